"""``jcor calibrate --wand --sync``: a wand calibration of cameras that expose at different
instants measures their offsets as a step, and its rig is then as good as a synchronised one."""

from __future__ import annotations

import numpy as np
import pytest

from calib.compare import calibration_errors
from calib.rigfile import read_rig, write_rig
from calib.wand import builtin_wand_path, read_wand
from jcor.cli import main
from synth_render.fixtures.images import disc_frames, write_capture
from synth_render.fixtures.rigs import four_camera_rig

RATE = 120.0
OFFSETS = np.array([0.0, 0.4, -1.3, 2.7])  # frames
F = 160


def _wand_at(wand, t):
    """(T, M, 3) mm: the wand swept and turned through the volume at times t (s)."""
    centred = wand.points - wand.points.mean(axis=0)
    centre = np.stack([150 * np.sin(3.3 * t), 100 * np.sin(2.9 * t + 1), 70 * np.cos(3.9 * t)], -1)
    a, b = 1.4 * np.sin(2.1 * t), 0.6 * np.sin(2.7 * t + 0.5)
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    z, o = 0 * a, 1 + 0 * a
    Rz = np.stack(
        [np.stack([ca, -sa, z], -1), np.stack([sa, ca, z], -1), np.stack([z, z, o], -1)], -2
    )
    Rx = np.stack(
        [np.stack([o, z, z], -1), np.stack([z, cb, -sb], -1), np.stack([z, sb, cb], -1)], -2
    )
    return centre[:, None, :] + np.einsum("tij,tjk,nk->tni", Rz, Rx, centred)


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    root = tmp_path_factory.mktemp("wand_unsynced")
    rig = four_camera_rig()
    wand = read_wand(builtin_wand_path("linear3"))
    frames = {}
    for c, cam in enumerate(rig.cameras):
        X = _wand_at(wand, (np.arange(F) + OFFSETS[c]) / RATE)
        one = type(rig)(cameras=(cam,))
        d = np.full(wand.n_markers, wand.marker_diameter_mm)
        frames[cam.name] = disc_frames(one, X, d)[cam.name]
    write_capture(root / "cap", frames)
    write_rig(root / "truth.toml", rig)
    return root, rig


def _calibrate(root, out, *extra):
    args = ["calibrate", str(root / "cap"), "--wand", "linear3", "--no-progress"]
    return main([*args, "--intrinsics", str(root / "truth.toml"), "-o", str(out), *extra])


@pytest.fixture(scope="module")
def calibrated(capture, tmp_path_factory):
    """The wand calibrations without and with --sync, and what --sync printed."""
    import contextlib
    import io

    root, _ = capture
    out = tmp_path_factory.mktemp("calibrated")
    assert _calibrate(root, out / "plain.toml") == 0
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert _calibrate(root, out / "synced.toml", "--sync") == 0
    return out, printed.getvalue()


def test_sync_step_recovers_offsets_and_the_rig(capture, calibrated):
    _, truth = capture
    tmp_path, out = calibrated
    assert "offset (frames)" in out and "cam3" in out
    synced = read_rig(tmp_path / "synced.toml")
    got = np.array([synced.time_offset_s(n) * RATE for n in synced.names])
    np.testing.assert_allclose(got, OFFSETS, atol=0.05)
    assert synced.metadata.frame_rate_hz == RATE
    assert (tmp_path / "synced.sync.png").read_bytes()[:4] == b"\x89PNG"
    plain = read_rig(tmp_path / "plain.toml")
    err_plain = _max_position_mm(plain, truth)
    err_synced = _max_position_mm(synced, truth)
    # corrected, the cameras' positions are far closer to the truth than uncorrected
    assert err_synced < 1.0
    assert err_synced < 0.25 * err_plain
    assert synced.metadata.rms_px < 0.5 * plain.metadata.rms_px


def test_offsets_of_the_intrinsics_rig_are_applied_and_kept(capture, calibrated, tmp_path):
    root, truth = capture
    done, _ = calibrated
    again = tmp_path / "again.toml"
    args = ["calibrate", str(root / "cap"), "--wand", "linear3", "--no-progress"]
    assert main([*args, "--intrinsics", str(done / "synced.toml"), "-o", str(again)]) == 0
    rig = read_rig(again)
    synced = read_rig(done / "synced.toml")
    assert rig.metadata.time_offset_s == synced.metadata.time_offset_s
    assert _max_position_mm(rig, truth) < 1.0


def _max_position_mm(rig, truth) -> float:
    return max(e.position_mm for e in calibration_errors(rig, truth))
