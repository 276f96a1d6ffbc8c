"""Marker and joint-centre errors against the truth (the rig alignment is calib.compare's)."""

import dataclasses

import numpy as np

import calib.compare
from calib.rig import Rig
from calib.transform import RigidTransform
from synth_render import truth_compare
from synth_render.rig_generator import RigSpec, make_rig
from synth_render.truth_compare import align_rigs, centre_errors, marker_errors


def test_rig_comparison_is_calibs():
    for name in ("align_rigs", "calibration_errors", "RigAlignment", "CameraError"):
        assert getattr(truth_compare, name) is getattr(calib.compare, name)


def test_marker_errors_after_the_gauge_alignment(rng):
    true = make_rig(RigSpec())
    gauge = RigidTransform.from_rvec(rng.normal(size=3), rng.normal(scale=300, size=3))
    est = Rig(
        cameras=tuple(
            dataclasses.replace(cam, cam_from_world=cam.cam_from_world @ gauge.inverse())
            for cam in true.cameras
        )
    )
    al = align_rigs(est, true)
    pts = rng.normal(scale=100, size=(5, 2, 3))
    merr = marker_errors(["a", "b"], gauge.apply(pts), pts, al)
    assert max(m.rms_mm for m in merr) < 1e-9 and merr[0].coverage == 1.0


def test_centre_errors_are_planar_rms():
    true = np.zeros((4, 4, 3))
    est = true.copy()
    est[:, 1, 0] = 0.3  # DIP off by 0.3 mm in x
    est[:, 2, 2] = 5.0  # PIP off in z only: not counted (the method is planar)
    est[0, 3] = np.nan  # a frame without an estimate is skipped
    np.testing.assert_allclose(centre_errors(est, true), [0.3, 0.0, 0.0])
