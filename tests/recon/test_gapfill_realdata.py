"""The spline fill's error estimate on real marker tracks (Vicon C3D files), and the filled
samples those files flag."""

from __future__ import annotations

import math

import numpy as np
import pytest

from recon.formats import read_trajectory
from recon.gapfill import fill_gaps_spline

pytestmark = pytest.mark.realdata


def _cut_and_fill(traj, rng, length, tries=120):
    """Artificial gaps in measured stretches of random markers: (estimate, error) pairs, the
    error against the measured samples that were cut."""
    measured = traj.valid if traj.filled is None else traj.valid & ~traj.filled
    out = []
    for _ in range(tries):
        m = int(rng.integers(traj.n_markers))
        s = int(rng.integers(30, traj.n_frames - 30 - length))
        if not measured[s - 30 : s + length + 30, m].all():
            continue
        X = np.array(traj.positions)
        cut = X[s : s + length, m].copy()
        X[s : s + length, m] = np.nan
        result = fill_gaps_spline(
            traj.replace(positions=X, filled=None), max_gap_frames=10, fill_tolerance_mm=math.inf
        )
        (gap,) = [g for g in result.filled if g.marker == traj.markers[m] and g.start == s]
        err = np.linalg.norm(result.trajectory.positions[s : s + length, m] - cut, axis=1).max()
        out.append((gap.error_mm, err))
    return np.array(out)


@pytest.mark.parametrize("length", [3, 5])
def test_estimate_on_real_gait_tracks(shared_data, length):
    path = shared_data / "c3d-samples" / "c3d" / "PiG_PiG_Motion-FlatFoot-Full.c3d"
    traj = read_trajectory(path)
    pairs = _cut_and_fill(traj, np.random.default_rng(0), length)
    assert len(pairs) > 80
    est, err = pairs.T
    ratio = est / err
    # measured: median 1.9-2.2 (the estimate errs on the safe side), 10th percentile 0.85-0.98
    assert 1.0 < np.median(ratio) < 3.0
    assert np.percentile(ratio, 10) > 0.5
    accepted = est <= 0.2
    assert accepted.sum() > 30  # the slow stretches are filled ...
    assert (err[accepted] < 0.4).all()  # ... and none of them far off (measured: 1 of 168 > 0.3)


def test_vicon_files_flag_their_zero_residual_samples_as_filled(shared_data):
    traj = read_trajectory(shared_data / "c3d-samples" / "c3d" / "c3d.org_sample01_Eb015pi.c3d")
    assert traj.filled is not None
    runs = {
        m: int(traj.filled[:, k].sum())
        for k, m in enumerate(traj.markers)
        if traj.filled[:, k].any()
    }
    assert runs == {"LFT1": 2, "LSK2": 1, "PV3": 16}
    assert np.isnan(traj.residuals[traj.filled]).all()
    assert (traj.residuals[traj.valid & ~traj.filled] > 0).all()
