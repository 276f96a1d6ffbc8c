"""Synthetic truth for the recon tests: anti-aliased discs drawn analytically into arrays.

No rendering: each disc's pixel value is its exact area coverage, estimated by supersampling
each pixel ``ss × ss`` times. Pixel centres are at integer coordinates (as cv2.projectPoints).
"""

from __future__ import annotations

import numpy as np


def draw_disc(
    image: np.ndarray, centre_xy, radius_px: float, value: float, ss: int = 16
) -> np.ndarray:
    """Add ``value × coverage`` of a disc to ``image`` (float, modified in place and returned)."""
    cx, cy = float(centre_xy[0]), float(centre_xy[1])
    h, w = image.shape
    x0, x1 = max(int(np.floor(cx - radius_px)) - 1, 0), min(int(np.ceil(cx + radius_px)) + 2, w)
    y0, y1 = max(int(np.floor(cy - radius_px)) - 1, 0), min(int(np.ceil(cy + radius_px)) + 2, h)
    if x0 >= x1 or y0 >= y1:
        return image
    offs = (np.arange(ss) + 0.5) / ss - 0.5
    xs = (np.arange(x0, x1)[:, None] + offs[None, :]).ravel()
    ys = (np.arange(y0, y1)[:, None] + offs[None, :]).ravel()
    inside = ((xs[None, :] - cx) ** 2 + (ys[:, None] - cy) ** 2) <= radius_px**2
    cov = inside.reshape(y1 - y0, ss, x1 - x0, ss).mean(axis=(1, 3))
    image[y0:y1, x0:x1] += value * cov
    return image


def disc_image(
    size_wh,
    centres_xy,
    radii_px,
    value: float = 255.0,
    background: float = 0.0,
    dtype=np.uint8,
    noise_sigma: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """An image of discs (overlaps saturate at ``value``), quantised to ``dtype``."""
    w, h = size_wh
    img = np.zeros((h, w))
    radii = np.broadcast_to(np.asarray(radii_px, dtype=float), (len(centres_xy),))
    for c, r in zip(centres_xy, radii, strict=True):
        if np.all(np.isfinite(c)):
            draw_disc(img, c, r, 1.0)
    img = background + (value - background) * np.minimum(img, 1.0)
    if noise_sigma > 0:
        img = img + rng.normal(0.0, noise_sigma, img.shape)
    if np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        return np.clip(np.rint(img), info.min, info.max).astype(dtype)
    return img.astype(dtype)


def look_at_camera(
    name, center_world, target_world, *, size=(640, 480), f_px=900.0, dist=(0.0, 0.0, 0.0, 0.0, 0.0)
):
    """A Camera at ``center_world`` (mm) looking at ``target_world``, OpenCV axes."""
    from calib.camera import Camera
    from calib.transform import RigidTransform

    c = np.asarray(center_world, float)
    z = np.asarray(target_world, float) - c
    z /= np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])  # rows: camera axes in world
    K = np.array([[f_px, 0, (size[0] - 1) / 2], [0, f_px, (size[1] - 1) / 2], [0, 0, 1.0]])
    return Camera(
        name=name,
        size=size,
        K=K,
        dist=np.asarray(dist, float),
        cam_from_world=RigidTransform(R, -R @ c),
    )


def four_camera_rig(distance_mm=1000.0, *, size=(640, 480), f_px=900.0, distorted=True):
    """Four cameras on a ring ~1 m from the origin, slightly above, looking at the origin."""
    from calib.rig import Rig

    cams = []
    for k in range(4):
        a = np.deg2rad(45 + 90 * k)
        centre = distance_mm * np.array([np.cos(a) * 0.9, np.sin(a) * 0.9, 0.45])
        dist = (-0.08 + 0.01 * k, 0.03, 0.0005, -0.0003, 0.0) if distorted else (0,) * 5
        cams.append(look_at_camera(f"cam{k}", centre, (0, 0, 0), size=size, f_px=f_px, dist=dist))
    return Rig(cameras=tuple(cams))


def project_all(rig, points_world) -> np.ndarray:
    """(C, N, 2) distorted pixels of ``points_world`` (N, 3) in each camera of ``rig``."""
    return np.stack([cam.project(points_world) for cam in rig.cameras])


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def posed_hand(
    markerset,
    *,
    flex_deg=(0.0, 0.0, 0.0),
    scale=1.0,
    rotation=None,
    translation=(0.0, 0.0, 0.0),
    jitter_mm=0.0,
    rng=None,
    marker_offset_mm=0.0,
) -> np.ndarray:
    """Marker positions (M, 3) mm of ``markerset`` with each finger chain flexed.

    The fingers bend palmar (toward −x) about the hand-frame z axis: ``flex_deg`` are the
    angles at the chain's 1st, 2nd and 3rd joint (knuckle, PIP, DIP), about joint centres
    ``marker_offset_mm`` palmar of the markers (so skin-marker distances change with flexion,
    as on a real finger). Then the whole hand is
    scaled, optionally jittered (hands differ from the template), rotated and translated.
    """
    P = np.array(markerset.positions_mm, dtype=float)
    for chain in markerset.chain_indices.values():
        for j, ang in enumerate(flex_deg[: len(chain) - 1]):
            a = np.deg2rad(ang)
            c, s = np.cos(a), np.sin(a)
            Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])  # y toward -x for a > 0
            pivot = P[chain[j]] - np.array([marker_offset_mm, 0.0, 0.0])
            rest = chain[j + 1 :]
            P[rest] = (P[rest] - pivot) @ Rz.T + pivot
    P *= scale
    if jitter_mm:
        P += rng.normal(0, jitter_mm, P.shape)
    R = np.eye(3) if rotation is None else np.asarray(rotation)
    return P @ R.T + np.asarray(translation, float)


HAND_TO_WORLD = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # dorsal up


def hand_motion(markerset, T, *, rng=None, flex_max_deg=45.0):
    """(T, M, 3) marker positions: the hand dorsal side up near the origin, the finger
    flexing from straight to ``flex_max_deg`` at each joint while the hand drifts."""
    out = []
    centre = markerset.positions_mm.mean(axis=0) @ HAND_TO_WORLD.T
    for t in range(T):
        s = t / max(T - 1, 1)
        a = np.deg2rad(10.0 * s)
        Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
        f = flex_max_deg * s
        X = posed_hand(
            markerset,
            flex_deg=(f, f, 0.6 * f),
            rotation=Rz @ HAND_TO_WORLD,
            translation=-Rz @ centre + np.array([20.0 * s, -10.0 * s, 5.0 * s]),
        )
        out.append(X)
    return np.array(out)


def render_frames(rig, positions, diameters_mm, dtype=np.uint8, value=230.0):
    """Per camera, a list of T images of anti-aliased discs at the projected marker centres.

    The disc radius is ``f · (d/2) / depth``. NaN positions are not drawn.
    """
    frames = {}
    for cam in rig.cameras:
        imgs = []
        for X in positions:
            px = cam.project(X)
            depth = cam.cam_from_world.apply(X)[:, 2]
            r = cam.K[0, 0] * (np.asarray(diameters_mm) / 2.0) / depth
            imgs.append(disc_image(cam.size, px, r, value=value, dtype=dtype))
        frames[cam.name] = imgs
    return frames


def write_capture(folder, frames, ext="png"):
    """Write ``frames`` (camera -> images) as ``folder/<camera>/f0000.<ext>``."""
    import cv2

    for name, imgs in frames.items():
        d = folder / name
        d.mkdir(parents=True, exist_ok=True)
        for k, img in enumerate(imgs):
            cv2.imwrite(str(d / f"f{k:04d}.{ext}"), img)
    return folder
