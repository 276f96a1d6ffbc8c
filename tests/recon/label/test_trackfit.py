"""Tracks and frame fits: the overlap rule, fits with labelled tracks fixed, adopting labels."""

from __future__ import annotations

import numpy as np

from recon.label.state import LabelState
from recon.label.trackfit import adopt_frame, fit_tracks_at, may_take, overlaps
from recon.markerset import default_markerset
from tests.recon.label.cases import static_trial, tracks_of


def test_overlaps():
    # Track 0 holds marker 5 over [0, 10).
    tracks = tracks_of([(0, 10), (8, 20), (2, 5), (10, 20), (0, 20)])
    label = np.array([5, -1, -1, -1, -1])
    assert overlaps(tracks, 1, 5, label)  # two frames shared
    assert not overlaps(tracks, 1, 5, label, max_overlap=2)  # ... tolerated at the end
    assert overlaps(tracks, 1, 5, label, max_overlap=1)
    assert overlaps(tracks, 2, 5, label, max_overlap=10)  # within track 0: never
    assert overlaps(tracks, 4, 5, label, max_overlap=30)  # containing track 0: never
    assert not overlaps(tracks, 3, 5, label)  # starts where track 0 stops
    assert not overlaps(tracks, 1, 6, label)  # nobody holds marker 6


def test_may_take_respects_bans():
    ms = default_markerset()
    trial = static_trial(ms.positions_mm, 3)
    s = LabelState.unlabelled(7)
    assert may_take(trial, s, 2, 2)
    assert not may_take(trial, s.with_banned([(2, 2)]), 2, 2)
    assert not may_take(trial, s.with_labels({0: 2}), 2, 2)  # track 0 has it all along


def test_fit_with_fixed_tracks_and_adopt(rng):
    ms = default_markerset()
    trial = static_trial(ms.positions_mm, 3)
    s = LabelState.unlabelled(7).with_labels({0: 0, 1: 1})
    fl = fit_tracks_at(trial, s, 1)
    assert fl.ok and fl.labels.tolist() == list(range(7))
    # Only tracks 5 and 6 may take labels: the others stay unlabelled in the fit.
    fl = fit_tracks_at(trial, s, 1, {2, 3, 4, 5, 6} - {4})
    assert fl.labels.tolist() == [0, 1, 2, 3, -1, 5, 6]
    s2 = adopt_frame(trial, s, 1, fl)
    assert s2.track_label.tolist() == [0, 1, 2, 3, -1, 5, 6]
    assert s.track_label.tolist() == [0, 1, -1, -1, -1, -1, -1]


def test_adopt_does_not_relabel_nor_overlap():
    ms = default_markerset()
    trial = static_trial(ms.positions_mm, 3)
    s = LabelState.unlabelled(7).with_labels({0: 6})  # track 0 wrongly holds TIP2 throughout
    fl = fit_tracks_at(trial, LabelState.unlabelled(7), 0)
    s2 = adopt_frame(trial, s, 0, fl)
    # Track 0 keeps its label; track 6 cannot take TIP2 (track 0 has it over the same frames).
    assert s2.track_label.tolist() == [6, 1, 2, 3, 4, 5, -1]


def test_small_points_take_no_label():
    ms = default_markerset()
    d = ms.diameters_mm.copy()
    d[6] = 4.0  # TIP2's blob is partly hidden: 4 mm < 0.85 × 6 mm
    trial = static_trial(ms.positions_mm, 2, diameters=d)
    fl = fit_tracks_at(trial, LabelState.unlabelled(7), 0)
    assert fl.labels.tolist() == [0, 1, 2, 3, 4, 5, -1]
