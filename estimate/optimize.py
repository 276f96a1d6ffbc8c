"""The eq 14 cost and its bounded minimisation with nlopt's SLSQP and an analytic gradient.

``J(d, L) = Σ_i Σ_t (|L_i| − |L_i(t; d)|)²`` over the six unknowns ``x = [|d_1..3|, |L_1..3|]``,
with ``|L_i(t; d)|`` from :mod:`estimate.link_models`. For fixed d the best ``|L_i|`` is the
mean over t of ``|L_i(t; d)|``; :func:`reduced_cost` is that 3-parameter problem, used as a
cross-check of the solver.

Bounds (the paper's, with documented defaults, :class:`Bounds`): ``|d_0| = 0`` by
construction; ``0 ≤ |d_i| ≤ thickness_i``; ``0 ≤ |L_i| ≤ finger length``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from estimate.link_models import (
    FixedMcpLinkFunction,
    LinkEvaluation,
    LinkFunction,
    LinkModel,
    McpReference,
)
from jcor.options import POSITIVE, at_least, check_ranges
from jcor.shapes import check_shape

# Zhang, Lee & Braido (2003), the paper's Table 2: mean |d| over 24 subjects (start point).
ZHANG_D_MM = (5.25, 8.87, 13.39)


@dataclass(frozen=True, kw_only=True)
class Bounds:
    """Upper bounds of the unknowns (lower bounds are 0).

    Attributes
    ----------
    thickness_mm : (3,) float
        Upper bound of |d_1|, |d_2|, |d_3|: the dorso-palmar thickness of DIP, PIP and MCP.
        Defaults 12, 16 and 22 mm, above the largest adult values (Zhang's Table 2 mean + 2 sd
        is 10.0, 12.4 and 15.7 mm).
    finger_length_mm : float
        Upper bound of every |L_i|; default 120 mm, above an adult index finger's length.
    """

    thickness_mm: tuple[float, float, float] = field(
        default=(12.0, 16.0, 22.0), metadata={"range": POSITIVE}
    )
    finger_length_mm: float = field(default=120.0, metadata={"range": POSITIVE})

    def __post_init__(self) -> None:
        t = check_shape("thickness_mm", self.thickness_mm, (3,))
        object.__setattr__(self, "thickness_mm", tuple(float(v) for v in t))
        check_ranges(self)

    @property
    def lower(self) -> np.ndarray:
        return np.zeros(6)

    @property
    def upper(self) -> np.ndarray:
        return np.array([*self.thickness_mm, *([self.finger_length_mm] * 3)])


@dataclass(frozen=True, kw_only=True)
class SolverOptions:
    """How :func:`fit_link_model` solves eq 14."""

    model: LinkModel = LinkModel.CONSISTENT
    mcp_reference: McpReference = McpReference.AXIS
    bounds: Bounds = field(default_factory=Bounds)
    start_d_mm: tuple[float, float, float] = ZHANG_D_MM
    xtol_abs_mm: float = field(default=1e-7, metadata={"range": POSITIVE})
    ftol_rel: float = field(default=1e-14, metadata={"range": POSITIVE})
    max_evaluations: int = field(default=1000, metadata={"range": at_least(1)})

    def __post_init__(self) -> None:
        object.__setattr__(self, "model", LinkModel(self.model))
        object.__setattr__(self, "mcp_reference", McpReference(self.mcp_reference))
        check_ranges(self)


@dataclass(frozen=True)
class FitResult:
    """The solution of eq 14 for one trial.

    Attributes
    ----------
    d_mm, L_mm : (3,) float
    cost : float
        J at the solution (eq 14, a sum over frames), mm².
    evaluations : int
        Cost-and-gradient evaluations by the solver.
    converged : bool
    message : str
    links : LinkEvaluation
        Link lengths and centres at the solution.
    at_upper_bound : (6,) bool
        Which of [d_1..3, L_1..3] ended on its upper bound.
    mcp_centre_mm : (2,) float or None
        :func:`fit_fixed_mcp`'s constant MCP centre in the plane (None otherwise); ``d_mm[2]``
        is then its distance from the MCP marker's mean position, and ``links.jacobian``'s
        third column the derivative along that distance.
    """

    d_mm: np.ndarray
    L_mm: np.ndarray
    cost: float
    evaluations: int
    converged: bool
    message: str
    links: LinkEvaluation
    at_upper_bound: np.ndarray
    mcp_centre_mm: np.ndarray | None = None


def link_cost(x, links: LinkFunction) -> tuple[float, np.ndarray]:
    """Eq 14 and its gradient.

    Parameters
    ----------
    x : (6,) float
        [|d_1|, |d_2|, |d_3|, |L_1|, |L_2|, |L_3|], mm.
    links : LinkFunction
        The trial's markers and model.

    Returns
    -------
    cost : float
    gradient : (6,) float
    """
    xv = check_shape("x", x, (6,))
    lengths, jac = links.lengths_frames_last(xv[:3])  # (3, T), (3, 3, T)
    r = xv[3:, None] - lengths
    grad = np.empty(6)
    grad[3:] = 2.0 * r.sum(axis=1)
    grad[:3] = -2.0 * (jac * r[:, None, :]).sum(axis=(0, 2))
    return float(np.sum(r * r)), grad


def reduced_cost(
    d, links: LinkFunction | FixedMcpLinkFunction
) -> tuple[float, np.ndarray, np.ndarray]:
    """Eq 14 minimised over |L| in closed form (|L_i| = mean_t |L_i(t)|), with its gradient.

    ``d`` holds the unknowns ``links`` takes: (3,) |d_1..3| for a :class:`LinkFunction`,
    (4,) ``[|d_1|, |d_2|, c_x, c_y]`` for a :class:`FixedMcpLinkFunction`. At the best |L|
    the residuals sum to 0, so the gradient needs no term for the means' own change.

    Returns ``(cost, gradient (K,), best L (3,))``.
    """
    lengths, jac = links.lengths_frames_last(d)  # (3, T), (3, K, T)
    L = lengths.mean(axis=1)
    r = lengths - L[:, None]
    grad = 2.0 * (jac * r[:, None, :]).sum(axis=(0, 2))
    return float(np.sum(r * r)), grad, L


def _minimise(cost_fn, x0, lo, hi, T: int, opts: SolverOptions):
    """Minimise ``cost_fn(x) -> (J, ∇J)`` from ``x0`` within ``[lo, hi]`` with nlopt LD_SLSQP
    (fed J/T); returns ``(x, J, evaluations, converged, message)``, the best point seen."""
    import nlopt

    best = {"f": np.inf, "x": x0.copy()}

    def objective(x, grad):
        f, g = cost_fn(x)
        if grad.size:
            grad[:] = g / T
        if f < best["f"]:
            best["f"], best["x"] = f, x.copy()
        return f / T

    opt = nlopt.opt(nlopt.LD_SLSQP, x0.size)
    opt.set_lower_bounds(lo)
    opt.set_upper_bounds(hi)
    opt.set_min_objective(objective)
    opt.set_xtol_abs(opts.xtol_abs_mm)
    opt.set_ftol_rel(opts.ftol_rel)
    opt.set_maxeval(opts.max_evaluations)
    codes = {
        nlopt.SUCCESS: "success",
        nlopt.FTOL_REACHED: "ftol reached",
        nlopt.XTOL_REACHED: "xtol reached",
        nlopt.STOPVAL_REACHED: "stopval reached",
        nlopt.MAXEVAL_REACHED: "maximum evaluations reached",
        nlopt.MAXTIME_REACHED: "maximum time reached",
    }
    try:
        x = opt.optimize(x0)
        code = opt.last_optimize_result()
        converged = code in (nlopt.SUCCESS, nlopt.FTOL_REACHED, nlopt.XTOL_REACHED)
        message = codes.get(code, f"nlopt code {code}")
    except nlopt.RoundoffLimited:
        # SLSQP stops here when the cost is already at machine precision; keep the best point.
        x = best["x"]
        converged, message = True, "roundoff-limited at the optimum"
    except (RuntimeError, ValueError) as exc:
        x = best["x"]
        converged, message = False, f"nlopt failed: {exc}"
    cost = cost_fn(x)[0]
    if best["f"] < cost:  # SLSQP may return its last iterate rather than its best one
        x, cost = best["x"], best["f"]
    return x, cost, opt.get_numevals(), bool(converged), message


def fit_link_model(markers, options: SolverOptions | None = None) -> FitResult:
    """Minimise eq 14 with nlopt LD_SLSQP and the analytic gradient, within the bounds.

    Parameters
    ----------
    markers : (T, 4, 2) float
        Finger markers in the x-y plane of {w}, all finite.
    options : SolverOptions

    Returns
    -------
    FitResult
        A result that did not converge says so in ``converged`` and ``message``.
    """
    opts = options or SolverOptions()
    M = check_shape("markers", markers, (None, 4, 2))
    T = M.shape[0]
    links = LinkFunction(M, opts.model, opts.mcp_reference)
    lo, hi = opts.bounds.lower, opts.bounds.upper
    d0 = np.clip(np.asarray(opts.start_d_mm, dtype=float), lo[:3], hi[:3])
    L0 = links(d0).lengths.mean(axis=0)
    x0 = np.clip(np.concatenate([d0, L0]), lo, hi)

    x, cost, evaluations, converged, message = _minimise(
        lambda x: link_cost(x, links), x0, lo, hi, T, opts
    )
    ev = links(x[:3])
    at_upper = np.isclose(x, hi, rtol=0, atol=1e-6)
    return FitResult(
        d_mm=x[:3].copy(),
        L_mm=x[3:].copy(),
        cost=cost,
        evaluations=evaluations,
        converged=bool(converged),
        message=message,
        links=ev,
        at_upper_bound=at_upper,
    )


def fixed_mcp_cost(p, links: FixedMcpLinkFunction) -> tuple[float, np.ndarray, np.ndarray]:
    """Eq 14 with each |L_i| at its best value, the mean over the frames of |L_i(t)| (the
    reduced problem of the module docstring), for ``p = [|d_1|, |d_2|, c_x, c_y]`` (4,) mm,
    the MCP centre fixed at ``c`` (:class:`estimate.link_models.FixedMcpLinkFunction`).

    Returns ``(cost, gradient (4,), best |L| (3,))`` (:func:`reduced_cost`).
    """
    return reduced_cost(p, links)


def fit_fixed_mcp(markers, options: SolverOptions | None = None) -> FitResult:
    """Eq 14 for a finger whose MCP marker is fixed in {w}: the MCP centre is a constant point.

    The unknowns are |d_1|, |d_2| and the MCP centre ``c`` (2,) in the plane; each |L_i| is
    the mean of |L_i(t)| (:func:`fixed_mcp_cost`; the same optimum as eq 14 over all seven,
    in fewer iterations), reported on its upper bound if it reaches it. ``c`` is bounded to
    within ``thickness_mm[2]`` of the MCP marker's mean position in each coordinate and
    starts ``start_d_mm[2]`` palmar of it. The result's ``d_mm[2]`` is
    ``|c − mean MCP marker|``, and ``links.jacobian[..., 2]`` the derivative of the link
    lengths along that distance (c moving along the line to the marker), which is what the
    standard errors of the six reported unknowns take.

    Parameters
    ----------
    markers : (T, 4, 2) float
        TIP, DIP, PIP and the fixed MCP marker in the finger's plane, all finite, mm.
    options : SolverOptions
    """
    opts = options or SolverOptions()
    M = check_shape("markers", markers, (None, 4, 2))
    T = M.shape[0]
    links = FixedMcpLinkFunction(M, opts.model, opts.mcp_reference)
    m3 = M[:, 3].mean(axis=0)
    b = opts.bounds
    t3 = b.thickness_mm[2]
    lo = np.r_[0.0, 0.0, m3 - t3]
    hi = np.r_[b.thickness_mm[0], b.thickness_mm[1], m3 + t3]
    p0 = np.r_[opts.start_d_mm[0], opts.start_d_mm[1], m3 - [min(opts.start_d_mm[2], t3), 0.0]]
    p0 = np.clip(p0, lo, hi)
    p, cost, evaluations, converged, message = _minimise(
        lambda p: fixed_mcp_cost(p, links)[:2], p0, lo, hi, T, opts
    )
    L = np.minimum(fixed_mcp_cost(p, links)[2], b.finger_length_mm)
    x = np.r_[p, L]
    ev = links(p)
    c = x[2:4].copy()
    offset = m3 - c
    d3 = float(np.hypot(*offset))
    e = offset / d3 if d3 > 0 else np.array([1.0, 0.0])
    # c = m3 − |d_3| e: the derivative along |d_3| with the direction e held
    jac = np.empty((T, 3, 3))
    jac[:, :, :2] = ev.jacobian[:, :, :2]
    jac[:, :, 2] = -(ev.jacobian[:, :, 2] * e[0] + ev.jacobian[:, :, 3] * e[1])
    links_out = LinkEvaluation(
        lengths=ev.lengths,
        jacobian=jac,
        centres=ev.centres,
        newton_iterations=ev.newton_iterations,
        max_constraint_mm=ev.max_constraint_mm,
    )
    at_upper = np.zeros(6, dtype=bool)
    at_upper[:2] = np.isclose(x[:2], hi[:2], rtol=0, atol=1e-6)
    at_upper[2] = (
        d3 >= t3 - 1e-6
        or bool(np.isclose(x[2:4], lo[2:4], atol=1e-6).any())
        or bool(np.isclose(x[2:4], hi[2:4], atol=1e-6).any())
    )
    at_upper[3:] = x[4:] >= b.finger_length_mm - 1e-6
    return FitResult(
        d_mm=np.array([x[0], x[1], d3]),
        L_mm=x[4:].copy(),
        cost=cost,
        evaluations=evaluations,
        converged=converged,
        message=message,
        links=links_out,
        at_upper_bound=at_upper,
        mcp_centre_mm=c,
    )
