"""Spline gap filling against a known smooth trajectory."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from recon.gapfill import Gap, fill_gaps_spline, find_gaps, noise_sd_mm, unbroken_run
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


def test_a_gap_is_filled_only_when_its_fill_can_be_checked_on_both_sides():
    truth = smooth_truth(100)
    # One measured frame before the gap: nothing there to check the fill's start against.
    result = fill_gaps_spline(with_gaps(truth, [(0, 1, 4)]), max_gap_frames=5)
    assert result.filled == []
    (gap,) = result.unfilled
    assert (gap.start, gap.stop) == (1, 4) and math.isnan(gap.error_mm)
    assert "no measured stretch of 9 frames on each side" in gap.reason
    # Nine frames (the gap's length with 3 frames' margin either side of an artificial
    # gap): checked, and filled within 0.05 mm.
    result = fill_gaps_spline(with_gaps(truth, [(0, 9, 12)]), max_gap_frames=5)
    assert result.filled == [Gap("A", 9, 12)]
    assert np.abs(result.trajectory.positions[9:12, 0] - truth[9:12, 0]).max() < 0.05


def test_a_fills_context_is_the_unbroken_run_beside_the_gap():
    have = np.array([1, 1, 0, 1, 1, 1, 0, 0, 1, 1], bool)
    assert unbroken_run(have, 6, -1).tolist() == [3, 4, 5]  # before frame 6, back to the gap
    assert unbroken_run(have, 8, 1).tolist() == [8, 9]  # from frame 8 to the end
    assert unbroken_run(have, 2, -1).tolist() == [0, 1]
    assert unbroken_run(have, 3, 1).tolist() == [3, 4, 5]
    assert unbroken_run(have, 2, 1).tolist() == []  # frame 2 itself is a gap


def test_a_marker_seen_briefly_between_two_gaps_is_not_bridged_on_one_sides_evidence():
    # Marker A, hidden, is measured at frame 24 alone between a 4-frame gap and a 35-frame
    # one. The spline's context stops at the long gap, and with nothing after the short gap
    # to check a fill against, it stays a gap (a fill checked on the left only passed).
    truth = smooth_truth(120)
    traj = with_gaps(truth, [(0, 20, 24), (0, 25, 60)])
    result = fill_gaps_spline(traj, max_gap_frames=10)
    assert result.filled == []
    assert [(g.start, g.stop) for g in result.unfilled] == [(20, 24), (25, 60)]
    assert "on each side" in result.unfilled[0].reason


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


# --- fills that know their error ---------------------------------------------------------


def fast_flexion(seed=0, noise_mm=0.0):
    """The seven-marker hand flexing its finger four times in two seconds (120 Hz), and its
    noise-free positions."""
    from synth_render.fixtures.trials import synthetic_trial
    from synth_render.motion import FlexionMotion

    motion = FlexionMotion(cycles=4, cycle_s=0.5, amplitude_jitter=0.0)
    angles = motion.angles_deg(np.random.default_rng(seed))
    truth, *_ = synthetic_trial(angles_deg=angles, rng=np.random.default_rng(seed))
    noisy, *_ = synthetic_trial(
        angles_deg=angles, rng=np.random.default_rng(seed), noise_mm=noise_mm
    )
    return noisy, truth.positions


def _cut(traj, marker, start, stop):
    X = np.array(traj.positions)
    X[start:stop, traj.markers.index(marker)] = np.nan
    return traj.replace(positions=X)


@pytest.mark.parametrize("marker", ["TIP2", "DIP2", "PIP2"])
@pytest.mark.parametrize("start", [40, 100, 160])
def test_10_frame_gap_in_fast_flexion_is_filled_within_tolerance_or_left(marker, start):
    traj, truth = fast_flexion()
    m = traj.markers.index(marker)
    result = fill_gaps_spline(_cut(traj, marker, start, start + 10), max_gap_frames=10)
    out = result.trajectory.positions[start : start + 10, m]
    if result.filled:
        err = np.linalg.norm(out - truth[start : start + 10, m], axis=1)
        assert err.max() < 0.2
    else:
        (gap,) = result.unfilled
        assert np.isnan(out).all()
        # the spline would be 0.5-4 mm off here, and the estimate says so
        assert gap.error_mm > 0.2 and "above the fill tolerance of 0.2 mm" in gap.reason
    assert not result.trajectory.filled[:, m].any() or result.filled


@pytest.mark.parametrize(("noise_mm", "low", "high"), [(0.0, 0.5, 2.0), (0.02, 0.4, 2.5)])
def test_leave_out_estimate_is_within_a_factor_two_of_the_true_error(noise_mm, low, high):
    traj, truth = fast_flexion(noise_mm=noise_mm)
    ratios = []
    for marker in ("TIP2", "DIP2", "PIP2"):
        m = traj.markers.index(marker)
        for start in (40, 75, 100, 130, 160):
            for length in (4, 10):
                result = fill_gaps_spline(
                    _cut(traj, marker, start, start + length),
                    max_gap_frames=10,
                    fill_tolerance_mm=math.inf,
                )
                (gap,) = result.filled
                bridged = result.trajectory.positions[start : start + length, m]
                err = np.linalg.norm(bridged - truth[start : start + length, m], axis=1).max()
                ratios.append(gap.error_mm / err)
    ratios = np.array(ratios)
    # measured 0.76-1.36 without noise; 0.57-2.2 with 0.02 mm noise (4-frame gaps, errors of
    # a few microns, are where the noise tells)
    assert ((ratios > low) & (ratios < high)).all(), ratios
    assert 0.7 < np.median(ratios) < 1.5


def test_noise_estimate_from_fourth_differences():
    traj, truth = fast_flexion(noise_mm=0.1)
    m = traj.markers.index("TIP2")
    sd = noise_sd_mm(traj.positions[:, m], traj.valid[:, m])
    assert 0.08 < sd < 0.12
    assert noise_sd_mm(truth[:, m], np.ones(len(truth), bool)) < 0.01  # the motion itself


def test_gap_at_the_start_is_left_because_it_touches_the_start(caplog):
    truth = smooth_truth(100)
    traj = with_gaps(truth, [(0, 0, 9), (1, 95, 100)])
    with caplog.at_level(logging.INFO, logger="recon.gapfill"):
        result = fill_gaps_spline(traj, max_gap_frames=10)
    first, last = result.unfilled
    assert "touches the trial's start" in first.reason
    assert "touches the trial's end" in last.reason
    assert "A left empty: frames 1-9 (it touches the trial's start" in caplog.text
    assert "max-gap" not in caplog.text and ">" not in caplog.text


def test_long_gap_reason_and_tolerance_is_validated():
    result = fill_gaps_spline(with_gaps(smooth_truth(100), [(0, 40, 52)]), max_gap_frames=10)
    assert "longer than 10 frames" in result.unfilled[0].reason
    for bad in (0.0, -0.1, math.nan, "0.2"):
        with pytest.raises(ValueError, match="fill_tolerance_mm"):
            fill_gaps_spline(with_gaps(smooth_truth(20), []), fill_tolerance_mm=bad)


def test_filled_gaps_carry_their_estimate():
    truth = smooth_truth()
    result = fill_gaps_spline(with_gaps(truth, [(0, 100, 110)]), max_gap_frames=10)
    (gap,) = result.filled
    bridged = result.trajectory.positions[100:110, 0]
    err = np.linalg.norm(bridged - truth[100:110, 0], axis=1).max()
    assert gap.reason == "cubic spline"
    # measured: 0.027 mm estimated, 0.008 mm off; both far below the tolerance
    assert err / 2 < gap.error_mm < 0.05, (gap.error_mm, err)
