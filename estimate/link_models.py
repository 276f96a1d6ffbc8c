"""Internal link lengths |L_i(t)| as functions of the marker offsets |d_i|.

Two models of where the joint centre C_i lies relative to its marker M_i (MATH.md):

``paper``
    The seed's model: ``d_i = |d_i| u_i`` with u_i the dorsal bisector of the *marker* links
    l_i and l_{i+1} (eq 6), so ``C_i = M_i − |d_i| u_i(M)`` and
    ``L_i(t) = l_i + d_{i−1} − d_i`` (eq 13). u_i does not depend on |d|.
``consistent``
    u_i bisects the *internal* links L_i and L_{i+1}, the joint-centre polyline itself, which
    is where a marker on the dorsal bisector of the bones sits. The centres then solve, per
    frame, ``C_i + |d_i| u_i(C) = M_i`` (i = 1..3, C_0 = M_0); jcor solves this 6×6 system by
    Newton's method from the ``paper`` centres, and differentiates it implicitly.

At the MCP joint the link proximal of MCP2 has no marker; ``mcp_reference`` chooses its
direction: ``axis`` (−y of {w}, the metacarpal's long axis) or ``mid`` (towards MID, the origin
of {w}, from MCP2 in ``paper`` and from C_3 in ``consistent``).

Shapes: markers ``(T, 4, 2)``; d ``(3,)``; lengths ``(T, 3)``; jacobian ``(T, 3, 3)`` with
``[t, i, k] = ∂|L_{i+1}(t)| / ∂|d_{k+1}|``; centres ``(T, 4, 2)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from estimate.directions import AXIS_PROXIMAL, PERP, bisector_direction, marker_links, unit
from jcor.shapes import check_shape


class LinkModel(StrEnum):
    """Which model places the joint centres (see the module docstring)."""

    PAPER = "paper"
    CONSISTENT = "consistent"


class McpReference(StrEnum):
    """Direction of the link proximal of MCP: the hand's long axis, or the line to MID."""

    AXIS = "axis"
    MID = "mid"


@dataclass(frozen=True)
class LinkEvaluation:
    """Link lengths for one value of d, with their derivative.

    Attributes
    ----------
    lengths : (T, 3) float
        |L_1(t)|, |L_2(t)|, |L_3(t)| in mm.
    jacobian : (T, 3, 3) float
        ∂|L_i(t)|/∂|d_k|.
    centres : (T, 4, 2) float
        C_0 (= TIP2) .. C_3 in the x-y plane of {w}, mm.
    newton_iterations : int
        Inner iterations (0 for ``paper``).
    max_constraint_mm : float
        Largest residual of the consistent model's per-frame equations (0 for ``paper``).
    """

    lengths: np.ndarray
    jacobian: np.ndarray
    centres: np.ndarray
    newton_iterations: int = 0
    max_constraint_mm: float = 0.0


def _proximal_reference(point: np.ndarray, reference: McpReference) -> np.ndarray:
    """Unit direction of the link proximal of MCP, from ``point`` (T, 2)."""
    if McpReference(reference) is McpReference.AXIS:
        return np.broadcast_to(AXIS_PROXIMAL, point.shape).copy()
    return unit(-point)[0]


def paper_directions(markers, reference: McpReference | str) -> np.ndarray:
    """u_1..u_3 of the ``paper`` model from markers ``(T, 4, 2)`` → ``(T, 3, 2)``."""
    markers = check_shape("markers", markers, (None, 4, 2))
    links = unit(marker_links(markers))[0]
    b3 = _proximal_reference(markers[:, 3], reference)
    nxt = np.concatenate([links[:, 1:], b3[:, None]], axis=1)
    return bisector_direction(links, nxt)


def _lengths_from_centres(centres: np.ndarray, dC_dd: np.ndarray) -> tuple[np.ndarray, ...]:
    """|L_i| and ∂|L_i|/∂d from centres (T, 4, 2) and their derivative (T, 4, 2, 3)."""
    links = centres[:, 1:] - centres[:, :-1]
    L_hat, lengths = unit(links)
    dlink = dC_dd[:, 1:] - dC_dd[:, :-1]  # (T, 3, 2, 3)
    jac = np.einsum("tia,tiak->tik", L_hat, dlink)
    return lengths, jac


def _unit_jacobian(v_hat: np.ndarray, norm: np.ndarray) -> np.ndarray:
    """∂(v/|v|)/∂v = (I − v̂ v̂ᵀ)/|v| for (T, 2) → (T, 2, 2)."""
    eye = np.eye(2)[None]
    return (eye - v_hat[:, :, None] * v_hat[:, None, :]) / norm[:, None, None]


def _consistent_directions(
    centres: np.ndarray, reference: McpReference
) -> tuple[np.ndarray, np.ndarray]:
    """u_i bisecting the internal links, and ∂u_i/∂C_j, j = 1..3.

    Returns ``U (T, 3, 2)`` and ``dU (T, 3, 2, 3, 2)`` indexed ``[t, i, :, j, :]``.
    """
    T = centres.shape[0]
    seg_hat, seg_len = unit(centres[:, 1:] - centres[:, :-1])  # s_1..s_3, proximal-pointing
    N = [_unit_jacobian(seg_hat[:, k], seg_len[:, k]) for k in range(3)]
    b3 = _proximal_reference(centres[:, 3], reference)
    if reference is McpReference.AXIS:
        db3 = np.zeros((T, 2, 2))
    else:
        db3 = -_unit_jacobian(b3, np.linalg.norm(centres[:, 3], axis=1))
    U = np.empty((T, 3, 2))
    dU = np.zeros((T, 3, 2, 3, 2))
    for i in range(3):  # joint i+1; C index j+1 -> column j
        a = seg_hat[:, i]
        b = seg_hat[:, i + 1] if i < 2 else b3
        w_hat, w_norm = unit(a + b)
        U[:, i] = w_hat @ PERP.T
        Nw = PERP[None] @ _unit_jacobian(w_hat, w_norm)
        # a = unit(C_{i+1} − C_i): +N on C_{i+1} (col i), −N on C_i (col i−1, if not the tip).
        da = {i: N[i]}
        if i >= 1:
            da[i - 1] = -N[i]
        db = {i + 1: N[i + 1], i: -N[i + 1]} if i < 2 else {2: db3}
        for j in set(da) | set(db):
            dU[:, i, :, j, :] = Nw @ (da.get(j, 0.0) + db.get(j, 0.0))
    return U, dU


def _consistent_centres(
    markers: np.ndarray, d: np.ndarray, reference: McpReference, start: np.ndarray
) -> tuple[np.ndarray, np.ndarray, int, float]:
    """Newton solve of C_i + |d_i| u_i(C) = M_i; returns centres, dC/dd, iterations, residual.

    The converged Jacobian is reused for the implicit derivative
    ``dC/dd = −(∂G/∂C)⁻¹ ∂G/∂d`` with ``∂G_i/∂|d_i| = u_i``.
    """
    T = markers.shape[0]
    C = start.copy()
    eye6 = np.eye(6)[None]
    iterations = 0
    while True:
        U, dU = _consistent_directions(C, reference)
        G = C[:, 1:] + d[None, :, None] * U - markers[:, 1:]
        JG = eye6 + (d[None, :, None, None, None] * dU).reshape(T, 6, 6)
        resid = float(np.abs(G).max())
        if resid < 1e-10 or iterations == 40 or not np.isfinite(resid):
            break
        C[:, 1:] -= np.linalg.solve(JG, G.reshape(T, 6, 1)).reshape(T, 3, 2)
        iterations += 1
    dG_dd = np.zeros((T, 3, 2, 3))
    for k in range(3):
        dG_dd[:, k, :, k] = U[:, k]
    dC = -np.linalg.solve(JG, dG_dd.reshape(T, 6, 3)).reshape(T, 3, 2, 3)
    dC_dd = np.concatenate([np.zeros((T, 1, 2, 3)), dC], axis=1)
    return C, dC_dd, iterations, resid


class LinkFunction:
    """``d ↦ LinkEvaluation`` for one trial's markers, with the d-independent work done once.

    The ``paper`` directions are computed once; the ``consistent`` model's Newton solve starts
    from the previous call's centres (the optimiser moves d in small steps), and falls back to
    the ``paper`` centres when that start fails to converge.

    Parameters
    ----------
    markers : (T, 4, 2) float
        TIP2, DIP2, PIP2, MCP2 in the x-y plane of {w}, mm; all finite.
    model : LinkModel
    mcp_reference : McpReference
    """

    def __init__(self, markers, model=LinkModel.CONSISTENT, mcp_reference=McpReference.AXIS):
        self.markers = check_shape("markers", markers, (None, 4, 2))
        self.model = LinkModel(model)
        self.mcp_reference = McpReference(mcp_reference)
        self.paper_u = paper_directions(self.markers, self.mcp_reference)
        T = self.markers.shape[0]
        self._paper_dC = np.zeros((T, 4, 2, 3))
        for k in range(3):
            self._paper_dC[:, k + 1, :, k] = -self.paper_u[:, k]
        self._last_centres: np.ndarray | None = None

    def paper_centres(self, d: np.ndarray) -> np.ndarray:
        centres = self.markers.copy()
        centres[:, 1:] -= d[None, :, None] * self.paper_u
        return centres

    def __call__(self, d) -> LinkEvaluation:
        """Evaluate at ``d`` (3,) mm."""
        dv = check_shape("d", d, (3,))
        if self.model is LinkModel.PAPER:
            centres = self.paper_centres(dv)
            lengths, jac = _lengths_from_centres(centres, self._paper_dC)
            return LinkEvaluation(lengths, jac, centres)
        start = self._last_centres if self._last_centres is not None else self.paper_centres(dv)
        centres, dC_dd, its, resid = _consistent_centres(
            self.markers, dv, self.mcp_reference, start
        )
        if resid >= 1e-10 and self._last_centres is not None:
            self._last_centres = None
            return self(dv)
        self._last_centres = centres
        lengths, jac = _lengths_from_centres(centres, dC_dd)
        return LinkEvaluation(lengths, jac, centres, its, resid)


def evaluate_links(
    markers,
    d,
    model: LinkModel | str = LinkModel.CONSISTENT,
    mcp_reference: McpReference | str = McpReference.AXIS,
) -> LinkEvaluation:
    """Internal link lengths and their Jacobian for marker offsets ``d``.

    Parameters
    ----------
    markers : (T, 4, 2) float
        TIP2, DIP2, PIP2, MCP2 in the x-y plane of {w}, mm; all finite.
    d : (3,) float
        |d_1|, |d_2|, |d_3| in mm.
    model : LinkModel
    mcp_reference : McpReference

    Returns
    -------
    LinkEvaluation
    """
    return LinkFunction(markers, model, mcp_reference)(d)
