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

from estimate.link_models import LinkEvaluation, LinkFunction, LinkModel, McpReference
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
    """

    d_mm: np.ndarray
    L_mm: np.ndarray
    cost: float
    evaluations: int
    converged: bool
    message: str
    links: LinkEvaluation
    at_upper_bound: np.ndarray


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


def reduced_cost(d, links: LinkFunction) -> tuple[float, np.ndarray, np.ndarray]:
    """Eq 14 minimised over |L| in closed form (|L_i| = mean_t |L_i(t)|), with its gradient.

    Returns ``(cost, gradient (3,), best L (3,))``.
    """
    ev = links(check_shape("d", d, (3,)))
    L = ev.lengths.mean(axis=0)
    r = ev.lengths - L[None, :]
    grad = 2.0 * np.einsum("ti,tik->k", r, ev.jacobian)
    return float(np.sum(r * r)), grad, L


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
    import nlopt

    opts = options or SolverOptions()
    M = check_shape("markers", markers, (None, 4, 2))
    T = M.shape[0]
    links = LinkFunction(M, opts.model, opts.mcp_reference)
    lo, hi = opts.bounds.lower, opts.bounds.upper
    d0 = np.clip(np.asarray(opts.start_d_mm, dtype=float), lo[:3], hi[:3])
    L0 = links(d0).lengths.mean(axis=0)
    x0 = np.clip(np.concatenate([d0, L0]), lo, hi)

    best = {"f": np.inf, "x": x0.copy()}

    def objective(x, grad):
        f, g = link_cost(x, links)
        if grad.size:
            grad[:] = g / T
        if f < best["f"]:
            best["f"], best["x"] = f, x.copy()
        return f / T

    opt = nlopt.opt(nlopt.LD_SLSQP, 6)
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
    cost = link_cost(x, links)[0]
    if best["f"] < cost:  # SLSQP may return its last iterate rather than its best one
        x, cost = best["x"], best["f"]
    ev = links(x[:3])
    at_upper = np.isclose(x, hi, rtol=0, atol=1e-6)
    return FitResult(
        d_mm=x[:3].copy(),
        L_mm=x[3:].copy(),
        cost=cost,
        evaluations=opt.get_numevals(),
        converged=bool(converged),
        message=message,
        links=ev,
        at_upper_bound=at_upper,
    )
