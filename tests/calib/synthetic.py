"""Synthetic truth for calib tests: a four-camera ring, board and wand observations made with
cv2.projectPoints (no rendering), and the gauge-aligned comparison with the truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib.camera import Camera
from calib.transform import RigidTransform, fit_similarity, rotation_angle_deg

SIZE = (1280, 1024)


def look_at(centre: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> RigidTransform:
    """``cam_from_world`` of a camera at ``centre`` looking at ``target`` (OpenCV axes)."""
    z = target - centre
    z = z / np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return RigidTransform(R, -R @ centre)


def ring_cameras(n: int = 4, radius_mm: float = 1300.0, height_mm: float = 700.0) -> list[Camera]:
    cams = []
    for i in range(n):
        a = 2 * np.pi * i / n + 0.4
        c = np.array([radius_mm * np.cos(a), radius_mm * np.sin(a), height_mm])
        f = 1150.0 + 40.0 * i
        K = np.array([[f, 0.0, 640.0 + 4 * i], [0.0, f * 1.001, 512.0 - 3 * i], [0.0, 0.0, 1.0]])
        dist = np.array([-0.12 + 0.01 * i, 0.08, 0.0004, -0.0003, 0.0])
        cams.append(
            Camera(
                name=f"cam{i}", size=SIZE, K=K, dist=dist, cam_from_world=look_at(c, np.zeros(3))
            )
        )
    return cams


def _in_image(px: np.ndarray, margin: float = 5.0) -> np.ndarray:
    w, h = SIZE
    return (
        np.isfinite(px).all(axis=-1)
        & (px[..., 0] > margin)
        & (px[..., 0] < w - margin)
        & (px[..., 1] > margin)
        & (px[..., 1] < h - margin)
    )


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    a, b, c, d = q
    return np.array(
        [
            [a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)],
            [2 * (b * c + a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
            [2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d],
        ]
    )


def board_observations(cams, object_points, n_frames, rng, noise_px=0.1):
    """Board poses facing a random direction near the cameras; (C, F, N, 2) with NaN."""
    centre = object_points.mean(axis=0)
    obs = np.full((len(cams), n_frames, object_points.shape[0], 2), np.nan)
    poses = []
    for f in range(n_frames):
        cam = cams[rng.integers(len(cams))]
        toward = cam.center_world - 0.0
        az = rng.normal(scale=0.6)
        el = rng.normal(scale=0.3)
        Rz = RigidTransform.from_rvec(np.array([0.0, 0.0, az]), np.zeros(3)).rotation
        n = Rz @ toward
        n = n / np.linalg.norm(n)
        n = n + np.array([0.0, 0.0, el])
        n /= np.linalg.norm(n)
        # board z points into the board, i.e. away from the cameras it faces
        z = -n
        x = np.cross([0.0, 0.0, 1.0], z)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        R = np.stack([x, y, z], axis=1)
        spin = RigidTransform.from_rvec(np.array([0.0, 0.0, rng.uniform(-0.5, 0.5)]), np.zeros(3))
        R = R @ spin.rotation
        pos = rng.uniform(-300, 300, size=3) + n * rng.uniform(0, 500)
        t = pos - R @ centre
        world_from_board = RigidTransform(R, t)
        poses.append(world_from_board)
        X = world_from_board.apply(object_points)
        for c, cc in enumerate(cams):
            Xc = cc.cam_from_world.apply(X)
            normal_c = cc.cam_from_world.rotation @ z
            if np.dot(normal_c, Xc.mean(axis=0)) <= 0.2 * np.linalg.norm(Xc.mean(axis=0)):
                continue  # the printed side must face the camera
            px = cc.project(X) + rng.normal(scale=noise_px, size=(X.shape[0], 2))
            ok = _in_image(px)
            if ok.sum() >= 8:
                obs[c, f, ok] = px[ok]
    return obs, poses


def floor_board_observation(cams, object_points, offset_mm, rng, noise_px=0.1):
    """The board lying on the floor (z = 0, printed side up) at ``offset_mm``; (C, 1, N, 2)."""
    world_from_board = RigidTransform(np.diag([1.0, -1.0, -1.0]), np.asarray(offset_mm, float))
    X = world_from_board.apply(object_points)
    obs = np.full((len(cams), 1, object_points.shape[0], 2), np.nan)
    for c, cc in enumerate(cams):
        px = cc.project(X) + rng.normal(scale=noise_px, size=(X.shape[0], 2))
        ok = _in_image(px)
        obs[c, 0, ok] = px[ok]
    return obs


def wand_observations(cams, wand_points, n_frames, rng, noise_px=0.1):
    """The wand waved through the shared volume; (C, F, M, 2), NaN when not fully in view."""
    obs = np.full((len(cams), n_frames, wand_points.shape[0], 2), np.nan)
    for f in range(n_frames):
        T = RigidTransform(_random_rotation(rng), rng.uniform(-450, 450, size=3))
        X = T.apply(wand_points - wand_points.mean(axis=0))
        for c, cc in enumerate(cams):
            px = cc.project(X) + rng.normal(scale=noise_px, size=(X.shape[0], 2))
            if _in_image(px).all():
                obs[c, f] = px
    return obs


@dataclass(frozen=True)
class PoseErrors:
    rotation_deg: np.ndarray  # (C,)
    position_mm: np.ndarray  # (C,)
    scale: float  # estimated -> true similarity scale


def pose_errors(est: list[Camera], true: list[Camera], *, with_scale: bool) -> PoseErrors:
    """Align the estimate's gauge to the truth (Umeyama on camera centres), then compare."""
    ce = np.array([c.center_world for c in est])
    ct = np.array([c.center_world for c in true])
    s, T = fit_similarity(ce, ct, with_scale=with_scale)
    rot = []
    pos = []
    for e, t in zip(est, true, strict=True):
        # cam_from_true = cam_from_est @ est_from_true; est_from_true rotation = T.rotation^T
        R_e = e.cam_from_world.rotation @ T.rotation.T
        rot.append(rotation_angle_deg(RigidTransform(R_e, np.zeros(3)), t.cam_from_world))
        pos.append(np.linalg.norm(s * T.rotation @ e.center_world + T.translation - t.center_world))
    return PoseErrors(np.array(rot), np.array(pos), s)
