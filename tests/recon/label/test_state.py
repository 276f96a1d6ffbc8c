"""The state between passes: read-only, and every change makes a new state."""

from __future__ import annotations

import numpy as np
import pytest

from recon.label import LabelOptions
from recon.label.state import LabelState, Trial
from recon.markerset import default_markerset
from tests.recon.label.cases import frame, static_trial, tracks_of


def test_changes_make_new_states_and_leave_the_old_one():
    s0 = LabelState.unlabelled(4)
    s1 = s0.with_labels({1: 5, 3: 2})
    assert s0.track_label.tolist() == [-1, -1, -1, -1]
    assert s1.track_label.tolist() == [-1, 5, -1, 2]
    s2 = s1.without_labels([1]).with_banned([(1, 5)])
    assert s2.track_label.tolist() == [-1, -1, -1, 2] and s2.banned == {(1, 5)}
    assert s1.banned == frozenset()
    assert s1.present([0, 1, 3]) == {5, 2} and s2.present([0, 1]) == set()
    # No change, no new state.
    assert s2.with_labels({}) is s2 and s2.with_banned([(1, 5)]) is s2


def test_state_arrays_and_ranges_are_read_only():
    labels = np.array([-1, 0])
    s = LabelState(labels, pair_ranges={(3, 4): (20.0, 30.0)})
    labels[0] = 7  # the state holds its own copy
    assert s.track_label.tolist() == [-1, 0]
    with pytest.raises(ValueError, match="read-only"):
        s.track_label[0] = 3
    with pytest.raises(TypeError):
        s.pair_ranges[(3, 5)] = (1.0, 2.0)  # type: ignore[index]
    with pytest.raises(AttributeError):
        s.key_frame = 3  # type: ignore[misc]


def test_fitting_defaults_to_the_trials_marker_set_and_options():
    ms = default_markerset()
    trial = static_trial(ms.positions_mm, 2)
    s = LabelState.unlabelled(7)
    assert s.fitting(trial) == (trial.markerset, trial.options)
    narrow = LabelOptions(scale_range=(0.97, 1.03))
    assert s.replace(fit_options=narrow).fitting(trial) == (trial.markerset, narrow)
    assert trial.n_markers == 7 and trial.hand == {0, 1, 2, 3}


def test_trial_checks_its_frames():
    ms = default_markerset()
    tracks = tracks_of([(0, 3)])
    with pytest.raises(ValueError, match="2 frames and 2 masks for 3 tracked frames"):
        Trial(tracks, (frame([[0, 0, 0]]),) * 2, ms, LabelOptions(), (np.zeros(1, bool),) * 2)
