"""Rigid-body fill of hand markers: only truly rigid markers, each fill checked for its error."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from recon.gapfill import fill_gaps_spline
from recon.markerset import BUILTIN_SETS, MarkerSet, builtin_markerset, default_markerset
from recon.rigidfill import fill_gaps_rigid
from recon.trajectory import Trajectory
from synth_render.fixtures.hands import posed_hand
from synth_render.fixtures.rotations import random_rotation
from synth_render.fixtures.trials import synthetic_trial

TOLERANCE_MM = 0.2


def _with_rigid(ms: MarkerSet, rigid: set[str]) -> MarkerSet:
    return MarkerSet(
        name=ms.name,
        hand=ms.hand,
        markers=ms.markers,
        positions_mm=ms.positions_mm,
        diameters_mm=ms.diameters_mm,
        segments=ms.segments,
        chains=ms.chains,
        rigid=tuple(n in rigid for n in ms.markers),
    )


def _posed_trial(rng, T=40):
    """The template hand turning and drifting; its knuckle MCP2 does not move in the hand."""
    ms = default_markerset()
    R0 = random_rotation(rng)
    X = []
    for t in range(T):
        a = np.deg2rad(1.0 * t)
        Rt = R0 @ np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        X.append(
            posed_hand(
                ms,
                flex_deg=(20 + 10 * np.sin(0.2 * t), 30, 10),
                rotation=Rt,
                translation=[2.0 * t, 50.0, -t * 0.5],
            )
        )
    return ms, np.array(X)


def _flexion_trial(seed=1, noise_mm=0.0):
    """The seven-marker hand flexing its index finger (MCP2 moves with the MCP joint), and
    the same trial without noise (the truth)."""
    truth, *_ = synthetic_trial(n_frames=300, rng=np.random.default_rng(seed))
    noisy, *_ = synthetic_trial(n_frames=300, rng=np.random.default_rng(seed), noise_mm=noise_mm)
    return noisy, truth.positions


def _cut(traj, marker, start, stop):
    X = np.array(traj.positions)
    X[start:stop, traj.markers.index(marker)] = np.nan
    return traj.replace(positions=X)


@pytest.mark.parametrize("name", BUILTIN_SETS)
def test_shipped_sets_fill_only_from_the_wrist_pair_and_mcp3(name):
    ms = builtin_markerset(name)
    assert sorted(ms.markers[i] for i in ms.rigid_indices) == ["MCP3", "RWRA", "RWRB"]
    # the labeller's hand segment is unchanged: MCP2 is still fitted with the hand
    assert "MCP2" in [ms.markers[i] for i in ms.hand_indices]


def test_mcp2_moves_against_the_rigid_markers_in_a_flexion_trial():
    traj, truth = _flexion_trial()
    d = np.linalg.norm(
        truth[:, traj.markers.index("MCP2")] - truth[:, traj.markers.index("RWRA")], axis=1
    )
    assert d.max() - d.min() > 5.0  # it cannot be a rigid marker


@pytest.mark.parametrize("marker", ["RWRA", "MCP3", "RWRB"])
def test_30_frame_gap_in_a_flexion_trial_is_filled_within_tolerance(marker):
    traj, truth = _flexion_trial()
    m = traj.markers.index(marker)
    res = fill_gaps_rigid(_cut(traj, marker, 120, 150), default_markerset())
    assert res.group == ("RWRA", "RWRB", "MCP3")
    assert [(g.marker, g.start, g.stop) for g in res.filled] == [(marker, 120, 150)]
    err = np.linalg.norm(res.trajectory.positions[120:150, m] - truth[120:150, m], axis=1)
    assert err.max() < TOLERANCE_MM  # measured: under 0.01 mm
    assert res.filled[0].error_mm < TOLERANCE_MM
    assert res.trajectory.filled[120:150, m].all() and res.trajectory.filled.sum() == 30


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noisy_rwra_gap_is_never_filled_off_by_more_than_tolerance_and_noise(seed):
    noise = 0.05
    traj, truth = _flexion_trial(seed, noise_mm=noise)
    m = traj.markers.index("RWRA")
    res = fill_gaps_rigid(_cut(traj, "RWRA", 120, 150), default_markerset())
    out = res.trajectory
    err = np.linalg.norm(out.positions[120:150, m] - truth[120:150, m], axis=1)
    filled = out.filled[120:150, m]
    assert filled.all() or not filled.any()
    if filled.any():
        assert err.max() < TOLERANCE_MM + 3 * noise  # measured: up to 0.19 mm
    else:
        assert np.isnan(out.positions[120:150, m]).all()
        assert res.unfilled[0].error_mm > TOLERANCE_MM


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_circle_fill_estimate_is_within_a_factor_two_of_its_error(seed):
    traj, truth = _flexion_trial(seed, noise_mm=0.05)
    m = traj.markers.index("RWRA")
    res = fill_gaps_rigid(
        _cut(traj, "RWRA", 120, 150), default_markerset(), fill_tolerance_mm=math.inf
    )
    (gap,) = res.filled
    err = np.linalg.norm(res.trajectory.positions[120:150, m] - truth[120:150, m], axis=1).max()
    assert 0.5 < gap.error_mm / err < 2.0, (gap.error_mm, err)  # measured 0.75-0.94


def test_mcp2_is_not_rigid_filled():
    traj, _ = _flexion_trial()
    res = fill_gaps_rigid(_cut(traj, "MCP2", 120, 150), default_markerset())
    assert res.filled == [] and not res.trajectory.filled.any()
    assert np.isnan(res.trajectory.marker("MCP2")[120:150]).all()


def test_a_marker_declared_rigid_that_moves_is_left_out_for_the_trial(caplog):
    traj, truth = _flexion_trial()
    ms = _with_rigid(default_markerset(), {"RWRA", "RWRB", "MCP3", "MCP2"})
    with caplog.at_level(logging.INFO, logger="recon.rigidfill"):
        res = fill_gaps_rigid(_cut(traj, "RWRA", 120, 150), ms)
    assert "MCP2" not in res.group and len(res.group) == 3
    line = next(
        r.getMessage() for r in caplog.records if "left out of the rigid group" in r.message
    )
    assert line.startswith("rigid fill: MCP2 left out")
    least, most = (float(v) for v in line.split("vary by ")[1].split(" mm")[0].split(" to "))
    # MCP2 against MCP3 (measured 2.96 mm) and against the wrist pair (measured 8.4 mm)
    assert 1.0 < least < most and 5.0 < most < 12.0, line
    m = traj.markers.index("RWRA")
    err = np.linalg.norm(res.trajectory.positions[120:150, m] - truth[120:150, m], axis=1)
    assert err.max() < TOLERANCE_MM


def test_long_gap_rigid_fit_with_three_rigid_markers(rng):
    ms, X = _posed_trial(rng)
    ms = _with_rigid(ms, {"RWRA", "RWRB", "MCP3", "MCP2"})  # rigid in this hand
    truth = X.copy()
    mcp3 = ms.index("MCP3")
    X[10:30, mcp3] = np.nan  # 20 frames: too long for the spline
    traj = Trajectory(markers=ms.markers, positions=X, rate_hz=120.0)
    spl = fill_gaps_spline(traj, max_gap_frames=10)
    assert len(spl.unfilled) == 1
    res = fill_gaps_rigid(traj, ms)
    assert [(g.marker, g.start, g.stop) for g in res.filled] == [("MCP3", 10, 30)]
    assert res.filled[0].error_mm < 1e-6
    np.testing.assert_allclose(res.trajectory.positions, truth, atol=1e-9)
    assert res.trajectory.filled[10:30, mcp3].all() and res.trajectory.filled.sum() == 20


def test_rigid_fit_estimate_follows_the_noise(rng):
    ms, X = _posed_trial(rng, T=80)
    ms = _with_rigid(ms, {"RWRA", "RWRB", "MCP3", "MCP2"})
    truth = X.copy()
    X = X + rng.normal(scale=0.1, size=X.shape)
    mcp3 = ms.index("MCP3")
    X[30:50, mcp3] = np.nan
    res = fill_gaps_rigid(
        Trajectory(markers=ms.markers, positions=X, rate_hz=120.0), ms, fill_tolerance_mm=math.inf
    )
    (gap,) = res.filled
    err = np.linalg.norm(res.trajectory.positions[30:50, mcp3] - truth[30:50, mcp3], axis=1).max()
    assert 0.5 < gap.error_mm / err < 2.5, (gap.error_mm, err)


def test_a_gap_without_measured_frames_beside_it_is_left_with_its_reason(rng):
    ms, X = _posed_trial(rng)
    mcp3 = ms.index("MCP3")
    X[10:30, mcp3] = np.nan  # no 20-frame measured stretch beside it to check the circle on
    res = fill_gaps_rigid(Trajectory(markers=ms.markers, positions=X, rate_hz=120.0), ms)
    assert res.filled == []
    (gap,) = res.unfilled
    assert (gap.marker, gap.start, gap.stop) == ("MCP3", 10, 30)
    assert "nothing measured beside it" in gap.reason and math.isnan(gap.error_mm)


def test_a_finger_marker_is_not_rigid_filled_and_the_spline_closes_it(rng):
    ms, X = _posed_trial(rng)
    truth = X.copy()
    tip = ms.index("TIP2")
    X[20:24, tip] = np.nan
    traj = Trajectory(markers=ms.markers, positions=X, rate_hz=120.0)
    assert fill_gaps_rigid(traj, ms).filled == []
    spl = fill_gaps_spline(traj, max_gap_frames=10)
    assert [(g.marker, g.start, g.stop) for g in spl.filled] == [("TIP2", 20, 24)]
    assert np.abs(spl.trajectory.positions[20:24, tip] - truth[20:24, tip]).max() < 0.05


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan])
def test_bad_fill_tolerance_is_refused(bad):
    traj, _ = _flexion_trial()
    with pytest.raises(ValueError, match="fill_tolerance_mm"):
        fill_gaps_rigid(traj, default_markerset(), fill_tolerance_mm=bad)


def test_hostile_trajectories_never_crash_and_never_lose_a_sample():
    """Seeded random tracks: tiny, huge, frozen, coincident markers, random gaps."""
    ms = default_markerset()
    rng = np.random.default_rng(7)
    for _ in range(300):
        T = int(rng.integers(0, 40))
        X = rng.normal(size=(T, 7, 3)) * rng.choice([0.0, 1e-9, 1.0, 100.0, 1e6])
        if T and rng.random() < 0.3:
            X[:] = X[:1]  # frozen
        if T and rng.random() < 0.2:
            X[:, 1] = X[:, 0]  # RWRA on RWRB
        X[rng.random((T, 7)) < rng.random()] = np.nan
        traj = Trajectory(markers=ms.markers, positions=X, rate_hz=float(rng.choice([1, 120])))
        tol = float(rng.choice([0.2, math.inf, 1e-12]))
        rigid = fill_gaps_rigid(traj, ms, fill_tolerance_mm=tol)
        out = fill_gaps_spline(
            rigid.trajectory, max_gap_frames=int(rng.integers(0, 12)), fill_tolerance_mm=tol
        ).trajectory
        assert np.isfinite(out.positions[out.valid]).all()
        assert not (traj.valid & ~out.valid).any()  # nothing measured is lost
        np.testing.assert_array_equal(out.positions[traj.valid], traj.positions[traj.valid])
        assert out.filled[out.valid & ~traj.valid].all()  # every new sample is flagged
