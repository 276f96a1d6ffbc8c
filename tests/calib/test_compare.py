"""Aligning one calibration's world frame to a reference rig's, and per-camera errors."""

import dataclasses

import numpy as np
import pytest

from calib.compare import align_rigs, calibration_errors
from calib.rig import Rig, UnknownCameraError
from calib.transform import RigidTransform
from synth_render.rig_generator import RigSpec, make_rig


def _moved(rig: Rig, world2_from_world: RigidTransform, scale: float = 1.0) -> Rig:
    """The same cameras described in another world frame (and optionally scaled)."""
    world_from_world2 = world2_from_world.inverse()
    cams = []
    for cam in rig.cameras:
        c = cam.cam_from_world @ world_from_world2
        cams.append(
            dataclasses.replace(
                cam, cam_from_world=RigidTransform(c.rotation, c.translation * scale)
            )
        )
    return Rig(cameras=tuple(cams), metadata=rig.metadata)


def test_alignment_removes_the_gauge_exactly(rng):
    true = make_rig(RigSpec())
    gauge = RigidTransform.from_rvec(rng.normal(size=3), rng.normal(scale=300, size=3))
    est = _moved(true, gauge)
    al = align_rigs(est, true)
    assert al.scale == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(al.true_from_est.matrix, gauge.inverse().matrix, atol=1e-9)
    errs = calibration_errors(est, true, al)
    assert [e.name for e in errs] == list(true.names)
    assert max(e.rotation_deg for e in errs) < 1e-9
    assert max(e.position_mm for e in errs) < 1e-9
    assert max(abs(e.focal_pct) for e in errs) < 1e-12


def test_known_errors_are_measured():
    true = make_rig(RigSpec())
    cams = list(true.cameras)
    bump = RigidTransform.from_rvec([0.0, np.deg2rad(0.5), 0.0], [0.0, 0.0, 0.0])
    K = cams[0].K.copy()
    K[0, 0] *= 1.01
    K[1, 1] *= 1.01
    cams[0] = dataclasses.replace(cams[0], cam_from_world=bump @ cams[0].cam_from_world, K=K)
    est = Rig(cameras=tuple(cams), metadata=true.metadata)
    errs = calibration_errors(est, true, align_rigs(est, true))
    assert errs[0].focal_pct == pytest.approx(1.0, abs=1e-9)
    assert 0.3 < errs[0].rotation_deg < 0.6  # the alignment spreads part of it over the rig
    scaled = _moved(true, RigidTransform.identity(), scale=1.002)
    assert align_rigs(scaled, true).scale == pytest.approx(1 / 1.002, rel=1e-9)


def test_cameras_are_matched_by_name(rng):
    true = make_rig(RigSpec())
    gauge = RigidTransform.from_rvec(rng.normal(size=3), rng.normal(scale=300, size=3))
    shuffled = list(_moved(true, gauge).cameras)[::-1]
    # a list of cameras in another order is as good as a Rig; the alignment defaults
    errs = calibration_errors(shuffled, list(true.cameras))
    assert [e.name for e in errs] == list(true.names)
    assert max(e.position_mm for e in errs) < 1e-9
    with pytest.raises(UnknownCameraError):
        align_rigs(shuffled[1:], true)
