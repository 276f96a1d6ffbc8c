"""Internal link lengths |L_i(t)| as functions of the marker offsets |d_i|.

Two models of where the joint centre C_i lies relative to its marker M_i (docs/method.md):

``paper``
    The paper's model: ``d_i = |d_i| u_i`` with u_i the dorsal bisector of the *marker* links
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

from estimate.directions import AXIS_PROXIMAL, bisector_direction, marker_links, unit
from jcor.shapes import check_shape

# The consistent model's per-frame equations are solved to this residual (mm): far below any
# measurement, and tight enough that finite differences of the cost see no solver noise.
NEWTON_TOL_MM = 1e-12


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


# The kernels below work on "structure of arrays": points as (K, 2, T) with frames last, so
# that every operation is one ufunc over contiguous frames (about 10× faster than (T, K, 2)
# with einsum for the small fixed dimensions here).


def _hypot(v: np.ndarray) -> np.ndarray:
    """Norm over axis 1 of (K, 2, ...) → (K, ...)."""
    return np.sqrt(v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1])


def _perp(v: np.ndarray) -> np.ndarray:
    """Rotate (K, 2, ...) vectors by +90° (proximal-pointing → dorsal)."""
    return np.stack([-v[:, 1], v[:, 0]], axis=1)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product over axis 1 of (K, 2, ...) arrays."""
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]


def _lengths_from_centres(C: np.ndarray, dC: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|L_i| (3, T) and ∂|L_i|/∂d_k (3, 3, T) from centres C (4, 2, T) and dC (4, 2, 3, T)."""
    links = C[1:] - C[:-1]
    lengths = _hypot(links)
    L_hat = links / lengths[:, None]
    dlink = dC[1:] - dC[:-1]  # (3, 2, 3, T)
    jac = L_hat[:, 0, None] * dlink[:, 0] + L_hat[:, 1, None] * dlink[:, 1]
    return lengths, jac


def _tridiagonal_solve3(diag, lower, upper, rhs):
    """Solve a 3×3 tridiagonal system per frame (Thomas, no pivoting: S is near identity).

    diag (3, T), lower (2, T) = S[1,0], S[2,1], upper (2, T) = S[0,1], S[1,2], rhs (3, ..., T).
    """
    c0 = upper[0] / diag[0]
    q0 = rhs[0] / diag[0]
    den1 = diag[1] - lower[0] * c0
    c1 = upper[1] / den1
    q1 = (rhs[1] - lower[0] * q0) / den1
    den2 = diag[2] - lower[1] * c1
    y2 = (rhs[2] - lower[1] * q1) / den2
    y1 = q1 - c1 * y2
    y0 = q0 - c0 * y1
    return np.stack([y0, y1, y2])


class _ConsistentLinearisation:
    """u_i(C) and the structure of ∂G/∂C for the consistent model at centres C (4, 2, T).

    In 2D ``∂(v/|v|)/∂v = p pᵀ/|v|`` with p ⟂ v̂, and ``∂u_i/∂w_i = −ŵ_i u_iᵀ/|w_i|``, so every
    2×2 block ``∂u_i/∂C_j`` is an outer product ``ŵ_i ⊗ g_ij``, non-zero only for |i − j| ≤ 1.
    The 6×6 Jacobian of ``G_i = C_i + |d_i| u_i − M_i`` is therefore ``I + A Bᵀ`` with A, B of
    rank 3, and Woodbury's identity turns each 6×6 solve into a 3×3 tridiagonal one.
    """

    def __init__(self, C: np.ndarray, reference: McpReference) -> None:
        seg = C[1:] - C[:-1]  # s_1..s_3, proximal-pointing
        n = _hypot(seg)
        s_hat = seg / n[:, None]
        p = _perp(s_hat)
        if reference is McpReference.AXIS:
            b3 = np.broadcast_to(AXIS_PROXIMAL[:, None], C[3].shape)
        else:
            r = np.sqrt(C[3, 0] ** 2 + C[3, 1] ** 2)
            b3 = -C[3] / r
        b = np.concatenate([s_hat[1:], b3[None]], axis=0)
        w = s_hat + b
        m = _hypot(w)
        self.w_hat = w / m[:, None]
        self.u = _perp(self.w_hat)
        # Joint i (0-based): a = ŝ_i moves with C_i (+) and C_{i−1} (−), b = ŝ_{i+1} with
        # C_{i+1} (+) and C_i (−). g_diag[i] = g_ii, g_low[i−1] = g_{i,i−1}, g_up[i] = g_{i,i+1}.
        ha = (_dot(self.u, p) / n)[:, None] * p  # (3, 2, T)
        hb = (_dot(self.u[:2], p[1:]) / n[1:])[:, None] * p[1:]  # (2, 2, T)
        diag = -ha
        diag[:2] += hb
        if reference is McpReference.MID:
            pr = _perp(b3[None])[0]
            diag[2] += ((self.u[2, 0] * pr[0] + self.u[2, 1] * pr[1]) / r) * pr
        self.g_diag = diag / m[:, None]
        self.g_low = ha[1:] / m[1:, None]
        self.g_up = -hb / m[:2, None]

    def solve(self, d: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """Solve ``(∂G/∂C) x = rhs`` for rhs (3, 2, ..., T)."""
        dw = d[:, None, None] * self.w_hat  # (3, 2, T): block k of column k of A
        S_diag = 1.0 + _dot(self.g_diag, dw)
        S_low = _dot(self.g_low, dw[:2])  # S[i, i−1] = g_{i,i−1} · dw_{i−1}
        S_up = _dot(self.g_up, dw[1:])  # S[i, i+1] = g_{i,i+1} · dw_{i+1}
        extra = rhs.ndim - 3
        gd, gl, gu = (
            g.reshape(g.shape[:2] + (1,) * extra + g.shape[2:])
            for g in (self.g_diag, self.g_low, self.g_up)
        )
        q = _dot(gd, rhs)
        q[1:] += _dot(gl, rhs[:2])
        q[:2] += _dot(gu, rhs[1:])
        y = _tridiagonal_solve3(S_diag, S_low, S_up, q)  # (3, ..., T)
        dw_b = dw.reshape(dw.shape[:2] + (1,) * extra + dw.shape[2:])
        return rhs - dw_b * y[:, None]


def _consistent_centres(M, d, reference, start):
    """Newton solve of ``C_i + |d_i| u_i(C) = M_i`` (arrays (4, 2, T)).

    Returns centres (4, 2, T), dC/dd (4, 2, 3, T), iterations and the largest residual. The
    converged linearisation gives the implicit derivative ``dC/dd = −(∂G/∂C)⁻¹ ∂G/∂d`` with
    ``∂G_i/∂|d_i| = u_i``. At least one Newton step is taken even from a start that already
    meets the tolerance: from there it lands at rounding level, so the cost is a smooth
    function of d (finite differences of it agree with the analytic gradient).
    """
    C = start.copy()
    iterations = 0
    while True:
        lin = _ConsistentLinearisation(C, reference)
        G = C[1:] + d[:, None, None] * lin.u - M[1:]
        resid = float(np.abs(G).max())
        done = resid < NEWTON_TOL_MM and iterations >= 1
        if done or iterations == 40 or not np.isfinite(resid):
            break
        C[1:] -= lin.solve(d, G)
        iterations += 1
    T = M.shape[-1]
    dG_dd = np.zeros((3, 2, 3, T))
    for k in range(3):
        dG_dd[k, :, k] = lin.u[k]
    dC = np.zeros((4, 2, 3, T))
    dC[1:] = -lin.solve(d, dG_dd)
    return C, dC, iterations, resid


class LinkFunction:
    """``d ↦ LinkEvaluation`` for one trial's markers, with the d-independent work done once.

    The ``paper`` directions are computed once. The ``consistent`` model's Newton solve starts
    from the previous call's centres moved by their derivative, ``C + dC/dd · Δd``: the
    optimiser moves d in small steps, so this first-order guess is already close. It falls
    back to the ``paper`` centres when that start fails to converge.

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
        self._M = np.ascontiguousarray(self.markers.transpose(1, 2, 0))  # (4, 2, T)
        self._paper_u = np.ascontiguousarray(
            paper_directions(self.markers, self.mcp_reference).transpose(1, 2, 0)
        )
        T = self.markers.shape[0]
        self._paper_dC = np.zeros((4, 2, 3, T))
        for k in range(3):
            self._paper_dC[k + 1, :, k] = -self._paper_u[k]
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # d, C, dC/dd

    def _paper_centres(self, d: np.ndarray) -> np.ndarray:
        C = self._M.copy()
        C[1:] -= d[:, None, None] * self._paper_u
        return C

    def _evaluate(self, dv: np.ndarray):
        """Centres (4, 2, T), lengths (3, T), Jacobian (3, 3, T), iterations, residual."""
        its, resid = 0, 0.0
        if self.model is LinkModel.PAPER:
            C, dC = self._paper_centres(dv), self._paper_dC
        else:
            if self._last is not None:
                d0, C0, dC0 = self._last
                start = C0 + np.einsum("xykt,k->xyt", dC0, dv - d0)
            else:
                start = self._paper_centres(dv)
            C, dC, its, resid = _consistent_centres(self._M, dv, self.mcp_reference, start)
            if not resid < NEWTON_TOL_MM and self._last is not None:
                self._last = None
                return self._evaluate(dv)
            self._last = (dv.copy(), C, dC)
        lengths, jac = _lengths_from_centres(C, dC)
        return C, lengths, jac, its, resid

    def lengths_frames_last(self, d) -> tuple[np.ndarray, np.ndarray]:
        """|L_i(t)| ``(3, T)`` and ∂|L_i(t)|/∂|d_k| ``(3, 3, T)``, frames last.

        The optimiser's inner loop: the same numbers as :meth:`__call__` without building
        the (T, ...) views.
        """
        _, lengths, jac, _, _ = self._evaluate(check_shape("d", d, (3,)))
        return lengths, jac

    def __call__(self, d) -> LinkEvaluation:
        """Evaluate at ``d`` (3,) mm."""
        C, lengths, jac, its, resid = self._evaluate(check_shape("d", d, (3,)))
        return LinkEvaluation(
            lengths=lengths.T,
            jacobian=jac.transpose(2, 0, 1),
            centres=C.transpose(2, 0, 1),
            newton_iterations=its,
            max_constraint_mm=resid,
        )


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
