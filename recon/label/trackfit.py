"""Tracks and frame fits: fitting one frame with the labelled tracks held fixed, and taking
the labels of such a fit onto the frame's tracks.

A track may take a marker only when no track with that marker shares frames with it, except
up to ``LabelOptions.max_overlap_frames`` at the ends (:func:`overlaps`).
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np

from recon.label.frame import FrameLabels, label_frame
from recon.label.state import LabelState, Trial
from recon.track import Tracks

__all__ = ["adopt_frame", "fit_tracks_at", "may_take", "overlaps"]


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


def may_take(trial: Trial, state: LabelState, k: int, m: int) -> bool:
    """Track ``k`` may take marker ``m``: not refuted for it, and no overlap."""
    return (k, m) not in state.banned and not overlaps(
        trial.tracks, k, m, state.track_label, trial.options.max_overlap_frames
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
    where no overlap forbids it."""
    tracks = trial.tracks
    for k in np.nonzero(tracks.point_index[t] >= 0)[0]:
        if state.track_label[k] >= 0:
            continue
        lab = int(fl.labels[tracks.point_index[t, k]])
        if lab >= 0 and not overlaps(
            tracks, k, lab, state.track_label, trial.options.max_overlap_frames
        ):
            state = state.with_labels({int(k): lab})
    return state
