"""Marker diameters learned from the trial: the size classes from the points before any label,
each marker's own after; the labelling with markers of other sizes than declared; the markers
never found and why."""

from __future__ import annotations

import numpy as np
import pytest

from recon.label import LabelError, LabelOptions, label_tracks
from recon.label.diameters import learn_diameters, reliable_point_diameters
from recon.markerset import default_markerset
from recon.match import FramePoints
from recon.track import TrackOptions, link_tracks
from synth_render.fixtures.hands import posed_hand
from synth_render.fixtures.rotations import random_rotation
from tests.recon.label.cases import frame

MS = default_markerset()  # RWRA RWRB 10 mm; MCP3 MCP2 PIP2 DIP2 TIP2 6 mm
WRIST = np.array([n in ("RWRA", "RWRB") for n in MS.markers])


def _sized(finger_mm, wrist_mm):
    return np.where(WRIST, wrist_mm, finger_mm)


def _frames(diameters, T=30, views=4):
    """T frames of the seven markers (points anywhere: only their diameters matter here)."""
    return [frame(np.arange(21.0).reshape(7, 3) + t, diameters, views) for t in range(T)]


@pytest.mark.parametrize(("finger_mm", "wrist_mm"), [(6, 10), (5, 10), (6, 8), (4.5, 7.5)])
def test_size_classes_are_learned_from_the_points(finger_mm, wrist_mm):
    learned = learn_diameters(_frames(_sized(finger_mm, wrist_mm)), MS, LabelOptions())
    np.testing.assert_allclose(learned.observed_mm, _sized(finger_mm, wrist_mm))
    np.testing.assert_allclose(learned.prior_mm, _sized(finger_mm, wrist_mm))
    np.testing.assert_array_equal(learned.declared_mm, MS.diameters_mm)
    assert learned.n_points == 30 * 7


def test_partly_hidden_points_and_two_view_points_do_not_pull_the_classes_down(rng):
    frames = []
    for _ in range(40):
        d = _sized(5.0, 8.0) + rng.normal(0, 0.02, 7)
        d[rng.random(7) < 0.2] *= 0.6  # a fifth partly hidden
        views = np.full(7, 4)
        frames.append(frame(np.zeros((7, 3)), d, views))
        # a ghost seen by two cameras, tiny, in every frame: not counted
        frames.append(frame(np.zeros((1, 3)), [2.0], 2))
    learned = learn_diameters(frames, MS, LabelOptions())
    np.testing.assert_allclose(learned.observed_mm, _sized(5.0, 8.0), atol=0.05)


def test_classes_seen_unevenly_are_learned():
    # The wrist markers in every frame, the finger markers in one frame of four.
    frames = [
        frame(
            np.zeros((7 if t % 4 == 0 else 2, 3)),
            _sized(5, 8)[np.argsort(~WRIST)][: 7 if t % 4 == 0 else 2],
        )
        for t in range(80)
    ]
    learned = learn_diameters(frames, MS, LabelOptions())
    np.testing.assert_allclose(learned.observed_mm, _sized(5, 8))


def test_too_few_points_or_hostile_diameters_keep_the_declared_ones():
    few = learn_diameters(_frames(_sized(5, 8), T=5), MS, LabelOptions())  # 35 < 2 × 20 points
    assert np.isnan(few.observed_mm).all()
    np.testing.assert_array_equal(few.prior_mm, MS.diameters_mm)
    bad = [frame(np.zeros((4, 3)), [np.nan, np.inf, -3.0, 0.0]) for _ in range(30)]
    bad += [FramePoints(np.zeros((0, 3)), np.zeros(0), np.zeros((0, 4), int), np.zeros(0))]
    assert reliable_point_diameters(bad, 3).size == 0
    np.testing.assert_array_equal(
        learn_diameters(bad, MS, LabelOptions()).prior_mm, MS.diameters_mm
    )


def test_the_prior_stays_within_its_range_and_mismatches_are_named():
    learned = learn_diameters(_frames(_sized(3.0, 10.0)), MS, LabelOptions())
    np.testing.assert_allclose(learned.observed_mm, _sized(3.0, 10.0))
    np.testing.assert_allclose(learned.prior_mm, _sized(0.7 * 6, 10.0))  # diameter_prior_range
    assert learned.mismatch(MS, (0.85, 1.15)) == (
        "the points found are 3.0 mm across where the marker set declares 6 mm for "
        "MCP3, MCP2, PIP2, DIP2, TIP2"
    )
    assert learned.mismatch(MS, (0.4, 1.15)) == ""
    ok = learn_diameters(_frames(_sized(5.4, 10.5)), MS, LabelOptions())  # 0.9 and 1.05
    assert ok.mismatch(MS, (0.85, 1.15)) == ""


def _moving_frames(diameters, rng, T=30):
    frames, truth = [], []
    R0 = random_rotation(rng)
    for t in range(T):
        X = posed_hand(MS, flex_deg=(1.5 * t, 2.0 * t, 1.0 * t), rotation=R0, translation=[t, 0, 0])
        perm = rng.permutation(len(MS))
        truth.append(X)
        frames.append(FramePoints(X[perm], np.zeros(7), np.zeros((7, 4), int), diameters[perm]))
    return frames, np.array(truth)


@pytest.mark.parametrize(("finger_mm", "wrist_mm"), [(4.5, 10.0), (6.0, 7.5), (7.5, 12.5)])
def test_markers_of_other_sizes_are_labelled(rng, finger_mm, wrist_mm):
    frames, truth = _moving_frames(_sized(finger_mm, wrist_mm), rng)
    lab = label_tracks(link_tracks(frames, TrackOptions(gate_mm=8.0)), frames, MS)
    assert lab.never_found == () and lab.partial_points == 0
    assert np.isfinite(lab.positions).all()
    assert np.abs(lab.positions - truth).max() < 1e-9
    np.testing.assert_allclose(lab.diameters_mm, _sized(finger_mm, wrist_mm))


def test_a_hand_fit_that_fails_for_diameters_names_them(rng):
    frames, _ = _moving_frames(_sized(3.0, 5.0), rng)  # half the declared size
    with pytest.raises(LabelError) as info:
        label_tracks(link_tracks(frames, TrackOptions(gate_mm=8.0)), frames, MS)
    assert str(info.value) == (
        "marker set right-hand-7: could not fit its hand markers (RWRA, RWRB, MCP3, MCP2) to "
        "any of 30 frames tried: the points found are 3.0 mm across where the marker set "
        "declares 6 mm for MCP3, MCP2, PIP2, DIP2, TIP2, and 5.0 mm across where it declares "
        "10 mm for RWRA, RWRB; correct diameter_mm in the marker set"
    )


def test_a_marker_smaller_than_its_size_class_is_measured(rng):
    d = _sized(6.0, 10.0)
    d[MS.index("RWRB")] = 8.0  # a fifth smaller than the other wrist marker
    frames, truth = _moving_frames(d, rng)
    lab = label_tracks(link_tracks(frames, TrackOptions(gate_mm=8.0)), frames, MS)
    assert lab.never_found == () and lab.partial_points == 0
    assert np.abs(lab.positions - truth).max() < 1e-9
    np.testing.assert_allclose(lab.diameters_mm, d)


def test_a_marker_whose_samples_are_all_partly_hidden_is_never_found(rng):
    d = _sized(6.0, 10.0)
    d[MS.index("RWRB")] = 6.5  # always much smaller than the wrist markers' 10 mm
    frames, truth = _moving_frames(d, rng)
    lab = label_tracks(link_tracks(frames, TrackOptions(gate_mm=8.0)), frames, MS)
    assert lab.never_found == ("RWRB",)
    assert lab.never_found_reasons == {
        "RWRB": "all 30 samples left out: 30 partly hidden (under 0.85 × 8.0 mm across)"
    }
    assert np.isnan(lab.positions[:, MS.index("RWRB")]).all()
    others = [m for m in range(7) if MS.markers[m] != "RWRB"]
    assert np.abs(lab.positions[:, others] - truth[:, others]).max() < 1e-9
