"""Assembly: samples per frame and marker, partly hidden points and doubled markers left out."""

from __future__ import annotations

import numpy as np
import pytest

from recon.label import LabelOptions
from recon.label.assemble import Assembled, assemble, reference_diameters
from recon.markerset import default_markerset
from tests.recon.label.cases import frame, static_trial, tracks_of, trial_of


def test_samples_land_at_their_marker():
    ms = default_markerset()
    trial = static_trial(ms.positions_mm[:3], 4)
    out = assemble(trial, np.array([2, -1, 0]))
    assert out.positions.shape == (4, 7, 3) and out.unlabelled == 4 and out.partial == 0
    np.testing.assert_array_equal(out.positions[:, 2], np.broadcast_to(ms.positions_mm[0], (4, 3)))
    np.testing.assert_array_equal(out.owner[:, [0, 1, 2]], np.broadcast_to([2, -1, 0], (4, 3)))
    assert (out.views[:, [0, 2]] == 4).all() and (out.views[:, 1] == 0).all()
    assert np.isnan(out.positions[:, 1]).all() and (out.residual[:, 0] == 0.1).all()


def test_partly_hidden_points_are_left_out():
    ms = default_markerset()
    # TIP2-sized 6 mm markers: 5.0 mm is below 0.85 × 6 = 5.1; 5.3 is above it but below
    # 0.9 × 6 = 5.4, the ratio for a point seen by two cameras only.
    P = np.zeros((4, 3)) + np.arange(4)[:, None]
    frames = [frame(P, [5.0, 5.3, 5.3, np.nan], views=[4, 4, 2, 2])]
    tracks = tracks_of([(0, 1)] * 4, P[None])
    trial = trial_of(frames, tracks, ms)
    out = assemble(trial, np.array([3, 4, 5, 6]))
    assert out.partial == 2
    assert np.isfinite(out.positions[0, [4, 6], 0]).all()
    assert np.isnan(out.positions[0, [3, 5], 0]).all()
    # Against a smaller reference diameter, 5.0 mm is a whole marker.
    ref = ms.diameters_mm.copy()
    ref[3] = 5.5
    assert assemble(trial, np.array([3, 4, 5, 6]), ref).partial == 1


def test_frames_where_a_marker_has_two_tracks_are_gaps():
    tracks = tracks_of([(0, 6), (4, 10)], np.zeros((10, 2, 3)))
    frames = [frame(np.zeros((int((tracks.point_index[t] >= 0).sum()), 3))) for t in range(10)]
    out = assemble(trial_of(frames, tracks), np.array([6, 6]))
    seen = np.isfinite(out.positions[:, 6, 0])
    assert seen.tolist() == [True] * 4 + [False] * 2 + [True] * 4
    assert out.owner[:, 6].tolist() == [0] * 4 + [-1] * 2 + [1] * 4


def test_assembled_is_read_only_and_without_makes_gaps():
    ms = default_markerset()
    out = assemble(static_trial(ms.positions_mm, 2), np.arange(7))
    with pytest.raises(ValueError, match="read-only"):
        out.positions[0, 0] = 0.0
    drop = np.zeros((2, 7), bool)
    drop[1, 3] = True
    less = out.without(drop)
    assert isinstance(less, Assembled) and np.isnan(less.positions[1, 3]).all()
    assert less.owner[1, 3] == -1 and less.views[1, 3] == 0 and out.owner[1, 3] == 3


def _diameters(n, d, views=3):
    ms = default_markerset()
    trial = static_trial(ms.positions_mm[:1], n, diameters=[d], views=views)
    return reference_diameters(trial, np.array([0]))[0]


def test_reference_diameters():
    # RWRA is a 10 mm marker: its median is taken within 0.8-1.2 × 10 mm ...
    assert _diameters(20, 10.6) == pytest.approx(10.6)
    assert _diameters(20, 13.0) == pytest.approx(12.0)
    # ... from at least 20 samples seen by at least three cameras.
    assert _diameters(19, 10.6) == 10.0
    assert _diameters(20, 10.6, views=2) == 10.0
    trial = static_trial(default_markerset().positions_mm[:1], 5, diameters=[10.6])
    opt = LabelOptions(min_reference_samples=5, reference_diameter_range=(0.9, 1.05))
    trial = trial_of(trial.frames, trial.tracks, options=opt)
    assert reference_diameters(trial, np.array([0]))[0] == pytest.approx(10.5)
    opt = LabelOptions(min_reference_samples=5, min_diameter_ratio=0.5)
    trial = static_trial(default_markerset().positions_mm[:1], 5, diameters=[7.0], options=opt)
    assert reference_diameters(trial, np.array([0]))[0] == pytest.approx(8.0)
