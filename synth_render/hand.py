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

import numpy as np

from estimate.trial import FINGER_MARKERS, HAND_MARKERS
from estimate.wrist_frame import Hand
from jcor.shapes import check_shape
from synth_render.finger import FingerGeometry, planar_finger

PAPER_MARKERS = FINGER_MARKERS + HAND_MARKERS  # the seven markers of the paper


@dataclass(frozen=True, kw_only=True)
class HandModel:
    """A hand with one index finger and the paper's three hand markers.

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


# ----------------------------------------------------------------------------------------
# Sizes, the four-finger hand and the skin


#: Default marker diameters (the paper's): finger and knuckle markers 6 mm, wrist markers 10 mm.
FINGER_MARKER_DIAMETER_MM = 6.0
WRIST_MARKER_DIAMETER_MM = 10.0

#: Digits 3-5 relative to the index finger: (length scale, MCP y mm, plane z mm). Digit 3
#: lies under the MCP3 knuckle marker; 4 and 5 lie ulnar of it (−z for a right hand).
OTHER_DIGITS = {3: (1.08, 73.0, 2.0), 4: (1.0, 69.0, -16.0), 5: (0.8, 63.0, -32.0)}


def digit_marker_names(digit: int) -> tuple[str, ...]:
    """Marker names of one digit. Digit 3 has no MCP marker: MCP3 is the hand's knuckle marker."""
    names = [f"TIP{digit}", f"DIP{digit}", f"PIP{digit}", f"MCP{digit}"]
    return tuple(names[:3]) if digit == 3 else tuple(names)


@dataclass(frozen=True, kw_only=True)
class HandBody:
    """Everything a renderer needs about a hand beyond the index finger's kinematics.

    Attributes
    ----------
    model : HandModel
        The index finger and the three hand markers.
    digits : tuple of int
        ``(2,)`` for the paper's hand, ``(2, 3, 4, 5)`` for the four-finger hand.
    finger_marker_diameter_mm, wrist_marker_diameter_mm : float
        Marker sphere diameters; RWRA and RWRB are wrist markers, all others finger markers.
    skin_radius_mm : (3,) float
        Radius of the skin capsule of the distal, middle and proximal phalanx of the index
        finger (other digits are scaled with their length).
    palm_thickness_mm : float
        Dorsal-palmar thickness of the palm box.
    """

    model: HandModel = field(default_factory=HandModel)
    digits: tuple[int, ...] = (2,)
    finger_marker_diameter_mm: float = FINGER_MARKER_DIAMETER_MM
    wrist_marker_diameter_mm: float = WRIST_MARKER_DIAMETER_MM
    skin_radius_mm: tuple[float, float, float] = (7.0, 8.0, 9.0)
    palm_thickness_mm: float = 24.0

    def __post_init__(self) -> None:
        digits = tuple(int(d) for d in self.digits)
        if digits not in ((2,), (2, 3, 4, 5)):
            raise ValueError(f"digits: expected [2] or [2, 3, 4, 5], got {list(self.digits)}")
        object.__setattr__(self, "digits", digits)
        for key in ("finger_marker_diameter_mm", "wrist_marker_diameter_mm", "palm_thickness_mm"):
            v = float(getattr(self, key))
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{key}: must be > 0, got {getattr(self, key)}")
            object.__setattr__(self, key, v)
        r = check_shape("skin_radius_mm", self.skin_radius_mm, (3,))
        if not np.all(r > 0):
            raise ValueError(f"skin_radius_mm: must be > 0, got {list(self.skin_radius_mm)}")
        object.__setattr__(self, "skin_radius_mm", tuple(float(v) for v in r))

    @property
    def z_sign(self) -> float:
        """+1 for a right hand (radial is +z of {w}), −1 for a left hand."""
        return self.model._z_sign

    @property
    def marker_names(self) -> tuple[str, ...]:
        """All markers: the paper's seven first, then digits 3-5."""
        extra = [n for d in self.digits if d != 2 for n in digit_marker_names(d)]
        return PAPER_MARKERS + tuple(extra)

    def marker_radius_mm(self, name: str) -> float:
        """Sphere radius of marker ``name``."""
        if name in ("RWRA", "RWRB"):
            return self.wrist_marker_diameter_mm / 2
        return self.finger_marker_diameter_mm / 2

    def digit_geometry(self, digit: int) -> tuple[FingerGeometry, float, float]:
        """``(geometry, finger_z_mm, length scale)`` of one digit (2 is the model's finger)."""
        g = self.model.finger
        if digit == 2:
            return g, self.model.finger_z_mm, 1.0
        scale, mcp_y, z = OTHER_DIGITS[digit]
        L = tuple(scale * v for v in g.L_mm)
        d = tuple(scale * v for v in g.d_mm)
        geom = FingerGeometry(L_mm=L, d_mm=d, mcp_xy_mm=(-d[2], mcp_y * self.hand_scale))
        return geom, z * self.hand_scale, scale

    @property
    def hand_scale(self) -> float:
        """Palm scale relative to the default hand (from the wrist width)."""
        return self.model.wrist_width_mm / 55.0

    def digit_poses(self, angles_deg) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Per digit, ``(centres (T, 4, 3), markers (T, 4, 3))`` in {w}, rows TIP, DIP, PIP, MCP.

        All digits follow the same joint angles ``(T, 3)``.
        """
        s = self.z_sign
        out = {}
        for digit in self.digits:
            geom, z, _ = self.digit_geometry(digit)
            pose = planar_finger(geom, angles_deg)
            T = pose.centres.shape[0]
            zz = np.full((T, 4, 1), s * z)
            out[digit] = (
                np.concatenate([pose.centres, zz], axis=2),
                np.concatenate([pose.markers, zz], axis=2),
            )
        return out

    def markers_wrist(self, angles_deg) -> dict[str, np.ndarray]:
        """All marker centres in {w}, name -> ``(T, 3)`` mm, in :attr:`marker_names` order."""
        out = self.model.markers_wrist(angles_deg)
        poses = self.digit_poses(angles_deg)
        for digit in self.digits:
            if digit == 2:
                continue
            _, markers = poses[digit]
            for k, name in enumerate(digit_marker_names(digit)):
                out[name] = markers[:, k]
        return {name: out[name] for name in self.marker_names}

    def skin_capsules(self, angles_deg) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """The phalanges as capsules in {w}: a list of ``(start (T, 3), end (T, 3), radius)``.

        Each capsule lies along its bone, shifted palmar so that its dorsal surface passes
        under the markers (a marker sits on the skin, ``|d_i|`` from the joint centre). The
        distal capsule stops short of the fingertip so the tip marker sits on its end.
        """
        out = []
        r_m = self.finger_marker_diameter_mm / 2
        for digit, (centres, _) in self.digit_poses(angles_deg).items():
            geom, _, scale = self.digit_geometry(digit)
            radii = [scale * r for r in self.skin_radius_mm]
            # bone k joins centre k+1 (proximal) to centre k (distal): distal, middle, proximal.
            for k in range(3):
                distal, proximal = centres[:, k], centres[:, k + 1]
                v = distal - proximal
                length = np.linalg.norm(v, axis=1, keepdims=True)
                u = v / length
                dorsal = np.column_stack([u[:, 1], -u[:, 0], np.zeros(len(u))])
                r = radii[k]
                # dorsal skin under the markers of both joints of this bone (the tip has none)
                d_joint = geom.d_mm[0] if k == 0 else min(geom.d_mm[k - 1], geom.d_mm[k])
                surface = max(d_joint - r_m, 0.0)
                axis_shift = -(r - surface) * dorsal
                start = proximal + axis_shift + u * r  # keep the joints free of overlap
                end = distal + axis_shift
                if k == 0:
                    end = distal + axis_shift - u * (r + r_m)
                out.append((start, end, r))
        return out

    def palm_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The palm as a box in {w}: ``(centre (3,), half extents (3,))`` mm.

        It spans the wrist line to just short of the MCP joints, under the hand markers.
        """
        s = self.z_sign
        mcp_y = min(self.digit_geometry(d)[0].mcp_xy_mm[1] for d in self.digits)
        zs = [s * self.digit_geometry(d)[1] for d in self.digits] + [
            s * self.model.wrist_width_mm / 2,
            -s * self.model.wrist_width_mm / 2,
        ]
        z_lo, z_hi = min(zs), max(zs)
        top = -self.wrist_marker_diameter_mm / 2  # dorsal face under the wrist markers
        x_hi, x_lo = top, top - self.palm_thickness_mm
        y_lo, y_hi = 8.0, mcp_y - 12.0 * self.hand_scale
        centre = np.array([(x_hi + x_lo) / 2, (y_lo + y_hi) / 2, (z_hi + z_lo) / 2])
        half = np.array([(x_hi - x_lo) / 2, (y_hi - y_lo) / 2, (z_hi - z_lo) / 2 + 6.0])
        return centre, half


def scaled_hand(model: HandModel, scale: float) -> HandModel:
    """The same hand ``scale`` times larger (bones, offsets, palm and wrist)."""
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale: must be > 0, got {scale}")
    f = model.finger
    finger = FingerGeometry(
        L_mm=tuple(scale * v for v in f.L_mm),
        d_mm=tuple(scale * v for v in f.d_mm),
        mcp_xy_mm=tuple(scale * v for v in f.mcp_xy_mm),
    )
    return HandModel(
        finger=finger,
        side=model.side,
        wrist_width_mm=scale * model.wrist_width_mm,
        mcp3_wrist_mm=tuple(scale * v for v in model.mcp3_wrist_mm),
        finger_z_mm=scale * model.finger_z_mm,
    )
