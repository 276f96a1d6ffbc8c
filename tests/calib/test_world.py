"""World frame from a static L-frame seen by the calibrated rig."""

from __future__ import annotations

import numpy as np
import pytest

from calib.rig import Rig, UpAxis, WorldFrame
from calib.transform import RigidTransform, rotation_angle_deg
from calib.wand import builtin_wand_path, read_wand
from calib.world import locate_static_target, reframe
from jcor.errors import JcorError
from synth_render.fixtures.rigs import ring_cameras


def test_l_frame_on_the_floor_defines_the_world(rng):
    cams = ring_cameras()
    lframe = read_wand(builtin_wand_path("lframe4"))
    # the L-frame lies on the floor at (120, -80, 0), turned 30° about z
    world_from_l = RigidTransform.from_rvec(np.array([0, 0, np.radians(30)]), [120.0, -80, 0])
    X = world_from_l.apply(lframe.points)
    px = np.stack([c.project(X) + rng.normal(scale=0.1, size=(4, 2)) for c in cams])
    # the rig in some other frame (as a wand calibration leaves it: first camera at origin)
    old_from_world = cams[0].cam_from_world
    rig = Rig(
        cameras=tuple(
            type(c)(
                name=c.name,
                size=c.size,
                K=c.K,
                dist=c.dist,
                cam_from_world=c.cam_from_world @ old_from_world.inverse(),
            )
            for c in cams
        )
    )
    T = locate_static_target(rig.cameras, lframe, px)
    new = reframe(rig, T, WorldFrame.WAND, UpAxis.Z)
    assert new.metadata.world_frame is WorldFrame.WAND and new.metadata.up_axis is UpAxis.Z
    for est, true in zip(new, cams, strict=True):
        expect = world_from_l.inverse().apply(true.center_world)  # centre in the L-frame
        assert np.linalg.norm(est.center_world - expect) < 1.0
        assert rotation_angle_deg(est.cam_from_world, true.cam_from_world @ world_from_l) < 0.05


def test_static_target_errors():
    cams = ring_cameras()
    lframe = read_wand(builtin_wand_path("lframe4"))
    px = np.stack([c.project(lframe.points) for c in cams])
    px[1:, 2] = np.nan
    with pytest.raises(JcorError, match="marker\\(s\\) x_far seen by fewer than two"):
        locate_static_target(cams, lframe, px)
    with pytest.raises(JcorError, match="collinear"):
        locate_static_target(cams, read_wand(builtin_wand_path("linear3")), px[:, :3])
    bad = np.stack([c.project(lframe.points * 1.1) for c in cams])
    with pytest.raises(JcorError, match="fit its geometry"):
        locate_static_target(cams, lframe, bad)
