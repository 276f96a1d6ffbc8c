"""Gap-filled samples survive a C3D round trip: written with residual 0, read back as filled."""

from __future__ import annotations

import warnings

import numpy as np

from recon.formats import read_trajectory, write_trajectory
from recon.gapfill import fill_gaps_spline
from recon.trajectory import Trajectory

RATE_HZ = 120.0


def _measured(rng, T=200):
    """Three markers moving smoothly, with residuals 0.05-0.5 mm; B has a 6-frame gap."""
    t = np.arange(T) / RATE_HZ
    base = np.stack([30 * np.sin(2 * np.pi * 0.5 * t), 20 * np.cos(2 * np.pi * 0.3 * t), 5 * t], 1)
    X = np.stack([base, base + np.array([60.0, 0, 0]), base + np.array([0, 80.0, 10])], axis=1)
    X[50:56, 1] = np.nan
    residuals = rng.uniform(0.05, 0.5, (T, 3))
    return Trajectory(markers=("A", "B", "C"), positions=X, rate_hz=RATE_HZ, residuals=residuals)


def test_filled_samples_read_back_as_filled(tmp_path, rng):
    measured = _measured(rng)
    filled = fill_gaps_spline(measured, max_gap_frames=10).trajectory
    assert filled.filled.sum() == 6  # the gap was filled
    path = write_trajectory(tmp_path / "t.c3d", filled)
    back = read_trajectory(path)
    np.testing.assert_array_equal(back.filled, filled.filled)
    assert np.isnan(back.residuals[50:56, 1]).all()
    np.testing.assert_allclose(
        back.residuals[~filled.filled], measured.residuals[~filled.filled], atol=0.002
    )
    np.testing.assert_allclose(back.positions, filled.positions, atol=1e-4)


def test_another_reader_sees_residual_zero_at_the_filled_samples(tmp_path, rng):
    import c3d

    filled = fill_gaps_spline(_measured(rng), max_gap_frames=10).trajectory
    path = write_trajectory(tmp_path / "t.c3d", filled)
    with open(path, "rb") as handle, warnings.catch_warnings():
        warnings.filterwarnings("ignore", "No analog data", UserWarning)  # none written
        residuals = np.array([p[:, 3] for _, p, _ in c3d.Reader(handle).read_frames()])
    np.testing.assert_array_equal(residuals == 0, filled.filled)
    assert (residuals[~filled.filled] > 0).all()


def test_a_marker_without_residuals_is_not_taken_as_filled(tmp_path, rng):
    measured = _measured(rng)
    residuals = np.array(measured.residuals)
    residuals[:, 2] = np.nan  # C: a virtual marker, no residual recorded anywhere
    traj = measured.replace(residuals=residuals)
    back = read_trajectory(write_trajectory(tmp_path / "t.c3d", traj))
    assert back.filled is None
    assert np.isnan(back.residuals[:, 2]).all() or (back.residuals[:, 2] == 0).all()


def test_a_file_without_residuals_has_no_filled_samples(tmp_path, rng):
    traj = _measured(rng).replace(residuals=None)
    back = read_trajectory(write_trajectory(tmp_path / "t.c3d", traj))
    assert back.filled is None and back.residuals is None
