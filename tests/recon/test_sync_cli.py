"""``jcor sync``: time offsets measured from the images of moving markers, written into the
rig, on a capture whose cameras expose at known, different instants."""

from __future__ import annotations

import numpy as np
import pytest

from calib.rigfile import read_rig, rig_to_toml, write_rig
from jcor.cli import main
from synth_render.fixtures.images import disc_frames, write_capture
from synth_render.fixtures.rigs import four_camera_rig

RATE = 120.0
OFFSETS = np.array([0.0, 0.4, -1.3, 2.7])  # frames
F = 150


def wand_positions(t):
    """(T, 3, 3) mm: three 12 mm markers of a wand swept through the volume at times t (s)."""
    centre = np.stack([140 * np.sin(4.0 * t), 90 * np.sin(3.1 * t + 1), 60 * np.cos(3.7 * t)], -1)
    a = 1.2 * np.sin(2.3 * t)
    u = np.stack([np.cos(a), np.sin(a), 0.3 * np.sin(1.7 * t)], -1)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    return centre[:, None, :] + u[:, None, :] * np.array([-120.0, 0.0, 80.0])[None, :, None]


@pytest.fixture(scope="module")
def unsynced(tmp_path_factory):
    """Camera c's frame k shows the wand at (k + OFFSETS[c]) / RATE."""
    root = tmp_path_factory.mktemp("unsynced")
    rig = four_camera_rig()
    frames = {}
    for c, cam in enumerate(rig.cameras):
        X = wand_positions((np.arange(F) + OFFSETS[c]) / RATE)
        one = type(rig)(cameras=(cam,))
        frames[cam.name] = disc_frames(one, X, np.full(3, 12.0))[cam.name]
    write_capture(root / "cap", frames)
    write_rig(root / "rig.toml", rig)
    return root, rig


def test_sync_measures_the_offsets_and_writes_them_into_the_rig(unsynced, capsys):
    root, rig = unsynced
    rig_file = root / "in_place.toml"
    rig_file.write_text(rig_to_toml(rig))
    assert main(["sync", str(root / "cap"), "--rig", str(rig_file), "--no-progress"]) == 0
    got = read_rig(rig_file)
    offsets = np.array([got.time_offset_s(n) * RATE for n in got.names])
    np.testing.assert_allclose(offsets, OFFSETS, atol=0.05)  # the target: 0.05 frame
    sd = np.array([got.metadata.time_offset_sd_s[n] * RATE for n in got.names])
    assert sd[0] == 0 and np.all((sd[1:] > 0) & (sd[1:] < 0.05))
    assert got.metadata.frame_rate_hz == RATE and got.metadata.time_base == "frame-numbers"
    for a, b in zip(rig.cameras, got.cameras, strict=True):  # nothing else changed
        np.testing.assert_array_equal(a.K, b.K)
        np.testing.assert_array_equal(a.cam_from_world.rotation, b.cam_from_world.rotation)
    figure = root / "in_place.sync.png"
    assert figure.read_bytes()[:4] == b"\x89PNG"
    out = capsys.readouterr().out
    assert "cam3" in out and "+2.7" in out and str(figure) in out


def test_sync_to_another_file_leaves_the_rig_alone(unsynced, tmp_path):
    root, _ = unsynced
    before = (root / "rig.toml").read_bytes()
    out = tmp_path / "synced.toml"
    args = ["sync", str(root / "cap"), "--rig", str(root / "rig.toml"), "-o", str(out)]
    assert main([*args, "--no-progress", "--figure", str(tmp_path / "c.png")]) == 0
    assert (root / "rig.toml").read_bytes() == before
    assert read_rig(out).time_offset_s("cam2") * RATE == pytest.approx(-1.3, abs=0.05)


def test_sync_refusals_name_the_fix(unsynced, tmp_path, capsys):
    root, rig = unsynced
    yaml = write_rig(tmp_path / "rig.yaml", rig)
    assert main(["sync", str(root / "cap"), "--rig", str(yaml), "--no-progress"]) != 0
    assert "give -o RIG.toml" in capsys.readouterr().err
    args = ["sync", str(root / "cap"), "--rig", str(root / "rig.toml"), "-o", str(tmp_path / "r")]
    assert main(args) != 0
    assert "-o RIG.toml" in capsys.readouterr().err
    assert main(["sync", str(tmp_path / "nowhere"), "--rig", str(root / "rig.toml")]) != 0
    assert "nowhere" in capsys.readouterr().err
