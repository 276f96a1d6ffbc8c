"""Synthetic trials with known truth for the estimate tests (no rendering).

A hand from :mod:`synth_render.hand` flexes its index finger while the whole hand moves
rigidly through the lab, so the wrist-frame transform is exercised too.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from recon.trajectory import Trajectory
from synth_render.finger import FingerGeometry
from synth_render.hand import SEED_MARKERS, Hand, HandModel, to_world

PEAK_FLEXION_DEG = (70.0, 100.0, 80.0)  # DIP, PIP, MCP


def flexion_angles(n_frames: int, peak_deg=PEAK_FLEXION_DEG, start_deg=(0.0, 0.0, 0.0)):
    """A smooth extension → flexion ramp (raised cosine), ``(T, 3)`` degrees."""
    s = (1 - np.cos(np.linspace(0, np.pi, n_frames))) / 2
    start, peak = np.asarray(start_deg), np.asarray(peak_deg)
    return start + s[:, None] * (peak - start)


def rigid_motion(n_frames: int, rng: np.random.Generator):
    """A slow random rotation and translation of the hand, ``(T, 3, 3)`` and ``(T, 3)`` mm."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    base = Rotation.from_rotvec(rng.normal(size=3))
    angle = np.deg2rad(25) * np.sin(np.linspace(0, np.pi, n_frames))
    R = (base * Rotation.from_rotvec(angle[:, None] * axis)).as_matrix()
    t = rng.normal(scale=200, size=3) + np.linspace(0, 1, n_frames)[:, None] * rng.normal(
        scale=40, size=3
    )
    return R, t


def synthetic_trial(
    *,
    n_frames: int = 300,
    geometry: FingerGeometry | None = None,
    angles_deg=None,
    side: Hand | str = Hand.RIGHT,
    noise_mm: float = 0.0,
    rng: np.random.Generator | None = None,
    moving: bool = True,
):
    """A trial's Trajectory (lab frame, mm) and the hand model that made it."""
    rng = rng or np.random.default_rng(0)
    model = HandModel(finger=geometry or FingerGeometry(), side=side)
    angles = flexion_angles(n_frames) if angles_deg is None else np.asarray(angles_deg)
    markers = model.markers_wrist(angles)
    pos = np.stack([markers[name] for name in SEED_MARKERS], axis=1)
    if moving:
        R, t = rigid_motion(angles.shape[0], rng)
    else:
        R, t = np.tile(np.eye(3), (angles.shape[0], 1, 1)), np.zeros((angles.shape[0], 3))
    world = to_world(pos, R, t)
    if noise_mm:
        world = world + rng.normal(scale=noise_mm, size=world.shape)
    traj = Trajectory(markers=SEED_MARKERS, positions=world, rate_hz=120.0)
    return traj, model, angles, (R, t)
