"""Spline gap filling against a known smooth trajectory."""

from __future__ import annotations

import numpy as np
import pytest

from recon.gapfill import Gap, fill_gaps_spline, find_gaps
from recon.trajectory import Trajectory

RATE_HZ = 100.0


def smooth_truth(n_frames=300):
    """(T, 2, 3) mm: finger-like motion, 40 mm amplitude sinusoids at 0.7-1.3 Hz."""
    t = np.arange(n_frames) / RATE_HZ
    a = np.stack([40 * np.sin(2 * np.pi * 1.0 * t), 40 * np.cos(2 * np.pi * 0.7 * t), 5 * t], 1)
    b = np.stack([30 * np.sin(2 * np.pi * 1.3 * t + 1), 100 + 0 * t, 20 * np.cos(4 * t)], 1)
    return np.stack([a, b], axis=1)


def with_gaps(truth, gaps):
    positions = truth.copy()
    for m, start, stop in gaps:
        positions[start:stop, m] = np.nan
    return Trajectory(markers=("A", "B"), positions=positions, rate_hz=RATE_HZ)


def test_gap_length_and_validation():
    assert Gap("A", 3, 7).length == 4
    with pytest.raises(ValueError, match="start < stop"):
        Gap("A", 5, 5)


def test_find_gaps_including_edges():
    traj = with_gaps(smooth_truth(50), [(0, 0, 3), (0, 10, 12), (1, 45, 50)])
    assert find_gaps(traj) == [Gap("A", 0, 3), Gap("A", 10, 12), Gap("B", 45, 50)]


def test_interior_gaps_are_filled_close_to_truth():
    truth = smooth_truth()
    traj = with_gaps(truth, [(0, 100, 110), (1, 50, 55), (1, 200, 201)])
    result = fill_gaps_spline(traj, max_gap_frames=10)
    assert result.filled == [Gap("A", 100, 110), Gap("B", 50, 55), Gap("B", 200, 201)]
    assert result.unfilled == []
    filled = result.trajectory.positions
    assert not np.isnan(filled).any()
    # a 10-frame (0.1 s) gap in a 40 mm, 1 Hz sinusoid: spline error below 0.02 mm (measured 0.008)
    error = np.abs(filled - truth).max()
    assert error < 0.02, error
    # measured samples are untouched
    np.testing.assert_array_equal(filled[traj.valid], truth[traj.valid])


def test_mask_marks_exactly_the_filled_frames_and_merges():
    truth = smooth_truth(100)
    previous = np.zeros((100, 2), dtype=bool)
    previous[5, 1] = True
    traj = with_gaps(truth, [(0, 20, 24), (1, 60, 90)]).replace(filled=previous)
    result = fill_gaps_spline(traj, max_gap_frames=10)
    expected = previous.copy()
    expected[20:24, 0] = True
    np.testing.assert_array_equal(result.trajectory.filled, expected)


def test_long_and_edge_gaps_stay_nan_and_are_reported():
    truth = smooth_truth(120)
    traj = with_gaps(truth, [(0, 0, 4), (0, 40, 51), (1, 30, 40), (1, 115, 120)])
    result = fill_gaps_spline(traj, max_gap_frames=10)
    assert result.filled == [Gap("B", 30, 40)]
    assert result.unfilled == [Gap("A", 0, 4), Gap("A", 40, 51), Gap("B", 115, 120)]
    out = result.trajectory
    assert np.isnan(out.positions[0:4, 0]).all()
    assert np.isnan(out.positions[40:51, 0]).all()
    assert np.isnan(out.positions[115:, 1]).all()
    assert not out.filled[:, 0].any()
    assert out.filled[30:40, 1].all() and out.filled[:, 1].sum() == 10


def test_gap_near_the_start_uses_the_context_available():
    truth = smooth_truth(100)
    traj = with_gaps(truth, [(0, 1, 4)])  # one measured frame before the gap
    result = fill_gaps_spline(traj, max_gap_frames=5)
    assert result.filled == [Gap("A", 1, 4)]
    assert np.abs(result.trajectory.positions[1:4, 0] - truth[1:4, 0]).max() < 0.05


def test_max_gap_zero_fills_nothing_and_input_is_unchanged():
    traj = with_gaps(smooth_truth(60), [(0, 10, 12)])
    before = traj.positions.copy()
    result = fill_gaps_spline(traj, max_gap_frames=0)
    assert result.filled == [] and result.unfilled == [Gap("A", 10, 12)]
    np.testing.assert_array_equal(traj.positions, before)
    assert traj.filled is None


def test_residuals_stay_nan_at_filled_samples():
    truth = smooth_truth(60)
    positions = truth.copy()
    positions[10:12, 0] = np.nan
    traj = Trajectory(
        markers=("A", "B"), positions=positions, rate_hz=RATE_HZ, residuals=np.ones((60, 2))
    )
    out = fill_gaps_spline(traj).trajectory
    assert np.isnan(out.residuals[10:12, 0]).all()
    assert not np.isnan(out.positions[10:12, 0]).any()


@pytest.mark.parametrize("bad", [-1, 2.5, True])
def test_bad_max_gap_is_refused(bad):
    with pytest.raises(ValueError, match="max_gap_frames"):
        fill_gaps_spline(with_gaps(smooth_truth(20), []), max_gap_frames=bad)
