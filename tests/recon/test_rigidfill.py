"""Rigid-body fill of hand markers, next to the spline fill of a finger marker."""

from __future__ import annotations

import numpy as np

from recon.gapfill import fill_gaps_spline
from recon.markerset import default_markerset
from recon.rigidfill import fill_gaps_rigid
from recon.trajectory import Trajectory
from synth_render.fixtures.hands import posed_hand
from synth_render.fixtures.rotations import random_rotation


def _trial(rng, T=40):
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


def test_long_gap_rigid_fill_with_three_markers(rng):
    ms, X = _trial(rng)
    truth = X.copy()
    mcp3 = ms.index("MCP3")
    X[10:30, mcp3] = np.nan  # 20 frames: too long for the spline
    traj = Trajectory(markers=ms.markers, positions=X, rate_hz=120.0)
    spl = fill_gaps_spline(traj, max_gap_frames=10)
    assert len(spl.unfilled) == 1
    res = fill_gaps_rigid(traj, ms)
    assert [(g.marker, g.start, g.stop) for g in res.filled] == [("MCP3", 10, 30)]
    np.testing.assert_allclose(res.trajectory.positions, truth, atol=1e-9)
    assert res.trajectory.filled[10:30, mcp3].all() and res.trajectory.filled.sum() == 20


def test_rigid_fill_from_two_markers_uses_the_circle(rng):
    ms, X = _trial(rng)
    truth = X.copy()
    mcp3, mcp2 = ms.index("MCP3"), ms.index("MCP2")
    X[12:18, [mcp3, mcp2]] = np.nan  # only RWRA and RWRB remain
    res = fill_gaps_rigid(Trajectory(markers=ms.markers, positions=X, rate_hz=120.0), ms)
    err = np.linalg.norm(
        res.trajectory.positions[12:18, [mcp3, mcp2]] - truth[12:18, [mcp3, mcp2]], axis=-1
    )
    # Distances to both wrist markers are exact; only the angle about their line is guessed.
    assert err.max() < 1.0
    d = np.linalg.norm(
        res.trajectory.positions[12:18, mcp3] - truth[12:18, ms.index("RWRA")], axis=1
    )
    np.testing.assert_allclose(
        d, np.linalg.norm(truth[12:18, mcp3] - truth[12:18, ms.index("RWRA")], axis=1), atol=1e-9
    )


def test_spline_closes_a_finger_gap(rng):
    ms, X = _trial(rng)
    truth = X.copy()
    tip = ms.index("TIP2")
    X[20:24, tip] = np.nan
    traj = Trajectory(markers=ms.markers, positions=X, rate_hz=120.0)
    assert fill_gaps_rigid(traj, ms).filled == []  # a finger marker is not rigid
    spl = fill_gaps_spline(traj, max_gap_frames=10)
    assert [(g.marker, g.start, g.stop) for g in spl.filled] == [("TIP2", 20, 24)]
    assert np.abs(spl.trajectory.positions[20:24, tip] - truth[20:24, tip]).max() < 0.05
