"""Hand fit: anchors, the size cue, the clipped similarity fit and the hypotheses."""

from __future__ import annotations

import numpy as np
import pytest

from recon.label import LabelOptions
from recon.label.handfit import HandFit, HandPose, anchor_triple, fit_hand, fit_pose, size_cost
from recon.markerset import default_markerset
from synth_render.fixtures.rotations import random_rotation


def test_anchor_triple_is_the_farthest_pair_then_the_farthest_from_their_line():
    tmpl = np.array([[0.0, 0, 0], [50, 5, 0], [100, 0, 0], [50, -30, 0]])
    assert anchor_triple(tmpl) == [0, 2, 3]
    ms = default_markerset()
    hand = ms.hand_indices
    # RWRA-MCP3 is the longest span of the default hand; MCP2 is off the line.
    assert [ms.markers[hand[k]] for k in anchor_triple(ms.positions_mm[hand])] == [
        "RWRB",
        "MCP2",
        "RWRA",
    ]


def test_size_cost_ignores_unknown_diameters():
    np.testing.assert_array_equal(size_cost(np.array([6.0, np.nan, 10.0]), 6.0), [0, 0, 4])


def test_fit_pose_recovers_a_similarity_and_clips_the_scale(rng):
    R = random_rotation(rng)
    src = rng.normal(0, 50, (6, 3))
    dst = 1.1 * src @ R.T + [10.0, -5.0, 3.0]
    pose, rms = fit_pose(src, dst, (0.8, 1.25))
    assert pose.scale == pytest.approx(1.1, abs=1e-12) and rms < 1e-9
    np.testing.assert_allclose(pose.rotation, R, atol=1e-12)
    np.testing.assert_allclose(pose.place(src), dst, atol=1e-9)
    np.testing.assert_allclose(pose.to_hand(dst), src, atol=1e-9)
    # Four points 10 mm from their centroid, scaled 1.5 but clipped to 1.25: each ends
    # 0.25 × 10 mm off.
    sq = np.array([[10.0, 0, 0], [-10, 0, 0], [0, 10, 0], [0, -10, 0]])
    pose, rms = fit_pose(sq, 1.5 * sq @ R.T, (0.8, 1.25))
    assert pose.scale == 1.25 and rms == pytest.approx(2.5, abs=1e-9)


def _moved_hand(rng, scale=1.0):
    ms = default_markerset()
    R = random_rotation(rng)
    t = np.array([100.0, -40.0, 700.0])
    return ms, R, t, scale * ms.positions_mm @ R.T + t


def test_hypotheses_find_the_hand_among_strays(rng):
    ms, R, t, X = _moved_hand(rng, scale=1.1)
    hand = ms.hand_indices
    strays = X[hand].mean(axis=0) + np.array([[0.0, 0, 60], [40, 40, 0]])
    pts = np.vstack([strays, X[hand]])  # the hand markers are points 2..5
    diam = np.r_[6.0, 10.0, ms.diameters_mm[hand]]
    found = fit_hand(pts, diam, ms, {}, np.ones(len(pts), bool), LabelOptions())
    assert isinstance(found, HandFit)
    assert dict(found.assignment) == {int(m): 2 + k for k, m in enumerate(hand)}
    assert found.pose.scale == pytest.approx(1.1, abs=1e-9)
    np.testing.assert_allclose(found.pose.rotation, R, atol=1e-9)
    np.testing.assert_allclose(found.pose.translation, t, atol=1e-6)


def test_three_fixed_hand_markers_give_the_pose_without_hypotheses(rng):
    ms, _, _, X = _moved_hand(rng)
    hand = [int(m) for m in ms.hand_indices]
    fixed = {m: k for k, m in enumerate(hand[:3])}
    pts = X[hand]
    found = fit_hand(
        pts, np.full(4, np.nan), ms, fixed, np.array([0, 0, 0, 1], bool), LabelOptions()
    )
    assert isinstance(found, HandFit) and dict(found.assignment) == {}
    np.testing.assert_allclose(found.pose.place(ms.positions_mm), X, atol=1e-9)


def test_the_scale_range_holds_for_the_final_fit(rng):
    """A hand 20 % larger than the template, fitted with the scale held within ±5 %: the pose
    the fingers are labelled with keeps to that range."""
    ms, _, _, X = _moved_hand(rng, scale=1.2)
    hand = ms.hand_indices
    opt = LabelOptions(scale_range=(0.95, 1.05))
    found = fit_hand(X[hand], ms.diameters_mm[hand], ms, {}, np.ones(4, bool), opt)
    assert isinstance(found, HandFit) and len(found.assignment) >= 3
    assert found.pose.scale == 1.05


def test_no_hand_says_why(rng):
    ms, _, _, X = _moved_hand(rng)
    opt = LabelOptions()
    two = X[:2]
    assert fit_hand(two, np.full(2, np.nan), ms, {}, np.ones(2, bool), opt) == (
        "fewer than 3 candidate hand points"
    )
    far = np.array([[0.0, 0, 0], [1000, 0, 0], [0, 1000, 0]])
    assert fit_hand(far, np.full(3, np.nan), ms, {}, np.ones(3, bool), opt) == (
        "no point triple matches the hand's shape"
    )


def test_hand_pose_is_frozen():
    pose = HandPose(1.0, np.eye(3), np.zeros(3))
    with pytest.raises(AttributeError):
        pose.scale = 2.0  # type: ignore[misc]
