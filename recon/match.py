"""Correspondence across views for one frame set, and triangulation of the matched points.

Per frame set, each camera contributes a list of undistorted (normalised) blob centres.
For every camera pair, blobs closer than ``epipolar_tol_px`` to each other's epipolar lines
are candidate matches (rays that do not meet are never candidates). Each candidate is
triangulated from its two views and projected into the other cameras, where the nearest
blob within ``support_tol_px`` joins it. All hypotheses are refined on their reprojection
error, and then accepted greedily, most views first and lowest residual next, each blob
being used once (twice for a blob flagged as merged). Ghosts, the intersections of rays of
*different* markers, lose in this competition because the real markers' blobs are taken by
hypotheses with more views. Finally, views from blobs flagged as merged (two touching
markers) are left out of a point's triangulation when at least ``min_views`` clean views
remain, since a split blob's centroid is less accurate. Each accepted point carries two
residuals over the views that made it: the RMS reprojection error (px) and the RMS distance
from their rays (mm).

Shapes: per camera ``(n_c, 2)`` normalised coordinates; result ``(N, 3)`` points mm,
``(N, C)`` camera/blob tables.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from calib.triangulate import (
    ViewGeometry,
    ray_residual_mm,
    refine_points,
    triangulate_dlt,
    triangulate_midpoint,
)
from jcor.shapes import check_shape

__all__ = ["FramePoints", "MatchOptions", "epipolar_distance_px", "match_frames", "match_points"]


@dataclass(frozen=True, kw_only=True)
class MatchOptions:
    """Tolerances of :func:`match_points`.

    Attributes
    ----------
    epipolar_tol_px : float
        Max distance of a blob from the other view's epipolar line, px (symmetric mean).
    support_tol_px : float
        Max distance between a two-view point's projection and a blob in a further view, px.
    max_residual_px : float
        Max RMS reprojection error of an accepted point, px.
    min_views : int
        Fewest cameras for a point (2 keeps points that two of four cameras see).
    view_outlier_px : float
        A point seen by three or more cameras leaves out its worst view while that view's
        reprojection error is above this, px (or above 4 × the median view error of its
        frame's points of three or more views, when that is more: noisy footage keeps its
        views), and two views remain: the shifted centre of a marker that skin or another
        marker partly covers, or another marker's blob.
    oversize_ratio : float
        A view whose blob is this many times the diameter the point's other views give (at
        its depth) holds more than one marker, and is left out where two views remain.
    two_view_size_ratio : float
        A point of two views is kept only when the smaller of the diameters its two blobs
        give at its depth is at least this share of the larger: two views cannot outvote
        each other, and a blob that skin or another marker partly covers is the smaller.
    two_view_max_residual_px : float
        A point of two views is kept only up to this RMS reprojection error, px, or up to
        ``_NOISE_FACTOR`` × the median residual of the points of three or more views matched
        with it, when that is more (noisy footage): its views meet only along their epipolar
        lines, so the residual sees half of what is wrong.
    """

    epipolar_tol_px: float = 2.0
    support_tol_px: float = 3.0
    max_residual_px: float = 2.0
    min_views: int = 2
    view_outlier_px: float = 0.05
    oversize_ratio: float = 1.25
    two_view_size_ratio: float = 0.92
    two_view_max_residual_px: float = 0.1

    def __post_init__(self) -> None:
        for name in (
            "epipolar_tol_px",
            "support_tol_px",
            "max_residual_px",
            "view_outlier_px",
            "oversize_ratio",
            "two_view_size_ratio",
            "two_view_max_residual_px",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a positive number, got {v}")
        if int(self.min_views) < 2:
            raise ValueError(f"min_views: must be ≥ 2, got {self.min_views}")
        if self.two_view_size_ratio > 1:
            raise ValueError(f"two_view_size_ratio: must be ≤ 1, got {self.two_view_size_ratio}")
        if self.oversize_ratio < 1:
            raise ValueError(f"oversize_ratio: must be ≥ 1, got {self.oversize_ratio}")


#: Cameras a point's camera mask can name (bits of an int64).
MASK_BITS = 62


@dataclass(frozen=True)
class FramePoints:
    """The 3D points of one frame set.

    Attributes
    ----------
    points : (N, 3) float
        mm.
    residual_px : (N,) float
        RMS reprojection error over the cameras that saw the point, px.
    blob_index : (N, C) int
        Index of the blob used in each camera, -1 where the camera did not contribute.
    diameter_mm : (N,) float
        Marker diameter estimated from the blob radii and depths (NaN without radii).
    residual_mm : (N,) float or None
        RMS distance of the point from the rays of the cameras that saw it, mm
        (:func:`calib.triangulate.ray_residual_mm`); None (not known) becomes NaN.
    """

    points: np.ndarray
    residual_px: np.ndarray
    blob_index: np.ndarray
    diameter_mm: np.ndarray
    residual_mm: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.points)
        if self.residual_mm is None:
            object.__setattr__(self, "residual_mm", np.full(n, np.nan))
        elif np.shape(self.residual_mm) != (n,):
            raise ValueError(
                f"residual_mm: expected shape ({n},), got {np.shape(self.residual_mm)}"
            )

    @property
    def cameras(self) -> np.ndarray:
        """(N, C) bool: which cameras saw each point."""
        return self.blob_index >= 0

    @property
    def n_views(self) -> np.ndarray:
        """(N,) int."""
        return self.cameras.sum(axis=1)

    @functools.cached_property
    def camera_mask(self) -> np.ndarray:
        """(N,) int: bit c set where camera c saw the point (cameras beyond the 62nd are not
        named: an int64 holds no more)."""
        seen = self.cameras[:, :MASK_BITS]
        return seen.astype(np.int64) @ (np.int64(1) << np.arange(seen.shape[1], dtype=np.int64))

    def __len__(self) -> int:
        return self.points.shape[0]

    @classmethod
    def empty(cls, n_cameras: int) -> FramePoints:
        return cls(
            np.zeros((0, 3)), np.zeros(0), np.zeros((0, n_cameras), int), np.zeros(0), np.zeros(0)
        )


def _skew(t: np.ndarray) -> np.ndarray:
    return np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])


def epipolar_distance_px(geometry: ViewGeometry, i: int, j: int, xy_i, xy_j) -> np.ndarray:
    """Symmetric epipolar distance ``(n_i, n_j)`` in px between normalised points of two views.

    Parameters
    ----------
    xy_i : (n_i, 2) float
    xy_j : (n_j, 2) float
    """
    a = check_shape("xy_i", xy_i, (None, 2))
    b = check_shape("xy_j", xy_j, (None, 2))
    E = _essential(geometry, i, j)
    ah = np.column_stack([a, np.ones(len(a))])
    bh = np.column_stack([b, np.ones(len(b))])
    lj = ah @ E.T  # lines in view j, (n_i, 3)
    li = bh @ E  # lines in view i, (n_j, 3)
    alg = lj @ bh.T  # (n_i, n_j) = x_j^T E x_i
    dj = np.abs(alg) / np.maximum(np.linalg.norm(lj[:, :2], axis=1), 1e-300)[:, None]
    di = np.abs(alg) / np.maximum(np.linalg.norm(li[:, :2], axis=1), 1e-300)[None, :]
    return 0.5 * (dj * geometry.focal_px[j] + di * geometry.focal_px[i])


def match_points(
    geometry: ViewGeometry,
    xy: Sequence[np.ndarray],
    *,
    radius_px: Sequence[np.ndarray] | None = None,
    merged: Sequence[np.ndarray] | None = None,
    covered: Sequence[np.ndarray] | None = None,
    options: MatchOptions | None = None,
) -> FramePoints:
    """Match blobs across the cameras of one frame set and triangulate them.

    Parameters
    ----------
    geometry : ViewGeometry
        C cameras.
    xy : sequence of C arrays (n_c, 2)
        Undistorted, normalised blob centres per camera (``Camera.undistort``).
    radius_px : sequence of C arrays (n_c,), optional
        Blob radii, for the marker-diameter estimate.
    merged : sequence of C bool arrays (n_c,), optional
        Blobs flagged as merged may be used by two points.
    covered : sequence of C bool arrays (n_c,), optional
        Blobs of partly covered markers (``recon.detect.Blobs.covered``): like merged blobs,
        left out of a point that has two other views.
    options : MatchOptions, optional

    Returns
    -------
    FramePoints
    """
    C = len(geometry)
    if len(xy) != C:
        raise ValueError(f"xy: expected {C} cameras' blobs, got {len(xy)}")
    obs = [check_shape(f"xy[{c}]", v, (None, 2)) for c, v in enumerate(xy)]
    return match_frames(
        geometry,
        [obs],
        radius_px=None if radius_px is None else [radius_px],
        merged=None if merged is None else [merged],
        covered=None if covered is None else [covered],
        options=options,
    )[0]


def match_frames(
    geometry: ViewGeometry,
    xy: Sequence[Sequence[np.ndarray]],
    *,
    radius_px: Sequence[Sequence[np.ndarray]] | None = None,
    merged: Sequence[Sequence[np.ndarray]] | None = None,
    covered: Sequence[Sequence[np.ndarray]] | None = None,
    options: MatchOptions | None = None,
) -> list[FramePoints]:
    """:func:`match_points` for many frame sets at once (vectorised across the frames).

    Every frame set is matched on its own, exactly as :func:`match_points` does (the same
    candidates, the same greedy acceptance and so the same points), but the epipolar search,
    the support search, and the triangulation and refinement of all hypotheses run as single
    array operations over the frames. Use chunks of some tens of frames.

    Parameters
    ----------
    geometry : ViewGeometry
        C cameras.
    xy : sequence (T frames) of sequences of C arrays (n_tc, 2)
        Undistorted, normalised blob centres per frame and camera.
    radius_px : like ``xy`` with arrays (n_tc,), optional
    merged, covered : like ``xy`` with bool arrays (n_tc,), optional
    options : MatchOptions, optional

    Returns
    -------
    list of T FramePoints
    """
    opt = options or MatchOptions()
    C = len(geometry)
    T = len(xy)
    for k, frame in enumerate(xy):
        if len(frame) != C:
            raise ValueError(f"xy[{k}]: expected {C} cameras' blobs, got {len(frame)}")
    for name, extra in (("radius_px", radius_px), ("merged", merged), ("covered", covered)):
        if extra is not None and len(extra) != T:
            raise ValueError(f"{name}: expected {T} frames, got {len(extra)}")
    if T == 0:
        return []
    cams = [
        _CameraBlobs.stack(
            [xy[k][c] for k in range(T)],
            None if radius_px is None else [radius_px[k][c] for k in range(T)],
            None if merged is None else [merged[k][c] for k in range(T)],
            None if covered is None else [covered[k][c] for k in range(T)],
            name=f"camera {c}",
        )
        for c in range(C)
    ]
    return _match_stacked(geometry, cams, T, merged is not None, opt)


@dataclass(frozen=True)
class _CameraBlobs:
    """One camera's blobs over T frames: flat arrays, frame offsets and a padded copy."""

    flat: np.ndarray  # (n, 2)
    offsets: np.ndarray  # (T + 1,)
    padded: np.ndarray  # (T, m, 2), NaN beyond each frame's count
    radius: np.ndarray | None  # (n,)
    merged: np.ndarray  # (n,) bool
    covered: np.ndarray  # (n,) bool

    @classmethod
    def stack(cls, xy, radius, merged, covered, *, name: str) -> _CameraBlobs:
        arrs = [check_shape(f"xy ({name}, frame {k})", v, (None, 2)) for k, v in enumerate(xy)]
        counts = np.array([len(a) for a in arrs], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(counts)])
        flat = np.concatenate(arrs).astype(np.float64, copy=False) if arrs else np.zeros((0, 2))
        m = int(counts.max(initial=0))
        padded = np.full((len(arrs), m, 2), np.nan)
        if flat.size:
            frame = np.repeat(np.arange(len(arrs)), counts)
            padded[frame, np.arange(len(flat)) - offsets[frame]] = flat
        rad = None
        if radius is not None:
            rad = np.concatenate([np.asarray(r, np.float64).reshape(-1) for r in radius])
        flags = []
        for v in (merged, covered):
            flags.append(
                np.zeros(len(flat), bool)
                if v is None
                else np.concatenate([np.asarray(f, bool).reshape(-1) for f in v])
            )
        mer, cov = flags
        for label, v in (("radius_px", rad), ("merged", mer), ("covered", cov)):
            if v is not None and len(v) != len(flat):
                raise ValueError(f"{label} ({name}): expected {len(flat)} values, got {len(v)}")
        return cls(flat, offsets, padded, rad, mer, cov)


def _essential(geometry: ViewGeometry, i: int, j: int) -> np.ndarray:
    P = geometry.cam_from_world
    Ri, ti, Rj, tj = P[i, :, :3], P[i, :, 3], P[j, :, :3], P[j, :, 3]
    R = Rj @ Ri.T
    return _skew(tj - R @ ti) @ R  # x_j^T E x_i = 0


def _match_stacked(geometry, cams, T: int, has_merged: bool, opt) -> list[FramePoints]:
    C = len(cams)
    P = geometry.cam_from_world
    R = P[:, :, :3]
    f = geometry.focal_px
    # 1. Pairwise candidates by epipolar distance, triangulated from two views (midpoint).
    hyp_t, hyp_h, hyp_x = [], [], []
    for i in range(C):
        for j in range(i + 1, C):
            a, b = cams[i].padded, cams[j].padded  # (T, m_i, 2), (T, m_j, 2)
            if a.shape[1] == 0 or b.shape[1] == 0:
                continue
            E = _essential(geometry, i, j)
            ah = np.concatenate([a, np.ones((*a.shape[:2], 1))], axis=-1)
            bh = np.concatenate([b, np.ones((*b.shape[:2], 1))], axis=-1)
            lj = ah @ E.T  # (T, m_i, 3) lines in view j
            li = bh @ E  # (T, m_j, 3) lines in view i
            alg = np.abs(np.einsum("tak,tbk->tab", lj, bh))
            with np.errstate(invalid="ignore"):
                nj = np.maximum(np.sqrt(lj[..., 0] ** 2 + lj[..., 1] ** 2), 1e-300)
                ni = np.maximum(np.sqrt(li[..., 0] ** 2 + li[..., 1] ** 2), 1e-300)
                d = 0.5 * (alg / nj[:, :, None] * f[j] + alg / ni[:, None, :] * f[i])
                tt, ai, bj = np.nonzero(d <= opt.epipolar_tol_px)
            if tt.size == 0:
                continue
            xi = a[tt, ai]
            xj = b[tt, bj]
            di = xi @ R[i, :2] + R[i, 2]  # R^T [x, 1], row-wise
            dj = xj @ R[j, :2] + R[j, 2]
            X, ok = triangulate_midpoint(geometry.centers[i], di, geometry.centers[j], dj)
            if not ok.any():
                continue
            X = X[ok]
            h = np.full((int(ok.sum()), C), -1, dtype=np.int64)
            h[:, i], h[:, j] = ai[ok], bj[ok]
            hyp_t.append(tt[ok])
            hyp_h.append(h)
            hyp_x.append(X)
    if not hyp_h:
        return [FramePoints.empty(C) for _ in range(T)]
    tf = np.concatenate(hyp_t)
    H = np.concatenate(hyp_h)
    X2 = np.concatenate(hyp_x)
    # 2. Support from the other views: the nearest blob of the same frame.
    for k in range(C):
        pad = cams[k].padded
        if pad.shape[1] == 0:
            continue
        free = np.nonzero(H[:, k] < 0)[0]
        if free.size == 0:
            continue
        Xc = X2[free] @ R[k].T + P[k, :, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            proj = Xc[:, :2] / Xc[:, 2:3]
            diff = proj[:, None, :] - pad[tf[free]]
            dist = np.sqrt((diff**2).sum(axis=-1)) * f[k]  # (n, m_k)
        dist[np.isnan(dist)] = np.inf
        nearest = np.argmin(dist, axis=1)
        good = (Xc[:, 2] > 0) & (dist[np.arange(free.size), nearest] <= opt.support_tol_px)
        H[free[good], k] = nearest[good]
    # Duplicates (a 4-view point is found by all 6 pairs), per frame.
    U = np.unique(np.column_stack([tf, H]), axis=0)
    tf, H = U[:, 0], U[:, 1:]
    n_views = (H >= 0).sum(axis=1)
    sel = n_views >= opt.min_views
    tf, H = tf[sel], H[sel]
    if len(H) == 0:
        return [FramePoints.empty(C) for _ in range(T)]
    # Global blob ids (into each camera's flat arrays), -1 where absent.
    G = np.where(H >= 0, H + np.stack([cams[c].offsets[tf] for c in range(C)], axis=1), -1)
    # 3. Refine every hypothesis on its full support. A view that disagrees with the others
    # is left out while two remain (the hypothesis had three or more); then the poorly fitting
    # hypotheses are dropped.
    obs_h = _gather_flat(cams, G)
    X, res = refine_points(P, f, obs_h, triangulate_dlt(P, obs_h))
    X, res = _drop_outlier_views(P, f, obs_h, G, H, X, res, tf, T, opt)
    keep = np.isfinite(res) & (res <= opt.max_residual_px)
    tf, H, G, X, res = tf[keep], H[keep], G[keep], X[keep], res[keep]
    obs = obs_h[:, keep]  # (C, N, 2): each kept point's observations, for its ray residual
    n_views = (H >= 0).sum(axis=1)
    # 4. Greedy acceptance per frame: most views, then smallest residual; blobs used once. A
    # hypothesis of three or more views whose blob in some camera is taken already (two
    # markers in one blob there, or another marker's blob near this one's projection) is
    # accepted without that view while two views remain, and the blob is *shared*.
    order = np.lexsort((res, -n_views, tf))
    capacity = [np.where(cb.merged, 2, 1).tolist() if has_merged else None for cb in cams]
    used = [[0] * len(cb.flat) for cb in cams]
    shared = [np.zeros(len(cb.flat), bool) for cb in cams]
    rows = G.tolist()
    nv = n_views.tolist()
    chosen, trimmed = [], []
    for h in order.tolist():
        row = rows[h]
        taken = [
            c
            for c in range(C)
            if row[c] >= 0 and used[c][row[c]] >= (capacity[c][row[c]] if has_merged else 1)
        ]
        if taken:
            if nv[h] < 3 or nv[h] - len(taken) < 2:
                continue
            for c in taken:
                shared[c][row[c]] = True
                row[c] = -1
            trimmed.append(h)
        for c in range(C):
            if row[c] >= 0:
                used[c][row[c]] += 1
        chosen.append(h)
    if trimmed:
        t = np.asarray(trimmed, dtype=np.int64)
        G[t] = np.asarray([rows[h] for h in trimmed], dtype=np.int64)
        H[t] = np.where(G[t] >= 0, H[t], -1)
        _retriangulate(P, f, cams, G, X, res, obs, t)
    chosen = np.asarray(chosen, dtype=np.int64)
    tf, H, G, X, res = tf[chosen], H[chosen].copy(), G[chosen].copy(), X[chosen], res[chosen]
    obs = obs[:, chosen]
    # 5. Views that hold more or less than this marker are less accurate: blobs flagged as
    # merged, blobs two points share, blobs far larger than the point's other views say, and
    # partly covered markers' blobs. They are left out where enough clean views remain.
    if len(H):
        suspect = _view_flags(G, [shared[c] | cb.merged | cb.covered for c, cb in enumerate(cams)])
        suspect |= _oversize_views(P, f, X, G, cams, opt.oversize_ratio)
        clean = ((H >= 0) & ~suspect).sum(axis=1)
        redo = np.flatnonzero(suspect.any(axis=1) & (clean >= opt.min_views))
        if redo.size:
            H[redo] = np.where(suspect[redo], -1, H[redo])
            G[redo] = np.where(suspect[redo], -1, G[redo])
            _retriangulate(P, f, cams, G, X, res, obs, redo)
        # The views left may still disagree (a trimmed or cleaned point): again, the worst
        # view goes while it is off and two remain.
        X, res = _drop_outlier_views(P, f, obs, G, H, X, res, tf, T, opt)
        # A trimmed or cleaned point is held to the residual limit again.
        fits = np.isfinite(res) & (res <= opt.max_residual_px)
        if not fits.all():
            tf, H, G, X, res, obs = tf[fits], H[fits], G[fits], X[fits], res[fits], obs[:, fits]
    # 6. Two views must agree on the marker's size, and their rays must nearly meet; and
    # neither may be a blob that holds two markers (two views cannot outvote its centre).
    if len(H):
        two = (H >= 0).sum(axis=1) == 2
        if two.any():
            d = _view_diameters(P, f, X[two], G[two], cams)
            d = np.sort(np.where(np.isnan(d), np.inf, d), axis=1)[:, :2]  # smaller first
            known = np.isfinite(d).all(axis=1)  # without radii there is nothing to compare
            agree = ~known | (d[:, 0] >= opt.two_view_size_ratio * np.where(known, d[:, 1], 0))
            typical = _frame_medians(tf[~two], res[~two], T)[tf[two]]
            tol = np.fmin(
                np.fmax(opt.two_view_max_residual_px, _NOISE_FACTOR * typical),
                opt.max_residual_px,
            )
            doubtful = _view_flags(G[two], [shared[c] | cb.merged for c, cb in enumerate(cams)])
            doubtful = doubtful.any(axis=1)
            ok = np.ones(len(H), bool)
            ok[two] = agree & (res[two] <= tol) & ~doubtful
            tf, H, G, X, res, obs = tf[ok], H[ok], G[ok], X[ok], res[ok], obs[:, ok]
    diam = _diameters_flat(P, f, X, G, cams)
    res_mm = ray_residual_mm(P, obs, X)  # over exactly the views kept
    bounds = np.searchsorted(tf, np.arange(T + 1))
    return [
        FramePoints(X[a:b], res[a:b], H[a:b], diam[a:b], res_mm[a:b])
        for a, b in pairwise(bounds.tolist())
    ]


#: A view is an outlier only beyond this many times the median view error of the frames
#: matched together (noisy footage), whatever ``MatchOptions.view_outlier_px``.
_NOISE_FACTOR = 4.0


def _frame_medians(frame: np.ndarray, values: np.ndarray, n_frames: int) -> np.ndarray:
    """(n_frames,) median of ``values`` per frame (``frame`` the frame of each value; NaN
    values ignored), NaN for a frame without values."""
    ok = np.isfinite(values)
    frame, values = frame[ok], values[ok]
    out = np.full(n_frames, np.nan)
    if values.size == 0:
        return out
    order = np.lexsort((values, frame))
    frame, values = frame[order], values[order]
    start = np.searchsorted(frame, np.arange(n_frames))
    stop = np.searchsorted(frame, np.arange(n_frames), side="right")
    has = stop > start
    lo, hi = start + (stop - start - 1) // 2, start + (stop - start) // 2
    out[has] = 0.5 * (values[lo[has]] + values[hi[has]])
    return out


def _drop_outlier_views(P, f, obs, G, H, X, res, frame, n_frames: int, opt: MatchOptions):
    """Leave out, point by point, the worst view while its reprojection error exceeds
    ``opt.view_outlier_px`` (or ``_NOISE_FACTOR`` × the median view error of the frame set's
    points of three or more views, when that is more: noisy footage keeps its views) and the
    point keeps two views (from three or more); ``obs``, ``G`` and ``H`` are updated in place.
    Returns the refined points and residuals. Each frame set is treated on its own."""
    from calib.triangulate import reprojection_errors_px

    X, res = X.copy(), res.copy()
    tol = np.full(len(X), float(opt.view_outlier_px))
    many = np.flatnonzero(((G >= 0).sum(axis=1) >= 3) & (res <= opt.max_residual_px))
    if many.size:
        e = reprojection_errors_px(P, f, obs[:, many], X[many])  # (C, n)
        typical = _frame_medians(np.broadcast_to(frame[many], e.shape).ravel(), e.ravel(), n_frames)
        tol = np.fmax(tol, _NOISE_FACTOR * typical[frame])
    for _ in range(P.shape[0] - 2):
        nv = (G >= 0).sum(axis=1)
        cand = np.flatnonzero(nv >= 3)
        if cand.size == 0:
            break
        e = reprojection_errors_px(P, f, obs[:, cand], X[cand])  # (C, n)
        e = np.where(np.isfinite(e), e, -np.inf)
        worst = np.argmax(e, axis=0)
        bad = e[worst, np.arange(cand.size)] > tol[cand]
        if not bad.any():
            break
        idx, cw = cand[bad], worst[bad]
        G[idx, cw] = -1
        H[idx, cw] = -1
        obs[cw, idx] = np.nan
        X[idx], res[idx] = refine_points(P, f, obs[:, idx], triangulate_dlt(P, obs[:, idx]))
    return X, res


def _view_diameters(P, focal_px, X, G, cams) -> np.ndarray:
    """(n, C) marker diameter each view's blob radius gives at the point's depth, mm (NaN
    where the camera did not contribute or radii are unknown)."""
    d = np.full(G.shape, np.nan)
    if len(X) == 0 or any(cb.radius is None for cb in cams):
        return d
    depth = X @ P[:, 2, :3].T + P[None, :, 2, 3]  # (n, C)
    for c, cb in enumerate(cams):
        s = G[:, c] >= 0
        d[s, c] = 2.0 * cb.radius[G[s, c]] * depth[s, c] / focal_px[c]
    return d


def _oversize_views(P, focal_px, X, G, cams, ratio: float) -> np.ndarray:
    """(n, C) bool: views whose blob is over ``ratio`` × the median of the point's views."""
    d = _view_diameters(P, focal_px, X, G, cams)
    seen = np.isfinite(d)
    out = np.zeros(G.shape, bool)
    if not seen.any():
        return out
    many = seen.sum(axis=1) >= 3  # with two views, which of them is the odd one is unknown
    if many.any():
        with np.errstate(invalid="ignore"):
            med = np.nanmedian(d[many], axis=1)
            out[many] = d[many] > ratio * med[:, None]
    return out


def _view_flags(G: np.ndarray, flags: Sequence[np.ndarray]) -> np.ndarray:
    """(n, C) bool: each view's flag, ``flags[c]`` (per blob of camera c) at blob ``G[:, c]``;
    False where the camera did not contribute."""
    out = np.zeros(G.shape, bool)
    for c, flag in enumerate(flags):
        s = G[:, c] >= 0
        out[s, c] = flag[G[s, c]]
    return out


def _retriangulate(P, f, cams, G, X, res, obs, rows: np.ndarray) -> None:
    """Triangulate ``rows`` again from the views ``G`` now names; ``X``, ``res`` and ``obs``
    are updated in place."""
    obs[:, rows] = _gather_flat(cams, G[rows])
    X[rows], res[rows] = refine_points(P, f, obs[:, rows], triangulate_dlt(P, obs[:, rows]))


def _gather_flat(cams: Sequence[_CameraBlobs], G: np.ndarray) -> np.ndarray:
    """(C, n, 2) observations for global blob table ``G`` (n, C), NaN where -1."""
    out = np.full((len(cams), G.shape[0], 2), np.nan)
    for c, cb in enumerate(cams):
        s = G[:, c] >= 0
        out[c, s] = cb.flat[G[s, c]]
    return out


def _diameters_flat(P, focal_px, X, G, cams) -> np.ndarray:
    d = _view_diameters(P, focal_px, X, G, cams)
    cnt = np.isfinite(d).sum(axis=1)
    return np.where(cnt > 0, np.nansum(d, axis=1) / np.maximum(cnt, 1), np.nan)
