"""Plausibility: partly hidden points, learned finger geometry, the chain check, ghosts."""

from __future__ import annotations

import numpy as np
import pytest

from recon.label import LabelOptions
from recon.label.assemble import Assembled, assemble
from recon.label.plausibility import (
    chain_check,
    chain_ranges,
    drop_ghosts,
    forget_finger_labels,
    partly_hidden,
    refute_tracks,
)
from recon.label.state import LabelState
from recon.markerset import default_markerset
from tests.recon.label.cases import frame, static_trial, tracks_of, trial_of

MCP2, PIP2, DIP2, TIP2 = 3, 4, 5, 6


def test_partly_hidden():
    fp = frame(np.zeros((3, 3)), [6.0, 5.0, np.nan])
    assert partly_hidden(fp, 6.0, 0.85).tolist() == [False, True, False]
    assert partly_hidden(fp, [6.0, 7.0, 6.0], 0.75).tolist() == [False, True, False]


def _assembled(positions, views=4, diameter=np.nan):
    seen = np.isfinite(positions[..., 0])
    return Assembled(
        positions.copy(),
        np.where(seen, 0.1, np.nan),
        np.where(seen, views, 0),
        np.where(seen, diameter, np.nan),
        np.where(seen, 0, -1),
        0,
        0,
    )


def _finger(T, tip_offset):
    """T frames of the default template with TIP2 moved by ``tip_offset(t)`` mm along +y."""
    ms = default_markerset()
    P = np.broadcast_to(ms.positions_mm, (T, 7, 3)).copy()
    for t in range(T):
        P[t, TIP2, 1] += tip_offset(t)
    return ms, P


def test_chain_ranges_are_percentiles_over_reliable_frames():
    ms, P = _finger(50, lambda t: 0.1 * t)  # DIP2-TIP2 grows by 0.1 mm per frame
    trial = static_trial(ms.positions_mm, 1)
    ranges = chain_ranges(trial, _assembled(P))
    d = np.linalg.norm(P[:, TIP2] - P[:, DIP2], axis=1)
    assert ranges[(DIP2, TIP2)] == (np.percentile(d, 2), np.percentile(d, 98))
    assert ranges[(PIP2, DIP2)][0] == ranges[(PIP2, DIP2)][1]  # never changes
    assert set(ranges) == {(3, 4), (3, 5), (3, 6), (4, 5), (4, 6), (5, 6)}
    # DIP2 missing in 35 frames: 15 frames with it are too few for every pair that spans or
    # ends at DIP2.
    Q = P.copy()
    Q[:35, DIP2] = np.nan
    assert set(chain_ranges(trial, _assembled(Q))) == {(3, 4)}
    # Two-view samples and samples of the wrong size are not reliable.
    assert chain_ranges(trial, _assembled(P, views=2)) == {}
    assert chain_ranges(trial, _assembled(P, diameter=7.0)) == {}  # 7 mm is > 10 % off 6 mm
    assert set(chain_ranges(trial, _assembled(P, diameter=6.5))) == set(ranges)
    opt = LabelOptions(min_range_frames=51)
    assert chain_ranges(static_trial(ms.positions_mm, 1, options=opt), _assembled(P)) == {}


def test_markers_with_others_between_may_be_as_far_apart_as_their_links_allow():
    # The tip swings dorsally off the finger's line (0 to 10 mm along x), so PIP2-TIP2 is
    # shorter than PIP2-DIP2 + DIP2-TIP2 in every reliable frame; a tip seen straight ahead,
    # by two cameras only, is still within reach of its links.
    ms = default_markerset()
    P = np.broadcast_to(ms.positions_mm, (50, 7, 3)).copy()
    P[:, TIP2, 0] += np.linspace(2.0, 10.0, 50)
    trial = static_trial(ms.positions_mm, 1)
    ranges = chain_ranges(trial, _assembled(P))
    d = np.linalg.norm(P[:, TIP2] - P[:, PIP2], axis=1)
    straight = ranges[(PIP2, DIP2)][1] + ranges[(DIP2, TIP2)][1]
    assert np.percentile(d, 98) < straight - 0.1
    assert ranges[(PIP2, TIP2)] == (np.percentile(d, 2), straight)
    links = [(MCP2, PIP2), (PIP2, DIP2), (DIP2, TIP2)]
    assert ranges[(MCP2, TIP2)][1] == pytest.approx(sum(ranges[k][1] for k in links))
    # The tip straight ahead of DIP2, at its longest link: no distance broken.
    Q = P[:1].copy()
    u = (Q[0, DIP2] - Q[0, PIP2]) / np.linalg.norm(Q[0, DIP2] - Q[0, PIP2])
    Q[0, TIP2] = Q[0, DIP2] + u * ranges[(DIP2, TIP2)][1]
    assert not chain_check(Q, ranges, ms, 0.0).any()


def test_chain_check_refutes_the_marker_that_breaks_most_distances():
    ms, P = _finger(3, lambda t: 0.0)
    P[1, TIP2, 1] += 10.0  # frame 1: TIP2 10 mm too far
    P[2, PIP2, 1] += 9.0  # frame 2: PIP2 9 mm distal
    d = {
        (a, b): (np.linalg.norm(P[0, a] - P[0, b]),) * 2
        for a, b in [(3, 4), (3, 5), (3, 6), (4, 5), (4, 6), (5, 6)]
    }
    refuted = chain_check(P, d, ms, 5.0)
    assert np.argwhere(refuted).tolist() == [[1, TIP2], [2, PIP2]]
    # Within the slack, nothing.
    assert not chain_check(P, d, ms, 12.0).any()
    # Without ranges, nothing is refuted.
    assert not chain_check(P, {}, ms, 5.0).any()


def test_chain_check_refutes_the_more_distal_marker_on_a_tie():
    ms, P = _finger(1, lambda t: 0.0)
    ranges = {(DIP2, TIP2): (0.0, 10.0)}  # DIP2-TIP2 is 20 mm: one vote each
    assert np.argwhere(chain_check(P, ranges, ms, 5.0)).tolist() == [[0, TIP2]]
    ranges = {(PIP2, DIP2): (0.0, 10.0)}
    assert np.argwhere(chain_check(P, ranges, ms, 5.0)).tolist() == [[0, DIP2]]


def test_chain_check_never_refutes_the_knuckle():
    ms, P = _finger(1, lambda t: 0.0)
    ranges = {(MCP2, PIP2): (0.0, 10.0)}  # MCP2-PIP2 is 43 mm: broken
    refuted = chain_check(P, ranges, ms, 5.0)
    assert np.argwhere(refuted).tolist() == [[0, PIP2]]


def test_forget_finger_labels_keeps_the_hand_and_the_key_frame():
    # Tracks 0-3: hand markers; 4: PIP2 at the key frame; 5: DIP2 later; 6: TIP2 later.
    tracks = tracks_of([(0, 10)] * 5 + [(5, 10)] * 2)
    trial = trial_of([frame(np.zeros((7, 3)))] * 10, tracks)
    s = LabelState(np.arange(7)).replace(key_frame=0)
    assert forget_finger_labels(trial, s).track_label.tolist() == [0, 1, 2, 3, 4, -1, -1]


def test_refute_tracks_bans_what_the_check_refutes_in_most_frames():
    ms = default_markerset()
    trial = static_trial(ms.positions_mm, 4)
    s = LabelState(np.arange(7))
    out = assemble(trial, s.track_label)
    refuted = np.zeros((4, 7), bool)
    refuted[:3, TIP2] = True  # 3 of 4 frames
    refuted[:2, DIP2] = True  # 2 of 4: not more than half
    s2 = refute_tracks(trial, s, out, refuted)
    assert s2.track_label.tolist() == [0, 1, 2, 3, 4, 5, -1] and s2.banned == {(6, TIP2)}
    loose = static_trial(ms.positions_mm, 4, options=LabelOptions(refute_track_fraction=0.4))
    s3 = refute_tracks(loose, s, out, refuted)
    assert s3.track_label.tolist() == [0, 1, 2, 3, 4, -1, -1]


def test_short_two_view_finger_tracks_are_ghosts():
    ms = default_markerset()
    X = ms.positions_mm
    # 7 markers in 5 frames; TIP2's track is 2 frames long (frames 0-1), seen by 2 cameras;
    # RWRA's track likewise, but a hand marker is never a ghost.
    spans = [(0, 2), (0, 5), (0, 5), (0, 5), (0, 5), (0, 5), (0, 2)]
    pos = np.full((5, 7, 3), np.nan)
    for k, (s, e) in enumerate(spans):
        pos[s:e, k] = X[k]
    tracks = tracks_of(spans, pos)
    views = [2, 4, 4, 4, 4, 4, 2]
    frames = [frame(X[:7], views=views)] * 2 + [frame(X[1:6], views=4)] * 3
    trial = trial_of(frames, tracks, ms)
    s = LabelState(np.arange(7))
    out = assemble(trial, s.track_label)
    less, n = drop_ghosts(trial, s, out)
    assert n == 2 and np.isnan(less.positions[:, TIP2]).all()
    assert np.isfinite(less.positions[:2, 0]).all()  # RWRA stays
    # With a 2-frame minimum, a 2-frame track is no ghost.
    opt = LabelOptions(min_two_view_track_frames=2)
    assert drop_ghosts(trial_of(frames, tracks, ms, opt), s, out)[1] == 0


@pytest.mark.parametrize("views", [3, 4])
def test_tracks_seen_by_three_cameras_are_no_ghosts(views):
    ms = default_markerset()
    spans = [(0, 5)] * 6 + [(0, 2)]
    X = ms.positions_mm
    pos = np.full((5, 7, 3), np.nan)
    for k, (s, e) in enumerate(spans):
        pos[s:e, k] = X[k]
    tracks = tracks_of(spans, pos)
    frames = [frame(X, views=views)] * 2 + [frame(X[:6])] * 3
    trial = trial_of(frames, tracks, ms)
    s = LabelState(np.arange(7))
    assert drop_ghosts(trial, s, assemble(trial, s.track_label))[1] == 0
