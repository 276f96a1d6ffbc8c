"""Tracks and frame fits: fitting one frame with the labelled tracks held fixed, and taking
the labels of such a fit onto the frame's tracks.

A track may take a marker only when no track with that marker shares frames with it, except
up to ``LabelOptions.max_overlap_frames`` at the ends (:func:`overlaps`), and only when it
continues that marker's own trajectory: a track that begins (or ends) a few frames after (or
before) one of the marker's tracks must start where the marker could have moved since
(:func:`breaks_trajectory`); a marker does not jump tens of millimetres between two frames, so
a gap is better than a neighbour's point there.
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np

from recon.label.frame import FrameLabels, label_frame
from recon.label.options import LabelOptions
from recon.label.state import LabelState, Trial
from recon.track import Tracks

__all__ = [
    "adopt_frame",
    "breaks_trajectory",
    "fit_tracks_at",
    "may_take",
    "overlaps",
    "trajectory_bound_mm",
]


def overlaps(
    tracks: Tracks, k: int, label: int, track_label: np.ndarray, max_overlap: int = 0
) -> bool:
    """Track ``k`` cannot take ``label``: a track with that label shares frames with it.

    Up to ``max_overlap`` shared frames at the ends are tolerated (a marker's track that
    begins while a fragment of the same marker, e.g. from a partly hidden blob, is still
    going); neither track may lie within the other. The shared frames are left out.
    """
    same = np.nonzero(track_label == label)[0]
    s, e = tracks.start[k], tracks.stop[k]
    s2, e2 = tracks.start[same], tracks.stop[same]
    shared = np.minimum(e, e2) - np.maximum(s, s2)
    hit = shared > 0
    if not hit.any():
        return False
    if max_overlap <= 0:
        return True
    inside = ((s2 <= s) & (e2 >= e)) | ((s <= s2) & (e >= e2))
    return bool(np.any(hit & ((shared > max_overlap) | inside)))


def _end_state(tracks: Tracks, k: int, t: int, step: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Position of track ``k`` at its end frame ``t`` and its velocity (mm per frame, in the
    direction ``step`` away from the track), None when the track has one sample there."""
    p = tracks.positions[t, k]
    prev = t - step
    if 0 <= prev < tracks.n_frames and tracks.point_index[prev, k] >= 0:
        return p, p - tracks.positions[prev, k]
    return p, None


def trajectory_bound_mm(options: LabelOptions, gap: int) -> float:
    """How far, mm, a marker may be from its constant-velocity prediction ``gap`` frames on:
    ``trajectory_tol_mm + trajectory_accel_mm × gap²`` (a bounded acceleration)."""
    return options.trajectory_tol_mm + options.trajectory_accel_mm * gap**2


def breaks_trajectory(trial: Trial, state: LabelState, k: int, m: int) -> bool:
    """Track ``k`` cannot be marker ``m``: the last of ``m``'s labelled tracks that ends before
    ``k`` begins (or the first that begins after ``k`` ends), within
    ``trajectory_max_gap_frames``, predicts ``m`` (at constant velocity from its last two
    samples) farther from ``k``'s first (last) point than :func:`trajectory_bound_mm`. A
    track with a single sample at that end says nothing: without a velocity the marker may
    have moved any distance (e.g. sparse frames, where every track breaks each frame)."""
    tracks, opt = trial.tracks, trial.options
    if opt.trajectory_max_gap_frames <= 0:
        return False
    same = np.nonzero(state.track_label == m)[0]
    same = same[same != k]
    if not len(same):
        return False
    s, e = int(tracks.start[k]), int(tracks.stop[k])
    before = same[tracks.stop[same] <= s]
    after = same[tracks.start[same] >= e]
    ends = []
    if len(before):
        j = int(before[np.argmax(tracks.stop[before])])
        ends.append((j, int(tracks.stop[j]) - 1, s, 1))
    if len(after):
        j = int(after[np.argmin(tracks.start[after])])
        ends.append((j, int(tracks.start[j]), e - 1, -1))
    for j, t_ref, t_k, step in ends:
        gap = abs(t_k - t_ref)
        if gap > opt.trajectory_max_gap_frames:
            continue
        p, v = _end_state(tracks, j, t_ref, step)
        if v is None:
            continue
        miss = float(np.linalg.norm(tracks.positions[t_k, k] - (p + v * gap)))
        if miss > trajectory_bound_mm(opt, gap):
            return True
    return False


def may_take(trial: Trial, state: LabelState, k: int, m: int) -> bool:
    """Track ``k`` may take marker ``m``: not refuted for it, no overlap, and it continues
    ``m``'s trajectory (:func:`breaks_trajectory`)."""
    return (
        (k, m) not in state.banned
        and not overlaps(trial.tracks, k, m, state.track_label, trial.options.max_overlap_frames)
        and not breaks_trajectory(trial, state, k, m)
    )


def fit_tracks_at(
    trial: Trial,
    state: LabelState,
    t: int,
    candidate_tracks: Collection[int] | None = None,
    *,
    strict: bool = False,
) -> FrameLabels:
    """Fit frame ``t`` with its labelled tracks' points fixed; the unlabelled tracks (those in
    ``candidate_tracks``, default all) whose points are not too small may take labels."""
    tracks = trial.tracks
    fp = trial.frames[t]
    fit_set, fit_opt = state.fitting(trial)
    fixed = {}
    cand = np.zeros(len(fp), bool)
    for k in np.nonzero(tracks.point_index[t] >= 0)[0]:
        i = tracks.point_index[t, k]
        if state.track_label[k] >= 0:
            fixed[int(state.track_label[k])] = int(i)
        elif (candidate_tracks is None or k in candidate_tracks) and not trial.small[t][i]:
            cand[i] = True
    return label_frame(
        fp.points,
        fit_set,
        diameters_mm=fp.diameter_mm,
        fixed=fixed,
        candidates=cand,
        options=fit_opt,
        strict=strict,
        pair_ranges=state.pair_ranges,
    )


def adopt_frame(trial: Trial, state: LabelState, t: int, fl: FrameLabels) -> LabelState:
    """The unlabelled tracks at frame ``t`` take the labels of ``fl`` (a fit of frame ``t``)
    where :func:`may_take` allows it."""
    tracks = trial.tracks
    for k in np.nonzero(tracks.point_index[t] >= 0)[0]:
        if state.track_label[k] >= 0:
            continue
        lab = int(fl.labels[tracks.point_index[t, k]])
        if lab >= 0 and may_take(trial, state, int(k), lab):
            state = state.with_labels({int(k): lab})
    return state
