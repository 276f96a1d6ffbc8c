"""Re-identification: continuity, fragments giving way, and the sweep over a trial."""

from __future__ import annotations

import dataclasses

import numpy as np

from recon.label import LabelOptions
from recon.label.reid import displace, reidentify_by_motion, sweep
from recon.label.state import LabelState
from recon.markerset import default_markerset
from recon.track import TrackOptions, link_tracks
from tests.recon.label.cases import frame, tracks_of, trial_of


def _moving(spans, paths, T):
    """Tracks over ``spans`` whose positions follow ``paths[k](t)`` (3,) mm."""
    pos = np.full((T, len(spans), 3), np.nan)
    for k, (s, e) in enumerate(spans):
        for t in range(s, e):
            pos[t, k] = paths[k](t)
    tracks = tracks_of(spans, pos, T)
    frames = [frame(pos[t][tracks.point_index[t] >= 0]) for t in range(T)]
    return trial_of(frames, tracks)


def _line(v, x0=0.0, y=0.0):
    return lambda t: np.array([x0 + v * t, y, 0.0])


def test_a_track_starting_at_the_prediction_takes_the_lost_marker():
    # Marker 6 on track 0 moves 1 mm/frame until frame 4; track 1 starts at frame 7, 0.5 mm
    # from the prediction 7 mm; the gate there is 4 + 1 × 3 mm.
    trial = _moving([(0, 5), (7, 12)], [_line(1.0), _line(1.0, 0.5)], 12)
    s = LabelState.unlabelled(2).with_labels({0: 6})
    assert reidentify_by_motion(trial, s, [1], set(), 7, 1) == {1: 6}
    assert reidentify_by_motion(trial, s, [1], {6}, 7, 1) == {}  # marker 6 is seen
    assert reidentify_by_motion(trial, s, [1], set(), 8, 1) == {}  # track 1 starts at 7
    # Going backward: track 1 holds the marker, track 0 ends at frame 4.
    s = LabelState.unlabelled(2).with_labels({1: 6})
    assert reidentify_by_motion(trial, s, [0], set(), 4, -1) == {0: 6}


def test_outside_the_gate_or_too_late_no_label():
    # 8 mm from the prediction: beyond the 7 mm gate after a 3-frame gap.
    trial = _moving([(0, 5), (7, 12)], [_line(1.0), _line(1.0, 8.0)], 12)
    s = LabelState.unlabelled(2).with_labels({0: 6})
    assert reidentify_by_motion(trial, s, [1], set(), 7, 1) == {}
    wide = dataclasses.replace(trial, options=LabelOptions(reid_gate_mm=6.0))
    assert reidentify_by_motion(wide, s, [1], set(), 7, 1) == {1: 6}
    # An 11-frame gap is beyond reid_max_gap_frames = 10.
    trial = _moving([(0, 5), (15, 20)], [_line(0.0), _line(0.0)], 20)
    assert reidentify_by_motion(trial, LabelState([6, -1]), [1], set(), 15, 1) == {}


def test_two_lost_markers_close_together_are_ambiguous():
    # Markers 5 and 6 lost 2 mm apart; the new track starts between them.
    trial = _moving(
        [(0, 5), (0, 5), (6, 10)],
        [_line(0.0, 0.0), _line(0.0, 2.0), _line(0.0, 0.8)],
        10,
    )
    s = LabelState([5, 6, -1])
    assert reidentify_by_motion(trial, s, [2], set(), 6, 1) == {}
    # Clearly nearer one of them (0.3 mm against 1.7 mm): taken.
    trial = _moving(
        [(0, 5), (0, 5), (6, 10)],
        [_line(0.0, 0.0), _line(0.0, 2.0), _line(0.0, 0.3)],
        10,
    )
    assert reidentify_by_motion(trial, s, [2], set(), 6, 1) == {2: 5}


def test_a_marker_of_the_finger_missing_for_long_may_be_the_one_that_reappears():
    # DIP2 (marker 5) seen once, at frame 0; a track starts at frame 9, 9 mm from it: within
    # the 13 mm gate. TIP2 (6), missing with no track, is 20.2 mm from DIP2 on the template;
    # DIP2 may have moved 9 mm since, so TIP2 may be 11.2 mm from its prediction, and 9 mm
    # is not clearly nearer (ratio 0.5).
    hand_and_pip = {0, 1, 2, 3, 4}
    trial = _moving([(0, 1), (9, 12)], [_line(0.0), _line(0.0, 9.0)], 12)
    s = LabelState.unlabelled(2).with_labels({0: 5})
    assert reidentify_by_motion(trial, s, [1], hand_and_pip, 9, 1) == {}
    # With TIP2 seen in that frame, continuity speaks.
    assert reidentify_by_motion(trial, s, [1], hand_and_pip | {6}, 9, 1) == {1: 5}
    # 2 mm from the prediction is clearly nearer.
    trial = _moving([(0, 1), (9, 12)], [_line(0.0), _line(0.0, 2.0)], 12)
    assert reidentify_by_motion(trial, s, [1], hand_and_pip, 9, 1) == {1: 5}


def test_displace_takes_the_label_from_a_short_fragment_inside():
    # Track 1 (frames 3-6) holds marker 4; track 2 (frames 2-12) is the marker's own track.
    tracks = tracks_of([(0, 20), (3, 6), (2, 12)])
    trial = trial_of([frame(np.zeros((3, 3)))] * 20, tracks)
    s = LabelState([0, 4, -1]).replace(key_frame=0)
    s2 = displace(trial, s, 2, 4)
    assert s2.track_label.tolist() == [0, -1, 4] and s2.banned == {(1, 4)}
    # A fragment seen at the key frame keeps its label.
    s4 = s.replace(key_frame=4)
    assert displace(trial, s4, 2, 4) is s4
    # A longer track is no fragment.
    assert displace(trial, LabelState([4, -1, -1]), 2, 4).track_label.tolist() == [4, -1, -1]


def test_sweep_labels_a_marker_that_comes_back(rng):
    ms = default_markerset()
    X = ms.positions_mm
    tip = ms.index("TIP2")
    T = 20
    frames = []
    for t in range(T):
        vis = np.ones(7, bool)
        vis[tip] = not 5 <= t < 9
        # The hand moves 0.5 mm per frame; the points come in a new order each frame.
        P = X[vis] + [0.5 * t, 0.0, 0.0]
        perm = rng.permutation(len(P))
        frames.append(frame(P[perm], ms.diameters_mm[vis][perm]))
    tracks = link_tracks(frames, TrackOptions(gate_mm=8.0))
    trial = trial_of(frames, tracks, ms)
    assert tracks.n_tracks == 8
    tip_tracks = [k for k in range(8) if tracks.start[k] == 9 or tracks.stop[k] == 5]
    s = LabelState.unlabelled(8).replace(key_frame=0)
    # The key frame's labels, then the sweep.
    at0 = np.nonzero(tracks.point_index[0] >= 0)[0]
    truth0 = {}
    for k in at0:
        p = frames[0].points[tracks.point_index[0, k]]
        truth0[int(k)] = int(np.argmin(np.linalg.norm(X - p, axis=1)))
    s = s.with_labels(truth0)
    out = sweep(trial, s)
    for k in tip_tracks:
        assert out.track_label[k] == tip
    assert (out.track_label >= 0).all() and (out.track_label == tip).sum() == 2
