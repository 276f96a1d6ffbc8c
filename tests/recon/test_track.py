"""Tracking: constant-velocity + Hungarian keeps identities through a crossing; gaps break."""

from __future__ import annotations

import numpy as np
import pytest

from recon.match import FramePoints
from recon.track import TrackOptions, link_tracks


def _fp(points):
    p = np.asarray(points, float).reshape(-1, 3)
    n = len(p)
    return FramePoints(p, np.zeros(n), np.zeros((n, 4), int), np.full(n, np.nan))


def test_crossing_keeps_identities(rng):
    T = 40
    t = np.arange(T)
    a = np.stack([-40 + 2.0 * t, 2.0 * np.ones(T), np.zeros(T)], axis=1)
    b = np.stack([40 - 2.0 * t, -2.0 * np.ones(T), np.zeros(T)], axis=1)  # 4 mm apart at cross
    c = np.stack([np.zeros(T), 30 + 0.5 * t, np.zeros(T)], axis=1)
    frames = []
    for k in range(T):
        pts = np.stack([a[k], b[k], c[k]])[rng.permutation(3)]
        frames.append(_fp(pts + rng.normal(0, 0.05, pts.shape)))
    tr = link_tracks(frames, TrackOptions(gate_mm=10.0))
    assert tr.n_tracks == 3 and tr.positions.shape == (T, 3, 3)
    assert np.all(tr.start == 0) and np.all(tr.stop == T)
    for k in range(3):
        x = tr.positions[:, k]
        d = [np.abs(x - ref).max() for ref in (a, b, c)]
        assert min(d) < 0.5  # the whole track follows a single marker


def test_gap_breaks_track_and_gate():
    frames = [_fp([[0, 0, float(k)]]) for k in range(5)]
    frames[2] = _fp(np.zeros((0, 3)))
    frames.append(_fp([[0, 0, 40.0]]))  # a jump beyond the gate starts a new track
    tr = link_tracks(frames, TrackOptions(gate_mm=5.0))
    assert tr.n_tracks == 3
    np.testing.assert_array_equal(tr.start, [0, 3, 5])
    np.testing.assert_array_equal(tr.stop, [2, 5, 6])
    assert tr.point_index[2].max() == -1


def test_ambiguous_meeting_breaks_instead_of_swapping():
    # Two static markers 0.2 mm apart after being 20 mm apart: the assignment is ambiguous.
    frames = [
        _fp([[0, 0, 0], [20, 0, 0]]),
        _fp([[0, 0, 0], [20, 0, 0]]),
        _fp([[5, 0, 0], [5.2, 0, 0]]),
    ]
    tr = link_tracks(frames, TrackOptions(gate_mm=50.0, ambiguity_mm=1.0))
    assert tr.n_tracks == 4 and np.all(tr.stop[:2] == 2)


def test_options_validated():
    with pytest.raises(ValueError, match="gate_mm"):
        TrackOptions(gate_mm=0)
