"""Marker diameters learned from the trial: the marker set's diameters are a prior.

Before any point has a label, :func:`learn_diameters` finds what size the markers of each
declared diameter appear in this capture, from the diameters of the points that at least
``LabelOptions.reliable_min_views`` cameras see. The markers of one declared diameter are a
*size class*. The points are split between the classes by rank, in the proportions of the
classes' marker counts (the largest markers take the largest points), and the split is then
refined by assigning each point to the nearest class (in log diameter) until it settles. A
class's diameter is the ``reference_diameter_percentile`` of its points' diameters: a blob
partly hidden by skin or another marker only ever looks smaller, so a marker's diameter lies
in the upper part of its points'. The learned diameters, within ``diameter_prior_range`` ×
the declared ones, take the place of the declared ones in the labelling (the size cue and the
partly hidden test), so markers up to a quarter smaller or larger than declared are labelled
as well as markers of the declared size.

Once the tracks are labelled, each marker's own diameter is learned from its samples
(:func:`recon.label.assemble.reference_diameters`).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from recon.label.options import LabelOptions
from recon.markerset import MarkerSet
from recon.match import FramePoints

__all__ = ["LearnedDiameters", "learn_diameters", "reliable_point_diameters"]


def _frozen(a) -> np.ndarray:
    out = np.array(a, float)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class LearnedDiameters:
    """What the points of a trial say about the marker set's diameters (arrays read-only).

    Attributes
    ----------
    declared_mm : (M,) float
        The marker set's diameters.
    observed_mm : (M,) float
        Each marker's size class as the points show it, mm; NaN where the trial has too few
        points to tell.
    prior_mm : (M,) float
        ``observed_mm`` within ``diameter_prior_range`` × ``declared_mm`` (the declared
        diameter where NaN): the diameters the labelling fits with.
    n_points : int
        Points the estimate is based on.
    """

    declared_mm: np.ndarray
    observed_mm: np.ndarray
    prior_mm: np.ndarray
    n_points: int

    def __post_init__(self) -> None:
        for name in ("declared_mm", "observed_mm", "prior_mm"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    def mismatch(self, markerset: MarkerSet, agreement: tuple[float, float]) -> str:
        """The size classes whose observed/declared ratio lies outside ``agreement`` (lo, hi),
        e.g. ``"the points found are 5.0 mm across where the marker set declares 6 mm for
        MCP3, MCP2"``; empty when every class agrees (or is unknown)."""
        lo, hi = agreement
        parts = []
        for d in sorted(set(self.declared_mm.tolist())):
            idx = np.nonzero(self.declared_mm == d)[0]
            obs = self.observed_mm[idx[0]]
            if not np.isfinite(obs) or lo <= obs / d <= hi:
                continue
            names = ", ".join(markerset.markers[i] for i in idx)
            where = "the marker set declares" if not parts else "it declares"
            parts.append(f"{obs:.1f} mm across where {where} {d:g} mm for {names}")
        if not parts:
            return ""
        return "the points found are " + ", and ".join(parts)


def reliable_point_diameters(frames: Sequence[FramePoints], min_views: int) -> np.ndarray:
    """(n,) mm: the finite, positive diameters of the points of ``frames`` that at least
    ``min_views`` cameras see."""
    out = []
    for fp in frames:
        d = np.asarray(fp.diameter_mm, float)
        if d.size == 0:
            continue
        views = (np.asarray(fp.blob_index) >= 0).sum(axis=1)
        out.append(d[(views >= min_views) & np.isfinite(d) & (d > 0)])
    return np.concatenate(out) if out else np.zeros(0)


def _class_sizes(logd: np.ndarray, weights: np.ndarray, percentile: float) -> np.ndarray:
    """(C,) log diameters of ``C = len(weights)`` size classes (ascending) from the sorted
    log diameters ``logd`` (n,): a split by rank in the proportions ``weights``, refined by
    nearest-class assignment; NaN for a class left without points."""
    n, C = len(logd), len(weights)
    edges = np.round(np.concatenate([[0.0], np.cumsum(weights) / weights.sum()]) * n).astype(int)
    centre = np.array(
        [np.median(logd[a:b]) if b > a else np.nan for a, b in itertools.pairwise(edges)]
    )
    # Classes the rank split left empty sit between their neighbours (or at the ends).
    if np.isnan(centre).any():
        known = np.nonzero(np.isfinite(centre))[0]
        centre = np.interp(np.arange(C), known, centre[known])
    member = np.zeros(n, dtype=np.int64)
    for _ in range(50):
        bounds = (centre[:-1] + centre[1:]) / 2
        member = np.searchsorted(bounds, logd)
        new = np.array(
            [np.median(logd[member == c]) if (member == c).any() else centre[c] for c in range(C)]
        )
        if np.allclose(new, centre, atol=1e-9, rtol=0):
            break
        centre = new
    return np.array(
        [
            np.percentile(logd[member == c], percentile) if (member == c).any() else np.nan
            for c in range(C)
        ]
    )


def learn_diameters(
    frames: Sequence[FramePoints], markerset: MarkerSet, options: LabelOptions
) -> LearnedDiameters:
    """Each size class's diameter in this trial (see the module docstring); with fewer than
    ``min_reference_samples`` points per class, the declared diameters."""
    opt = options
    declared = np.asarray(markerset.diameters_mm, float)
    d = reliable_point_diameters(frames, opt.reliable_min_views)
    classes = np.unique(declared)
    observed = np.full(len(declared), np.nan)
    if len(d) >= opt.min_reference_samples * len(classes):
        weights = np.array([(declared == c).sum() for c in classes], float)
        sizes = np.exp(_class_sizes(np.sort(np.log(d)), weights, opt.reference_diameter_percentile))
        for c, size in zip(classes, sizes, strict=True):
            observed[declared == c] = size
    lo, hi = opt.diameter_prior_range
    clipped = np.clip(observed, lo * declared, hi * declared)
    prior = np.where(np.isfinite(observed), clipped, declared)
    return LearnedDiameters(declared, observed, prior, len(d))
