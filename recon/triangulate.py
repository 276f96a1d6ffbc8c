"""Multi-view triangulation: vectorised DLT, then Gauss-Newton on the reprojection error.

Observations are *undistorted, normalised* image coordinates (``Camera.undistort``), so the
maths is the pinhole model ``x = (R X + t)[:2] / (R X + t)[2]``. Errors are reported in
pixels by scaling with each camera's focal length (undistorted-pixel residuals).

Shapes: ``(C, N, 2)`` per-camera observations with NaN where a camera does not see a point;
``(N, 3)`` points in mm; ``(C, 3, 4)`` stacked ``[R | t]`` (cam_from_world, mm).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from jcor.shapes import check_shape

__all__ = [
    "Triangulation",
    "ViewGeometry",
    "refine_points",
    "reprojection_errors_px",
    "triangulate",
    "triangulate_dlt",
]


@dataclass(frozen=True)
class ViewGeometry:
    """The parts of C cameras that triangulation needs, stacked.

    Attributes
    ----------
    cam_from_world : (C, 3, 4) float
        ``[R | t]``, t in mm.
    focal_px : (C,) float
        Mean of fx and fy, to express normalised errors in pixels.
    centers : (C, 3) float
        Optical centres in the world, mm.
    names : tuple of str
    """

    cam_from_world: np.ndarray
    focal_px: np.ndarray
    centers: np.ndarray
    names: tuple[str, ...]

    def __post_init__(self) -> None:
        P = check_shape("cam_from_world", self.cam_from_world, ("C", 3, 4))
        c = P.shape[0]
        f = check_shape("focal_px", self.focal_px, (c,))
        ctr = check_shape("centers", self.centers, (c, 3))
        if len(self.names) != c:
            raise ValueError(f"names: expected {c} names, got {len(self.names)}")
        for a in (P, f, ctr):
            a.setflags(write=False)
        object.__setattr__(self, "cam_from_world", P)
        object.__setattr__(self, "focal_px", f)
        object.__setattr__(self, "centers", ctr)
        object.__setattr__(self, "names", tuple(self.names))

    @classmethod
    def from_cameras(cls, cameras: Sequence) -> ViewGeometry:
        """From ``calib.camera.Camera`` objects (or a ``calib.rig.Rig``)."""
        cams = list(cameras)
        P = np.stack([c.cam_from_world.matrix[:3] for c in cams])
        f = np.array([0.5 * (c.K[0, 0] + c.K[1, 1]) for c in cams])
        ctr = np.stack([c.center_world for c in cams])
        return cls(P, f, ctr, tuple(c.name for c in cams))

    def __len__(self) -> int:
        return self.cam_from_world.shape[0]


@dataclass(frozen=True)
class Triangulation:
    """Triangulated points.

    Attributes
    ----------
    points : (N, 3) float
        mm; NaN rows where fewer than two cameras saw the point.
    residual_px : (N,) float
        RMS reprojection error over the cameras that saw the point, px.
    n_views : (N,) int
    """

    points: np.ndarray
    residual_px: np.ndarray
    n_views: np.ndarray


def _observed(xy: np.ndarray) -> np.ndarray:
    return np.isfinite(xy).all(axis=-1)


def _rms(err: np.ndarray, seen: np.ndarray) -> np.ndarray:
    sq = np.where(seen, np.nan_to_num(err) ** 2, 0.0).sum(axis=0)
    return np.sqrt(sq / np.maximum(seen.sum(axis=0), 1))


def triangulate_dlt(cam_from_world, xy) -> np.ndarray:
    """Linear (DLT) triangulation of N points from C views at once.

    The homogeneous point is the eigenvector of the smallest eigenvalue of ``AᵀA`` (a batched
    4×4 symmetric eigen-solve, the same solution as the SVD of ``A`` at a fraction of the
    cost), in world coordinates centred on the cameras and scaled to ~1, with unit rows.

    Parameters
    ----------
    cam_from_world : (C, 3, 4) float
        ``[R | t]`` per camera.
    xy : (C, N, 2) float
        Normalised image coordinates, NaN where not observed.

    Returns
    -------
    (N, 3) float
        mm; NaN for points seen by fewer than two cameras.
    """
    P = check_shape("cam_from_world", cam_from_world, ("C", 3, 4))
    obs = check_shape("xy", xy, (P.shape[0], None, 2))
    N = obs.shape[1]
    out = np.full((N, 3), np.nan)
    if N == 0:
        return out
    seen = _observed(obs)
    ok = seen.sum(axis=0) >= 2
    if not ok.any():
        return out
    # Precondition: world coordinates relative to the camera centroid, scaled to ~1.
    R, t = P[:, :, :3], P[:, :, 3]
    centers = -np.einsum("cji,cj->ci", R, t)
    c0 = centers.mean(axis=0)
    scale = max(float(np.linalg.norm(centers - c0, axis=1).mean()), 1e-9)
    T = np.eye(4)
    T[:3, :3] *= scale
    T[:3, 3] = c0
    Pn = P @ T  # (C, 3, 4)
    x = np.nan_to_num(obs[:, ok])  # (C, n, 2)
    A = x[..., :, None] * Pn[:, None, None, 2, :] - Pn[:, None, :2, :]  # (C, n, 2, 4)
    A *= seen[:, ok, None, None] / np.maximum(np.linalg.norm(A, axis=-1, keepdims=True), 1e-300)
    M = np.einsum("cnri,cnrj->nij", A, A)  # (n, 4, 4) = AᵀA
    _, v = np.linalg.eigh(M)
    Xh = v[:, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        Xn = Xh[:, :3] / Xh[:, 3:4]
    out[ok] = Xn * scale + c0
    return out


def _project(P: np.ndarray, X: np.ndarray):
    """(C, N, 3) camera coordinates and (C, N, 2) normalised projections."""
    Xc = np.einsum("cij,nj->cni", P[:, :, :3], X) + P[:, None, :, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        proj = Xc[..., :2] / Xc[..., 2:3]
    return Xc, proj


def reprojection_errors_px(cam_from_world, focal_px, xy, points) -> np.ndarray:
    """Per-view reprojection error ``(C, N)`` in px (NaN where not observed)."""
    P = check_shape("cam_from_world", cam_from_world, ("C", 3, 4))
    obs = check_shape("xy", xy, (P.shape[0], "N", 2))
    X = check_shape("points", points, (obs.shape[1], 3))
    f = check_shape("focal_px", focal_px, (P.shape[0],))
    _, proj = _project(P, X)
    return np.linalg.norm(proj - obs, axis=-1) * f[:, None]


def refine_points(
    cam_from_world, focal_px, xy, points, iterations: int = 10, step_tol_mm: float = 1e-6
):
    """Gauss-Newton refinement of each point on its reprojection error (vectorised).

    Each point stops as soon as its step is below ``step_tol_mm`` (from a DLT start that is
    after one or two steps); ``iterations`` caps the count.

    Parameters
    ----------
    cam_from_world : (C, 3, 4) float
    focal_px : (C,) float
        Weights the normalised residuals into pixels.
    xy : (C, N, 2) float
        Normalised observations, NaN where not observed.
    points : (N, 3) float
        Starting points (e.g. from :func:`triangulate_dlt`), mm.
    iterations : int
        Most Gauss-Newton steps per point.
    step_tol_mm : float
        A point has converged when no coordinate moves more than this, mm.

    Returns
    -------
    points : (N, 3) float
    residual_px : (N,) float
        RMS over the observing cameras.
    """
    P = check_shape("cam_from_world", cam_from_world, ("C", 3, 4))
    obs = check_shape("xy", xy, (P.shape[0], "N", 2))
    X = check_shape("points", points, (obs.shape[1], 3)).copy()
    f = check_shape("focal_px", focal_px, (P.shape[0],))
    seen = _observed(obs)
    valid = np.isfinite(X).all(axis=1) & (seen.sum(axis=0) >= 2)
    R, t = P[:, :, :3], P[:, :, 3]
    idx = np.nonzero(valid)[0]
    w = seen[:, idx] * f[:, None]  # (C, n)
    x_obs = np.nan_to_num(obs[:, idx])  # (C, n, 2)
    Xv = X[idx]
    eye = 1e-12 * np.eye(3)
    for _ in range(iterations):
        if idx.size == 0:
            break
        Xc = np.einsum("cij,nj->cni", R, Xv) + t[:, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_z = 1.0 / Xc[..., 2]
            proj = Xc[..., :2] * inv_z[..., None]
            s = w * inv_z  # (C, n)
            r = (proj - x_obs) * w[..., None]  # (C, n, 2)
            # d(proj)/dX = (R[0|1] - proj * R[2]) / z, weighted into px.
            Jx = (R[:, None, 0, :] - proj[..., 0:1] * R[:, None, 2, :]) * s[..., None]
            Jy = (R[:, None, 1, :] - proj[..., 1:2] * R[:, None, 2, :]) * s[..., None]
        if not (np.isfinite(Jx).all() and np.isfinite(Jy).all() and np.isfinite(r).all()):
            Jx, Jy, r = np.nan_to_num(Jx), np.nan_to_num(Jy), np.nan_to_num(r)
        JtJ = np.einsum("cni,cnj->nij", Jx, Jx) + np.einsum("cni,cnj->nij", Jy, Jy) + eye
        Jtr = np.einsum("cni,cn->ni", Jx, r[..., 0]) + np.einsum("cni,cn->ni", Jy, r[..., 1])
        delta = np.linalg.solve(JtJ, -Jtr[..., None])[..., 0]
        Xv = Xv + delta
        X[idx] = Xv
        moving = ~(np.abs(delta).max(axis=1) < step_tol_mm)
        if not moving.all():
            idx, w, x_obs, Xv = idx[moving], w[:, moving], x_obs[:, moving], Xv[moving]
    rms = _rms(reprojection_errors_px(P, f, obs, X), seen)
    rms[~valid] = np.nan
    X[~valid] = np.nan
    return X, rms


def triangulate(geometry: ViewGeometry, xy, *, refine: bool = True) -> Triangulation:
    """DLT plus (optionally) nonlinear refinement.

    Parameters
    ----------
    geometry : ViewGeometry
    xy : (C, N, 2) float
        Normalised (undistorted) observations, NaN where not seen.
    """
    obs = check_shape("xy", xy, (len(geometry), None, 2))
    X = triangulate_dlt(geometry.cam_from_world, obs)
    n_views = _observed(obs).sum(axis=0)
    if refine:
        X, res = refine_points(geometry.cam_from_world, geometry.focal_px, obs, X)
    else:
        err = reprojection_errors_px(geometry.cam_from_world, geometry.focal_px, obs, X)
        res = _rms(err, _observed(obs))
        res[~np.isfinite(X).all(axis=1)] = np.nan
    return Triangulation(X, res, n_views)
