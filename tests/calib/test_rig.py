"""Rig: names, lookup by name, iteration, validation."""

from __future__ import annotations

import numpy as np
import pytest

from calib.camera import Camera
from calib.rig import Rig, RigMetadata, UnknownCameraError, UpAxis, WorldFrame


def _cam(name: str) -> Camera:
    return Camera(
        name=name, size=(640, 480), K=np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    )


def test_names_len_iter_and_lookup():
    rig = Rig(cameras=(_cam("a"), _cam("b"), _cam("c")), metadata=RigMetadata())
    assert rig.names == ("a", "b", "c")
    assert len(rig) == 3
    assert [c.name for c in rig] == ["a", "b", "c"]
    assert rig.camera("b").name == "b"
    assert rig.index("c") == 2


def test_unknown_camera_lists_names():
    rig = Rig(cameras=(_cam("left"), _cam("right")))
    with pytest.raises(KeyError, match=r"no camera 'middle'.*left, right"):
        rig.camera("middle")
    with pytest.raises(UnknownCameraError):
        rig.camera("middle")


def test_duplicate_and_empty_rejected():
    with pytest.raises(ValueError, match=r"unique.*a"):
        Rig(cameras=(_cam("a"), _cam("a")))
    with pytest.raises(ValueError, match="at least one camera"):
        Rig(cameras=())


def test_metadata_enums_validated():
    m = RigMetadata(world_frame="board", up_axis="z", camera_views={"a": 3.0})
    assert m.world_frame is WorldFrame.BOARD and m.up_axis is UpAxis.Z
    assert m.camera_views == {"a": 3}
    with pytest.raises(ValueError, match="world_frame"):
        RigMetadata(world_frame="ceiling")
    with pytest.raises(ValueError, match="up_axis"):
        RigMetadata(up_axis="x")
