"""Plausibility: which labelled samples to leave out as gaps rather than trust.

- *partly hidden markers* (:func:`partly_hidden`): points much smaller than a marker (skin or
  another marker covers part of the disc, so the centroid is millimetres off) take no label;
- *learned finger geometry* (:func:`chain_ranges`, :func:`hand_ranges`, :func:`chain_check`):
  the range of every distance between two markers of one finger, and from each hand marker
  off its chain to the finger's first marker past the knuckle (e.g. PIP2 to the wrist
  markers, which a fingertip curled under the knuckle comes much nearer to), is learnt from
  the reliable samples of the trial; samples that break a range are refuted, and a track
  refuted in most of its frames loses its label (:func:`refute_tracks`);
- *ghosts* (:func:`drop_ghosts`): short finger tracks only two cameras ever see.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping

import numpy as np

from recon.label.assemble import Assembled
from recon.label.chain import hand_pairs
from recon.label.state import LabelState, Trial
from recon.markerset import MarkerSet
from recon.match import FramePoints

__all__ = [
    "chain_check",
    "chain_ranges",
    "drop_ghosts",
    "forget_finger_labels",
    "hand_pairs",
    "hand_ranges",
    "partly_hidden",
    "refute_tracks",
]


def partly_hidden(fp: FramePoints, diameter_mm, ratio: float) -> np.ndarray:
    """(N,) bool: points smaller than ``ratio × diameter_mm`` (a scalar or (N,)); points
    without a diameter estimate are never."""
    d = np.asarray(fp.diameter_mm, float)
    return np.isfinite(d) & (d < ratio * np.asarray(diameter_mm, float))


def chain_ranges(
    trial: Trial, out: Assembled, reference_mm: np.ndarray | None = None
) -> dict[tuple[int, int], tuple[float, float]]:
    """(lo, hi) mm of each within-finger marker distance (a, b in chain order), over the
    frames where both markers and every marker between them on the finger are reliable (seen
    by ≥ ``reliable_min_views`` cameras, diameter within ``reliable_diameter_frac`` of the
    marker's ``reference_mm`` (M,), default the trial marker set's, or unknown): the
    ``range_percentiles`` of the distance, so a few wrong labels do not widen the range.
    Requiring the markers between leaves out the frames where wrong labels occur (a tip whose
    middle markers are hidden). Pairs with fewer than ``min_range_frames`` such frames get
    none. Two markers with others between may be as far apart as their links allow: the
    upper end of their range is at least the sum of the links' upper ends."""
    opt, ms = trial.options, trial.markerset
    p_lo, p_hi = opt.range_percentiles
    ok = _reliable(trial, out, reference_mm)
    ranges = {}
    for chain in ms.chain_indices.values():
        chain = list(chain)
        for i, j in itertools.combinations(range(len(chain)), 2):
            full = ok[:, chain[i : j + 1]].all(axis=1)
            if full.sum() < opt.min_range_frames:
                continue
            a, b = chain[i], chain[j]
            dist = np.linalg.norm(out.positions[full, a] - out.positions[full, b], axis=1)
            ranges[(int(a), int(b))] = (
                float(np.percentile(dist, p_lo)),
                float(np.percentile(dist, p_hi)),
            )
        # A finger stretched further than its reliable frames show (the tip seen by two
        # cameras only, in full extension) is no wrong label: two markers may be as far
        # apart as the links between them allow, each at its longest.
        for i, j in itertools.combinations(range(len(chain)), 2):
            key = (int(chain[i]), int(chain[j]))
            links = [(int(chain[k]), int(chain[k + 1])) for k in range(i, j)]
            if j > i + 1 and key in ranges and all(link in ranges for link in links):
                straight = sum(ranges[link][1] for link in links)
                ranges[key] = (ranges[key][0], max(ranges[key][1], straight))
    return ranges


def hand_ranges(
    trial: Trial, out: Assembled, reference_mm: np.ndarray | None = None
) -> dict[tuple[int, int], tuple[float, float]]:
    """(lo, hi) mm of the distance from each hand marker h off a finger's chain to the
    chain's first marker past the knuckle (f, e.g. PIP2), keyed (h, f), over the frames where
    h, the knuckle and f are reliable (as in :func:`chain_ranges`): the ``range_percentiles``
    of the distance. That marker moves with one joint only and is seldom hidden, so its
    reliable frames cover nearly all its motion (the distal markers' cover only the flexion
    seen with the whole finger in view, too little for a range). Pairs with fewer than
    ``min_range_frames`` such frames get none."""
    opt, ms = trial.options, trial.markerset
    p_lo, p_hi = opt.range_percentiles
    ok = _reliable(trial, out, reference_mm)
    ranges = {}
    for chain in ms.chain_indices.values():
        chain = [int(m) for m in chain]
        if len(chain) < 2:
            continue
        f = chain[1]
        for h in (int(h) for h in ms.hand_indices):
            if h in chain:
                continue
            full = ok[:, chain[:2]].all(axis=1) & ok[:, h]
            if full.sum() < opt.min_range_frames:
                continue
            dist = np.linalg.norm(out.positions[full, h] - out.positions[full, f], axis=1)
            ranges[(h, f)] = (float(np.percentile(dist, p_lo)), float(np.percentile(dist, p_hi)))
    return ranges


def _reliable(trial: Trial, out: Assembled, reference_mm: np.ndarray | None) -> np.ndarray:
    """(T, M) bool: samples seen by ≥ ``reliable_min_views`` cameras whose diameter is within
    ``reliable_diameter_frac`` of ``reference_mm`` (or unknown)."""
    opt, ms = trial.options, trial.markerset
    ok = out.views >= opt.reliable_min_views
    d = out.diameter
    dm = (ms.diameters_mm if reference_mm is None else np.asarray(reference_mm, float))[None]
    ok &= ~np.isfinite(d) | (np.abs(d - dm) <= opt.reliable_diameter_frac * dm)
    return ok & np.isfinite(out.positions[..., 0])


def chain_check(
    positions: np.ndarray,
    ranges: Mapping[tuple[int, int], tuple[float, float]],
    markerset: MarkerSet,
    tol_mm: float,
    hand_tol_mm: float | None = None,
    stretch_mm: float = 0.0,
) -> np.ndarray:
    """(T, M) bool: finger samples of ``positions`` (T, M, 3) whose distances to the other
    markers of their finger leave the learned ``ranges`` by more than ``tol_mm`` (neighbours
    may be ``stretch_mm`` longer still: skin markers over flexing joints move apart, most in
    the deep flexion that the learned ranges miss), or whose
    distances to the hand markers off the chain (:func:`hand_ranges`) leave theirs by more
    than ``hand_tol_mm`` (default ``tol_mm``). Per frame, the marker with the most
    violations goes first (the most distal on a tie; never a hand marker such as the
    knuckle), until the rest agree."""
    T, M = positions.shape[:2]
    refuted = np.zeros((T, M), bool)
    if not ranges:
        return refuted
    hand_tol = tol_mm if hand_tol_mm is None else hand_tol_mm
    hand = set(markerset.hand_indices.tolist())
    seen = np.isfinite(positions[..., 0])
    for chain in markerset.chain_indices.values():
        pairs = [(a, b) for a, b in itertools.combinations(chain, 2) if (a, b) in ranges]
        n_chain = len(pairs)
        pairs += hand_pairs(chain, markerset, ranges)
        if not pairs:
            continue
        pos = {int(m): k for k, m in enumerate(chain)}
        bad = np.zeros((T, len(pairs)), bool)
        for p, (a, b) in enumerate(pairs):
            lo, hi = ranges[(a, b)]
            tol = tol_mm if p < n_chain else hand_tol
            stretch = stretch_mm if p < n_chain and pos[int(b)] - pos[int(a)] == 1 else 0.0
            dist = np.linalg.norm(positions[:, a] - positions[:, b], axis=1)
            bad[:, p] = seen[:, a] & seen[:, b] & ((dist < lo - tol) | (dist > hi + tol + stretch))
        for t in np.nonzero(bad.any(axis=1))[0]:
            alive = [m for m in chain if seen[t, m]]
            active = {p for p in range(len(pairs)) if bad[t, p]}
            while active:
                votes = {m: 0 for m in alive if m not in hand}
                for p in active:
                    for m in pairs[p]:
                        if m in votes:
                            votes[m] += 1
                if not votes:
                    break
                worst = max(votes, key=lambda m: (votes[m], list(chain).index(m)))
                refuted[t, worst] = True
                alive.remove(worst)
                active = {p for p in active if worst not in pairs[p]}
    return refuted


def forget_finger_labels(trial: Trial, state: LabelState) -> LabelState:
    """Finger tracks not seen at the key frame lose their labels (to be labelled again under
    the learned finger geometry)."""
    at_key = trial.tracks.point_index[state.key_frame] >= 0
    hand = trial.hand
    lab = state.track_label
    return state.without_labels(
        k for k in range(len(lab)) if lab[k] >= 0 and int(lab[k]) not in hand and not at_key[k]
    )


def refute_tracks(
    trial: Trial, state: LabelState, out: Assembled, refuted: np.ndarray
) -> LabelState:
    """Tracks whose samples in ``out`` are ``refuted`` (T, M) in more than
    ``refute_track_fraction`` of their frames lose their labels for good."""
    lose = []
    for k in np.nonzero(state.track_label >= 0)[0]:
        m = int(state.track_label[k])
        own = out.owner[:, m] == k
        if own.any() and refuted[own, m].mean() > trial.options.refute_track_fraction:
            lose.append((int(k), m))
    return state.with_banned(lose).without_labels(k for k, _ in lose)


def drop_ghosts(trial: Trial, state: LabelState, out: Assembled) -> tuple[Assembled, int]:
    """Leave out the samples of finger tracks shorter than ``min_two_view_track_frames``
    whose points two cameras at most see (likely ghosts: two rays of different markers
    that happen to meet where the marker could be); returns the samples and their count."""
    tracks, frames = trial.tracks, trial.frames
    hand = trial.hand
    length = tracks.stop - tracks.start
    short = (state.track_label >= 0) & (length < trial.options.min_two_view_track_frames)
    drop = np.zeros(out.owner.shape, bool)
    for k in np.nonzero(short)[0]:
        m = int(state.track_label[k])
        if m in hand:
            continue
        rows = np.nonzero(tracks.point_index[:, k] >= 0)[0]
        nv = [(frames[t].blob_index[tracks.point_index[t, k]] >= 0).sum() for t in rows]
        if max(nv) <= 2:
            drop[:, m] |= out.owner[:, m] == k
    return out.without(drop), int(drop.sum())
