"""Rig files: exact round trips (TOML, YAML, JSON), anipose files, and errors naming the key."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calib.camera import Camera, DistortionModel
from calib.rig import Rig, RigMetadata, UpAxis, WorldFrame
from calib.rigfile import read_rig, rig_from_toml, rig_to_toml, write_rig
from calib.transform import RigidTransform
from jcor.errors import InputFileError
from jcor.names import path_name_problem

ANIPOSE = """\
[cam_0]
name = "A"
size = [ 1280, 1024,]
matrix = [ [ 1412.5, 0.0, 640.2,], [ 0.0, 1410.1, 511.7,], [ 0.0, 0.0, 1.0,],]
distortions = [ -0.21, 0.08, 0.0, 0.0, 0.0,]
rotation = [ 0.0, 0.0, 0.0,]
translation = [ 0.0, 0.0, 0.0,]

[cam_1]
name = "B"
size = [ 1280, 1024,]
matrix = [ [ 1400.0, 0.0, 640.0,], [ 0.0, 1400.0, 512.0,], [ 0.0, 0.0, 1.0,],]
distortions = [ -0.2, 0.07, 0.001, -0.002, 0.0,]
rotation = [ 0.1, -0.7, 0.05,]
translation = [ 420.5, -3.2, 150.0,]

[metadata]
adjusted = false
error = 0.4321
"""


def _rig(rng: np.random.Generator) -> Rig:
    cams = []
    models = [DistortionModel.OPENCV, DistortionModel.RATIONAL, DistortionModel.FISHEYE]
    for i, model in enumerate(models):
        K = np.array([[1000 + rng.random(), 0.0, 640.3], [0.0, 1001.7, 512.1], [0.0, 0.0, 1.0]])
        T = RigidTransform.from_rvec(rng.normal(size=3), rng.normal(size=3) * 1000)
        dist = rng.normal(size=model.n_coeffs) * 0.01
        cams.append(
            Camera(name=f"cam{i}", size=(1280, 1024), K=K, dist=dist, cam_from_world=T, model=model)
        )
    meta = RigMetadata(
        world_frame="board",
        up_axis="z",
        method="board",
        rms_px=0.1234,
        camera_rms_px={"cam0": 0.11, "cam1": 0.12},
        camera_views={"cam0": 30},
        wand_length_error_mean_mm=0.01,
        wand_length_error_sd_mm=0.2,
        extra={"note": 'lab 2 "east"'},
    )
    return Rig(cameras=tuple(cams), metadata=meta)


def _assert_same(a: Rig, b: Rig) -> None:
    assert a.names == b.names
    for ca, cb in zip(a, b, strict=True):
        assert ca.size == cb.size and ca.model is cb.model
        np.testing.assert_array_equal(ca.K, cb.K)
        np.testing.assert_array_equal(ca.dist, cb.dist)
        np.testing.assert_array_equal(ca.cam_from_world.rotation, cb.cam_from_world.rotation)
        np.testing.assert_array_equal(ca.cam_from_world.translation, cb.cam_from_world.translation)
    ma, mb = a.metadata, b.metadata
    assert (ma.world_frame, ma.up_axis, ma.method, ma.rms_px) == (
        mb.world_frame,
        mb.up_axis,
        mb.method,
        mb.rms_px,
    )
    assert ma.camera_rms_px == mb.camera_rms_px and ma.camera_views == mb.camera_views
    assert ma.wand_length_error_sd_mm == mb.wand_length_error_sd_mm


@pytest.mark.parametrize("suffix", [".toml", ".yaml", ".json", ".xml"])
def test_round_trip_exact(tmp_path, rng, suffix):
    rig = _rig(rng)
    path = write_rig(tmp_path / f"rig{suffix}", rig)
    back = read_rig(path)
    _assert_same(rig, back)
    if suffix == ".toml":
        assert back.metadata.extra == {"note": 'lab 2 "east"'}
        assert rig_to_toml(back) == path.read_text()  # write -> read -> write is a fixed point


@pytest.mark.parametrize("suffix", [".toml", ".yaml", ".json", ".xml"])
def test_metadata_tables_round_trip(tmp_path, rng, suffix):
    """A calibration's tables (views per board polarity, the world fit per camera) survive
    every format; a table that FileStorage would read back as a matrix is left out."""
    extra = {
        "board_views_by_polarity": {"cam_0": {"normal": 0, "inverted": 48}},
        "world_fit_position_mm": {"cam_0": 0.0316, "cam_1": 0.0497},
        "world_kept_from": "board (board charuco:7x5:40:30:DICT_5X5_100)",
    }
    rig = _rig(rng)
    rig = replace(rig, metadata=replace(rig.metadata, extra=extra))
    back = read_rig(write_rig(tmp_path / f"rig{suffix}", rig))
    assert back.metadata.extra == extra
    if suffix != ".toml":
        odd = replace(rig, metadata=replace(rig.metadata, extra={"m": {"dt": "f", "data": 1}}))
        assert read_rig(write_rig(tmp_path / f"odd{suffix}", odd)).metadata.extra == {}


def test_anipose_file_loads_as_is(tmp_path):
    p = tmp_path / "calibration.toml"
    p.write_text(ANIPOSE)
    rig = read_rig(p)
    assert rig.names == ("A", "B")
    b = rig.camera("B")
    assert b.K[0, 0] == 1400.0 and b.model is DistortionModel.OPENCV
    np.testing.assert_allclose(b.cam_from_world.rvec, [0.1, -0.7, 0.05], atol=1e-12)
    np.testing.assert_array_equal(b.cam_from_world.translation, [420.5, -3.2, 150.0])
    assert rig.metadata.world_frame is WorldFrame.UNKNOWN and rig.metadata.up_axis is UpAxis.NONE
    assert rig.metadata.extra == {"adjusted": False, "error": 0.4321}
    # and a jcor re-write of it still has every key anipose reads
    import tomllib

    doc = tomllib.loads(rig_to_toml(rig))
    assert set(doc["cam_1"]) >= {"name", "size", "matrix", "distortions", "rotation", "translation"}


def _bad(tmp_path, old: str, new: str):
    p = tmp_path / "bad.toml"
    text = ANIPOSE.replace(old, new, 1)
    assert text != ANIPOSE
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("[cam_0]", "[cam_0", r"bad\.toml: not valid TOML"),
        ("[ 1412.5, 0.0, 640.2,], ", "", r"\[cam_0\]\.matrix: expected shape \(3, 3\)"),
        ("1412.5", "0.0", r"\[cam_0\]\.matrix: focal length must be > 0"),
        (
            "rotation = [ 0.0, 0.0, 0.0,]",
            "rotation = [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
            r"\[cam_0\]\.rotation: not an orthonormal rotation",
        ),
        (
            "size = [ 1280, 1024,]\nmatrix = [ [ 1412.5",
            "matrix = [ [ 1412.5",
            r"\[cam_0\]: missing key 'size'",
        ),
        (
            "translation = [ 0.0, 0.0, 0.0,]",
            "translation = [ 0.0, 0.0]",
            r"\[cam_0\]\.translation: expected 3 values",
        ),
        ('name = "B"', 'name = "A"', "unique"),
    ],
)
def test_bad_files_name_the_key(tmp_path, old, new, match):
    with pytest.raises(InputFileError, match=match):
        read_rig(_bad(tmp_path, old, new))


def test_missing_camera_and_empty_file(tmp_path):
    p = tmp_path / "calibration.toml"
    p.write_text(ANIPOSE)
    with pytest.raises(InputFileError, match=r"no camera named 'C'.*A, B"):
        read_rig(p, require=["A", "C"])
    empty = tmp_path / "empty.toml"
    empty.write_text("[metadata]\nunits = 'mm'\n")
    with pytest.raises(InputFileError, match="no camera tables"):
        read_rig(empty)
    with pytest.raises(FileNotFoundError):
        read_rig(tmp_path / "nope.toml")


def test_rotation_matrix_must_agree_with_rvec(tmp_path, rng):
    path = write_rig(tmp_path / "rig.toml", _rig(rng))
    text = path.read_text()
    import re

    path.write_text(re.sub(r"(?m)^rotation = \[.*\]$", "rotation = [0.5, 0.5, 0.5]", text, count=1))
    with pytest.raises(InputFileError, match=r"\[cam_0\]\.rotation_matrix: disagrees"):
        read_rig(path)


def test_malformed_yaml(tmp_path):
    p = tmp_path / "rig.yaml"
    p.write_text("%YAML:1.0\n---\ncam_0: [ unclosed\n")
    with pytest.raises(InputFileError, match=r"rig\.yaml"):
        read_rig(p)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    name=st.text(
        alphabet=st.characters(blacklist_categories=("Cs", "Cc")), min_size=1, max_size=12
    ).filter(lambda n: path_name_problem(n) is None),  # a name that can name a folder
    scale=st.floats(1e-3, 1e4),
)
def test_round_trip_property(seed, name, scale):
    """Any rig (random poses, unusual names, tiny or huge numbers) reads back bit for bit."""
    rng = np.random.default_rng(seed)
    K = np.array(
        [
            [scale * 1000 * (1 + rng.random()), 0.0, 640 * rng.random()],
            [0.0, scale * 1000 * (1 + rng.random()), 512 * rng.random()],
            [0.0, 0.0, 1.0],
        ]
    )
    cam = Camera(
        name=name,
        size=(1280, 1024),
        K=K,
        dist=rng.normal(size=5) * scale * 1e-3,
        cam_from_world=RigidTransform.from_rvec(rng.normal(size=3), rng.normal(size=3) * scale),
    )
    rig = Rig(cameras=(cam,), metadata=RigMetadata(camera_rms_px={name: rng.random()}))
    back = rig_from_toml(rig_to_toml(rig))
    _assert_same(rig, back)
    assert back.names == (name,)


@pytest.mark.parametrize("suffix", [".toml", ".yaml", ".json", ".xml"])
def test_time_offsets_round_trip(tmp_path, rng, suffix):
    """The cameras' time offsets, their uncertainties and the rate they refer to survive every
    format exactly."""
    rig = _rig(rng)
    meta = replace(
        rig.metadata,
        frame_rate_hz=119.88,
        time_offset_s={"cam0": 0.0, "cam1": 0.4 / 119.88, "cam2": -1.3 / 119.88},
        time_offset_sd_s={"cam1": 1.5e-4, "cam2": 2.25e-4},
        time_base="timestamps",
    )
    rig = replace(rig, metadata=meta)
    back = read_rig(write_rig(tmp_path / f"rig{suffix}", rig))
    assert back.metadata.frame_rate_hz == 119.88
    assert back.metadata.time_offset_s == meta.time_offset_s
    assert back.metadata.time_offset_sd_s == meta.time_offset_sd_s
    assert back.metadata.time_base == "timestamps"
    assert back.time_offset_s("cam2") == -1.3 / 119.88 and not back.synchronised
    assert back.metadata.extra == rig.metadata.extra


@pytest.mark.parametrize(
    ("meta", "match"),
    [
        ("frame_rate_hz = -120.0", "frame_rate_hz.*not a frame rate"),
        ('frame_rate_hz = "fast"', "frame_rate_hz: expected a number"),
        ("frame_rate_hz = 120.0\n[metadata.time_offset_s]\ncamX = 0.01", "no camera named 'camX'"),
        ("frame_rate_hz = 120.0\n[metadata.time_offset_s]\nB = inf", "B: inf s is not a time"),
        ("frame_rate_hz = 120.0\n[metadata.time_offset_s]\nB = true", "expected a number"),
        ("[metadata.time_offset_s]\nB = 0.01", "need the frame rate"),
        ("frame_rate_hz = 120.0\n[metadata.time_offset_sd_s]\nB = -0.01", "not negative"),
        ('time_base = "wall clock"', "time_base: 'wall clock' is not one of frame-numbers"),
    ],
)
def test_bad_time_offsets_name_the_key(tmp_path, meta, match):
    path = tmp_path / "rig.toml"
    path.write_text(ANIPOSE + meta + "\n")
    with pytest.raises(InputFileError, match=match) as info:
        read_rig(path)
    assert str(path) in str(info.value)
    assert read_rig(_write(tmp_path, ANIPOSE)).synchronised


def _write(tmp_path, text):
    path = tmp_path / "plain.toml"
    path.write_text(text)
    return path


def test_time_offsets_of_names_filestorage_cannot_hold_are_refused(tmp_path, rng):
    from jcor.errors import JcorError

    rig = _rig(rng)
    cams = tuple(replace(c, name=f"cam.{i}") for i, c in enumerate(rig.cameras))
    meta = replace(
        rig.metadata,
        camera_rms_px={},
        camera_views={},
        frame_rate_hz=120.0,
        time_offset_s={"cam.1": 0.002},
    )
    odd = Rig(cameras=cams, metadata=meta)
    with pytest.raises(JcorError, match=r"cam\.1.*write the rig as \.toml"):
        write_rig(tmp_path / "rig.yaml", odd)
    assert not list(tmp_path.iterdir())  # nothing left behind
    assert read_rig(write_rig(tmp_path / "rig.toml", odd)).time_offset_s("cam.1") == 0.002
