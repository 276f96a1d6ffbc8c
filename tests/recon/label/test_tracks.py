"""A whole trial: labels along tracks, reappearing markers, broken tracks, dropouts, skin."""

from __future__ import annotations

import numpy as np
import pytest

from recon.label import LabelError, label_tracks
from recon.markerset import builtin_markerset, default_markerset
from recon.match import FramePoints
from recon.track import TrackOptions, link_tracks
from synth_render.fixtures.hands import posed_hand
from synth_render.fixtures.rotations import random_rotation


def _frames_for(ms, rng, T=30, hide=None):
    frames, truth = [], []
    R0 = random_rotation(rng)
    for t in range(T):
        a = np.deg2rad(0.5 * t)
        Rt = R0 @ np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        X = posed_hand(
            ms, flex_deg=(1.5 * t, 2.0 * t, 1.0 * t), rotation=Rt, translation=[t * 1.0, 0.0, 0.0]
        )
        truth.append(X)
        vis = np.ones(len(ms), bool)
        if hide is not None:
            vis &= ~hide(t)
        perm = rng.permutation(np.nonzero(vis)[0])
        n = len(perm)
        frames.append(
            FramePoints(X[perm], np.zeros(n), np.zeros((n, 4), int), ms.diameters_mm[perm])
        )
    return frames, np.array(truth)


def test_labels_carry_along_tracks_and_reappearing_marker(rng):
    ms = default_markerset()
    tip, rwra = ms.index("TIP2"), ms.index("RWRA")

    def hide(t):
        h = np.zeros(len(ms), bool)
        h[tip] = 10 <= t < 15  # a gap in the middle
        h[rwra] = t < 3  # missing at the start
        return h

    frames, truth = _frames_for(ms, rng, hide=hide)
    tracks = link_tracks(frames, TrackOptions(gate_mm=8.0))
    lab = label_tracks(tracks, frames, ms)
    assert lab.positions.shape == (30, 7, 3) and lab.never_found == ()
    seen = np.isfinite(lab.positions[..., 0])
    assert seen.sum() == sum(len(f) for f in frames) and lab.unlabelled_points == 0
    assert np.nanmax(np.abs(lab.positions - truth)) < 1e-9
    assert not seen[10:15, tip].any() and seen[15:, tip].all() and seen[3:, rwra].all()


def test_user_labelled_first_frame_overrides(rng):
    ms = default_markerset()
    frames, truth = _frames_for(ms, rng, T=5)
    tracks = link_tracks(frames)
    # The user swaps DIP2 and PIP2 on purpose: the user's labels win.
    i_dip, i_pip = ms.index("DIP2"), ms.index("PIP2")
    initial = {name: truth[0, k] for k, name in enumerate(ms.markers)}
    initial["DIP2"], initial["PIP2"] = truth[0, i_pip], truth[0, i_dip]
    lab = label_tracks(tracks, frames, ms, initial=initial)
    np.testing.assert_allclose(lab.positions[:, i_dip], truth[:, i_pip])


def test_unfittable_marker_set_says_so(rng):
    ms = default_markerset()
    frames = [
        FramePoints(
            rng.uniform(-500, 500, (2, 3)), np.zeros(2), np.zeros((2, 4), int), np.full(2, np.nan)
        )
        for _ in range(3)
    ]
    with pytest.raises(LabelError, match="could not fit its hand markers"):
        label_tracks(link_tracks(frames), frames, ms)
    four = builtin_markerset("right_hand_four_finger")
    frames7, _ = _frames_for(ms, rng, T=3)
    # Seven markers cannot satisfy the 18-marker set; the missing ones are named.
    lab = label_tracks(
        link_tracks(frames7),
        frames7,
        four,
        initial={
            n: p
            for n, p in zip(ms.markers, _frames_for(ms, rng, T=1)[1][0], strict=True)
            if n in four.markers
        },
    )
    assert "TIP5" in lab.never_found


def test_every_track_breaks_each_frame_strong_flexion(rng):
    """Sparse frames of a full flexion (tracks cannot link): labels from geometry alone, with
    joint centres 8 mm below the markers so marker distances change by > 10 mm."""
    ms = default_markerset()
    frames, truth = [], []
    R0 = random_rotation(rng)
    for f in np.linspace(0, 85, 6):
        X = posed_hand(ms, flex_deg=(f, f, 0.7 * f), rotation=R0, marker_offset_mm=8.0)
        perm = rng.permutation(7)
        truth.append(X)
        frames.append(
            FramePoints(X[perm], np.zeros(7), np.zeros((7, 4), int), ms.diameters_mm[perm])
        )
    tracks = link_tracks(frames, TrackOptions(gate_mm=3.0))
    lab = label_tracks(tracks, frames, ms)
    np.testing.assert_allclose(lab.positions, np.array(truth), atol=1e-9)


def test_dropouts_and_strays_over_a_long_trial(rng):
    """600 frames of flexion cycles with 3 % random dropouts per marker (tracks break every
    ~30 frames) and stray points: continuity re-identification keeps the labels right."""
    ms = default_markerset()
    R0 = random_rotation(rng)
    frames, truth = [], []
    for t in range(600):
        f = 40 * (1 - np.cos(2 * np.pi * t / 240))
        X = posed_hand(
            ms,
            flex_deg=(f, f, 0.7 * f),
            rotation=R0,
            marker_offset_mm=8.0,
            translation=[20 * np.sin(t / 100), 0, 0],
        )
        vis = rng.random(7) > 0.03
        strays = rng.uniform(-200, 200, (int(rng.integers(0, 3)), 3))
        pts = np.vstack([X[vis], strays])
        perm = rng.permutation(len(pts))
        d = np.r_[ms.diameters_mm[vis], np.full(len(strays), 6.0)][perm]
        frames.append(FramePoints(pts[perm], np.zeros(len(pts)), np.zeros((len(pts), 4), int), d))
        truth.append(X)
    lab = label_tracks(link_tracks(frames, TrackOptions(gate_mm=8.0)), frames, ms)
    err = np.linalg.norm(lab.positions - np.array(truth), axis=-1)
    n_true = sum(len(f) for f in frames) - lab.unlabelled_points
    assert np.isfinite(err).sum() == n_true
    assert (err > 1e-6).sum() <= 2  # (almost) never a wrong label
    assert np.isfinite(err).sum() >= 0.97 * 0.97 * 600 * 7  # (almost) every true point labelled


def _skin_frames(ms, rng, T=480):
    """Flexion cycles to 90° where skin hides TIP2 (beyond 50°) and DIP2 (beyond 65°) for
    tens of frames; in the 12° before hiding a marker is partly hidden and seen as one or two
    small two-view fragments ~2 mm off (as blobs cut by a finger's skin), and now and then a
    small fragment appears beside PIP2 (so its track breaks and restarts while the fragment
    is still tracked)."""
    tip, dip, pip = (ms.index(n) for n in ("TIP2", "DIP2", "PIP2"))
    R0 = random_rotation(rng)
    frames, truth, real = [], [], []
    for t in range(T):
        f = 45 * (1 - np.cos(2 * np.pi * t / 160))
        X = posed_hand(
            ms,
            flex_deg=(f, f, 0.7 * f),
            rotation=R0,
            marker_offset_mm=8.0,
            translation=[20 * np.sin(t / 100), 0, 0],
        )
        truth.append(X)
        pts, diam, views = [], [], []
        seen = np.zeros(len(ms), bool)
        for m in range(len(ms)):
            hide_at = {tip: 50.0, dip: 65.0}.get(m)
            if hide_at is not None and f > hide_at:
                continue
            if hide_at is not None and f > hide_at - 12:
                for _ in range(int(rng.integers(1, 3))):
                    d = rng.normal(size=3)
                    pts.append(X[m] + d * rng.uniform(1.5, 3.0) / np.linalg.norm(d))
                    diam.append(rng.uniform(1.5, 4.4))
                    views.append(2)
                continue
            seen[m] = True
            pts.append(X[m])
            diam.append(ms.diameters_mm[m])
            views.append(int(rng.integers(2, 5)) if m in (tip, dip, pip) else 4)
        if 30 < f < 60 and rng.random() < 0.3:
            d = rng.normal(size=3)
            pts.append(X[pip] + 2.0 * d / np.linalg.norm(d))
            diam.append(3.0)
            views.append(2)
        pts = np.array(pts)
        perm = rng.permutation(len(pts))
        blob = np.zeros((len(pts), 4), int)
        for i, v in enumerate(np.array(views)[perm]):
            blob[i, v:] = -1
        frames.append(FramePoints(pts[perm], np.zeros(len(pts)), blob, np.array(diam)[perm]))
        real.append(seen)
    return frames, np.array(truth), np.array(real)


@pytest.mark.parametrize("case", [0, 2])
def test_skin_occlusion_partial_fragments_never_take_a_finger_label(case):
    """A skinned capture, without rendering: finger markers vanish behind the skin for tens
    of frames and come back, partly hidden markers show as small fragments ~2 mm off, and a
    fragment beside PIP2 makes its track break and restart. Every labelled sample is the
    true marker (no fragment nor neighbour takes a label), and every frame where a marker is
    seen whole is labelled."""
    ms = default_markerset()
    rng = np.random.default_rng(case)
    frames, truth, real = _skin_frames(ms, rng)
    lab = label_tracks(link_tracks(frames, TrackOptions(gate_mm=8.0)), frames, ms)
    err = np.linalg.norm(lab.positions - truth, axis=-1)
    labelled = np.isfinite(err)
    assert np.all(err[labelled] < 1e-9), "a fragment or a neighbour took a label"
    assert not labelled[~real].any()
    coverage = labelled.sum(axis=0) / real.sum(axis=0)
    assert coverage.min() >= 0.99, dict(zip(ms.markers, coverage.round(3), strict=True))
    assert lab.partial_points > 0  # fragments were met (and left out), not avoided
