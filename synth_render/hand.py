"""The hand model: the planar finger of :mod:`synth_render.finger` placed in a 3D hand.

The hand is described in its wrist frame {w} (``estimate.wrist_frame``'s convention: origin
at the wrist midpoint MID, x dorsal, y distal, z along the styloid line; for a right hand
z points to the radial styloid RWRA, for a left hand to the ulnar styloid RWRB). In the
paper's hand (:class:`HandModel`, ``HandBody(digits=(2,))``) the index finger moves in the
plane ``z = finger_z_mm`` (radial of MCP3), parallel to x-y. A rigid motion
``world_from_wrist(t)`` carries the hand into the lab.

The four-finger hand (``HandBody(digits=(2, 3, 4, 5))``) gives every digit its own flexion
plane (:class:`DigitFrame`): abducted about {w}'s x axis through its MCP joint centre by a few
degrees, spreading from the middle finger (:data:`FOUR_FINGER_ABDUCTION_DEG`), and optionally
tilted about {w}'s y axis (:class:`FingerPlacement`). Digits 3-5 are sized from the index
finger with the phalanx proportions of Buryanov & Kotiuk (2010), "Proportions of hand
segments", Int. J. Morphol. 28(3):755-758 (:data:`PHALANX_LENGTHS_MM`); their joint
thicknesses |d_i| scale with the finger's length (an assumption, :func:`girth_ratio`). Each
digit has its own joint angles (``synth_render.motion.FlexionPath.digit_angles_deg``).

Shapes: ``(T, 3)`` joint angles in degrees (DIP, PIP, MCP), or a dict digit → ``(T, 3)``;
``(T, M, 3)`` marker tracks, mm; ``(T, 4, 3)`` per-digit centres and markers, rows TIP, DIP,
PIP, MCP.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from estimate.planes import plane_from_normal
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

#: Mean bone lengths of the proximal, middle and distal phalanges of digits 2-5, mm, measured
#: on radiographs of 66 adult hands by Buryanov & Kotiuk (2010), "Proportions of hand
#: segments", Int. J. Morphol. 28(3):755-758, their table of segment lengths.
PHALANX_LENGTHS_MM = {
    2: (39.8, 22.4, 15.8),
    3: (44.6, 26.3, 17.4),
    4: (41.4, 25.7, 17.3),
    5: (32.7, 18.1, 16.0),
}

#: Knuckle layout of digits 3-5 for the default (55 mm wrist) hand: (MCP centre y, plane z) in
#: {w}, mm, radial-positive z. Digit 3 is not listed: its MCP centre lies |d_3| palmar of the
#: hand's MCP3 marker (``HandModel.mcp3_wrist_mm``). 4 and 5 lie ulnar of it.
OTHER_DIGITS = {4: (69.0, -16.0), 5: (63.0, -32.0)}

#: Abduction of each finger's flexion plane in the four-finger hand, deg, positive towards the
#: radial side (the thumb), measured from {w}'s x-y plane about {w}'s x axis: the fingers
#: spread from the middle finger in a relaxed, extended hand. These are modelling values, well
#: inside the largest angles between neighbouring fingers in full abduction reported by
#: Chatzıoglou, Pınar & Govsa (2024), Anat. Cell Biol. 57(2):172-182 (index-middle 17.2°,
#: middle-ring 14.3°, ring-little 32.1°). The paper's hand (``digits = (2,)``) keeps its index
#: finger in the wrist plane (abduction 0), as the paper assumes.
FOUR_FINGER_ABDUCTION_DEG = {2: 5.0, 3: 0.0, 4: -4.0, 5: -9.0}


#: The thinnest skin capsule a scene may have, mm (a marker closer to a bone is an error).
_MIN_SKIN_RADIUS_MM = 1.0


def point_segment_distance(p, a, b) -> np.ndarray:
    """Distance of points ``p`` (..., 3) from the segments ``a``-``b`` (broadcast; a segment
    of no length is its point)."""
    ab = b - a
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.sum((p - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1)
    s = np.clip(np.nan_to_num(s), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[..., None] * ab), axis=-1)


def digit_marker_names(digit: int) -> tuple[str, ...]:
    """Marker names of one digit. Digit 3 has no MCP marker: MCP3 is the hand's knuckle marker."""
    names = [f"TIP{digit}", f"DIP{digit}", f"PIP{digit}", f"MCP{digit}"]
    return tuple(names[:3]) if digit == 3 else tuple(names)


def phalanx_ratios(digit: int) -> tuple[float, float, float]:
    """Bone lengths of ``digit`` over the index finger's, in the order of ``L_mm`` (distal,
    middle, proximal phalanx), from :data:`PHALANX_LENGTHS_MM`."""
    if digit not in PHALANX_LENGTHS_MM:
        raise ValueError(f"digit: expected 2, 3, 4 or 5, got {digit!r}")
    p, m, d = PHALANX_LENGTHS_MM[digit]
    p2, m2, d2 = PHALANX_LENGTHS_MM[2]
    return (d / d2, m / m2, p / p2)


def girth_ratio(digit: int) -> float:
    """Thickness of ``digit`` over the index finger's: the ratio of the summed phalanx lengths
    (an assumption: joint thickness |d_i| and skin radius scale with the finger's length)."""
    if digit not in PHALANX_LENGTHS_MM:
        raise ValueError(f"digit: expected 2, 3, 4 or 5, got {digit!r}")
    return sum(PHALANX_LENGTHS_MM[digit]) / sum(PHALANX_LENGTHS_MM[2])


def _number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.number):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    return v


@dataclass(frozen=True, kw_only=True)
class FingerPlacement:
    """How one digit sits in the hand: its flexion plane and, for digits 3-5, its size.

    A field left at None (or an empty tuple) takes the hand's default (:func:`placements`).

    Attributes
    ----------
    digit : int
        2 (index) to 5 (little).
    abduction_deg : float or None
        Rotation of the flexion plane about {w}'s x axis (dorsal) through the MCP joint
        centre, deg, positive towards the radial side (the thumb) for either hand; within
        ±30°.
    tilt_deg : float or None
        Then a rotation of the plane's normal about {w}'s y axis, deg, positive when the
        flexing finger moves radially (the ulnar fingers converge on flexion); within ±30°.
        With both, the normal (right hand) is ``(sin t, −sin a cos t, cos a cos t)``.
    L_mm, d_mm : (3,) float or ()
        Bone lengths |L_1..3| and marker offsets |d_1..3| (digits 3-5 only; the index
        finger's are ``HandModel.finger``'s). Default: the index finger's scaled by
        :func:`phalanx_ratios` (L) and :func:`girth_ratio` (d).
    """

    digit: int = field(default=0, metadata={"required": True})
    abduction_deg: float | None = None
    tilt_deg: float | None = None
    L_mm: tuple[float, ...] = ()
    d_mm: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.digit, bool) or self.digit not in (2, 3, 4, 5):
            raise ValueError(f"digit: expected 2, 3, 4 or 5, got {self.digit!r}")
        object.__setattr__(self, "digit", int(self.digit))
        for key, limit in (("abduction_deg", 30.0), ("tilt_deg", 30.0)):
            v = getattr(self, key)
            if v is None:
                continue
            v = _number(key, v)
            if abs(v) > limit:
                raise ValueError(f"{key}: expected within ±{limit:g}°, got {v:g}")
            object.__setattr__(self, key, v)
        for key in ("L_mm", "d_mm"):
            v = tuple(getattr(self, key))
            if not v:
                object.__setattr__(self, key, ())
                continue
            if self.digit == 2:
                raise ValueError(
                    f"{key}: the index finger's sizes are [hand] {key}; give {key} for digits "
                    "3-5 only"
                )
            arr = check_shape(key, v, (3,))
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0 if key == "L_mm" else arr < 0):
                bound = "> 0" if key == "L_mm" else "≥ 0"
                raise ValueError(f"{key}: expected three finite numbers {bound}, got {list(v)}")
            object.__setattr__(self, key, tuple(float(x) for x in arr))


def placements(
    digits, given=(), index: FingerGeometry | None = None
) -> tuple[FingerPlacement, ...]:
    """Every digit's placement, complete: ``given`` (at most one per digit of ``digits``)
    with its unset fields filled from the defaults.

    Defaults: abduction :data:`FOUR_FINGER_ABDUCTION_DEG` in the four-finger hand, 0 for the
    paper's hand; tilt 0; digits 3-5 sized from ``index`` (default: ``FingerGeometry()``).
    """
    digits = tuple(int(d) for d in digits)
    by_digit: dict[int, FingerPlacement] = {}
    for k, p in enumerate(given):
        if not isinstance(p, FingerPlacement):
            raise ValueError(f"finger[{k}]: expected a table {{digit, abduction_deg, ...}}")
        if p.digit not in digits:
            raise ValueError(
                f"finger[{k}]: digit {p.digit} is not one of the hand's digits {list(digits)}"
            )
        if p.digit in by_digit:
            raise ValueError(f"finger[{k}]: digit {p.digit} is given twice")
        by_digit[p.digit] = p
    g = index or FingerGeometry()
    four = len(digits) > 1
    out = []
    for d in digits:
        p = by_digit.get(d, FingerPlacement(digit=d))
        abd = p.abduction_deg
        if abd is None:
            abd = FOUR_FINGER_ABDUCTION_DEG[d] if four else 0.0
        L, dd = p.L_mm, p.d_mm
        if d != 2:
            L = L or tuple(r * v for r, v in zip(phalanx_ratios(d), g.L_mm, strict=True))
            dd = dd or tuple(girth_ratio(d) * v for v in g.d_mm)
        out.append(
            FingerPlacement(
                digit=d,
                abduction_deg=abd,
                tilt_deg=0.0 if p.tilt_deg is None else p.tilt_deg,
                L_mm=L,
                d_mm=dd,
            )
        )
    return tuple(out)


@dataclass(frozen=True)
class DigitFrame:
    """One digit's flexion plane in {w} and its planar geometry.

    The planar finger of :func:`synth_render.finger.planar_finger` (coordinates ``(p, q)``)
    is carried into {w} by ``point = wrist_from_plane_R @ (p, q, 0) + wrist_from_plane_t``.
    The plane's axes are {w}'s x and y projected on it (y first, then x = y × normal), so a
    plane parallel to {w}'s x-y plane keeps p = x and q = y.

    Attributes
    ----------
    digit : int
    geometry : FingerGeometry
        |L|, |d| and the MCP centre in plane coordinates (p, q).
    wrist_from_plane_R : (3, 3) float
        Columns: the plane's dorsal axis, distal axis and normal (``normal · z > 0``) in {w}.
    wrist_from_plane_t : (3,) float, mm
    mcp_wrist_mm : (3,) float
        The MCP joint centre in {w}.
    abduction_deg, tilt_deg : float
        As :class:`FingerPlacement` (radial positive, for either hand).
    girth : float
        Thickness relative to the index finger (skin radii scale with it).
    """

    digit: int
    geometry: FingerGeometry
    wrist_from_plane_R: np.ndarray
    wrist_from_plane_t: np.ndarray
    mcp_wrist_mm: np.ndarray
    abduction_deg: float
    tilt_deg: float
    girth: float

    @property
    def normal(self) -> np.ndarray:
        """(3,) unit normal of the flexion plane in {w}, oriented with {w}'s z."""
        return self.wrist_from_plane_R[:, 2]

    @property
    def rotation_x_deg(self) -> float:
        """The plane's rotation about {w}'s x, deg, ``atan2(−n_y, n_z)`` (right-hand rule
        about +x; for a left hand the opposite sign of ``abduction_deg``)."""
        n = self.normal
        return float(np.degrees(np.arctan2(-n[1], n[2]))) + 0.0

    @property
    def rotation_y_deg(self) -> float:
        """The plane's rotation about {w}'s y, deg, ``asin(n_x)``."""
        return float(np.degrees(np.arcsin(np.clip(self.normal[0], -1.0, 1.0)))) + 0.0

    def to_wrist(self, points_plane) -> np.ndarray:
        """Plane points ``(T, K, 2)`` into {w}, ``(T, K, 3)``."""
        p = check_shape("points_plane", points_plane, (None, None, 2))
        xyz = np.concatenate([p, np.zeros((*p.shape[:2], 1))], axis=2)
        return np.einsum("ij,tkj->tki", self.wrist_from_plane_R, xyz) + self.wrist_from_plane_t


def plane_rotation(abduction_deg: float, tilt_deg: float, z_sign: float) -> np.ndarray:
    """``wrist_from_plane_R`` (3, 3) of a digit: columns dorsal axis, distal axis, normal.

    The right hand's normal is ``Rx(a) Ry(t) z``; a left hand (``z_sign = −1``) mirrors z.
    The in-plane axes are {w}'s y and x projected on the plane (Gram-Schmidt, y first), as
    :func:`estimate.planes.plane_from_normal` defines them.
    """
    if abduction_deg == 0.0 and tilt_deg == 0.0:
        return np.eye(3)
    a, t = np.radians(abduction_deg), np.radians(tilt_deg)
    n = np.array([np.sin(t), -np.sin(a) * np.cos(t), np.cos(a) * np.cos(t)])
    if z_sign < 0:  # the mirror image in z, its normal turned back towards +z
        n = np.array([-n[0], -n[1], n[2]])
    plane = plane_from_normal(n)
    return np.column_stack([plane.x_axis, plane.y_axis, plane.normal])


def _digit_angles(angles_deg, digits) -> dict[int, np.ndarray]:
    """Per-digit angles from one ``(T, 3)`` array (every digit follows it) or a dict."""
    if isinstance(angles_deg, dict):
        missing = [d for d in digits if d not in angles_deg]
        if missing:
            raise ValueError(f"angles_deg: no joint angles for digit(s) {missing}")
        out = {d: check_shape(f"angles_deg[{d}]", angles_deg[d], (None, 3)) for d in digits}
        if len({a.shape[0] for a in out.values()}) > 1:
            raise ValueError("angles_deg: every digit needs the same number of frames")
        return out
    a = check_shape("angles_deg", angles_deg, (None, 3))
    return dict.fromkeys(digits, a)


@dataclass(frozen=True, kw_only=True)
class HandBody:
    """Everything a renderer needs about a hand beyond the index finger's kinematics.

    Every digit flexes in its own plane (:class:`DigitFrame`), abducted and tilted as its
    :class:`FingerPlacement` says, with its own joint angles (``angles_deg`` may be a dict
    digit → ``(T, 3)``; one ``(T, 3)`` array moves every digit alike).

    Attributes
    ----------
    model : HandModel
        The index finger and the three hand markers.
    digits : tuple of int
        ``(2,)`` for the paper's hand, ``(2, 3, 4, 5)`` for the four-finger hand.
    fingers : tuple of FingerPlacement
        Per digit, in ``digits`` order (given ones completed by :func:`placements`).
    finger_marker_diameter_mm, wrist_marker_diameter_mm : float
        Marker sphere diameters; RWRA and RWRB are wrist markers, all others finger markers.
    skin_radius_mm : (3,) float
        Radius of the skin capsule of the distal, middle and proximal phalanx of the index
        finger (other digits are scaled with :func:`girth_ratio`; every radius is at most
        :meth:`skin_radius_limit_mm`, and is cut where a marker would reach into the skin,
        :meth:`skin_capsules`).
    palm_thickness_mm : float
        Dorsal-palmar thickness of the palm box.
    """

    model: HandModel = field(default_factory=HandModel)
    digits: tuple[int, ...] = (2,)
    fingers: tuple[FingerPlacement, ...] = ()
    finger_marker_diameter_mm: float = FINGER_MARKER_DIAMETER_MM
    wrist_marker_diameter_mm: float = WRIST_MARKER_DIAMETER_MM
    skin_radius_mm: tuple[float, float, float] = (7.0, 8.0, 9.0)
    palm_thickness_mm: float = 24.0

    def __post_init__(self) -> None:
        digits = tuple(int(d) for d in self.digits)
        if digits not in ((2,), (2, 3, 4, 5)):
            raise ValueError(f"digits: expected [2] or [2, 3, 4, 5], got {list(self.digits)}")
        object.__setattr__(self, "digits", digits)
        object.__setattr__(
            self, "fingers", placements(digits, tuple(self.fingers), self.model.finger)
        )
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

    @property
    def hand_scale(self) -> float:
        """Palm scale relative to the default hand (from the wrist width)."""
        return self.model.wrist_width_mm / 55.0

    def placement(self, digit: int) -> FingerPlacement:
        for p in self.fingers:
            if p.digit == digit:
                return p
        raise ValueError(f"digit: {digit} is not one of the hand's digits {list(self.digits)}")

    def digit_frame(self, digit: int) -> DigitFrame:
        """The flexion plane and planar geometry of one digit (2 is the model's finger)."""
        p = self.placement(digit)
        s = self.z_sign
        if digit == 2:
            geom, girth = self.model.finger, 1.0
            z = self.model.finger_z_mm
        else:
            girth = girth_ratio(digit)
            if digit == 3:
                mcp_y, z = self.model.mcp3_wrist_mm
            else:
                mcp_y, z = (v * self.hand_scale for v in OTHER_DIGITS[digit])
            geom = FingerGeometry(L_mm=p.L_mm, d_mm=p.d_mm, mcp_xy_mm=(-p.d_mm[2], mcp_y))
        R = plane_rotation(p.abduction_deg, p.tilt_deg, s)
        mcp = np.array([geom.mcp_xy_mm[0], geom.mcp_xy_mm[1], s * z])
        t = mcp - R @ np.array([geom.mcp_xy_mm[0], geom.mcp_xy_mm[1], 0.0])
        return DigitFrame(
            digit=digit,
            geometry=geom,
            wrist_from_plane_R=R,
            wrist_from_plane_t=t,
            mcp_wrist_mm=mcp,
            abduction_deg=p.abduction_deg,
            tilt_deg=p.tilt_deg,
            girth=girth,
        )

    def digit_geometry(self, digit: int) -> tuple[FingerGeometry, float, float]:
        """``(geometry, MCP centre z (radial-positive), girth)`` of one digit."""
        f = self.digit_frame(digit)
        return f.geometry, float(self.z_sign * f.mcp_wrist_mm[2]), f.girth

    def digit_poses(self, angles_deg) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Per digit, ``(centres (T, 4, 3), markers (T, 4, 3))`` in {w}, rows TIP, DIP, PIP, MCP.

        ``angles_deg``: ``(T, 3)`` for every digit, or a dict digit → ``(T, 3)``. Digit 3's
        MCP marker is the hand's knuckle marker MCP3, fixed on the metacarpal head |d_3|
        dorsal of the MCP centre (it defines {w}, so it does not ride on the joint).
        """
        angles = _digit_angles(angles_deg, self.digits)
        out = {}
        for digit in self.digits:
            frame = self.digit_frame(digit)
            pose = planar_finger(frame.geometry, angles[digit])
            centres, markers = frame.to_wrist(pose.centres), frame.to_wrist(pose.markers)
            if digit == 3:
                y3, z3 = self.model.mcp3_wrist_mm
                markers[:, 3] = [0.0, y3, self.z_sign * z3]
            out[digit] = (centres, markers)
        return out

    def markers_wrist(self, angles_deg) -> dict[str, np.ndarray]:
        """All marker centres in {w}, name -> ``(T, 3)`` mm, in :attr:`marker_names` order."""
        angles = _digit_angles(angles_deg, self.digits)
        out = self.model.markers_wrist(angles[2])
        poses = self.digit_poses(angles)
        for digit in self.digits:
            _, markers = poses[digit]
            for k, name in enumerate(digit_marker_names(digit)):
                out[name] = markers[:, k]
        return {name: out[name] for name in self.marker_names}

    def skin_radius_limit_mm(self, digit: int) -> float:
        """Largest skin radius of ``digit``: half the distance between its MCP joint centre and
        its nearest neighbour's (inf for a hand of one digit), so that neighbouring fingers
        touch but do not pass into each other."""
        mine = self.digit_frame(digit).mcp_wrist_mm
        gaps = [
            float(np.linalg.norm(self.digit_frame(d).mcp_wrist_mm[1:] - mine[1:]))
            for d in self.digits
            if d != digit
        ]
        return min(gaps) / 2 if gaps else float("inf")

    def skin_capsules(self, angles_deg) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """The phalanges as capsules in {w}: a list of ``(start (T, 3), end (T, 3), radius)``.

        Each capsule lies along its bone, shifted palmar (within the digit's flexion plane)
        so that its dorsal surface passes under the markers (a marker sits on the skin,
        ``|d_i|`` from the joint centre). The distal capsule stops short of the fingertip so
        the tip marker sits on its end.

        Skin never takes in part of a marker: each capsule's radius is at most, over every
        frame, each marker's distance from the capsule's axis less that marker's radius. In
        flexion a joint's marker, on the bisector of the bones, dips towards both bones' skin,
        and a curled fingertip nears the middle phalanx; a capsule that reached into a marker
        would hide a cap of the sphere in every view and move the centre of its image.
        """
        out = []
        r_m = self.finger_marker_diameter_mm / 2
        for digit, (centres, _) in self.digit_poses(angles_deg).items():
            frame = self.digit_frame(digit)
            geom = frame.geometry
            cap = self.skin_radius_limit_mm(digit)
            radii = [min(frame.girth * r, cap) for r in self.skin_radius_mm]
            n = frame.normal
            # bone k joins centre k+1 (proximal) to centre k (distal): distal, middle, proximal.
            for k in range(3):
                distal, proximal = centres[:, k], centres[:, k + 1]
                v = distal - proximal
                length = np.linalg.norm(v, axis=1, keepdims=True)
                u = v / length
                dorsal = np.cross(u, n)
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
        return self._clear_of_markers(out, angles_deg)

    def _clear_of_markers(self, capsules, angles_deg):
        """``capsules`` with each radius cut to the clearance of every marker (see
        :meth:`skin_capsules`)."""
        marks = self.markers_wrist(angles_deg)
        names = self.marker_names
        P = np.stack([marks[n] for n in names], axis=1)  # (T, M, 3)
        radii = np.array([self.marker_radius_mm(n) for n in names])
        out = []
        for k, (start, end, r) in enumerate(capsules):
            clearance = point_segment_distance(P, start[:, None], end[:, None]) - radii
            room = float(clearance.min())
            if room < _MIN_SKIN_RADIUS_MM:
                j = int(np.unravel_index(np.argmin(clearance), clearance.shape)[1])
                raise ValueError(
                    f"skin capsule {k}: marker {names[j]} comes within {room + radii[j]:.2f} mm "
                    f"of the bone's axis, which leaves no room for skin under it; lower "
                    f"[hand] skin_radius_mm or the marker diameters"
                )
            out.append((start, end, min(r, room)))
        return out

    def palm_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The palm as a box in {w}: ``(centre (3,), half extents (3,))`` mm.

        It spans the wrist line to just short of the MCP joints, under the hand markers.
        """
        s = self.z_sign
        frames = [self.digit_frame(d) for d in self.digits]
        mcp_y = min(f.mcp_wrist_mm[1] for f in frames)
        zs = [f.mcp_wrist_mm[2] for f in frames] + [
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

    def digit_truth(self) -> dict[str, dict]:
        """Per digit (keys "2".."5"), the truth of its geometry as plain JSON values:
        ``d_mm``, ``L_mm``, ``mcp_xy_mm`` (plane coordinates), ``plane_z_mm`` (the MCP
        centre's radial-positive z), ``mcp_wrist_mm``, ``markers`` (TIP, DIP, PIP, MCP
        names), ``mcp_marker_on_bisector`` (False for digit 3, whose MCP marker is the
        hand's MCP3, fixed on the metacarpal head), ``abduction_deg`` and ``tilt_deg``
        (radial positive), ``plane_normal_wrist``, ``plane_axes_wrist`` (dorsal ``x`` and
        distal ``y``), ``plane_rotation_x_deg`` and ``plane_rotation_y_deg`` ({w} right-hand
        rule, as ``estimate.planes`` reports them).
        """
        out = {}
        for d in self.digits:
            f = self.digit_frame(d)
            R = f.wrist_from_plane_R
            names = list(digit_marker_names(d)) + (["MCP3"] if d == 3 else [])
            out[str(d)] = {
                "d_mm": list(f.geometry.d_mm),
                "L_mm": list(f.geometry.L_mm),
                "mcp_xy_mm": list(f.geometry.mcp_xy_mm),
                "plane_z_mm": float(self.z_sign * f.mcp_wrist_mm[2]),
                "mcp_wrist_mm": f.mcp_wrist_mm.tolist(),
                "markers": names,
                "mcp_marker_on_bisector": d != 3,
                "abduction_deg": f.abduction_deg,
                "tilt_deg": f.tilt_deg,
                "plane_normal_wrist": R[:, 2].tolist(),
                "plane_axes_wrist": {"x": R[:, 0].tolist(), "y": R[:, 1].tolist()},
                "plane_rotation_x_deg": f.rotation_x_deg,
                "plane_rotation_y_deg": f.rotation_y_deg,
            }
        return out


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
