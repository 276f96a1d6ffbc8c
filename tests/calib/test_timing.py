"""Resampling 2D tracks to other instants, and linking blobs into tracks."""

from __future__ import annotations

import numpy as np
import pytest

from calib.timing import frame_times, link_points, resample, resampled_points


def _cubic(t):
    return np.stack([2.0 + 3.0 * t - 4.0 * t**2 + 0.5 * t**3, -1.0 + t**3], axis=-1)


def test_cubic_tracks_are_reproduced_exactly_on_uneven_frames(rng):
    times = np.cumsum(rng.uniform(0.5, 1.5, 20))
    values = _cubic(times)[:, None, :]  # (F, 1, 2)
    at = rng.uniform(times[1], times[-2], 200)
    got = resample(values, times, at)
    np.testing.assert_allclose(got[:, 0], _cubic(at), rtol=0, atol=1e-9)


def test_ends_and_missing_frames_fall_back_to_lines_or_nan():
    times = np.arange(8.0)
    values = np.arange(8.0)[:, None, None] ** 2  # t²: the line differs from the cubic
    values[5] = np.nan
    at = np.array([0.5, 2.5, 4.5, 5.5, 6.5, 7.0, 7.5, -0.1, 3.0])
    got = resample(values, times, at)[:, 0, 0]
    assert got[0] == pytest.approx(0.5)  # first interval: the line through t = 0, 1
    assert got[1] == pytest.approx(6.25)  # inside: exact for t²
    assert np.isnan(got[2]) and np.isnan(got[3])  # next to the missing frame 5
    assert got[4] == pytest.approx(42.5)  # 6.5 between 6 and 7 with 8 absent: the line
    assert got[5] == 49.0  # a frame's own instant: its value unchanged
    assert np.isnan(got[6]) and np.isnan(got[7])  # outside the track: no extrapolation
    assert got[8] == 9.0


def test_same_instants_pass_through_and_shape_errors():
    p = np.random.default_rng(1).normal(size=(2, 6, 3, 2))
    t = np.tile(np.arange(6.0), (2, 1))
    np.testing.assert_array_equal(resampled_points(p, t, t[0]), p)
    with pytest.raises(ValueError, match="increase strictly"):
        resample(p[0], np.array([0, 1, 1, 2, 3, 4.0]), [0.5])
    with pytest.raises(ValueError, match=r"\(F, N, D\)"):
        resample(p[0, :, 0], t[0], [0.5])
    np.testing.assert_allclose(frame_times([10, 11], 100.0, 0.002), [0.102, 0.112])


def test_link_points_follows_markers_and_never_jumps_between_them():
    F = 30
    t = np.arange(F)
    a = np.stack([100 + 4.0 * t, 200 + 0 * t], -1)
    b = np.stack([100 + 4.0 * t, 260 - 1.5 * t], -1)
    frames = []
    for k in range(F):
        pts = [a[k], b[k]] if k % 2 else [b[k], a[k]]  # order within a frame is arbitrary
        if k == 12:
            pts = [a[k]]  # b hidden for one frame: its track ends and a new one starts
        frames.append(np.array(pts))
    ids, n = link_points(frames, max_step_px=6.0)
    assert n == 3
    # every point of marker a carries one id, every point of b one of two ids
    pairs = [(int(i), p, k) for k in range(F) for i, p in zip(ids[k], frames[k], strict=True)]
    ida = {i for i, p, k in pairs if np.allclose(p, a[k])}
    idb = {i for i, p, k in pairs if np.allclose(p, b[k])}
    assert len(ida) == 1 and len(idb) == 2 and not ida & idb


def test_link_points_ends_ambiguous_tracks():
    # two points 1 px apart in the next frame, both near the prediction: no link
    frames = [np.array([[0.0, 0.0]]), np.array([[0.5, 0.0], [-0.5, 0.2]])]
    ids, n = link_points(frames, max_step_px=5.0)
    assert n == 3 and set(ids[1]) == {1, 2}
