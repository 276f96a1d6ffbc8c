"""The direction u_i of d_i (eqs 6-12), in the x-y plane of the wrist frame.

``u_i`` points from the joint centre C_i out to the dorsal marker M_i. The paper defines it as
the bisector of the angle between ``l_i`` and ``−l_{i+1}`` (eq 6) and computes it with eq 12,
which inverts ``[l_i; −l_{i+1}]`` and so is singular when the finger is straight. For unit
vectors ``a = l̂_i`` and ``b = l̂_{i+1}`` the bisector of a and −b is proportional to
``a − b``, which is perpendicular to ``a + b``; :func:`bisector_direction` therefore returns
the dorsal unit normal of ``a + b``, which is defined for every posture short of a joint
folded back on itself (180°).

Shapes: ``(*, 2)`` vectors; ``(T, 3, 2)`` links l_1..l_3.
"""

from __future__ import annotations

import numpy as np

from jcor.shapes import check_shape

# Rotation by +90°: maps a proximal-pointing direction to its dorsal normal, (0, −1) → (1, 0).
PERP = np.array([[0.0, -1.0], [1.0, 0.0]])
AXIS_PROXIMAL = np.array([0.0, -1.0])  # −y of {w}: the metacarpal, pointing proximally


def unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(v / |v|, |v|)`` for ``(*, 2)`` vectors (the norm has shape ``(*,)``).

    Zero vectors give NaN directions.
    """
    n = np.linalg.norm(v, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n[..., None], n


def bisector_direction(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dorsal unit normal of ``a + b`` for proximal-pointing unit vectors ``(*, 2)``.

    ``a`` is the link distal of the joint and ``b`` the link proximal of it, both pointing
    proximally (as ``l_i = M_i − M_{i−1}`` does). Rows where ``a + b`` vanishes are NaN.
    """
    w = a + b
    w_hat, norm = unit(w)
    out = w_hat @ PERP.T
    out[norm < 1e-12] = np.nan
    return out


def signed_flexion(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Flexion angle Θ (rad) at a joint: positive for flexion, negative for hyperextension.

    ``a``, ``b`` are as in :func:`bisector_direction`. Θ is the signed angle from the
    proximal link ``b`` to the distal link ``a``, with the sign chosen so that a distal
    segment turned palmar (towards −x of {w}) gives Θ > 0.
    """
    cross = b[..., 0] * a[..., 1] - b[..., 1] * a[..., 0]
    dot = np.sum(a * b, axis=-1)
    return np.arctan2(cross, dot)


def marker_links(markers) -> np.ndarray:
    """Surface links ``l_i = M_i − M_{i−1}``, i = 1..3: ``(T, 4, 2)`` → ``(T, 3, 2)``."""
    m = check_shape("markers", markers, (None, 4, 2))
    return m[:, 1:] - m[:, :-1]


def eq12_direction(l_i, l_next, flexion_rad) -> np.ndarray:
    """The paper's eq 12: solve ``[l_i; −l_{i+1}] u = [|l_i|; |l_{i+1}|] cos γ_i``.

    γ_i = (π − Θ)/2 in flexion (eq 7) and (π + |Θ|)/2 in hyperextension (eq 8). Kept for
    reference and for the test that shows the closed form agrees with it; it is singular when
    ``l_i ∥ l_{i+1}`` (Θ = 0).

    Parameters
    ----------
    l_i, l_next : (N, 2) float
    flexion_rad : (N,) float
        Signed flexion Θ (positive: flexion).
    """
    li = check_shape("l_i", l_i, (None, 2))
    ln = check_shape("l_next", l_next, (None, 2))
    theta = check_shape("flexion_rad", flexion_rad, (None,))
    gamma = np.where(theta >= 0, (np.pi - theta) / 2, (np.pi + np.abs(theta)) / 2)
    A = np.stack([li, -ln], axis=1)  # (N, 2, 2)
    rhs = np.stack([np.linalg.norm(li, axis=1), np.linalg.norm(ln, axis=1)], axis=1)
    rhs = rhs * np.cos(gamma)[:, None]
    return np.linalg.solve(A, rhs[..., None])[..., 0]
