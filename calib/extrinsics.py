"""Initial camera poses from co-visible target views, before bundle adjustment.

- Boards: each camera's view of the board gives ``cam_from_board`` by PnP; two cameras that see
  the board at the same instant give their relative pose; relative poses are averaged per pair
  and chained from the reference camera along a maximum spanning tree of camera overlap.
- Wands: per camera pair, the essential matrix of the labelled wand markers (undistorted)
  gives the relative pose up to scale; the scale comes from the wand's known lengths; the
  pairs are chained along the same kind of spanning tree.

Both return ``cam_from_ref`` per camera (camera 0 is the reference) and an initial
``ref_from_target`` per frame for :func:`calib.bundle.bundle_adjust`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from calib.camera import Camera
from calib.transform import RigidTransform, fit_similarity
from calib.triangulate import triangulate_pixels
from jcor.errors import JcorError
from jcor.shapes import check_shape

log = logging.getLogger(__name__)

MIN_PNP_POINTS = 6


def average_transforms(transforms: Sequence[RigidTransform]) -> RigidTransform:
    """Robust mean: chordal mean of the rotations, median of the translations."""
    if not transforms:
        raise ValueError("average_transforms: needs at least one transform")
    M = sum(t.rotation for t in transforms)
    u, _, vt = np.linalg.svd(M)
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    t = np.median(np.array([x.translation for x in transforms]), axis=0)
    return RigidTransform(u @ d @ vt, t)


def spanning_tree(weights: np.ndarray, names: Sequence[str], root: int = 0) -> list[int]:
    """Parent of every camera in a maximum spanning tree of ``weights`` (Prim).

    Parameters
    ----------
    weights : (C, C) float
        Overlap between cameras (e.g. shared frames); 0 = none.
    names : sequence (C) of str
        For the error message.

    Returns
    -------
    list of int
        ``parent[c]``; ``parent[root] = -1``.

    Raises
    ------
    JcorError
        Naming the cameras that share no view with the rest.
    """
    w = check_shape("weights", weights, ("C", "C"))
    n = w.shape[0]
    parent = [-1] * n
    in_tree = {root}
    while len(in_tree) < n:
        best = (0.0, -1, -1)
        for i in in_tree:
            for j in range(n):
                if j not in in_tree and w[i, j] > best[0]:
                    best = (w[i, j], i, j)
        if best[1] < 0:
            raise JcorError(_disconnected_message(w, names))
        parent[best[2]] = best[1]
        in_tree.add(best[2])
    return parent


def _disconnected_message(w: np.ndarray, names: Sequence[str]) -> str:
    n = w.shape[0]
    label = list(range(n))
    changed = True
    while changed:
        changed = False
        for i in range(n):
            for j in range(n):
                if w[i, j] > 0 and label[j] > label[i]:
                    label[j] = label[i]
                    changed = True
    groups: dict[int, list[str]] = {}
    for i in range(n):
        groups.setdefault(label[i], []).append(names[i])
    ordered = sorted(groups.values(), key=len)
    lost, rest = ordered[0], [x for g in ordered[1:] for x in g]
    return (
        f"camera(s) {', '.join(lost)} never see the target at the same time as camera(s) "
        f"{', '.join(rest)}; record frames where they overlap"
    )


def chain_tree(
    parent: list[int], relative: dict[tuple[int, int], RigidTransform]
) -> list[RigidTransform]:
    """``cam_from_ref`` per camera from ``relative[(i, j)] = cam_j_from_cam_i`` along the tree."""
    n = len(parent)
    out: list[RigidTransform | None] = [None] * n
    for c in range(n):
        if parent[c] < 0:
            out[c] = RigidTransform.identity()
    while any(o is None for o in out):
        for c in range(n):
            p = parent[c]
            if out[c] is None and p >= 0 and out[p] is not None:
                out[c] = relative[(p, c)] @ out[p]
    return out  # type: ignore[return-value]


def solve_pnp(camera: Camera, object_points, pixels) -> RigidTransform | None:
    """``cam_from_target`` from ≥ 6 correspondences (NaN rows ignored), or None."""
    import cv2

    obj = check_shape("object_points", object_points, ("N", 3))
    px = check_shape("pixels", pixels, ("N", 2))
    ok = np.isfinite(px).all(axis=1)
    if ok.sum() < MIN_PNP_POINTS:
        return None
    o = obj[ok]
    # undistorted normalised coordinates: the same PnP for every distortion model
    p = camera.undistort(px[ok])
    planar = np.linalg.svd(o - o.mean(axis=0), compute_uv=False)[2] < 1e-9 * max(1.0, np.ptp(o))
    flag = cv2.SOLVEPNP_IPPE if planar else cv2.SOLVEPNP_SQPNP
    eye = np.eye(3)
    good, rvec, tvec = cv2.solvePnP(o, p, eye, None, flags=flag)
    if not good:
        return None
    rvec, tvec = cv2.solvePnPRefineLM(o, p, eye, None, rvec, tvec)
    if tvec[2, 0] <= 0:
        return None
    return RigidTransform.from_rvec(rvec.ravel(), tvec.ravel())


def initial_from_board(
    cameras: Sequence[Camera],
    object_points,
    observations,
    cam_from_board: list[list[RigidTransform | None]] | None = None,
) -> tuple[list[RigidTransform], np.ndarray]:
    """Initial ``cam_from_ref`` per camera and ``ref_from_board`` ``(F, 4, 4)`` per frame.

    Parameters
    ----------
    cameras : sequence (C) of Camera
        Intrinsics (poses ignored).
    object_points : (N, 3) float
    observations : (C, F, N, 2) float
    cam_from_board : list (C) of list (F) of RigidTransform or None, optional
        Per-view poses already known (e.g. from ``calibrateCamera``); others come from PnP.
    """
    pts = check_shape("object_points", object_points, ("N", 3))
    obs = check_shape("observations", observations, (len(cameras), None, pts.shape[0], 2))
    n_cams, n_frames = obs.shape[:2]
    names = [c.name for c in cameras]
    views: list[list[RigidTransform | None]] = []
    for c, cam in enumerate(cameras):
        row = []
        for f in range(n_frames):
            known = None if cam_from_board is None else cam_from_board[c][f]
            row.append(known if known is not None else solve_pnp(cam, pts, obs[c, f]))
        views.append(row)
    weights = np.zeros((n_cams, n_cams))
    pairs: dict[tuple[int, int], list[RigidTransform]] = {}
    for f in range(n_frames):
        have = [c for c in range(n_cams) if views[c][f] is not None]
        for i in have:
            for j in have:
                if i != j:
                    weights[i, j] += 1
                    pairs.setdefault((i, j), []).append(views[j][f] @ views[i][f].inverse())
    for c in range(n_cams):
        if not any(v is not None for v in views[c]):
            raise JcorError(f"camera {names[c]} never sees the board (no usable view)")
    parent = spanning_tree(weights, names)
    relative = {k: average_transforms(v) for k, v in pairs.items()}
    cam_from_ref = chain_tree(parent, relative)
    ref_from_board = np.full((n_frames, 4, 4), np.nan)
    counts = np.isfinite(obs).all(axis=-1).sum(axis=-1)  # (C, F)
    for f in range(n_frames):
        cands = [c for c in range(n_cams) if views[c][f] is not None]
        if cands:
            c = max(cands, key=lambda k: counts[k, f])
            ref_from_board[f] = (cam_from_ref[c].inverse() @ views[c][f]).matrix
    return cam_from_ref, ref_from_board


def _pair_relative_from_wand(
    cam_i: Camera, cam_j: Camera, obs_i: np.ndarray, obs_j: np.ndarray, wand_points: np.ndarray
) -> tuple[RigidTransform, int] | None:
    """``cam_j_from_cam_i`` in mm from frames (F, M, 2) where both cameras see the whole wand."""
    import cv2

    both = np.isfinite(obs_i).all(axis=(1, 2)) & np.isfinite(obs_j).all(axis=(1, 2))
    n = int(both.sum())
    if n * wand_points.shape[0] < 15:
        return None
    m = wand_points.shape[0]
    xi = cam_i.undistort(obs_i[both].reshape(-1, 2))
    xj = cam_j.undistort(obs_j[both].reshape(-1, 2))
    f_mean = 0.5 * (cam_i.K[0, 0] + cam_j.K[0, 0])
    E, mask = cv2.findEssentialMat(
        xi, xj, np.eye(3), method=cv2.RANSAC, prob=0.9999, threshold=1.5 / f_mean
    )
    if E is None or E.shape != (3, 3):
        return None
    _, R, t, mask = cv2.recoverPose(E, xi, xj, np.eye(3), mask=mask)
    rel = RigidTransform(R, t.ravel())
    # scale: triangulate with |t| = 1 and compare the wand's lengths
    ci = Camera(name="i", size=cam_i.size, K=np.eye(3), dist=np.zeros(5))
    cj = Camera(name="j", size=cam_j.size, K=np.eye(3), dist=np.zeros(5), cam_from_world=rel)
    X = triangulate_pixels([ci, cj], np.stack([xi, xj])).reshape(n, m, 3)
    d_obs = np.linalg.norm(X[:, :, None] - X[:, None], axis=-1)
    d_true = np.linalg.norm(wand_points[:, None] - wand_points[None], axis=-1)
    iu = np.triu_indices(m, 1)
    ratio = d_true[iu][None] / d_obs[:, iu[0], iu[1]]
    scale = float(np.nanmedian(ratio))
    if not np.isfinite(scale) or scale <= 0:
        return None
    return RigidTransform(R, t.ravel() * scale), n


def initial_from_wand(
    cameras: Sequence[Camera], wand_points, observations
) -> tuple[list[RigidTransform], np.ndarray]:
    """Initial ``cam_from_ref`` per camera and ``ref_from_wand`` ``(F, 4, 4)`` per frame.

    Parameters
    ----------
    cameras : sequence (C) of Camera
        Intrinsics (poses ignored).
    wand_points : (M, 3) float
    observations : (C, F, M, 2) float
        Labelled wand markers, NaN where not identified.
    """
    pts = check_shape("wand_points", wand_points, ("M", 3))
    obs = check_shape("observations", observations, (len(cameras), None, pts.shape[0], 2))
    n_cams, n_frames = obs.shape[:2]
    names = [c.name for c in cameras]
    full = np.isfinite(obs).all(axis=(-1, -2))  # (C, F)
    for c in range(n_cams):
        if not full[c].any():
            raise JcorError(f"camera {names[c]} never sees the whole wand")
    weights = np.zeros((n_cams, n_cams))
    relative: dict[tuple[int, int], RigidTransform] = {}
    for i in range(n_cams):
        for j in range(i + 1, n_cams):
            got = _pair_relative_from_wand(cameras[i], cameras[j], obs[i], obs[j], pts)
            if got is None:
                continue
            rel, n = got
            weights[i, j] = weights[j, i] = n
            relative[(i, j)] = rel
            relative[(j, i)] = rel.inverse()
    parent = spanning_tree(weights, names)
    cam_from_ref = chain_tree(parent, relative)
    posed = [
        Camera(name=c.name, size=c.size, K=c.K, dist=c.dist, cam_from_world=T, model=c.model)
        for c, T in zip(cameras, cam_from_ref, strict=True)
    ]
    ref_from_wand = np.full((n_frames, 4, 4), np.nan)
    for f in range(n_frames):
        if full[:, f].sum() < 2:
            continue
        X = triangulate_pixels(posed, obs[:, f])
        if not np.isfinite(X).all():
            continue
        _, T = fit_similarity(pts, X, with_scale=False)
        ref_from_wand[f] = T.matrix
    return cam_from_ref, ref_from_wand
