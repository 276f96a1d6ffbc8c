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
remain, since a split blob's centroid is less accurate.

Shapes: per camera ``(n_c, 2)`` normalised coordinates; result ``(N, 3)`` points mm,
``(N, C)`` camera/blob tables.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from jcor.shapes import check_shape
from recon.triangulate import ViewGeometry, refine_points, triangulate_dlt

__all__ = ["FramePoints", "MatchOptions", "epipolar_distance_px", "match_points"]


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
    """

    epipolar_tol_px: float = 2.0
    support_tol_px: float = 3.0
    max_residual_px: float = 2.0
    min_views: int = 2

    def __post_init__(self) -> None:
        for name in ("epipolar_tol_px", "support_tol_px", "max_residual_px"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a positive number, got {v}")
        if int(self.min_views) < 2:
            raise ValueError(f"min_views: must be ≥ 2, got {self.min_views}")


@dataclass(frozen=True)
class FramePoints:
    """The 3D points of one frame set.

    Attributes
    ----------
    points : (N, 3) float
        mm.
    residual_px : (N,) float
        RMS reprojection error over the cameras that saw the point.
    blob_index : (N, C) int
        Index of the blob used in each camera, -1 where the camera did not contribute.
    diameter_mm : (N,) float
        Marker diameter estimated from the blob radii and depths (NaN without radii).
    """

    points: np.ndarray
    residual_px: np.ndarray
    blob_index: np.ndarray
    diameter_mm: np.ndarray

    @property
    def cameras(self) -> np.ndarray:
        """(N, C) bool: which cameras saw each point."""
        return self.blob_index >= 0

    @property
    def n_views(self) -> np.ndarray:
        """(N,) int."""
        return self.cameras.sum(axis=1)

    def __len__(self) -> int:
        return self.points.shape[0]

    @classmethod
    def empty(cls, n_cameras: int) -> FramePoints:
        return cls(np.zeros((0, 3)), np.zeros(0), np.zeros((0, n_cameras), int), np.zeros(0))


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
    P = geometry.cam_from_world
    Ri, ti, Rj, tj = P[i, :, :3], P[i, :, 3], P[j, :, :3], P[j, :, 3]
    R = Rj @ Ri.T
    t = tj - R @ ti
    E = _skew(t) @ R  # x_j^T E x_i = 0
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
    options : MatchOptions, optional

    Returns
    -------
    FramePoints
    """
    opt = options or MatchOptions()
    C = len(geometry)
    if len(xy) != C:
        raise ValueError(f"xy: expected {C} cameras' blobs, got {len(xy)}")
    obs = [check_shape(f"xy[{c}]", v, (None, 2)) for c, v in enumerate(xy)]
    P = geometry.cam_from_world
    # 1. Pairwise candidates by epipolar distance, triangulated from two views.
    hyp_cams: list[np.ndarray] = []
    hyp_pts: list[np.ndarray] = []
    R = P[:, :, :3]
    for i in range(C):
        for j in range(i + 1, C):
            if len(obs[i]) == 0 or len(obs[j]) == 0:
                continue
            d = epipolar_distance_px(geometry, i, j, obs[i], obs[j])
            ai, bj = np.nonzero(d <= opt.epipolar_tol_px)
            if ai.size == 0:
                continue
            # Two-view point: midpoint of the closest approach of the two rays.
            di = np.column_stack([obs[i][ai], np.ones(ai.size)]) @ R[i]  # R^T x, row-wise
            dj = np.column_stack([obs[j][bj], np.ones(bj.size)]) @ R[j]
            w0 = geometry.centers[i] - geometry.centers[j]
            a, b, c = (di * di).sum(1), (di * dj).sum(1), (dj * dj).sum(1)
            e, f = di @ w0, dj @ w0
            den = a * c - b * b
            ok = den > 1e-12 * a * c
            with np.errstate(divide="ignore", invalid="ignore"):
                si = (b * f - c * e) / den
                tj = (a * f - b * e) / den
            ok &= (si > 0) & (tj > 0)  # in front of both cameras
            if not ok.any():
                continue
            X = 0.5 * (
                geometry.centers[i]
                + si[ok, None] * di[ok]
                + geometry.centers[j]
                + tj[ok, None] * dj[ok]
            )
            h = np.full((int(ok.sum()), C), -1, dtype=np.int64)
            h[:, i], h[:, j] = ai[ok], bj[ok]
            hyp_cams.append(h)
            hyp_pts.append(X)
    if not hyp_cams:
        return FramePoints.empty(C)
    H = np.concatenate(hyp_cams)
    X2 = np.concatenate(hyp_pts)
    # 2. Support from the other views.
    for k in range(C):
        if len(obs[k]) == 0:
            continue
        free = H[:, k] < 0
        if not free.any():
            continue
        Xc = X2[free] @ P[k, :, :3].T + P[k, :, 3]
        ok = Xc[:, 2] > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            proj = Xc[:, :2] / Xc[:, 2:3]
        dist = np.linalg.norm(proj[:, None, :] - obs[k][None, :, :], axis=-1)
        dist *= geometry.focal_px[k]
        nearest = np.argmin(dist, axis=1)
        good = ok & (dist[np.arange(len(nearest)), nearest] <= opt.support_tol_px)
        col = H[free, k]
        col[good] = nearest[good]
        H[free, k] = col
    # Duplicates (a 4-view point is found by all 6 pairs).
    H = np.unique(H, axis=0)
    n_views = (H >= 0).sum(axis=1)
    H = H[n_views >= opt.min_views]
    if len(H) == 0:
        return FramePoints.empty(C)
    # 3. Refine every hypothesis on its full support; drop the poorly fitting ones.
    obs_h = _gather(obs, H)
    X = triangulate_dlt(P, obs_h)
    X, res = refine_points(P, geometry.focal_px, obs_h, X)
    keep = np.isfinite(res) & (res <= opt.max_residual_px)
    H, X, res = H[keep], X[keep], res[keep]
    n_views = (H >= 0).sum(axis=1)
    # 4. Greedy acceptance: most views, then smallest residual; blobs used once.
    order = np.lexsort((res, -n_views))
    capacity = [
        np.where(np.asarray(merged[c], bool), 2, 1) if merged is not None else np.ones(len(o), int)
        for c, o in enumerate(obs)
    ]
    used = [np.zeros(len(o), int) for o in obs]
    chosen = []
    for h in order:
        row = H[h]
        cams = np.nonzero(row >= 0)[0]
        if all(used[c][row[c]] < capacity[c][row[c]] for c in cams):
            for c in cams:
                used[c][row[c]] += 1
            chosen.append(h)
    chosen = np.asarray(chosen, dtype=np.int64)
    H, X, res = H[chosen].copy(), X[chosen], res[chosen]
    # 5. Views from merged blobs are less accurate: leave them out where enough others remain.
    if merged is not None and len(H):
        is_m = np.zeros(H.shape, bool)
        for c in range(C):
            sel = H[:, c] >= 0
            if sel.any():
                is_m[sel, c] = np.asarray(merged[c], bool)[H[sel, c]]
        clean = ((H >= 0) & ~is_m).sum(axis=1)
        redo = is_m.any(axis=1) & (clean >= opt.min_views)
        if redo.any():
            H[redo] = np.where(is_m[redo], -1, H[redo])
            obs_r = _gather(obs, H[redo])
            Xr, rr = refine_points(P, geometry.focal_px, obs_r, triangulate_dlt(P, obs_r))
            X[redo], res[redo] = Xr, rr
    diam = _diameters(P, geometry, X, H, radius_px)
    return FramePoints(X, res, H, diam)


def _gather(obs: Sequence[np.ndarray], H: np.ndarray) -> np.ndarray:
    """(C, n, 2) observations for hypothesis table ``H`` (n, C), NaN where -1."""
    C = H.shape[1]
    out = np.full((C, H.shape[0], 2), np.nan)
    for c in range(C):
        sel = H[:, c] >= 0
        if sel.any():
            out[c, sel] = obs[c][H[sel, c]]
    return out


def _diameters(P, geometry, X, H, radius_px) -> np.ndarray:
    if radius_px is None or len(X) == 0:
        return np.full(len(X), np.nan)
    depth = np.einsum("cij,nj->nci", P[:, :, :3], X)[..., 2] + P[None, :, 2, 3]  # (n, C)
    d = np.full(H.shape, np.nan)
    for c in range(H.shape[1]):
        sel = H[:, c] >= 0
        if sel.any():
            r = np.asarray(radius_px[c], dtype=np.float64)[H[sel, c]]
            d[sel, c] = 2.0 * r * depth[sel, c] / geometry.focal_px[c]
    cnt = np.isfinite(d).sum(axis=1)
    return np.where(cnt > 0, np.nansum(d, axis=1) / np.maximum(cnt, 1), np.nan)
