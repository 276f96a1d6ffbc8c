import numpy as np
import pytest

from estimate.wrist_frame import Hand, check_hand, wrist_frame
from synth_render.fixtures.trials import synthetic_trial


@pytest.mark.parametrize("side", ["right", "left"])
def test_frame_recovers_the_model_wrist_coordinates(side, rng):
    traj, model, angles, (R, t) = synthetic_trial(side=side, rng=rng)
    frame = wrist_frame(traj.marker("RWRA"), traj.marker("RWRB"), traj.marker("MCP3"), side)
    # Orthonormal, right-handed, and equal to the motion that made the data.
    RtR = np.einsum("tji,tjk->tik", frame.world_from_wrist_R, frame.world_from_wrist_R)
    np.testing.assert_allclose(RtR, np.broadcast_to(np.eye(3), RtR.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(frame.world_from_wrist_R), 1.0, atol=1e-12)
    np.testing.assert_allclose(frame.world_from_wrist_R, R, atol=1e-10)
    np.testing.assert_allclose(frame.origin, t, atol=1e-9)
    tip = frame.to_wrist(traj.marker("TIP2"))
    np.testing.assert_allclose(tip, model.markers_wrist(angles)["TIP2"], atol=1e-9)
    # x dorsal, y distal: the straight finger's MCP2 lies distal, the flexed tip palmar.
    assert tip[0, 1] > 100 and tip[-1, 0] < -30
    round_trip = frame.to_world(frame.to_wrist(traj.positions))
    np.testing.assert_allclose(round_trip, traj.positions, atol=1e-9)


@pytest.mark.parametrize(
    ("data_side", "flag", "looks", "agrees"),
    [
        ("right", "right", Hand.RIGHT, True),
        ("left", "left", Hand.LEFT, True),
        ("left", "right", Hand.LEFT, False),
        ("right", "left", Hand.RIGHT, False),
    ],
)
def test_hand_check(data_side, flag, looks, agrees, rng):
    traj, *_ = synthetic_trial(side=data_side, rng=rng)
    frame = wrist_frame(traj.marker("RWRA"), traj.marker("RWRB"), traj.marker("MCP3"), flag)
    check = check_hand(frame.to_wrist(traj.marker("TIP2")), flag)
    assert check.looks_like is looks
    assert check.agrees is agrees
    if not agrees:
        assert "RWRA and RWRB are swapped" in check.message
        assert check.tip_dx_mm > 20


def test_hand_check_is_undetermined_without_flexion(rng):
    traj, *_ = synthetic_trial(angles_deg=np.zeros((50, 3)), rng=rng)
    frame = wrist_frame(traj.marker("RWRA"), traj.marker("RWRB"), traj.marker("MCP3"))
    check = check_hand(frame.to_wrist(traj.marker("TIP2")), "right")
    assert check.looks_like is None and check.agrees is None
    assert "too little" in check.message


def test_shape_errors_name_the_argument():
    with pytest.raises(ValueError, match=r"rwrb: expected shape \(T, 3\), got \(4, 2\)"):
        wrist_frame(np.zeros((4, 3)), np.zeros((4, 2)), np.zeros((4, 3)))
