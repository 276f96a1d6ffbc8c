"""Planar finger kinematics with known joint centres: the truth behind the method.

The index finger moves in the x-y plane of the wrist frame {w} (x dorsal, y distal; see
``estimate.wrist_frame``). Its joint centres are C0 (fingertip), C1 (DIP), C2 (PIP) and
C3 (MCP); the bones between them have constant lengths ``|L_i| = |C_i − C_{i−1}|``. The
metacarpal, proximal of MCP, lies along +y of {w}.

Each marker M_i sits at a constant distance ``|d_i|`` from its joint centre, on the dorsal
bisector of the two *bones* that meet there (docs/method.md, "The paper model's bias"); the
fingertip marker is the tip itself (``|d_0| = 0``). Flexion angles are positive for flexion
(the distal bone turns palmar, towards −x) and negative for hyperextension.

Shapes: ``(T, 3)`` angles in degrees, columns DIP, PIP, MCP; ``(T, 4, 2)`` points in mm,
rows TIP, DIP, PIP, MCP.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jcor.shapes import check_shape

# The paper's Table 1: mean |d_i| of the five trials (4.85, not the misprinted 4.48) and |L_i|.
TABLE1_D_MM = (4.85, 8.58, 12.23)
TABLE1_L_MM = (14.33, 27.11, 37.69)


@dataclass(frozen=True, kw_only=True)
class FingerGeometry:
    """Constant dimensions of one finger, in mm.

    Attributes
    ----------
    L_mm : (3,) float
        Bone lengths |L_1| (DIP→TIP), |L_2| (PIP→DIP), |L_3| (MCP→PIP).
    d_mm : (3,) float
        Marker offsets |d_1| (DIP), |d_2| (PIP), |d_3| (MCP), each ≥ 0.
    mcp_xy_mm : (2,) float
        The MCP joint centre in the x-y plane of {w}.
    """

    L_mm: tuple[float, float, float] = TABLE1_L_MM
    d_mm: tuple[float, float, float] = TABLE1_D_MM
    mcp_xy_mm: tuple[float, float] = (-TABLE1_D_MM[2], 75.0)

    def __post_init__(self) -> None:
        L = check_shape("L_mm", self.L_mm, (3,))
        d = check_shape("d_mm", self.d_mm, (3,))
        check_shape("mcp_xy_mm", self.mcp_xy_mm, (2,))
        if not (np.all(L > 0) and np.all(np.isfinite(L))):
            raise ValueError(f"L_mm: bone lengths must be finite and > 0, got {self.L_mm}")
        if not (np.all(d >= 0) and np.all(np.isfinite(d))):
            raise ValueError(f"d_mm: marker offsets must be finite and ≥ 0, got {self.d_mm}")
        object.__setattr__(self, "L_mm", tuple(float(v) for v in L))
        object.__setattr__(self, "d_mm", tuple(float(v) for v in d))
        object.__setattr__(self, "mcp_xy_mm", tuple(float(v) for v in self.mcp_xy_mm))


@dataclass(frozen=True)
class FingerPose:
    """Joint centres and markers over time.

    Attributes
    ----------
    centres : (T, 4, 2) float
        C0 (TIP), C1 (DIP), C2 (PIP), C3 (MCP) in the x-y plane of {w}, mm.
    markers : (T, 4, 2) float
        M0 (TIP2), M1 (DIP2), M2 (PIP2), M3 (MCP2), mm.
    """

    centres: np.ndarray
    markers: np.ndarray


def bone_direction(angle_rad: np.ndarray) -> np.ndarray:
    """Distal-pointing unit vector of a bone at cumulative flexion ``angle_rad`` ``(*,)``.

    Zero is straight along +y; flexion turns the bone towards −x (palmar).
    """
    return np.stack([-np.sin(angle_rad), np.cos(angle_rad)], axis=-1)


def dorsal_normal(v: np.ndarray) -> np.ndarray:
    """The unit normal on the dorsal side of a *distal*-pointing direction ``(*, 2)``.

    A bone along +y has its dorsal side at +x.
    """
    n = np.stack([v[..., 1], -v[..., 0]], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def planar_finger(geometry: FingerGeometry, angles_deg) -> FingerPose:
    """Forward kinematics of the finger in the x-y plane of {w}.

    Parameters
    ----------
    geometry : FingerGeometry
    angles_deg : (T, 3) float
        Flexion of DIP, PIP and MCP in degrees (negative: hyperextension).

    Returns
    -------
    FingerPose
    """
    ang = np.deg2rad(check_shape("angles_deg", angles_deg, (None, 3)))
    T = ang.shape[0]
    dip, pip, mcp = ang[:, 0], ang[:, 1], ang[:, 2]
    # Cumulative orientations of metacarpal (0), proximal, middle and distal phalanges.
    phi = np.stack([np.zeros(T), mcp, mcp + pip, mcp + pip + dip], axis=1)
    bones = bone_direction(phi)  # (T, 4, 2) distal-pointing
    L1, L2, L3 = geometry.L_mm
    c3 = np.broadcast_to(np.asarray(geometry.mcp_xy_mm), (T, 2))
    c2 = c3 + L3 * bones[:, 1]
    c1 = c2 + L2 * bones[:, 2]
    c0 = c1 + L1 * bones[:, 3]
    centres = np.stack([c0, c1, c2, c3], axis=1)
    markers = centres.copy()
    # Joint i (1 = DIP, 2 = PIP, 3 = MCP) joins bone (4 - i) distally and (3 - i) proximally.
    for i in (1, 2, 3):
        distal, proximal = bones[:, 4 - i], bones[:, 3 - i]
        markers[:, i] += geometry.d_mm[i - 1] * dorsal_normal(distal + proximal)
    return FingerPose(centres=centres, markers=markers)
