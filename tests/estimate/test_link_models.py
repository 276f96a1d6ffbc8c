import numpy as np
import pytest

from estimate.directions import marker_links
from estimate.link_models import LinkFunction, evaluate_links, paper_directions
from synth_render.finger import FingerGeometry, planar_finger
from synth_render.fixtures.trials import flexion_angles

GEOMETRY = FingerGeometry()
TRUE_D = np.array(GEOMETRY.d_mm)
TRUE_L = np.array(GEOMETRY.L_mm)


@pytest.fixture(scope="module")
def pose():
    return planar_finger(GEOMETRY, flexion_angles(120, start_deg=(-10.0, -5.0, -15.0)))


@pytest.mark.parametrize("model", ["paper", "consistent"])
@pytest.mark.parametrize("reference", ["axis", "mid"])
def test_jacobian_matches_central_differences(pose, model, reference):
    d = np.array([5.5, 9.5, 11.0])
    ev = evaluate_links(pose.markers, d, model, reference)
    h = 1e-6
    fd = np.empty_like(ev.jacobian)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        plus = evaluate_links(pose.markers, d + e, model, reference).lengths
        minus = evaluate_links(pose.markers, d - e, model, reference).lengths
        fd[:, :, k] = (plus - minus) / (2 * h)
    np.testing.assert_allclose(ev.jacobian, fd, atol=1e-7)
    assert ev.lengths.shape == (120, 3) and ev.centres.shape == (120, 4, 2)


def test_consistent_model_inverts_the_bone_bisector_markers_exactly(pose):
    ev = evaluate_links(pose.markers, TRUE_D, "consistent", "axis")
    np.testing.assert_allclose(ev.centres, pose.centres, atol=1e-9)
    np.testing.assert_allclose(ev.lengths, np.broadcast_to(TRUE_L, ev.lengths.shape), atol=1e-9)
    assert ev.max_constraint_mm < 1e-9


def test_paper_model_is_eq13_and_biased_on_bone_bisector_markers(pose):
    ev = evaluate_links(pose.markers, TRUE_D, "paper", "axis")
    u = paper_directions(pose.markers, "axis")
    links = marker_links(pose.markers)
    D = np.concatenate([[0.0], TRUE_D])
    U = np.concatenate([np.zeros((u.shape[0], 1, 2)), u], axis=1)
    L_vec = links + D[None, :3, None] * U[:, :3] - D[None, 1:, None] * U[:, 1:]  # eq 13
    np.testing.assert_allclose(ev.lengths, np.linalg.norm(L_vec, axis=2), atol=1e-12)
    # With the true |d| the paper's directions miss the true centres by up to about a mm.
    miss = np.linalg.norm(ev.centres - pose.centres, axis=2).max()
    assert 0.2 < miss < 2.0


def test_link_function_warm_start_gives_the_same_answer_as_a_cold_start(pose):
    f = LinkFunction(pose.markers, "consistent", "mid")
    for d in ([5.0, 9.0, 12.0], [3.0, 12.0, 16.0], [5.0, 9.0, 12.0]):
        warm = f(np.array(d))
        cold = evaluate_links(pose.markers, np.array(d), "consistent", "mid")
        np.testing.assert_allclose(warm.lengths, cold.lengths, atol=1e-9)
        np.testing.assert_allclose(warm.jacobian, cold.jacobian, atol=1e-9)


def test_bad_inputs():
    with pytest.raises(ValueError, match=r"d: expected shape \(3\), got \(2,\)"):
        evaluate_links(np.zeros((5, 4, 2)), [1.0, 2.0])
    with pytest.raises(ValueError, match="'sideways' is not a valid LinkModel"):
        evaluate_links(np.ones((5, 4, 2)), [1.0, 2.0, 3.0], model="sideways")
