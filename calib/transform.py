"""Rigid transforms, named ``b_from_a``: ``x_b = R @ x_a + t``.

Translations are in millimetres throughout the project.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jcor.shapes import check_shape


@dataclass(frozen=True)
class RigidTransform:
    """A rotation and a translation mapping frame a to frame b.

    Attributes
    ----------
    rotation : (3, 3) float
        Orthonormal, det = +1.
    translation : (3,) float
        In mm.
    """

    rotation: np.ndarray
    translation: np.ndarray

    def __post_init__(self) -> None:
        R = check_shape("rotation", self.rotation, (3, 3)).copy()
        t = check_shape("translation", self.translation, (3,)).copy()
        if not np.all(np.isfinite(R)) or not np.all(np.isfinite(t)):
            raise ValueError("rotation and translation must be finite")
        err = np.abs(R @ R.T - np.eye(3)).max()
        if err > 1e-6 or np.linalg.det(R) < 0:
            raise ValueError(
                f"rotation: not a proper orthonormal matrix (|R Rᵀ − I| = {err:.2e}, "
                f"det = {np.linalg.det(R):+.6f})"
            )
        R.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "rotation", R)
        object.__setattr__(self, "translation", t)

    @classmethod
    def identity(cls) -> RigidTransform:
        return cls(np.eye(3), np.zeros(3))

    @classmethod
    def from_rvec(cls, rvec, tvec) -> RigidTransform:
        """From a Rodrigues vector (rad) and a translation (mm), as OpenCV and anipose use."""
        import cv2

        r = check_shape("rvec", rvec, (3,)).reshape(3, 1)
        R, _ = cv2.Rodrigues(r)
        return cls(R, check_shape("tvec", tvec, (3,)))

    @property
    def rvec(self) -> np.ndarray:
        """The rotation as a Rodrigues vector (3,), rad."""
        import cv2

        r, _ = cv2.Rodrigues(self.rotation)
        return r.ravel()

    @property
    def matrix(self) -> np.ndarray:
        """The 4×4 homogeneous matrix."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.translation
        return m

    def inverse(self) -> RigidTransform:
        """a_from_b."""
        return RigidTransform(self.rotation.T, -self.rotation.T @ self.translation)

    def __matmul__(self, other: RigidTransform) -> RigidTransform:
        """``c_from_b @ b_from_a`` gives ``c_from_a``."""
        return RigidTransform(
            self.rotation @ other.rotation, self.rotation @ other.translation + self.translation
        )

    def apply(self, points) -> np.ndarray:
        """Map points ``(*, 3)`` from frame a to frame b."""
        p = check_shape("points", points, ("*", 3))
        return p @ self.rotation.T + self.translation


def fit_similarities(
    src, dst, *, with_scale: bool = True, scale_range: tuple[float, float] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares ``dst ≈ s · R @ src + t`` (Umeyama 1991) for a batch of point sets.

    The one similarity fit of the project: :func:`fit_similarity` is its single-set form with
    NaN rows ignored. Proper rotations only.

    Parameters
    ----------
    src, dst : (B, N, 3) float
        B sets of N corresponding points, all finite; N ≥ 3 (two for collinear data: the
        rotation about the line is then arbitrary but proper).
    with_scale : bool
        False gives the rigid fit (Kabsch), s = 1.
    scale_range : (float, float), optional
        Clip the scale to ``[lo, hi]`` (0 < lo ≤ hi) before the translation is fitted, so
        ``t`` is the best translation for the clipped scale; the rotation is unchanged.
        Default: no clipping. Needs ``with_scale``.

    Returns
    -------
    scale : (B,) float
    rotation : (B, 3, 3) float
    translation : (B, 3) float
        Apply as ``scale * R @ x + t``.
    """
    if scale_range is not None:
        if not with_scale:
            raise ValueError("fit_similarities: scale_range needs with_scale=True")
        lo, hi = scale_range
        if not 0 < lo <= hi:
            raise ValueError(f"scale_range: need 0 < lo ≤ hi, got {scale_range}")
    a = check_shape("src", src, ("B", "N", 3))
    b = check_shape("dst", dst, ("B", "N", 3))
    if a.shape != b.shape:
        raise ValueError(f"dst: expected shape {a.shape} like src, got {b.shape}")
    n = a.shape[1]
    if n < 2:
        raise ValueError(f"fit_similarities: needs at least 2 point pairs, got {n}")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("fit_similarities: src and dst must be finite (drop NaN rows first)")
    ma, mb = a.mean(axis=1), b.mean(axis=1)
    ac, bc = a - ma[:, None], b - mb[:, None]
    cov = np.einsum("bni,bnj->bij", bc, ac) / n
    u, sv, vt = np.linalg.svd(cov)
    d = np.ones((a.shape[0], 3))
    d[np.linalg.det(u) * np.linalg.det(vt) < 0, 2] = -1.0
    R = np.einsum("bij,bj,bjk->bik", u, d, vt)
    var_a = (ac**2).sum(axis=(1, 2)) / n
    scale = np.ones(a.shape[0])
    if with_scale:
        pos = var_a > 0
        scale[pos] = (sv * d).sum(axis=1)[pos] / var_a[pos]
    if scale_range is not None:
        scale = np.clip(scale, lo, hi)
    t = mb - scale[:, None] * np.einsum("bij,bj->bi", R, ma)
    return scale, R, t


def fit_similarity(
    src, dst, *, with_scale: bool = True, scale_range: tuple[float, float] | None = None
) -> tuple[float, RigidTransform]:
    """Least-squares ``dst ≈ s · R @ src + t`` for one point set (:func:`fit_similarities`).

    Parameters
    ----------
    src, dst : (N, 3) float
        Corresponding points; rows with NaN are ignored. N ≥ 3 (two for collinear data; the
        rotation about the line is then arbitrary but proper).
    with_scale, scale_range
        As in :func:`fit_similarities`.

    Returns
    -------
    scale : float
    b_from_a : RigidTransform
        The rotation and translation; apply as ``scale * R @ x + t``.
    """
    a = check_shape("src", src, ("N", 3))
    b = check_shape("dst", dst, ("N", 3))
    if a.shape != b.shape:
        raise ValueError(f"dst: expected shape {a.shape} like src, got {b.shape}")
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    if ok.sum() < 2:
        raise ValueError(f"fit_similarity: needs at least 2 finite point pairs, got {ok.sum()}")
    scale, R, t = fit_similarities(
        a[ok][None], b[ok][None], with_scale=with_scale, scale_range=scale_range
    )
    return float(scale[0]), RigidTransform(R[0], t[0])


def rotation_angle_deg(a: RigidTransform, b: RigidTransform) -> float:
    """Angle of the rotation taking ``a``'s rotation to ``b``'s, degrees."""
    R = a.rotation.T @ b.rotation
    cos = (np.trace(R) - 1.0) / 2.0
    sin = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(np.degrees(np.arctan2(sin, cos)))


def look_at(center_world, target_world, up_world=(0.0, 0.0, 1.0)) -> RigidTransform:
    """``cam_from_world`` of a camera at ``center_world`` looking at ``target_world``.

    OpenCV camera axes: z along the viewing direction, x to the right of the image, y down
    the image. Image x is horizontal (perpendicular to ``up_world``) and image y points as
    much as possible against ``up_world``.

    Parameters
    ----------
    center_world, target_world : (3,) float
        The camera centre and the point it looks at, in the world frame, mm.
    up_world : (3,) float
        The world's up direction (any length).

    Returns
    -------
    RigidTransform
        ``cam_from_world``: the target lies on the camera's optical axis, at positive depth.

    Raises
    ------
    ValueError
        For non-finite input, a camera centre on the target, or a viewing direction parallel
        to ``up_world`` (the image's roll is then undefined: choose another up).
    """
    c = check_shape("center_world", center_world, (3,))
    z = check_shape("target_world", target_world, (3,)) - c
    up = check_shape("up_world", up_world, (3,))
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(up))):
        raise ValueError("look_at: centre, target and up must be finite")
    dist = np.linalg.norm(z)
    if dist == 0:
        raise ValueError("look_at: the target is the camera centre")
    z = z / dist
    x = np.cross(z, up)
    if not np.linalg.norm(x) > 1e-9 * np.linalg.norm(up):
        raise ValueError("look_at: viewing direction parallel to up (or no up); choose another up")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])  # rows: camera axes in the world
    return RigidTransform(R, -R @ c)
