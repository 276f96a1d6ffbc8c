"""The hand model: the planar finger of :mod:`synth_render.finger` placed in a 3D hand.

The hand is described in its wrist frame {w} (``estimate.wrist_frame``'s convention: origin
at the wrist midpoint MID, x dorsal, y distal, z along the styloid line; for a right hand
z points to the radial styloid RWRA, for a left hand to the ulnar styloid RWRB). The index
finger moves in the plane ``z = finger_z_mm`` (radial of MCP3), parallel to x-y. A rigid
motion ``world_from_wrist(t)`` carries the hand into the lab.

Shapes: ``(T, 3)`` joint angles in degrees (DIP, PIP, MCP); ``(T, M, 3)`` marker tracks, mm.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from jcor.shapes import check_shape
from synth_render.finger import FingerGeometry, planar_finger

FINGER_MARKERS = ("TIP2", "DIP2", "PIP2", "MCP2")
HAND_MARKERS = ("MCP3", "RWRA", "RWRB")
SEED_MARKERS = FINGER_MARKERS + HAND_MARKERS


class Hand(StrEnum):
    RIGHT = "right"
    LEFT = "left"


@dataclass(frozen=True, kw_only=True)
class HandModel:
    """A hand with one index finger and the seed's three hand markers.

    Attributes
    ----------
    finger : FingerGeometry
    side : Hand
    wrist_width_mm : float
        Distance RWRA–RWRB between the styloid markers.
    mcp3_wrist_mm : (2,) float
        MCP3 marker in the x-y plane of {w} (its x is 0 by definition of the frame; the value
        given here is the y and the z, towards the radial side for a right hand).
    finger_z_mm : float
        Radial offset of the index finger's plane from {w}'s x-y plane (right-hand sign).
    """

    finger: FingerGeometry = field(default_factory=FingerGeometry)
    side: Hand = Hand.RIGHT
    wrist_width_mm: float = 55.0
    mcp3_wrist_mm: tuple[float, float] = (72.0, 2.0)
    finger_z_mm: float = 20.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "side", Hand(self.side))
        if not self.wrist_width_mm > 0:
            raise ValueError(f"wrist_width_mm: must be > 0, got {self.wrist_width_mm}")

    @property
    def _z_sign(self) -> float:
        """+1 for a right hand: radial is +z. A left hand mirrors z."""
        return 1.0 if self.side is Hand.RIGHT else -1.0

    def markers_wrist(self, angles_deg) -> dict[str, np.ndarray]:
        """Marker centres in {w} for joint angles ``(T, 3)``; each value is ``(T, 3)`` mm."""
        pose = planar_finger(self.finger, angles_deg)
        T = pose.markers.shape[0]
        s = self._z_sign
        out: dict[str, np.ndarray] = {}
        for k, name in enumerate(FINGER_MARKERS):
            xy = pose.markers[:, k]
            out[name] = np.column_stack([xy, np.full(T, s * self.finger_z_mm)])
        y3, z3 = self.mcp3_wrist_mm
        half = self.wrist_width_mm / 2
        out["MCP3"] = np.tile([0.0, y3, s * z3], (T, 1))
        out["RWRA"] = np.tile([0.0, 0.0, s * half], (T, 1))
        out["RWRB"] = np.tile([0.0, 0.0, -s * half], (T, 1))
        return out

    def centres_wrist(self, angles_deg) -> np.ndarray:
        """Joint centres C0..C3 (TIP, DIP, PIP, MCP) in {w}, ``(T, 4, 3)`` mm."""
        pose = planar_finger(self.finger, angles_deg)
        T = pose.centres.shape[0]
        z = np.full((T, 4, 1), self._z_sign * self.finger_z_mm)
        return np.concatenate([pose.centres, z], axis=2)


def to_world(points_wrist, world_from_wrist_R, world_from_wrist_t) -> np.ndarray:
    """Apply a per-frame rigid motion to ``(T, ..., 3)`` points.

    Parameters
    ----------
    points_wrist : (T, ..., 3) float
    world_from_wrist_R : (T, 3, 3) float
    world_from_wrist_t : (T, 3) float, mm
    """
    p = np.asarray(points_wrist, dtype=np.float64)
    R = check_shape("world_from_wrist_R", world_from_wrist_R, ("T", 3, 3))
    t = check_shape("world_from_wrist_t", world_from_wrist_t, ("T", 3))
    if p.shape[0] != R.shape[0] or R.shape[0] != t.shape[0]:
        raise ValueError(
            f"points_wrist, world_from_wrist_R and world_from_wrist_t need the same number of "
            f"frames, got {p.shape[0]}, {R.shape[0]}, {t.shape[0]}"
        )
    flat = p.reshape(p.shape[0], -1, 3)
    out = np.einsum("tij,tnj->tni", R, flat) + t[:, None, :]
    return out.reshape(p.shape)
