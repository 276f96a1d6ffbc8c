import numpy as np
import pytest

from calib.rigfile import read_rig, write_rig
from synth_render.rig_generator import RigSpec, make_rig


def test_cameras_ring_the_volume_and_look_at_it():
    spec = RigSpec(n_cameras=6, look_at_mm=(10.0, -20.0, 30.0))
    rig = make_rig(spec)
    assert len(rig) == 6 and rig.names[0] == "cam0" and rig.cameras[0].size == (1280, 1024)
    target = np.array([spec.look_at_mm])
    for cam in rig.cameras:
        # the look-at point projects to the principal point (distortion is zero there)
        np.testing.assert_allclose(cam.project(target)[0], cam.K[:2, 2], atol=1e-9)
        c = cam.center_world
        assert np.linalg.norm(c - target[0]) == pytest.approx(1000.0)
        assert c[2] - target[0, 2] == pytest.approx(1000.0 * np.sin(np.deg2rad(40.0)))
        # image x is horizontal
        assert abs(cam.cam_from_world.rotation[0, 2]) < 1e-12


def test_rig_file_round_trip(tmp_path):
    rig = make_rig(RigSpec())
    back = read_rig(write_rig(tmp_path / "rig.toml", rig))
    for a, b in zip(rig.cameras, back.cameras, strict=True):
        np.testing.assert_array_equal(a.K, b.K)
        np.testing.assert_array_equal(a.dist, b.dist)
        np.testing.assert_array_equal(a.cam_from_world.rotation, b.cam_from_world.rotation)
    assert back.metadata.world_frame.value == "board" and back.metadata.up_axis.value == "z"


def test_bad_rig_values():
    with pytest.raises(ValueError, match="n_cameras"):
        RigSpec(n_cameras=0)
    with pytest.raises(ValueError, match="distortion"):
        RigSpec(distortion=(0.1, 0.2))
