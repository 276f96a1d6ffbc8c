"""Chain cost: which free points are the missing markers of one finger chain.

A finger chain runs from its knuckle (a hand marker) to its tip. Every assignment of free
points (or none) to the chain's unlabelled markers is scored by :func:`chain_cost`, and
:func:`label_chain` takes the cheapest. The cost keeps the template's link lengths, keeps
each marker near its finger's flexion plane (its sideways offset in the hand frame changes
little as the finger flexes, while its position in that plane is only a weak prior), and
wants every joint to turn palmar; learned distance ranges (between the chain's markers, and
from the hand markers off the chain to them), when given, reject assignments that break
them.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from recon.label.handfit import HandPose, size_cost
from recon.label.options import LabelOptions
from recon.markerset import MarkerSet

__all__ = ["ChainProblem", "chain_cost", "chain_problem", "conflict", "hand_pairs", "label_chain"]


def hand_pairs(
    chain, markerset: MarkerSet, ranges: Mapping[tuple[int, int], tuple[float, float]]
) -> list[tuple[int, int]]:
    """The (hand marker, finger marker) pairs of ``chain`` with a learned range, hand marker
    by hand marker."""
    chain = [int(m) for m in chain]
    return [
        (int(h), f)
        for h in markerset.hand_indices
        for f in chain
        if int(h) not in chain and (int(h), f) in ranges
    ]


@dataclass(frozen=True)
class ChainProblem:
    """One finger chain to complete in one frame.

    Attributes
    ----------
    points : (N, 3) float
        The frame's points, mm.
    diameters_mm : (N,) float
        Their estimated diameters (NaN unknown).
    chain : tuple of int
        Marker indices, knuckle first.
    where : Mapping[int, int]
        Marker -> point for the chain's markers already labelled.
    missing : tuple of int
        The chain's markers still to place, in chain order.
    candidates : tuple of int
        Free points that may take them.
    links : tuple of (int, int, float)
        Neighbouring markers and their template distance at the fitted scale, mm.
    pairs : tuple of (int, int, float, float, float)
        Marker pairs with a learned distance range: (a, b, lo, hi, slack), mm; a is a hand
        marker off the chain (one of ``anchors``) or, like b, a marker of the chain.
    anchors : Mapping[int, int]
        Hand marker -> point for the labelled hand markers off the chain that a learned
        range ties to a marker of the chain (e.g. the wrist markers to PIP2).
    """

    points: np.ndarray
    diameters_mm: np.ndarray
    chain: tuple[int, ...]
    where: Mapping[int, int]
    missing: tuple[int, ...]
    candidates: tuple[int, ...]
    links: tuple[tuple[int, int, float], ...]
    pairs: tuple[tuple[int, int, float, float, float], ...]
    hand_xy: np.ndarray  # (N, 2) points in the hand's x-y (flexion) plane
    lateral: np.ndarray  # (N,) hand-frame z of the points
    predicted: np.ndarray  # (M, 3) template positions placed by the hand fit
    template_lateral: np.ndarray  # (M,) hand-frame z of the template markers
    marker_diameters_mm: np.ndarray  # (M,)
    anchors: Mapping[int, int] = field(default_factory=dict)


def chain_problem(
    points: np.ndarray,
    diameters_mm: np.ndarray,
    chain: Sequence[int],
    labels: np.ndarray,
    free: np.ndarray,
    pose: HandPose,
    markerset: MarkerSet,
    options: LabelOptions,
    pair_ranges: Mapping[tuple[int, int], tuple[float, float]] | None = None,
) -> ChainProblem:
    """Set up the assignment of ``chain``'s unlabelled markers (``labels`` (N,): marker per
    point or -1) to the ``free`` (N,) points, under the hand fit ``pose``."""
    opt = options
    chain = tuple(int(m) for m in chain)
    hand_xyz = pose.to_hand(points)
    tmpl = markerset.positions_mm
    where = {m: int(np.nonzero(labels == m)[0][0]) for m in chain if (labels == m).any()}
    missing = tuple(m for m in chain if m not in where)
    links = tuple(
        (chain[k], chain[k + 1], pose.scale * np.linalg.norm(tmpl[chain[k + 1]] - tmpl[chain[k]]))
        for k in range(len(chain) - 1)
    )
    # Neighbours get the looser slack: their distance changes most with flexion, and the
    # learned range covers only the flexion seen with the whole finger in view; their
    # template link check still applies.
    pos = {m: k for k, m in enumerate(chain)}
    pairs = tuple(
        (
            a,
            b,
            *pair_ranges[(a, b)],
            opt.chain_check_tol_mm if pos[b] - pos[a] == 1 else opt.chain_tol_mm,
        )
        for a, b in itertools.combinations(chain, 2)
        if pair_ranges and (a, b) in pair_ranges
    )
    # Hand markers off the chain with a learned distance to a chain marker: a fingertip
    # curled under the knuckle, as far from it as the finger's middle marker, is much nearer
    # the wrist than that marker ever is.
    anchors = {}
    held = []
    for h, f in hand_pairs(chain, markerset, pair_ranges or {}):
        if (labels == h).any():
            anchors[h] = int(np.nonzero(labels == h)[0][0])
            held.append((h, f, *pair_ranges[(h, f)], opt.hand_range_tol_mm))
    pairs = pairs + tuple(held)
    return ChainProblem(
        points=points,
        diameters_mm=diameters_mm,
        chain=chain,
        where=where,
        missing=missing,
        candidates=tuple(int(i) for i in np.nonzero(free)[0]),
        links=links,
        pairs=pairs,
        hand_xy=hand_xyz[:, :2],
        lateral=hand_xyz[:, 2],
        predicted=pose.place(tmpl),
        template_lateral=tmpl[:, 2],
        marker_diameters_mm=markerset.diameters_mm,
        anchors=anchors,
    )


def chain_cost(problem: ChainProblem, combo: Sequence[int], options: LabelOptions) -> float:
    """Cost of giving point ``combo[k]`` (or none, -1) to ``problem.missing[k]``; inf when
    the assignment breaks a link tolerance or a learned range, or turns a joint dorsal by
    more than 90°. Costs are in squared-σ units."""
    opt = options
    P = problem.points
    assign = {**problem.anchors, **problem.where}
    assign.update({m: c for m, c in zip(problem.missing, combo, strict=True) if c >= 0})
    cost = 0.0
    for a, b, length in problem.links:
        if a in assign and b in assign:
            err = abs(np.linalg.norm(P[assign[a]] - P[assign[b]]) - length)
            if err > opt.link_tol_mm:
                return np.inf
            cost += (err / opt.link_sigma_mm) ** 2
    for a, b, lo, hi, tol in problem.pairs:
        if a in assign and b in assign:
            dist = np.linalg.norm(P[assign[a]] - P[assign[b]])
            if dist < lo - tol or dist > hi + tol:
                return np.inf
    # Fingers flex palmar: in the hand's x-y plane (x dorsal, y distal) each link turns from
    # the previous one (the first from +y) counterclockwise, or slightly the other way
    # (hyperextension). A chain that turns dorsal is in the wrong order.
    seq = [assign[m] for m in problem.chain if m in assign]
    prev = np.array([0.0, 1.0])
    for a_, b_ in itertools.pairwise(seq):
        u = problem.hand_xy[b_] - problem.hand_xy[a_]
        u = u / max(np.linalg.norm(u), 1e-9)
        turn = prev[0] * u[1] - prev[1] * u[0]  # sin of the signed turn, + = palmar
        if prev @ u < 0 and turn < 0:
            return np.inf
        if turn < -opt.hyperextension_sin:
            cost += ((turn + opt.hyperextension_sin) / opt.hyperextension_sigma_sin) ** 2
        prev = u
    # A missing marker costs more than its two links at the tolerance: any assignment within
    # tolerance beats leaving a marker out.
    cost += sum(c < 0 for c in combo) * (
        2.0 * (opt.link_tol_mm / opt.link_sigma_mm) ** 2 + opt.missing_marker_cost
    )
    for m, c in zip(problem.missing, combo, strict=True):
        if c >= 0:
            cost += (
                opt.position_prior_weight
                * np.linalg.norm(P[c] - problem.predicted[m])
                / opt.link_sigma_mm
            )
            cost += ((problem.lateral[c] - problem.template_lateral[m]) / opt.lateral_sigma_mm) ** 2
            d_m = problem.marker_diameters_mm[m : m + 1]
            sc = size_cost(problem.diameters_mm[c : c + 1], d_m)[0]
            cost += opt.size_weight * sc / opt.link_sigma_mm
    return cost


def conflict(a: Sequence[int], b: Sequence[int]) -> bool:
    """Two chain assignments (point or -1 per marker) give a point to different markers, or
    a marker to different points; merely leaving a marker out is no conflict."""
    if any(x >= 0 and y >= 0 and x != y for x, y in zip(a, b, strict=True)):
        return True
    where_b = {y: i for i, y in enumerate(b) if y >= 0}
    return any(x >= 0 and x in where_b and where_b[x] != i for i, x in enumerate(a))


def label_chain(
    problem: ChainProblem, options: LabelOptions, *, strict: bool = False
) -> dict[int, int]:
    """The cheapest assignment of ``problem``: point -> marker for the markers it places
    (empty when none fits). With ``strict``, an assignment whose best rival (one that
    conflicts with it) costs less than ``options.ambiguity`` more is not taken."""
    if not problem.missing or not problem.candidates:
        return {}
    options_per = [[*problem.candidates, -1] for _ in problem.missing]
    best, best_cost = None, np.inf
    runner_cost = np.inf  # best cost of an assignment that conflicts with the best one
    for combo in itertools.product(*options_per):
        used = [c for c in combo if c >= 0]
        if len(set(used)) != len(used):
            continue
        cost = chain_cost(problem, combo, options)
        if cost == np.inf:
            continue
        if cost < best_cost:
            if best is not None and conflict(best, combo):
                runner_cost = best_cost
            best_cost, best = cost, combo
        elif cost < runner_cost and conflict(best, combo):
            runner_cost = cost
    if best is None:
        return {}
    if strict and runner_cost - best_cost < options.ambiguity:
        return {}
    return {c: m for m, c in zip(problem.missing, best, strict=True) if c >= 0}
