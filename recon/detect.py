"""2D marker detection: bright blobs in one image, with subpixel centroids.

The detector takes an array (never a path). It works in two passes:

1. a coarse pass finds candidate regions cheaply: cells of ``DetectOptions.coarse_factor`` px
   holding a pixel above the threshold (on every second row), grouped by 8-connectivity (the
   same as labelling a max-pooled image, so even a 3 px marker is kept); the threshold itself
   comes from a sparse sample. For the default 4 px cells and frame sizes that are multiples
   of 4, the rows are max-pooled in pairs, thresholded, and each cell's 4 mask bytes read as
   one 32-bit word: three OpenCV calls over the image and no per-pixel Python work;
2. the exact work happens only in a small region of interest around each candidate, at full
   resolution: connected components, size and shape filters, the background level, and a
   grey-weighted centroid on background-subtracted intensities. For the weighted centroid all
   regions are gathered side by side into one strip and measured together (one labelling
   call, moments by ``np.bincount``), without a Python loop over blobs; a region with a blob
   that looks merged is measured again on its own, where it can be split.

Pixel convention: the origin is at the *centre* of the top-left pixel, ``x`` to the right and
``y`` down, the same as ``cv2.projectPoints``. Pixel ``(row i, column j)`` covers
``x ∈ [j − ½, j + ½]``, ``y ∈ [i − ½, i + ½]``.

Shapes: ``(N, 2)`` centroids ``(x, y)`` px, ``(N,)`` per-blob values.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from jcor.options import NON_NEGATIVE, POSITIVE, between, check_ranges

log = logging.getLogger(__name__)

__all__ = ["Blobs", "CentroidFit", "DetectOptions", "auto_threshold", "detect_blobs"]


class CentroidFit(StrEnum):
    """How a blob's centre is computed."""

    AUTO = "auto"  # weighted, or circle where the two disagree (a partly covered marker)
    WEIGHTED = "weighted"  # grey-weighted centroid of background-subtracted intensity
    CIRCLE = "circle"  # circle through the rim: the half-coverage contour (see _measure_boxes)
    ELLIPSE = "ellipse"  # cv2.fitEllipse through the same edge points


@dataclass(frozen=True, kw_only=True)
class DetectOptions:
    """Options of :func:`detect_blobs`; the defaults suit 8/16-bit marker footage.

    Attributes
    ----------
    threshold : float or None
        Absolute grey level (≥ 0) that separates markers from background, in the image's units.
        ``None`` (default) chooses it per image, see :func:`auto_threshold`.
    min_contrast : float
        For the automatic threshold: the level is at least ``bg + min_contrast * (max − bg)``.
    min_area_px, max_area_px : float
        Accepted blob area (pixels above threshold).
    min_circularity : float
        Blobs whose axis ratio (minor/major, from second moments) is below this are either
        split (``split_merged``) or reported with ``merged = True``; never silently dropped.
    reject_below : float
        Blobs with an axis ratio below this are dropped as not being markers (streaks, edges).
    coarse_factor : int
        Cell size (px) in which the coarse pass groups bright pixels.
    margin_px : int
        Extra full-resolution pixels around each candidate region.
    fit : CentroidFit
        ``auto`` (default): whole markers take the weighted centroid. A blob that is not
        quite round (axis ratio below ``auto_circularity``) or lies on an uneven background
        (skin beside it) is measured on its coverage, each pixel against its own background;
        when the circle through its rim lies more than ``auto_moved_px`` from that centre,
        it is a marker that skin or another marker partly covers, and takes the circle's
        centre and radius (``Blobs.covered``). ``weighted``: the weighted centroid for every
        blob; ``circle`` or ``ellipse``: that fit for every blob.
    auto_circularity : float
        For ``auto``: rounder blobs on an even background keep the weighted centroid.
    auto_moved_px : float
        For ``auto``: how far the rim circle may lie from the coverage centre of a whole
        marker, px.
    split_merged : bool
        Try to split blobs that look like two touching markers (distance-transform peaks).
    """

    threshold: float | None = field(default=None, metadata={"range": NON_NEGATIVE})
    min_contrast: float = 0.1
    min_area_px: float = field(default=3.0, metadata={"range": POSITIVE})
    max_area_px: float = field(default=5000.0, metadata={"range": POSITIVE})
    min_circularity: float = 0.7
    reject_below: float = 0.15
    coarse_factor: int = 4
    margin_px: int = 3
    fit: CentroidFit = CentroidFit.AUTO
    auto_circularity: float = field(default=0.995, metadata={"range": between(0.0, 1.0)})
    auto_moved_px: float = field(default=0.03, metadata={"range": NON_NEGATIVE})
    split_merged: bool = True

    def __post_init__(self) -> None:
        check_ranges(self)
        if not 0.0 <= self.min_contrast < 1.0:
            raise ValueError(f"min_contrast: must be in [0, 1), got {self.min_contrast}")
        if not 0 < self.min_area_px <= self.max_area_px:
            raise ValueError(
                f"min_area_px/max_area_px: need 0 < min ≤ max, got "
                f"{self.min_area_px}, {self.max_area_px}"
            )
        if not 0.0 <= self.reject_below <= self.min_circularity <= 1.0:
            raise ValueError("need 0 ≤ reject_below ≤ min_circularity ≤ 1")
        if int(self.coarse_factor) < 1:
            raise ValueError(f"coarse_factor: must be ≥ 1, got {self.coarse_factor}")
        if int(self.margin_px) < 1:
            raise ValueError(f"margin_px: must be ≥ 1, got {self.margin_px}")
        object.__setattr__(self, "fit", CentroidFit(self.fit))
        object.__setattr__(self, "coarse_factor", int(self.coarse_factor))
        object.__setattr__(self, "margin_px", int(self.margin_px))


def _readonly(a: np.ndarray, dtype) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=dtype)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Blobs:
    """Blobs found in one image.

    Attributes
    ----------
    centroids : (N, 2) float
        Subpixel centres ``(x, y)`` in px, pixel-centre origin (as ``cv2.projectPoints``).
    radius_px : (N,) float
        Equivalent radius: ``sqrt(integrated intensity / (peak − bg) / π)``; exact for a
        flat-topped disc, and independent of the threshold.
    peak : (N,) float
        Highest grey level in the blob (image units, background not subtracted).
    area_px : (N,) float
        Pixels above the threshold.
    circularity : (N,) float
        Minor/major axis ratio from intensity-weighted second moments (1 for a disc).
    merged : (N,) bool
        True where the blob looks like touching markers (split or not).
    covered : (N,) bool
        True where the centre is that of the circle through the visible rim (``fit`` auto,
        circle or ellipse, where it moved the centre): a marker that skin or another marker
        partly covers, whose centre is less certain than a whole marker's.
    threshold : float
        The grey level used.
    """

    centroids: np.ndarray
    radius_px: np.ndarray
    peak: np.ndarray
    area_px: np.ndarray
    circularity: np.ndarray
    merged: np.ndarray
    threshold: float = float("nan")
    covered: np.ndarray | None = None
    _n: int = field(init=False, repr=False, default=0)

    def __post_init__(self) -> None:
        from jcor.shapes import check_shape

        c = check_shape("centroids", self.centroids, (None, 2))
        n = c.shape[0]
        object.__setattr__(self, "centroids", _readonly(c, np.float64))
        for name in ("radius_px", "peak", "area_px", "circularity"):
            v = check_shape(name, getattr(self, name), (n,))
            object.__setattr__(self, name, _readonly(v, np.float64))
        m = check_shape("merged", self.merged, (n,), dtype=bool)
        object.__setattr__(self, "merged", _readonly(m, bool))
        cov = np.zeros(n, bool) if self.covered is None else self.covered
        object.__setattr__(self, "covered", _readonly(check_shape("covered", cov, (n,)), bool))
        object.__setattr__(self, "_n", n)

    def __len__(self) -> int:
        return self._n

    @classmethod
    def empty(cls, threshold: float = float("nan")) -> Blobs:
        z = np.zeros(0)
        return cls(np.zeros((0, 2)), z, z, z, z, np.zeros(0, bool), threshold)


def _to_grey(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (3, 4):
        import cv2

        code = cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        if img.dtype not in (np.uint8, np.uint16, np.float32):
            img = img.astype(np.float32)
        img = cv2.cvtColor(np.ascontiguousarray(img), code)
    elif img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim != 2:
        raise ValueError(f"image: expected shape (H, W) or (H, W, 3|4), got {np.shape(image)}")
    if img.dtype == np.bool_:
        img = img.astype(np.uint8) * 255
    if img.dtype not in (np.uint8, np.uint16, np.float32):
        img = img.astype(np.float32)
    return np.ascontiguousarray(img)


def _otsu(values: np.ndarray) -> float:
    """Otsu's level on a 256-bin histogram of ``values`` (any dtype)."""
    if values.dtype == np.uint8 and values.ndim == 2:
        import cv2

        level, _ = cv2.threshold(values, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
        return float(level) + 0.5
    lo, hi = float(values.min()), float(values.max())
    if hi <= lo:
        return hi
    scale = 255.0 / (hi - lo)
    bins = np.minimum(((values.astype(np.float32) - lo) * scale).astype(np.int32), 255)
    hist = np.bincount(bins.ravel(), minlength=256).astype(np.float64)
    p = hist / hist.sum()
    omega = np.cumsum(p)
    mu = np.cumsum(p * np.arange(256))
    with np.errstate(divide="ignore", invalid="ignore"):
        sigma_b = (mu[-1] * omega - mu) ** 2 / (omega * (1.0 - omega))
    sigma_b[~np.isfinite(sigma_b)] = 0.0
    k = int(np.argmax(sigma_b))
    return lo + (k + 0.5) / scale


def auto_threshold(grey: np.ndarray, min_contrast: float = 0.1) -> float:
    """Automatic marker threshold for a greyscale image.

    The background level ``bg`` and noise ``σ`` come from the median and MAD of a sparse
    sample (for a background clipped at the floor, from the pixels above it); the level is
    the largest of Otsu's level (on every 8th pixel of every 8th row), ``bg + 6σ`` and ``bg +
    min_contrast·(max − bg)`` (the maximum over every second row, as
    the coarse pass sees it), so that an image of pure noise yields no blobs.

    Parameters
    ----------
    grey : (H, W) array
        Any numeric dtype.
    """
    import cv2

    _, top, _, _ = cv2.minMaxLoc(grey[::2] if grey.shape[0] >= 64 else grey)
    return _auto_level(grey, min_contrast, float(top))


#: The median of a half-normal distribution, in units of its σ.
_HALF_NORMAL_MEDIAN = 0.6745

#: A background clipped at the floor is told by noise: at least this share of the pixels is
#: just above the floor (clipped zero-mean noise leaves 15-40 % there; markers and skin on a
#: noiseless black, none).
_CLIPPED_SHARE = 0.1


def _clipped_sigma(above: np.ndarray, n: int) -> float:
    """σ of noise clipped at the floor, from the histogram ``above`` of the levels 1, 2, ...
    above it (of ``n`` sampled pixels); 0 where there is no such noise.

    The noise is the run of occupied levels starting right above the floor, falling off
    from there; a plateau further up (skin, a marker) is not part of it. The median of that
    run is 0.67 σ above the floor.
    """
    if above.size == 0 or above[0] == 0:
        return 0.0
    empty = np.flatnonzero(above == 0)
    run = above[: empty[0]] if empty.size else above
    if run.sum() < _CLIPPED_SHARE * n or run[-1] > run[0]:
        return 0.0
    mid = int(np.searchsorted(np.cumsum(run), run.sum() / 2.0, side="left"))
    return (mid + 1) / _HALF_NORMAL_MEDIAN


def _auto_level(grey: np.ndarray, min_contrast: float, top: float) -> float:
    """:func:`auto_threshold` given the image's maximum ``top`` (over every second row).

    Where the background is clipped at the sensor's floor (half the pixels or more at the
    lowest level, so their MAD is 0 and says nothing of the noise) and noise lifts a tenth or
    more of them just above it, σ comes from those pixels instead (:func:`_clipped_sigma`):
    the median of the noise's upper half is 0.67 σ above it. Without this a dim frame's
    threshold falls into the noise, and thousands of noise
    specks are measured as blobs.
    """
    # An even step: the sampled rows are among those the coarse pass reads (still cached).
    step = max(2, 2 * int(np.sqrt(grey.size / 2048) / 2 + 0.5))
    if grey.dtype == np.uint8:
        # The same order statistics from histograms (np.partition is slow on the many equal
        # values of a dark frame): the smallest level whose cumulative count exceeds half.
        sample = grey[::step, ::step].ravel()
        half = sample.size // 2
        hist = np.bincount(sample, minlength=256)
        bg_i = int(np.searchsorted(np.cumsum(hist), half, side="right"))
        dev_hist = np.bincount(np.abs(np.arange(256) - bg_i), weights=hist)
        bg = float(bg_i)
        sigma = 1.4826 * float(np.searchsorted(np.cumsum(dev_hist), half, side="right"))
        floor = int(np.flatnonzero(hist)[0]) if sample.size else 0
        if bg_i == floor:
            sigma = max(sigma, _clipped_sigma(hist[floor + 1 :], sample.size))
    else:
        sample = grey[::step, ::step].astype(np.float32).ravel()
        half = sample.size // 2
        bg = float(np.partition(sample, half)[half])
        dev = np.abs(sample - bg)
        sigma = 1.4826 * float(np.partition(dev, half)[half])
        if sample.size and bg == float(sample.min()):
            levels = np.round(sample - bg).astype(np.int64)  # in the image's own units
            above = np.bincount(np.clip(levels, 0, 4096))[1:]
            sigma = max(sigma, _clipped_sigma(above, sample.size))
    sub = np.ascontiguousarray(grey[::8, ::8]) if grey.size > 65536 else grey
    return max(_otsu(sub), bg + 6.0 * sigma, bg + min_contrast * (top - bg))


def _pooled_rows(grey: np.ndarray, f: int) -> np.ndarray | None:
    """``max(row 4i, row 4i + 2)`` for every 4-row band, (H/4, W), when the fast coarse pass
    applies (``f == 4``, ``H`` and ``W`` multiples of 4, ``H ≥ 64``); otherwise None."""
    import cv2

    h, w = grey.shape
    if f != 4 or h < 64 or h % 4 or w % 4:
        return None
    return cv2.max(grey[0::4], grey[2::4])


def _coarse_cells(grey: np.ndarray, level: float, f: int, pooled: np.ndarray | None):
    """Cells of ``f × f`` px holding a pixel above ``level`` on an even row.

    Returns ``(cy, cx)`` int64 arrays of cell rows and columns in row-major order. With
    ``pooled`` (see :func:`_pooled_rows`; 8-bit ones are thresholded in place, so they are
    spent) the row-pair maxima are thresholded and each run of 4 mask bytes read as one
    32-bit word, so a cell is a nonzero word: no per-pixel lists.
    """
    import cv2

    lvl = float(np.floor(level)) if np.issubdtype(grey.dtype, np.integer) else float(level)
    if pooled is not None:
        if pooled.dtype == np.uint8:
            _, mask = cv2.threshold(pooled, lvl, 255, cv2.THRESH_BINARY, dst=pooled)
        else:
            mask = cv2.compare(pooled, lvl, cv2.CMP_GT)
        cells = (np.ascontiguousarray(mask).view(np.uint32) != 0).view(np.uint8)
        pts = cv2.findNonZero(cells)
        if pts is None:
            return None
        pts = pts.reshape(-1, 2).astype(np.int64)
        return pts[:, 1], pts[:, 0]
    h, w = grey.shape
    # Every second row is enough to find a blob at least 2 rows tall (the exact pass then
    # works on all rows of its region); it halves the cost of this full-image pass.
    row_step = 2 if h >= 64 else 1
    pts = cv2.findNonZero(cv2.compare(grey[::row_step], lvl, cv2.CMP_GT))
    if pts is None:
        return None
    pts = pts.reshape(-1, 2).astype(np.int64)
    pts[:, 1] *= row_step
    wc = (w + f - 1) // f
    cell = np.unique((pts[:, 1] // f) * wc + pts[:, 0] // f)
    return cell // wc, cell % wc


def _squeeze(v: np.ndarray, size: int) -> np.ndarray:
    """New coordinates for ``v`` (ints in ``[0, size)``): the occupied values in order, one
    empty slot after each run of them, none before the first (adjacency, and its absence,
    are kept)."""
    occ = np.zeros(size + 1, bool)
    occ[v + 1] = True
    kept = occ[1:] | occ[:-1]
    return np.cumsum(kept)[v] - 1


def _coarse_regions(
    grey: np.ndarray, level: float, f: int, margin: int, pooled: np.ndarray | None = None
) -> np.ndarray:
    """Boxes ``(x0, y0, x1, y1)`` (full-res, exclusive ends) around bright regions.

    The ``f × f`` cells holding a pixel above ``level`` (on every second row) are grouped by
    8-connectivity; each group's cells, grown by ``margin`` px, give one box. This equals
    labelling a max-pooled image.
    """
    import cv2

    h, w = grey.shape
    found = _coarse_cells(grey, level, f, pooled)
    if found is None:
        return np.zeros((0, 4), np.int64)
    cy, cx = found
    # Label a compressed cell image: the occupied rows and columns only, each run of empty
    # ones replaced by a single empty one. That keeps 8-connectivity exactly, and is a
    # fraction of the full cell grid.
    r, c = _squeeze(cy, (h + f - 1) // f), _squeeze(cx, (w + f - 1) // f)
    small = np.zeros((int(r.max()) + 1, int(c.max()) + 1), np.uint8)
    small[r, c] = 1
    _, img_lab = cv2.connectedComponents(small, connectivity=8, ltype=cv2.CV_32S)
    lab = img_lab[r, c] - 1
    n = int(lab.max()) + 1
    # Each group's cell range (ufunc.at on matching integer dtypes is a fast loop).
    cx, cy, lab = cx.astype(np.int64), cy.astype(np.int64), lab.astype(np.intp)
    g0 = np.full((2, n), np.iinfo(np.int64).max)
    g1 = np.full((2, n), -1)
    np.minimum.at(g0[0], lab, cx)
    np.minimum.at(g0[1], lab, cy)
    np.maximum.at(g1[0], lab, cx)
    np.maximum.at(g1[1], lab, cy)
    lo = np.maximum(g0 * f - margin, 0)
    hi = np.minimum((g1 + 1) * f + margin, np.array([[w], [h]]))
    return np.concatenate([lo, hi]).T.copy()


def _edge_points(patch: np.ndarray, level: float, support: np.ndarray) -> np.ndarray:
    """Subpixel crossings of ``level`` between 4-neighbours inside ``support``, (K, 2) x,y."""
    pts = []
    a, b = patch[:, :-1], patch[:, 1:]
    sel = ((a - level) * (b - level) < 0) & support[:, :-1] & support[:, 1:]
    if sel.any():
        r, c = np.nonzero(sel)
        t = (level - a[sel]) / (b[sel] - a[sel])
        pts.append(np.stack([c + t, r.astype(np.float64)], axis=1))
    a, b = patch[:-1, :], patch[1:, :]
    sel = ((a - level) * (b - level) < 0) & support[:-1, :] & support[1:, :]
    if sel.any():
        r, c = np.nonzero(sel)
        t = (level - a[sel]) / (b[sel] - a[sel])
        pts.append(np.stack([c.astype(np.float64), r + t], axis=1))
    return np.concatenate(pts) if pts else np.zeros((0, 2))


def _kasa(pts: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic (Kåsa) circle through points (n, 2): centre (2,) and radius."""
    m = pts.mean(axis=0)
    q = pts - m
    A = np.column_stack([q, np.ones(len(q))])
    rhs = (q**2).sum(axis=1)
    try:
        sol = np.linalg.solve(A.T @ A, A.T @ rhs)
    except np.linalg.LinAlgError:
        sol, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    c = sol[:2] / 2.0
    return m + c, float(np.sqrt(max(sol[2] + c @ c, 0.0)))


#: Edge points within this of a candidate circle count for it, px (RANSAC step).
_RIM_TOL_PX = 0.2
_RIM_TRIALS = 64


def _circles_through(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray):
    """Centres (K, 2) and radii (K,) of the circles through point triples (NaN: collinear)."""
    (ax, ay), (bx, by), (cx, cy) = p1.T, p2.T, p3.T
    d = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    a2, b2, c2 = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / d
        uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d
    return np.stack([ux, uy], axis=1), np.hypot(ax - ux, ay - uy)


def _fit_circle_radius(pts: np.ndarray) -> tuple[np.ndarray, float, float] | None:
    """Circle centre (2,), radius and inlier share through a blob's edge points, robust to
    the edge of something that covers part of the marker.

    The rim is the largest set of edge points on one circle: circles through random triples
    of points (a fixed seed, so the result is repeatable) are scored by the points within
    ``_RIM_TOL_PX``; the best one's points are fitted (Kåsa) and the fit refined on the
    points within ``max(0.75 × tol, 3 × robust sd)``. The points of a straight or concave
    occluding edge fit no circle of the marker's size and drop out. None with fewer than 5
    points.
    """
    n = pts.shape[0]
    if n < 5:
        return None
    centre, r = _kasa(pts)
    if np.abs(np.linalg.norm(pts - centre, axis=1) - r).max() < _RIM_TOL_PX:
        return centre, r, 1.0  # every point on one circle: nothing covers the marker
    rng = np.random.default_rng(0)
    triples = rng.integers(0, n, (_RIM_TRIALS, 3))  # a repeated point makes no circle
    centres, radii = _circles_through(pts[triples[:, 0]], pts[triples[:, 1]], pts[triples[:, 2]])
    span = float(np.ptp(pts, axis=0).max())
    ok = np.isfinite(radii) & (radii > 0.25 * span) & (radii < 1.5 * span)
    if ok.any():
        res = np.abs(np.linalg.norm(pts[None] - centres[ok][:, None], axis=2) - radii[ok][:, None])
        keep = res[np.argmax((res < _RIM_TOL_PX).sum(axis=1))] < _RIM_TOL_PX
    else:
        keep = np.ones(n, bool)
    if keep.sum() < 5:
        keep = np.ones(n, bool)
    centre, r = _kasa(pts[keep])
    for _ in range(5):
        res = np.abs(np.linalg.norm(pts - centre, axis=1) - r)
        new = res <= max(0.75 * _RIM_TOL_PX, 3.0 * 1.4826 * float(np.median(res[keep])))
        if new.sum() < 5 or np.array_equal(new, keep):
            break
        keep = new
        centre, r = _kasa(pts[keep])
    return centre, r, float(keep.mean())


def _fit_ellipse(pts: np.ndarray) -> np.ndarray | None:
    import cv2

    if pts.shape[0] < 6:
        return None
    (cx, cy), _, _ = cv2.fitEllipse(pts.astype(np.float32).reshape(-1, 1, 2))
    return np.array([cx, cy], dtype=np.float64)


def _split_seeds(mask: np.ndarray) -> list[tuple[float, float, float]]:
    """Distance-transform peaks ``(x, y, r)`` of a blob mask that look like separate discs."""
    import cv2

    dist = cv2.distanceTransform(mask, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    dmax = float(dist.max())
    if dmax < 1.5:
        return []
    peaks = (dist >= cv2.dilate(dist, np.ones((3, 3), np.uint8))) & (dist >= 0.5 * dmax)
    n, lab, _, cents = cv2.connectedComponentsWithStats(peaks.view(np.uint8), connectivity=8)
    seeds = []
    for k in range(1, n):
        r = float(dist[lab == k].max())
        seeds.append((float(cents[k, 0]), float(cents[k, 1]), r))
    # Keep only peaks that are not just ridges of one disc: mutual distance > larger radius.
    seeds.sort(key=lambda s: -s[2])
    kept: list[tuple[float, float, float]] = []
    for s in seeds:
        if all(np.hypot(s[0] - k[0], s[1] - k[1]) > max(s[2], k[2]) for k in kept):
            kept.append(s)
    return kept if len(kept) >= 2 else []


#: The background of a blob is this decile of the grey levels around it (capped at the
#: threshold): on black it is the noise floor, the median's equal within the noise, and where a
#: dim surface (skin, a sleeve) borders part of the marker it is that surface's level, so the
#: surface's pixels in the blob's rim weigh nothing and do not pull the centre toward it.
_BG_RANK = 9


#: The decile of a blob's own pixels taken as its flat top, for its coverage.
_TOP_RANK = 9

#: For ``auto``: a blob flagged as merged whose edge lies on one circle for at least this
#: share of its points is one partly covered marker (half a disc keeps about 0.6 of its
#: edge on its rim). Two touching markers keep about half each: the circle then is one of
#: them, whose centre is still right.
_RIM_SHARE = 0.5

#: For ``auto``: the share of its rim circle's disc a blob on black lacks before it counts
#: as partly covered.
_MISSING = 0.03

#: A circle fit's radius may exceed the blob's equivalent radius by this factor at most (a
#: marker half covered still shows an arc of its rim; a larger circle is a failed fit).
_MAX_RIM_GROWTH = 1.5

#: For ``auto``: a blob whose surroundings span more than this share of its height (their
#: upper and lower deciles) lies on an uneven background and is measured on its coverage.
_UNEVEN = 0.05


def _uneven(upper, lower, peak):
    """Whether a blob of ``peak`` lies on an uneven background, from its border's upper and
    lower deciles (scalars or arrays)."""
    return (upper - lower) > _UNEVEN * (peak - lower)


#: For ``auto``: an edge point lies on the marker's rim circle within this, px.
_EDGE_TOL_PX = 0.15

#: For ``auto``: a marker on an uneven background is whole, and measured on its edge, when
#: this share of its edge points lies on one circle that leaves no gap wider than
#: ``_EDGE_MAX_GAP`` (radians) around it.
_EDGE_SHARE = 0.9
_EDGE_MAX_GAP = np.pi / 3


def _gradient_edges(patch: np.ndarray, support: np.ndarray, centre, radius: float, band: float):
    """A marker's edge points, where its grey level rises fastest: ``(points (n, 2),
    weights (n,))``, the weights the gradient's magnitude.

    Beside a dim surface (skin) a marker's rim pixels mix the marker with a background that
    changes within a pixel or two of it, and no per-pixel background is right for all of
    them; the coverage's half level then moves away from the surface by up to 0.05 px. The
    edge itself, the steepest point of the marker's rise, moves only where the surface's own
    (much weaker) edge lies within a blur width of it. Edge points are the ``support`` pixels
    within ``band`` of the rim whose gradient points at the centre and is a local maximum
    along itself, placed to subpixel by a parabola through the gradient's magnitude (as in
    Devernay's subpixel Canny).
    """
    import cv2

    gx = cv2.Sobel(patch, cv2.CV_64F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(patch, cv2.CV_64F, 0, 1, ksize=3) / 8.0
    mag = np.hypot(gx, gy)
    h, w = patch.shape
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    dx, dy = centre[0] - xs, centre[1] - ys
    rho = np.hypot(dx, dy)
    near = support & (np.abs(rho - radius) < band)
    none = np.empty((0, 2)), np.empty(0)
    if not near.any():
        return none
    cand = near & (mag > 0.3 * mag[near].max())
    cand &= gx * dx + gy * dy > 0.8 * mag * rho
    cand[0, :] = cand[-1, :] = cand[:, 0] = cand[:, -1] = False
    yy, xx = np.nonzero(cand)
    if len(yy) == 0:
        return none
    m0 = mag[yy, xx]
    ux, uy = gx[yy, xx] / m0, gy[yy, xx] / m0

    def bilinear(x, y):
        x0 = np.clip(np.floor(x).astype(int), 0, w - 2)
        y0 = np.clip(np.floor(y).astype(int), 0, h - 2)
        fx, fy = x - x0, y - y0
        return (
            mag[y0, x0] * (1 - fx) * (1 - fy)
            + mag[y0, x0 + 1] * fx * (1 - fy)
            + mag[y0 + 1, x0] * (1 - fx) * fy
            + mag[y0 + 1, x0 + 1] * fx * fy
        )

    ahead = bilinear(xx + ux, yy + uy)
    behind = bilinear(xx - ux, yy - uy)
    peak = (m0 >= ahead) & (m0 >= behind)
    curv = behind - 2.0 * m0 + ahead
    with np.errstate(invalid="ignore", divide="ignore"):
        off = np.where(curv < 0, 0.5 * (behind - ahead) / curv, 0.0)
    off = np.clip(off, -0.5, 0.5)[peak]
    pts = np.column_stack([xx[peak] + off * ux[peak], yy[peak] + off * uy[peak]])
    return pts, m0[peak]


def _edge_circle(patch: np.ndarray, support: np.ndarray, centre, radius: float):
    """The circle through a marker's edge points (:func:`_gradient_edges`), by Gauss-Newton
    on the geometric distance with Huber weights: ``(centre (2,), radius, share of the points
    on the circle, widest angular gap between them)``, or None."""
    pts, wt = _gradient_edges(patch, support, centre, radius, 2.5)
    if len(pts) < 8:
        return None
    px, py = pts[:, 0], pts[:, 1]
    c = np.array(centre, dtype=np.float64)
    r = float(radius)
    for _ in range(6):
        ex, ey = px - c[0], py - c[1]
        d = np.hypot(ex, ey)
        if d.min() < 1e-6:  # a point at the centre: no marker's edge
            return None
        res = d - r
        ww = wt * np.minimum(1.0, _EDGE_TOL_PX / np.maximum(np.abs(res), 1e-12))
        J = np.column_stack([-ex / d, -ey / d, -np.ones_like(d)])
        try:
            step = np.linalg.solve(J.T @ (J * ww[:, None]), -(J.T @ (ww * res)))
        except np.linalg.LinAlgError:
            return None
        c = c + step[:2]
        r = r + step[2]
        if np.abs(step).max() < 1e-5:
            break
    on = np.abs(np.hypot(px - c[0], py - c[1]) - r) < _EDGE_TOL_PX
    if not on.any():
        return None
    ang = np.sort(np.arctan2(py[on] - c[1], px[on] - c[0]))
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
    return c, r, float(on.mean()), float(gaps.max())


def _moments(w: np.ndarray):
    """Weight sum, centroid (x, y) and minor/major axis ratio of a weight patch (h, w)."""
    wx = w.sum(axis=0)
    wy = w.sum(axis=1)
    s = float(wx.sum())
    if s <= 0:
        return 0.0, 0.0, 0.0, 0.0
    x = np.arange(w.shape[1], dtype=np.float64)
    y = np.arange(w.shape[0], dtype=np.float64)
    cx = float(wx @ x) / s
    cy = float(wy @ y) / s
    dx, dy = x - cx, y - cy
    cxx = float(wx @ (dx * dx)) / s
    cyy = float(wy @ (dy * dy)) / s
    cxy = float(dy @ w @ dx) / s
    tr, det = cxx + cyy, cxx * cyy - cxy * cxy
    disc = np.sqrt(max(tr * tr / 4.0 - det, 0.0))
    lmax, lmin = tr / 2.0 + disc, max(tr / 2.0 - disc, 0.0)
    ratio = float(np.sqrt(lmin / lmax)) if lmax > 0 else 1.0
    return s, cx, cy, ratio


def _local_background(patch: np.ndarray, blobs: np.ndarray, fallback: float) -> np.ndarray:
    """Each pixel's background (h, w): the grey level of the nearest pixel outside ``blobs``
    (the blobs with their rims), so that a marker bordered by black on one side and by a dim
    surface (skin) on the other has each rim pixel measured against its own side."""
    import cv2

    inside = blobs.astype(np.uint8)
    if inside.all():
        return np.full(patch.shape, fallback)
    # Each outside pixel's level is the mean of the outside pixels within 2 px of it: local
    # enough for an edge of skin, and five times less noisy than one pixel.
    out = (1 - inside).astype(np.float64)
    num = cv2.boxFilter(patch * out, -1, (5, 5), normalize=False, borderType=cv2.BORDER_CONSTANT)
    den = cv2.boxFilter(out, -1, (5, 5), normalize=False, borderType=cv2.BORDER_CONSTANT)
    with np.errstate(invalid="ignore", divide="ignore"):
        patch = np.where(out > 0, num / den, patch)
    _, labels = cv2.distanceTransformWithLabels(
        inside, cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL
    )
    zero = np.flatnonzero(inside.reshape(-1) == 0)  # labelled 1, 2, ... in scan order
    value = np.empty(len(zero) + 1)
    value[0] = fallback
    value[labels.reshape(-1)[zero]] = patch.reshape(-1)[zero]
    return value[labels]


def _measure_boxes(grey: np.ndarray, boxes, level: float, opt: DetectOptions, acc) -> None:
    """Exact per-box measurement (all fits, merged-blob splitting); appends to ``acc``.

    Each blob is measured on its *coverage*: the share of each pixel the marker covers,
    ``(grey − background) / (top − background)`` clipped to [0, 1], with each pixel's own
    background (:func:`_local_background`) and ``top`` the blob's flat-topped level (its 90th
    percentile). The weighted centre and the shape are the coverage's moments, the circle and
    ellipse fits go through its half-coverage contour. The radius is that of the coverage
    against the blob's peak instead, the strip pass's scale, so that both passes give one
    marker the same radius.
    """
    import cv2

    cents, radii, peaks, areas, circs, merged, covered = acc
    kernel = np.ones((5, 5), np.uint8)  # grows a component by its 2 px anti-aliased rim
    for x0, y0, x1, y1 in boxes:
        patch = grey[y0:y1, x0:x1].astype(np.float64)
        mask = (patch > level).view(np.uint8)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(
            np.ascontiguousarray(mask), connectivity=8, ltype=cv2.CV_32S
        )
        if n <= 1:
            continue
        ph, pw = patch.shape
        # Background where no pixel outside the blobs is near: the upper decile of the
        # patch's outer frame (outside the markers by construction).
        frame = np.sort(np.concatenate([patch[0], patch[-1], patch[1:-1, 0], patch[1:-1, -1]]))
        bg = min(float(frame[_BG_RANK * len(frame) // 10]), level)
        low = float(frame[len(frame) // 10])
        rims = cv2.dilate(mask, kernel).view(bool)
        local = np.minimum(_local_background(patch, rims, bg), level)
        single = n == 2
        for k in range(1, n):
            bx, by, bw, bh, area = (int(v) for v in stats[k])
            # A component touching the patch edge belongs to a neighbouring box (unless the
            # edge is the image border): skip here, it is handled by its own box.
            if (bx == 0 and x0 > 0) or (by == 0 and y0 > 0):
                continue
            if (bx + bw == pw and x1 < grey.shape[1]) or (by + bh == ph and y1 < grey.shape[0]):
                continue
            if area < opt.min_area_px or area > opt.max_area_px:
                continue
            comp = mask if single else (lab == k).view(np.uint8)
            # Support: the component grown by 2 px (its anti-aliased rim), minus other blobs.
            support = cv2.dilate(comp, kernel).view(bool)
            if not single:
                support = support & ((lab == 0) | (lab == k))
            own = patch[comp.view(bool)]
            peak = float(own.max())
            top = float(
                np.partition(own, _TOP_RANK * (len(own) - 1) // 10)[
                    _TOP_RANK * (len(own) - 1) // 10
                ]
            )
            with np.errstate(divide="ignore", invalid="ignore"):
                cover = (patch - local) / np.maximum(top - local, 1e-12)
                # The radius against the peak, as the strip pass measures it: one scale.
                on_peak = np.clip((patch - local) / np.maximum(peak - local, 1e-12), 0, 1)
            covered_px = float((on_peak * support).sum())
            w = np.clip(cover, 0.0, 1.0) * support
            s, cx, cy, ratio = _moments(w)
            scale = covered_px / s if s > 0 else 1.0
            if s <= 0 or ratio < opt.reject_below:
                continue
            is_merged = ratio < opt.min_circularity
            parts = [(cx, cy, s, ratio)]
            if is_merged and opt.split_merged:
                seeds = _split_seeds(comp)
                if seeds:
                    ys, xs = np.mgrid[0:ph, 0:pw].astype(np.float64)
                    sx = np.array([q[0] for q in seeds])
                    sy = np.array([q[1] for q in seeds])
                    sr = np.array([q[2] for q in seeds])
                    # Power-diagram assignment: nearest seed, measured from its rim.
                    d = np.hypot(xs[..., None] - sx, ys[..., None] - sy) - sr
                    owner = np.argmin(d, axis=-1)
                    parts = []
                    for j in range(len(seeds)):
                        wj = np.where(owner == j, w, 0.0)
                        sj, cxj, cyj, rj = _moments(wj)
                        if sj > 0:
                            parts.append((cxj, cyj, sj, rj))
            uneven = _uneven(bg, low, peak)
            for cx_, cy_, s_, r_ in parts:
                centre = np.array([cx_, cy_])
                radius = np.sqrt(s_ * scale / np.pi)
                on_rim = False
                still_merged = is_merged
                # A whole marker beside a dim surface is round in its coverage: its coverage
                # centre stands (auto), without the circle fit, unless its edge is a whole
                # circle, which is where it is best measured (:func:`_edge_circle`).
                whole = opt.fit is CentroidFit.AUTO and r_ >= opt.auto_circularity
                if opt.fit is CentroidFit.AUTO and len(parts) == 1 and not is_merged and uneven:
                    circle = _edge_circle(patch, support, centre, radius)
                    if (
                        circle is not None
                        and circle[2] >= _EDGE_SHARE
                        and circle[3] <= _EDGE_MAX_GAP
                        and np.hypot(*(circle[0] - centre)) < 0.5
                    ):
                        centre, whole = circle[0], True
                if opt.fit is not CentroidFit.WEIGHTED and len(parts) == 1 and not whole:
                    edge = cv2.dilate(support.view(np.uint8), np.ones((3, 3), np.uint8))
                    if opt.fit is CentroidFit.AUTO and uneven:
                        # beside skin the rim is where the grey level rises fastest
                        pts, _ = _gradient_edges(patch, edge.view(bool), centre, radius, 3.5)
                    else:
                        pts = _edge_points(w, 0.5, edge.view(bool))
                    share = 0.0
                    if opt.fit is CentroidFit.ELLIPSE:
                        fitted, fitted_r = _fit_ellipse(pts), radius
                    else:
                        fitted, fitted_r, share = _fit_circle_radius(pts) or (None, radius, 0.0)
                    if fitted is not None and np.all(np.isfinite(fitted)):
                        # Partly covered: the rim circle moves the centre (a whole marker's
                        # circle fit lies within its precision of the weighted centre), and
                        # the blob lacks part of the circle's disc or borders a dim surface
                        # (a small whole disc's circle fit wanders more than a large one's).
                        missing = 1.0 - s_ / (np.pi * fitted_r**2) if fitted_r > 0 else 0.0
                        far = np.hypot(*(fitted - centre)) > opt.auto_moved_px and (
                            missing > _MISSING or uneven or is_merged
                        )
                        # A blob too elongated for one whole marker that the split left
                        # whole, most of whose edge is one circle, is one marker partly
                        # covered (two touching markers leave half their edge off a circle).
                        rim = share >= _RIM_SHARE and opt.split_merged
                        if opt.fit is not CentroidFit.AUTO or (far and (rim or not is_merged)):
                            # The rim the circle follows gives the whole marker's radius,
                            # where part of it is covered; never more than the support allows.
                            centre = fitted
                            radius = min(fitted_r, radius * _MAX_RIM_GROWTH)
                            on_rim = bool(far)
                            still_merged = is_merged and not rim
                cents.append((centre[0] + x0, centre[1] + y0))
                radii.append(radius)
                peaks.append(peak)
                areas.append(area / len(parts))
                circs.append(r_)
                merged.append(still_merged)
                covered.append(on_rim)


def _measure_boxes_fast(grey: np.ndarray, boxes: np.ndarray, level: float, opt: DetectOptions):
    """Weighted centroids of all boxes at once, with no Python loop over boxes or blobs.

    The boxes are gathered side by side into one strip (one fancy-index gather, ≥ 2 empty
    columns apart), labelled in one ``cv2.connectedComponents`` call, and each component's
    weights (its pixels plus a 2 px rim, minus other components; background-subtracted) are
    summed into raw moments with ``np.bincount``. Boxes holding a blob that looks merged are
    left to :func:`_measure_boxes`, which can split it; so are, for ``auto``, boxes holding a
    blob that is not round (``auto_circularity``) or lies on an uneven background.

    Returns
    -------
    columns : tuple of arrays
        ``(centroids (N, 2), radius (N,), peak (N,), area (N,), circularity (N,), merged (N,))``.
    redo : (B,) bool
        Boxes to measure again with :func:`_measure_boxes`.
    """
    import cv2

    h_img, w_img = grey.shape
    B = len(boxes)
    x0, y0, x1, y1 = boxes.T
    widths, heights = x1 - x0, y1 - y0
    H = int(heights.max())
    Sw = int(widths.max()) + 2  # tile width: ≥ 2 empty columns, wider than the 2 px rim
    cols, rows, bi = np.arange(Sw), np.arange(H), np.arange(B)
    # Pixels outside a box (right of it, below it) are never used: the flat index may run
    # into the next row or past the end ('clip').
    start = (y0 + rows[:, None]) * w_img + x0  # (H, B)
    strip3 = grey.reshape(-1).take(start[:, :, None] + cols, mode="clip")  # (H, B, Sw)
    strip = strip3.reshape(H, B * Sw)
    in_x = cols < widths[:, None]  # (B, Sw)
    inside = ((rows[:, None] < heights)[:, :, None] & in_x).reshape(H, B * Sw)
    # Background: the upper decile (_BG_RANK) of each box's outer frame: top row, bottom row,
    # and the left and right columns between them.
    inner = strip3[1 : H - 1]
    frame = np.concatenate(
        [strip3[0], strip3[heights - 1, bi], inner[:, :, 0].T, inner[:, bi, widths - 1].T], axis=1
    )
    in_r = rows[: max(H - 2, 0)] < (heights - 2)[:, None]
    in_frame = np.concatenate([in_x, in_x, in_r, in_r], axis=1)
    # float32 holds 8/16-bit and float32 grey levels exactly, and sorts fast; padding: +inf.
    frame = np.where(in_frame, frame, np.float32(np.inf))
    frame.sort(axis=1)
    bgs = np.minimum(frame[bi, _BG_RANK * in_frame.sum(axis=1) // 10].astype(np.float64), level)
    mask = ((strip > level) & inside).view(np.uint8)
    # 16-bit labels when they cannot overflow (8-connected: ≤ ⌈H/2⌉·⌈W/2⌉ components), so
    # that cv2.dilate can grow them directly.
    small = (H + 1) * (B * Sw + 1) // 4 < 65535
    n, lab = cv2.connectedComponents(
        mask, connectivity=8, ltype=cv2.CV_16U if small else cv2.CV_32S
    )
    redo = np.zeros(B, dtype=bool)
    if n <= 1:
        return None, redo
    # A component touching an inner box edge (not the image border) belongs to a
    # neighbouring box: it is measured there. The labels on those edges: rows 0 and h - 1,
    # columns 0 and w - 1 of each tile (label 0 outside the boxes).
    lab3 = lab.reshape(H, B, Sw)
    touches = np.zeros(n, bool)
    touches[lab3[0, y0 > 0]] = True
    touches[lab3[heights - 1, bi][y1 < h_img]] = True
    touches[lab3[:, x0 > 0, 0]] = True
    touches[lab3[:, bi, widths - 1][:, x1 < w_img]] = True
    # Support: each pixel within 2 px (Chebyshev) of a component belongs to it (ties: the
    # higher label), pixels above threshold to their own component.
    if small:
        grown = cv2.dilate(lab, np.ones((5, 5), np.uint8))
    else:
        grown = cv2.dilate(lab.astype(np.float32), np.ones((5, 5), np.uint8)).astype(np.int32)
    owner = np.where(mask.view(bool), lab, grown)
    # One list of support pixels serves everything: a component's own pixels are the
    # support pixels above threshold.
    sel = cv2.findNonZero(((owner > 0) & inside).view(np.uint8)).reshape(-1, 2)
    xx, yy = sel[:, 0], sel[:, 1]
    flat_sel = yy * (B * Sw) + xx
    o = owner.reshape(-1).take(flat_sel).astype(np.intp)
    on = mask.reshape(-1).take(flat_sel)  # 1 on the component, 0 on its rim
    v = strip.reshape(-1).take(flat_sel)
    area = np.bincount(o, on, n)
    box_of = np.zeros(n, np.intp)
    box_of[o] = xx // Sw
    # Peak per component: ufunc.at is fast when the array and the values share a dtype.
    if np.issubdtype(strip.dtype, np.unsignedinteger):
        peak_v = np.zeros(n, strip.dtype)
        np.maximum.at(peak_v, o, v * on)  # rim pixels count as 0, below every peak
    else:
        peak_v = np.full(n, -np.inf, strip.dtype)
        np.maximum.at(peak_v, o, np.where(on > 0, v, -np.inf).astype(strip.dtype))
    peak = peak_v.astype(np.float64)
    xl, yl = xx % Sw, yy
    w = np.maximum(v - bgs[box_of[o]], 0.0)
    # Raw moments (local tile coordinates keep them well conditioned).
    wx, wy = w * xl, w * yl
    s0 = np.bincount(o, w, n)
    with np.errstate(invalid="ignore", divide="ignore"):
        cx = np.bincount(o, wx, n) / s0
        cy = np.bincount(o, wy, n) / s0
        cxx = np.bincount(o, wx * xl, n) / s0 - cx * cx
        cyy = np.bincount(o, wy * yl, n) / s0 - cy * cy
        cxy = np.bincount(o, wx * yl, n) / s0 - cx * cy
    tr, det = cxx + cyy, cxx * cyy - cxy * cxy
    disc = np.sqrt(np.maximum(tr * tr / 4.0 - det, 0.0))
    lmax, lmin = tr / 2.0 + disc, np.maximum(tr / 2.0 - disc, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(lmax > 0, np.sqrt(lmin / lmax), 1.0)
    ok = ~touches & (area >= opt.min_area_px) & (area <= opt.max_area_px)
    ok &= (s0 > 0) & (ratio >= opt.reject_below)
    ok[0] = False
    is_merged = ratio < opt.min_circularity
    again = is_merged if opt.split_merged else np.zeros(n, bool)
    if opt.fit is CentroidFit.AUTO:
        # Not quite round, or on an uneven background (a dim surface beside the marker): the
        # coverage measurement and the circle fit decide.
        lo = frame[bi, in_frame.sum(axis=1) // 10].astype(np.float64)[box_of]
        uneven = _uneven(bgs[box_of], lo, peak)
        again = again | (ratio < opt.auto_circularity) | uneven
    redo[box_of[ok & again]] = True
    ok &= ~redo[box_of]
    k = np.flatnonzero(ok)
    b = box_of[k]
    height = np.maximum(peak[k] - bgs[b], 1e-12)
    columns = (
        np.stack([cx[k] + x0[b], cy[k] + y0[b]], axis=1),
        np.sqrt(s0[k] / height / np.pi),
        peak[k],
        area[k].astype(np.float64),
        ratio[k],
        is_merged[k],
    )
    return columns, redo


@functools.cache
def _default_options() -> DetectOptions:
    return DetectOptions()


def detect_blobs(image: np.ndarray, options: DetectOptions | None = None) -> Blobs:
    """Find bright round blobs (markers) and their subpixel centres.

    Parameters
    ----------
    image : (H, W) or (H, W, 3|4) array
        8-bit, 16-bit or float; colour is converted to grey (BGR order, as OpenCV reads it).
    options : DetectOptions, optional

    Returns
    -------
    Blobs
        Sorted by row then column of the centroid (reading order), N ≥ 0.

    Raises
    ------
    ValueError
        For an array that is not an image.
    """

    import cv2

    opt = options or _default_options()
    grey = _to_grey(image)
    if grey.size == 0:
        raise ValueError(f"image: empty array of shape {np.shape(image)}")
    pooled = _pooled_rows(grey, opt.coarse_factor)
    if opt.threshold is not None:
        level = float(opt.threshold)
    elif pooled is not None:
        _, top, _, _ = cv2.minMaxLoc(pooled)
        level = _auto_level(grey, opt.min_contrast, float(top))
    else:
        level = auto_threshold(grey, opt.min_contrast)
    boxes = _coarse_regions(grey, level, opt.coarse_factor, opt.margin_px, pooled)
    acc = ([], [], [], [], [], [], [])
    fast = None
    if opt.fit in (CentroidFit.WEIGHTED, CentroidFit.AUTO) and len(boxes):
        fast, redo = _measure_boxes_fast(grey, boxes, level, opt)
        if redo.any():
            _measure_boxes(grey, boxes[redo], level, opt, acc)
    else:
        _measure_boxes(grey, boxes, level, opt, acc)
    columns = [] if fast is None else [(*fast, np.zeros(len(fast[0]), bool))]
    if acc[0]:
        cents, radii, peaks, areas, circs, merged, covered = acc
        columns.append(
            (
                np.asarray(cents, dtype=np.float64).reshape(-1, 2),
                np.asarray(radii, dtype=np.float64),
                np.asarray(peaks, dtype=np.float64),
                np.asarray(areas, dtype=np.float64),
                np.asarray(circs, dtype=np.float64),
                np.asarray(merged, dtype=bool),
                np.asarray(covered, dtype=bool),
            )
        )
    if len(columns) > 1:
        columns = [tuple(np.concatenate(parts) for parts in zip(*columns, strict=True))]
    if not columns or len(columns[0][0]) == 0:
        return Blobs.empty(level)
    c, radius, peak, area, circ, merged, covered = columns[0]
    order = np.lexsort((c[:, 0], c[:, 1]))
    return Blobs(
        centroids=c[order],
        radius_px=radius[order],
        peak=peak[order],
        area_px=area[order],
        circularity=circ[order],
        merged=merged[order],
        threshold=level,
        covered=covered[order],
    )
