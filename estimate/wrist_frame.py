"""The wrist frame {w} (the paper's eqs 1-5) and the check of which hand the data show.

Origin MID = (RWRA + RWRB)/2. For a right hand z = unit(RWRA − RWRB) and
x = unit((MCP3 − MID) × z), which points dorsal; y = z × x points distal. A left hand is the
mirror image, so there z = unit(RWRB − RWRA) and the same formulas keep x dorsal and y distal.
The paper leaves these signs open; jcor fixes them so (docs/method.md).

With the wrong hand (or RWRA and RWRB swapped) x points palmar instead, while y stays distal.
During flexion the fingertip moves palmar, so the sign of the tip's x-displacement between the
most extended and the most flexed frame tells which hand the data look like.

Shapes: ``(T, 3)`` marker tracks; ``(T, 3, 3)`` rotations; ``(T, ..., 3)`` points.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from jcor.shapes import check_shape

log = logging.getLogger(__name__)


class Hand(StrEnum):
    RIGHT = "right"
    LEFT = "left"


@dataclass(frozen=True)
class WristFrame:
    """{w} over a trial.

    Attributes
    ----------
    world_from_wrist_R : (T, 3, 3) float
        Columns are x, y, z of {w} in the lab frame (eq 4).
    origin : (T, 3) float
        MID in the lab frame, mm (eq 5).
    hand : Hand
    """

    world_from_wrist_R: np.ndarray
    origin: np.ndarray
    hand: Hand

    def to_wrist(self, points_world) -> np.ndarray:
        """Lab points ``(T, ..., 3)`` into {w} (eq 1)."""
        p = np.asarray(points_world, dtype=np.float64)
        T = self.origin.shape[0]
        if p.shape[0] != T or p.shape[-1] != 3:
            raise ValueError(f"points_world: expected shape ({T}, ..., 3), got {p.shape}")
        flat = p.reshape(T, -1, 3) - self.origin[:, None, :]
        out = np.einsum("tji,tnj->tni", self.world_from_wrist_R, flat)
        return out.reshape(p.shape)

    def to_world(self, points_wrist) -> np.ndarray:
        """Points in {w} ``(T, ..., 3)`` into the lab frame."""
        p = np.asarray(points_wrist, dtype=np.float64)
        T = self.origin.shape[0]
        if p.shape[0] != T or p.shape[-1] != 3:
            raise ValueError(f"points_wrist: expected shape ({T}, ..., 3), got {p.shape}")
        flat = p.reshape(T, -1, 3)
        out = np.einsum("tij,tnj->tni", self.world_from_wrist_R, flat) + self.origin[:, None]
        return out.reshape(p.shape)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def wrist_frame(rwra, rwrb, mcp3, hand: Hand | str = Hand.RIGHT) -> WristFrame:
    """Build {w} from the three hand markers.

    Parameters
    ----------
    rwra, rwrb, mcp3 : (T, 3) float
        Radial styloid, ulnar styloid and the third metacarpal head, lab frame, mm.
    hand : Hand

    Returns
    -------
    WristFrame
        Frames where a marker is missing or the three are collinear are NaN.
    """
    a = check_shape("rwra", rwra, ("T", 3))
    b = check_shape("rwrb", rwrb, ("T", 3))
    m = check_shape("mcp3", mcp3, ("T", 3))
    if not (a.shape == b.shape == m.shape):
        raise ValueError(f"rwra, rwrb, mcp3: shapes differ: {a.shape}, {b.shape}, {m.shape}")
    hand = Hand(hand)
    mid = (a + b) / 2
    z = _unit(a - b) if hand is Hand.RIGHT else _unit(b - a)
    x = _unit(np.cross(m - mid, z))
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=-1)
    return WristFrame(world_from_wrist_R=R, origin=mid, hand=hand)


@dataclass(frozen=True)
class HandCheck:
    """Which hand the data look like.

    Attributes
    ----------
    looks_like : Hand or None
        None when the fingertip does not move enough to tell.
    agrees : bool or None
        Whether that matches the hand the frame was built for.
    tip_dx_mm : float
        Tip's x-displacement (in {w}) from the most extended to the most flexed frame;
        negative (palmar) for a frame built for the right hand.
    message : str
    """

    looks_like: Hand | None
    agrees: bool | None
    tip_dx_mm: float
    message: str


def check_hand(tip_wrist, frame_hand: Hand | str, *, min_motion_mm: float = 5.0) -> HandCheck:
    """Compare the fingertip's motion in {w} with the hand the frame was built for.

    Parameters
    ----------
    tip_wrist : (T, 3) float
        TIP2 in {w} (NaN allowed in gaps).
    frame_hand : Hand
    min_motion_mm : float
        Below this x-displacement the hand is not judged.
    """
    tip = check_shape("tip_wrist", tip_wrist, (None, 3))
    frame_hand = Hand(frame_hand)
    ok = np.isfinite(tip).all(axis=1)
    if ok.sum() < 2:
        return HandCheck(None, None, float("nan"), "too few frames to check the hand")
    t = tip[ok]
    dx = float(t[np.argmin(t[:, 1]), 0] - t[np.argmax(t[:, 1]), 0])
    if abs(dx) < min_motion_mm:
        msg = f"the fingertip moves {abs(dx):.1f} mm in x, too little to tell which hand this is"
        return HandCheck(None, None, dx, msg)
    other = Hand.LEFT if frame_hand is Hand.RIGHT else Hand.RIGHT
    looks = frame_hand if dx < 0 else other
    agrees = looks is frame_hand
    if agrees:
        msg = f"the data look like a {looks} hand, as given"
    else:
        msg = (
            f"the data look like a {looks} hand, but --hand {frame_hand} was given: the "
            f"fingertip moves dorsal (+{dx:.1f} mm) when it flexes. Pass --hand {looks} if "
            f"this is a {looks} hand; if it is a {frame_hand} hand, RWRA and RWRB are "
            "swapped: swap their labels in the file"
        )
    return HandCheck(looks, agrees, dx, msg)
