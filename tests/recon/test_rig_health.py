"""Rig health: a camera that moved since the calibration is named by the reconstruction, with
its residual in this capture against the calibration's; a rig that fits says nothing."""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
import pytest

from calib.rig import RigMetadata
from calib.transform import RigidTransform
from recon.frames import Capture
from recon.markerset import default_markerset
from recon.options import ReconOptions
from recon.pipeline import reconstruct
from recon.rig_health import CameraResidual, rig_health_warnings
from synth_render.fixtures.hands import hand_motion
from synth_render.fixtures.images import disc_frames
from synth_render.fixtures.rigs import four_camera_rig

OPT = ReconOptions(progress=False, workers=1)
CALIBRATION_PX = {"cam0": 0.03, "cam1": 0.03, "cam2": 0.03, "cam3": 0.03}


@pytest.fixture(scope="module")
def capture():
    """Twelve frames filmed by the true rig, and that rig as its calibration described it."""
    rig = four_camera_rig()
    ms = default_markerset()
    X = hand_motion(ms, 12)
    rig = replace(rig, metadata=RigMetadata(camera_rms_px=CALIBRATION_PX))
    return rig, ms, Capture.from_arrays(disc_frames(rig, X, ms.diameters_mm))


def _turned(rig, name: str, deg: float):
    """``rig`` with camera ``name`` tilted by ``deg`` about its x axis (as if it had been
    knocked after the calibration: the footage was filmed by the true rig)."""
    cams = []
    for c in rig.cameras:
        if c.name == name:
            turn = RigidTransform.from_rvec(np.array([np.deg2rad(deg), 0.0, 0.0]), np.zeros(3))
            c = replace(c, cam_from_world=turn @ c.cam_from_world)
        cams.append(c)
    return replace(rig, cameras=tuple(cams))


def test_a_rig_that_fits_says_nothing(capture, caplog):
    rig, ms, cap = capture
    with caplog.at_level(logging.WARNING, logger="recon"):
        res = reconstruct(cap, rig, ms, OPT)
    assert "may have moved" not in caplog.text
    got = res.summary.camera_residual_px
    assert set(got) == set(rig.names) and max(got.values()) < 0.1
    assert res.summary.camera_calibration_px == CALIBRATION_PX
    assert "camera residuals (px, points seen by 3+ cameras; at calibration): cam0 " in (
        res.summary.format()
    )
    assert res.summary.to_dict()["camera_residual_px"]["cam2"] == got["cam2"]


def test_a_turned_camera_is_named(capture, caplog):
    rig, ms, cap = capture
    moved = _turned(rig, "cam1", 0.1)  # 1.6 px at f = 900 px
    with caplog.at_level(logging.WARNING, logger="recon"):
        res = reconstruct(cap, moved, ms, OPT)
    got = res.summary.camera_residual_px
    # its views against the others': about its 1.6 px turn; the others' less
    assert got["cam1"] == pytest.approx(1.57, abs=0.2) and got["cam1"] == max(got.values())
    warned = [r.getMessage() for r in caplog.records if "may have moved" in r.getMessage()]
    assert len(warned) == 1 and warned[0].startswith("camera cam1: reprojection residual 1.")
    assert "against 0.03 px at calibration (the other cameras'" in warned[0]
    assert "follow from it" in warned[0] and "jcor sync" in warned[0]


def test_warning_rules():
    ok, off, few = CameraResidual(0.05, 500), CameraResidual(0.9, 500), CameraResidual(5.0, 3)
    names = ("a", "b", "c", "d")
    cal = {"a": 0.04, "b": 0.04, "c": 0.04}
    # b off against its calibration, d nearly as far off against the others' median: both
    (out,) = rig_health_warnings(names, [ok, off, ok, CameraResidual(0.8, 500)], cal)
    assert out.startswith("cameras b, d: reprojection residuals in this capture well above")
    assert "b 0.90 px (0.04 at calibration)" in out and "the other cameras' median" in out
    # one camera far worse than the rest: it alone
    (one,) = rig_health_warnings(
        names, [CameraResidual(0.5, 500), CameraResidual(1.6, 500), ok, ok], cal
    )
    assert one.startswith("camera b: reprojection residual 1.60 px") and "0.04 px at" in one
    assert "(the other cameras' 0.05-0.50 px follow from it)" in one
    assert rig_health_warnings(names, [ok, ok, ok, ok], cal) == []
    assert rig_health_warnings(names, [ok, ok, few, ok], cal) == []  # too few views to judge
    # a small residual above a tiny calibration figure is not a moved camera
    assert rig_health_warnings(("a",), [CameraResidual(0.1, 500)], {"a": 0.01}) == []
