"""Re-identification: labels for the tracks that start after the key frame (or end before it,
going backwards): a marker reappearing after a gap, or a track that broke.

Two cues must agree (or only one speak): *continuity* (:func:`reidentify_by_motion`: a marker
lost just before, whose constant-velocity prediction is near where the track starts, and
clearly nearer than any alternative, a marker of its finger missing for longer included)
and *geometry* (the frame fit with the labelled tracks held fixed, leaving an ambiguous
finger chain for a later frame). :func:`sweep` runs both
forward from the key frame to the end, then backward to the start. Neither cue may give a
track a label that breaks the marker's own trajectory (a track beginning tens of millimetres
from where that marker's track ended a frame before).
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np

from recon.label.state import LabelState, Trial
from recon.label.trackfit import breaks_trajectory, fit_tracks_at, may_take, overlaps

__all__ = ["displace", "reidentify_by_motion", "sweep"]

_GATED = 1e9  # cost of a pair outside the gate


def reidentify_by_motion(
    trial: Trial,
    state: LabelState,
    todo: Collection[int],
    present: Collection[int],
    t: int,
    direction: int,
) -> dict[int, int]:
    """Labels for the tracks of ``todo`` that begin at ``t`` (``direction`` +1; end there for
    -1) from the markers not ``present`` at ``t`` that were lost nearby just before.

    Returns track -> marker for the unambiguous ones (nothing is assigned here).
    """
    from scipy.optimize import linear_sum_assignment

    tracks, opt, track_label = trial.tracks, trial.options, state.track_label
    first = tracks.start if direction > 0 else tracks.stop - 1
    new = [k for k in todo if first[k] == t]
    if not new:
        return {}
    preds, gates, labels, gaps = [], [], [], []
    for m in range(trial.n_markers):
        if m in present:
            continue
        ks = np.nonzero(track_label == m)[0]
        if direction > 0:
            ks = ks[tracks.stop[ks] <= t]
            if not len(ks):
                continue
            k = ks[np.argmax(tracks.stop[ks])]
            t_ref = int(tracks.stop[k]) - 1
        else:
            ks = ks[tracks.start[ks] > t]
            if not len(ks):
                continue
            k = ks[np.argmin(tracks.start[ks])]
            t_ref = int(tracks.start[k])
        gap = abs(t - t_ref)
        if gap > opt.reid_max_gap_frames:
            continue
        p = tracks.positions[t_ref, k]
        prev = t_ref - direction
        v = (
            p - tracks.positions[prev, k]
            if 0 <= prev < tracks.n_frames and tracks.point_index[prev, k] >= 0
            else np.zeros(3)
        )
        preds.append(p + v * gap)
        gates.append(opt.reid_gate_mm + opt.reid_gate_per_frame_mm * gap)
        labels.append(m)
        gaps.append(gap)
    if not labels:
        return {}
    pts = tracks.positions[t, new]
    cost = np.linalg.norm(pts[:, None] - np.asarray(preds)[None], axis=-1)
    gated = np.where(cost <= np.asarray(gates)[None], cost, _GATED)
    r, c = linear_sum_assignment(gated)
    unplaced = _unplaced_neighbours(trial, state, labels, gaps, present)
    out = {}
    for i, j in zip(r, c, strict=True):
        if gated[i, j] >= _GATED:
            continue
        # Unambiguous only: clearly nearer than any other prediction or any other new track,
        # and than the markers of its finger that are missing without a prediction.
        others = np.r_[np.delete(cost[i], j), np.delete(cost[:, j], i), unplaced[j]]
        if others.size and cost[i, j] > opt.reid_ambiguity_ratio * others.min():
            continue
        out[int(new[i])] = labels[j]
    return out


def _unplaced_neighbours(
    trial: Trial,
    state: LabelState,
    labels: list[int],
    gaps: list[int],
    present: Collection[int],
) -> list[float]:
    """Per marker of ``labels``, lost ``gaps`` frames before: how near its prediction, mm, a
    marker of its finger may be that is neither ``present`` nor among ``labels`` (missing for
    longer than continuity reaches, so anywhere near); inf without one.

    Such a marker is its template distance from the lost marker, which may have moved
    ``reid_gate_per_frame_mm`` per frame from its prediction: it may be that distance less
    the movement from the prediction. A fingertip hidden for a hundred frames reappears about
    a link from where its middle marker was lost a few frames before, and continuity alone
    cannot tell the two apart.
    """
    fit_set, _ = state.fitting(trial)
    tmpl = fit_set.positions_mm
    known = set(labels) | set(present) | trial.hand
    chains = list(trial.markerset.chain_indices.values())
    per_frame = trial.options.reid_gate_per_frame_mm
    out = []
    for m, gap in zip(labels, gaps, strict=True):
        d = [
            float(np.linalg.norm(tmpl[n] - tmpl[m]))
            for chain in chains
            if m in chain
            for n in chain
            if n not in known
        ]
        out.append(max(min(d) - per_frame * gap, 0.0) if d else np.inf)
    return out


def displace(trial: Trial, state: LabelState, k: int, m: int) -> LabelState:
    """Give ``m`` to track ``k`` when the tracks holding it that overlap ``k`` are shorter
    fragments within ``k``'s span that are not seen at the key frame (e.g. a partly hidden
    marker's blob that the tracker followed for a few frames while the marker's own track
    began), and any other overlap is a short one at the ends: the fragments lose ``m`` for
    good. Otherwise the state is unchanged."""
    tracks = trial.tracks
    same = np.nonzero(state.track_label == m)[0]
    s0, e0 = tracks.start[k], tracks.stop[k]
    hit = same[(tracks.stop[same] > s0) & (tracks.start[same] < e0)]
    inside = (tracks.start[hit] >= s0) & (tracks.stop[hit] <= e0)
    shorter = (tracks.stop[hit] - tracks.start[hit]) < (e0 - s0)
    at_key = tracks.point_index[state.key_frame, hit] >= 0
    lose = inside & shorter & ~at_key
    shared = np.minimum(e0, tracks.stop[hit]) - np.maximum(s0, tracks.start[hit])
    contains = (tracks.start[hit] <= s0) & (tracks.stop[hit] >= e0)
    end_overlap = (shared <= trial.options.max_overlap_frames) & ~contains
    if not (lose.any() and np.all(lose | end_overlap)):
        return state
    losers = [int(j) for j in hit[lose]]
    state = state.with_banned((j, m) for j in losers).without_labels(losers)
    if may_take(trial, state, k, m):
        state = state.with_labels({k: m})
    return state


def sweep(trial: Trial, state: LabelState) -> LabelState:
    """Label the unlabelled tracks frame by frame, forward from the key frame, then backward.

    A track is tried at its first ``max_track_attempts`` frames, then every
    ``retry_every_frames`` frames. It takes the label both cues give, or the one cue that
    speaks; when they disagree it waits. A label the track's start (or end) could not reach
    from where the marker's own neighbouring track was is never taken
    (:func:`recon.label.trackfit.breaks_trajectory`): e.g. a fingertip curled to where its
    finger's middle marker was a frame before. A label held by overlapping short fragments
    may be taken from them (:func:`displace`).
    """
    tracks, opt = trial.tracks, trial.options
    T, K, M = tracks.n_frames, tracks.n_tracks, trial.n_markers
    key = state.key_frame
    attempts = np.zeros(K, dtype=np.int64)
    for t in [*range(key, T), *range(key - 1, -1, -1)]:
        ks = np.nonzero(tracks.point_index[t] >= 0)[0]
        age = np.abs(t - np.where(t >= key, tracks.start[ks], tracks.stop[ks] - 1))
        retry = (age % opt.retry_every_frames == 0) if opt.retry_every_frames > 0 else False
        todo = [
            int(k)
            for k, r in zip(ks, np.broadcast_to(retry, ks.shape), strict=True)
            if state.track_label[k] < 0 and (attempts[k] < opt.max_track_attempts or r)
        ]
        if not todo:
            continue
        present = state.present(ks)
        if len(present) == M:
            continue
        direction = 1 if t >= key else -1
        by_motion = reidentify_by_motion(trial, state, todo, present, t, direction)
        attempts[todo] += 1
        fl = fit_tracks_at(trial, state, t, set(todo), strict=True)
        for k in todo:
            g = int(fl.labels[tracks.point_index[t, k]]) if fl.ok else -1
            m = by_motion.get(k, -1)
            choice = m if g < 0 else (g if m < 0 or m == g else -1)
            if choice < 0:
                continue
            if (k, choice) in state.banned or breaks_trajectory(trial, state, k, choice):
                continue
            if not overlaps(tracks, k, choice, state.track_label, opt.max_overlap_frames):
                state = state.with_labels({k: choice})
            else:
                state = displace(trial, state, k, choice)
    return state
