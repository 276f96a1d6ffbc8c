"""Wands: files, degenerate geometry, and labelling blobs as markers."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calib.transform import RigidTransform
from calib.wand import Wand, builtin_wand_path, identify_wand, label_wand_points, read_wand
from jcor.errors import InputFileError
from synth_render.fixtures.rigs import ring_cameras


@pytest.mark.parametrize(
    ("name", "m", "collinear"), [("linear3", 3, True), ("tee5", 5, False), ("lframe4", 4, False)]
)
def test_shipped_wands_load(name, m, collinear):
    w = read_wand(builtin_wand_path(name))
    assert w.n_markers == m and w.collinear is collinear
    assert w.points.shape == (m, 3)


def test_unknown_builtin_lists_names():
    with pytest.raises(InputFileError, match="linear3"):
        builtin_wand_path("nope")


@pytest.mark.parametrize(
    ("markers", "match"),
    [
        ("A = [0.0, 0, 0]\nB = [100.0, 0, 0]\nC = [200.0, 0, 0]", "symmetric"),
        ("A = [0.0, 0, 0]\nB = [95.0, 0, 0]\nC = [200.0, 0, 0]", "ends cannot be told apart"),
        ("A = [0.0, 0, 0]\nB = [5.0, 0, 0]\nC = [200.0, 0, 0]", "closer than a marker diameter"),
        ("A = [0.0, 0, 0]\nB = [100.0, 0, 0]", "3 to 5 markers"),
        ("A = [0.0, 0, 0]\nB = [100.0, 0, 0]\nC = [30.0, 80, 0]", "must be collinear"),
        ("A = [-200.0, 0, 0]\nB = [200.0, 0, 0]\nC = [0.0, 0, 0]\nD = [0.0, 300, 0]", "symmetric"),
        ("A = [0.0, 0]\nB = [100.0, 0, 0]\nC = [300.0, 0, 0]", r"markers\.A"),
    ],
)
def test_degenerate_wand_files(tmp_path, markers, match):
    p = tmp_path / "w.toml"
    p.write_text(f'name = "bad"\n[markers]\n{markers}\n')
    with pytest.raises(InputFileError, match=match):
        read_wand(p)


def test_wand_file_not_toml(tmp_path):
    p = tmp_path / "w.toml"
    p.write_text("markers = [")
    with pytest.raises(InputFileError, match="not valid TOML"):
        read_wand(p)


def _project(cam, wand, T):
    return cam.project(T.apply(wand.points))


def test_collinear_identification_with_clutter(rng):
    cam = ring_cameras()[0]
    wand = read_wand(builtin_wand_path("linear3"))
    hits = 0
    for _ in range(30):
        rvec = rng.normal(size=3)
        T = cam.cam_from_world.inverse() @ RigidTransform.from_rvec(rvec, [0.0, 0.0, 1500.0])
        px = _project(cam, wand, T)
        blobs = np.vstack([px, rng.uniform([0, 0], cam.size, size=(2, 2))])
        blobs = blobs[rng.permutation(len(blobs))]
        got = identify_wand(blobs, wand)
        if np.isfinite(got).all():
            hits += 1
            np.testing.assert_allclose(got, px, atol=1e-9)
    assert hits >= 20  # the rest: clutter on the line, or foreshortened to near-even spacing


def test_four_marker_collinear_uses_cross_ratio():
    cam = ring_cameras()[1]
    wand = Wand(
        name="l4",
        marker_names=("a", "b", "c", "d"),
        points=np.array([[0.0, 0, 0], [60, 0, 0], [200, 0, 0], [260 + 90, 0, 0]]),
    )
    T = cam.cam_from_world.inverse() @ RigidTransform.from_rvec([0.3, 1.2, 0.4], [0, 0, 1400.0])
    px = _project(cam, wand, T)
    got = identify_wand(px[::-1].copy(), wand)
    np.testing.assert_allclose(got, px, atol=1e-9)


def test_tee_wand_needs_camera_and_is_labelled(rng):
    cam = ring_cameras()[2]
    wand = read_wand(builtin_wand_path("tee5"))
    T = cam.cam_from_world.inverse() @ RigidTransform.from_rvec([0.4, -0.2, 0.9], [30, 0, 1500.0])
    px = _project(cam, wand, T)
    shuffled = px[[3, 0, 4, 2, 1]]
    with pytest.raises(ValueError, match="needs a camera"):
        identify_wand(shuffled, wand)
    got = identify_wand(shuffled, wand, cam)
    np.testing.assert_allclose(got, px, atol=1e-9)
    # one marker missing: not found rather than guessed
    assert np.isnan(identify_wand(px[:4], wand, cam)).all()


def test_label_wand_points_shape():
    cams = ring_cameras()
    wand = read_wand(builtin_wand_path("linear3"))
    blobs = [[np.zeros((0, 2)), np.array([[10.0, 10], [20, 20], [30, 30]])] for _ in cams]
    out = label_wand_points(blobs, wand)
    assert out.shape == (4, 2, 3, 2) and np.isnan(out[:, 0]).all()
    with pytest.raises(ValueError, match="same number of frames"):
        label_wand_points([[np.zeros((0, 2))], []], wand)
    assert replace(wand, name="x").name == "x"
