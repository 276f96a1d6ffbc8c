"""``jcor info``: what trajectories, rig files and capture folders hold, against independent
readings of real files (the c3d package, a plain parse of a TRC, OpenCV on the videos)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from calib.rig import RigMetadata
from calib.rigfile import write_rig
from jcor.cli import main
from jcor.errors import InputFileError
from recon.formats import read_trajectory, write_trajectory
from recon.info import (
    CaptureInfo,
    RigInfo,
    TrajectoryInfo,
    describe,
    longest_run,
    read_with_units,
)
from recon.trajectory import Trajectory
from synth_render.fixtures.images import write_capture
from synth_render.fixtures.rigs import four_camera_rig


def _runs(gap: np.ndarray) -> tuple[int, int]:
    """(number of gaps, longest gap) by walking the frames one by one."""
    n = longest = run = 0
    for g in gap:
        run = run + 1 if g else 0
        n += run == 1
        longest = max(longest, run)
    return n, longest


def test_longest_run():
    assert longest_run([]) == 0
    assert longest_run([False, False]) == 0
    assert longest_run([True, False, True, True, True, False, True, True]) == 3
    assert longest_run(np.ones(7, bool)) == 7


def test_trajectory_with_gaps_and_residuals(tmp_path):
    positions = np.zeros((10, 2, 3))
    positions[2:5, 0] = np.nan  # 3 frames
    positions[7, 0] = np.nan
    positions[:, 1] = np.nan  # never seen
    residuals = np.full((10, 2), 0.25)
    residuals[9, 0] = 1.5
    residuals[0, 0] = 0.0  # none recorded: not counted
    traj = Trajectory(
        markers=("A", "B"), positions=positions, rate_hz=200.0, residuals=residuals, first_frame=5
    )
    path = write_trajectory(tmp_path / "t.c3d", traj)
    info = describe(path)
    assert isinstance(info, TrajectoryInfo) and info.file_format == ".c3d"
    assert (info.n_frames, info.first_frame, info.rate_hz, info.units) == (10, 5, 200.0, "mm")
    assert info.duration_s == pytest.approx(0.05)
    a, b = info.markers
    assert (a.valid_fraction, a.gaps, a.longest_gap_frames) == (0.6, 2, 3)
    assert (b.valid_fraction, b.gaps, b.longest_gap_frames) == (0.0, 1, 10)
    step = 1.5 / 255  # the C3D residual step
    assert a.residual_min_mm == pytest.approx(0.25, abs=step)
    assert a.residual_max_mm == pytest.approx(1.5)
    assert b.residual_min_mm is None and info.residual_max_mm == pytest.approx(1.5)
    text = info.format()
    assert "2 markers, 10 frames (5–14) at 200 Hz, 0.050 s; positions in mm" in text
    assert text.splitlines()[-1].split()[:4] == ["B", "0.0%", "1", "10"]


def test_units_declared_by_the_file(tmp_path):
    traj = Trajectory(markers=("A",), positions=np.full((3, 1, 3), 12.5), rate_hz=100.0)
    mm = write_trajectory(tmp_path / "t.trc", traj)
    cm = tmp_path / "cm.trc"
    cm.write_text(mm.read_text().replace("\tmm\t", "\tcm\t"))
    assert "\tcm\t" in cm.read_text()
    back, units = read_with_units(cm)
    assert units == "cm"
    np.testing.assert_allclose(back.positions, 125.0)
    assert describe(cm).units == "cm" and describe(mm).units == "mm"


@pytest.mark.realdata
def test_real_c3d_against_the_c3d_package(shared_data):
    c3d = pytest.importorskip("c3d")
    path = shared_data / "c3d-samples" / "c3d" / "c3d.org_sample01_Eb015pi.c3d"
    with path.open("rb") as f:
        reader = c3d.Reader(f)
        rate, first, labels = reader.point_rate, reader.first_frame, reader.point_labels
        points = np.stack([p for _, p, _ in reader.read_frames()])
    info = describe(path)
    assert info.n_frames == len(points) == 450 and info.first_frame == first == 1
    assert info.rate_hz == rate == 50.0 and info.duration_s == pytest.approx(9.0)
    assert [m.name for m in info.markers] == [s.strip() for s in labels[: points.shape[1]]]
    residual = points[..., 3]
    gap = residual < 0
    for m, row in enumerate(info.markers):
        assert row.valid_fraction == pytest.approx(1 - gap[:, m].mean(), abs=1e-12)
        assert (row.gaps, row.longest_gap_frames) == _runs(gap[:, m])
        r = residual[:, m][residual[:, m] > 0]
        assert row.residual_min_mm == pytest.approx(r.min(), rel=1e-6)
        assert row.residual_max_mm == pytest.approx(r.max(), rel=1e-6)
    assert info.residual_max_mm == pytest.approx(6.75, rel=1e-6)
    lft1 = info.markers[[m.name for m in info.markers].index("LFT1")]
    assert lft1.longest_gap_frames == 25 and lft1.gaps == 2


@pytest.mark.realdata
def test_real_c3d_in_metres(shared_data):
    """FP1.C3D declares 'mete' (metres cut to four characters)."""
    info = describe(shared_data / "c3d-samples" / "c3d" / "c3d.org_sample15_FP1.C3D")
    assert info.units == "m" and len(info.markers) == 8 and info.n_frames == 480
    assert info.residual_min_mm is None and "no residuals recorded" in info.format()


@pytest.mark.realdata
def test_real_trc_against_a_plain_parse(shared_data):
    path = shared_data / "c3d-samples" / "trc" / "Knee.trc"
    lines = path.read_text().splitlines()
    n_markers = int(lines[2].split("\t")[3])
    rows = [ln.split("\t") for ln in lines[5:] if ln.strip()]
    x = np.array(
        [[float(c) if c.strip() else np.nan for c in r[2 : 2 + 3 * n_markers : 3]] for r in rows]
    )
    info = describe(path)
    assert info.n_frames == len(rows) == 200 and info.rate_hz == 200.0
    assert len(info.markers) == n_markers == 71 and info.residual_min_mm is None
    for m, row in enumerate(info.markers):
        gap = np.isnan(x[:, m])
        assert row.valid_fraction == pytest.approx(1 - gap.mean(), abs=1e-12)
        assert (row.gaps, row.longest_gap_frames) == _runs(gap)
    assert sum(m.valid_fraction == 0 for m in info.markers) == 17  # markers never seen


@pytest.mark.realdata
def test_real_video_capture(shared_data):
    import cv2

    folder = shared_data / "caliscope-charuco4" / "capture"
    info = describe(folder)
    assert isinstance(info, CaptureInfo) and info.n_frames == 111
    assert [c.name for c in info.cameras] == ["cam_0", "cam_1", "cam_2", "cam_3"]
    for c in info.cameras:
        v = cv2.VideoCapture(str(c.path))
        fps = v.get(cv2.CAP_PROP_FPS)
        v.release()
        assert (c.source, c.n_frames, c.size) == ("video", 111, (1280, 720))
        assert c.rate_hz == pytest.approx(fps) and 5.0 < c.rate_hz < 7.0
    text = info.format()
    assert "capture, 4 cameras (video), 111 frames (numbers 0-110) in every camera" in text
    with pytest.raises(InputFileError, match=r"cam_0\.mp4: a video is one camera's footage"):
        describe(folder / "cam_0.mp4")


@pytest.mark.realdata
def test_a_flat_image_folder_is_not_a_capture(shared_data, capsys):
    folder = shared_data / "opencv-stereo"
    with pytest.raises(InputFileError, match=r"not a capture folder: it holds 26 images") as e:
        describe(folder)
    assert "left*: 13, right*: 13" in str(e.value)
    assert main(["info", str(folder)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "move each camera's images into a folder" in err


def test_image_capture(tmp_path):
    frames = {
        "camA": [np.zeros((48, 64), np.uint8)] * 3,
        "camB": [np.zeros((48, 64), np.uint8)] * 2,
    }
    cap = write_capture(tmp_path / "cap", frames)
    (cap / "notes").mkdir()  # a folder without images is not a camera
    info = describe(cap)
    assert [(c.name, c.source, c.n_frames, c.size, c.rate_hz) for c in info.cameras] == [
        ("camA", "images", 3, (64, 48), None),
        ("camB", "images", 2, (64, 48), None),
    ]
    assert info.n_frames == 2
    text = info.format()
    assert "different numbers of frames" in text and "--rate" in text


def _jcor_rig(tmp_path, suffix=".toml"):
    rig = four_camera_rig()
    meta = RigMetadata(
        world_frame="wand",
        up_axis="z",
        method="wand",
        rms_px=0.21,
        camera_rms_px={c.name: 0.1 + 0.01 * i for i, c in enumerate(rig.cameras)},
        camera_views={c.name: 100 + i for i, c in enumerate(rig.cameras)},
        wand_length_error_mean_mm=0.012,
        wand_length_error_sd_mm=0.08,
    )
    rig = dataclasses.replace(rig, metadata=meta)
    return rig, write_rig(tmp_path / f"rig{suffix}", rig)


@pytest.mark.parametrize("suffix", [".toml", ".yaml", ".json"])
def test_rig_written_by_jcor(tmp_path, suffix):
    rig, path = _jcor_rig(tmp_path, suffix)
    info = describe(path)
    assert isinstance(info, RigInfo)
    assert (info.world_frame, info.up_axis, info.method, info.units) == ("wand", "z", "wand", "mm")
    assert info.rms_px == pytest.approx(0.21)
    assert info.wand_length_error_mean_mm == pytest.approx(0.012)
    assert info.wand_length_error_sd_mm == pytest.approx(0.08)
    for i, (c, cam) in enumerate(zip(info.cameras, rig.cameras, strict=True)):
        assert c.name == cam.name and c.size == tuple(cam.size)
        assert c.focal_px == pytest.approx((cam.K[0, 0], cam.K[1, 1]))
        assert c.principal_point_px == pytest.approx((cam.K[0, 2], cam.K[1, 2]))
        assert c.distortion == pytest.approx(tuple(cam.dist)) and c.distortion_model == "opencv"
        np.testing.assert_allclose(c.center_mm, cam.center_world, atol=1e-9)
        assert c.rms_px == pytest.approx(0.1 + 0.01 * i) and c.views == 100 + i
    text = info.format()
    assert "world frame wand, z up" in text and "calibration RMS 0.210 px" in text
    assert "wand length error +0.012 mm ± 0.080 mm (sd)" in text


def test_cli_json_is_the_same(tmp_path, capsys):
    _rig, path = _jcor_rig(tmp_path)
    assert main(["info", "--json", str(path)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["kind"] == "rig" and d["rms_px"] == pytest.approx(0.21)
    assert [c["rms_px"] for c in d["cameras"]] == pytest.approx([0.10, 0.11, 0.12, 0.13])
    traj = Trajectory(markers=("A",), positions=np.zeros((4, 1, 3)), rate_hz=60.0)
    t = write_trajectory(tmp_path / "t.csv", traj)
    assert main(["info", str(t), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["kind"] == "trajectory" and d["n_frames"] == 4 and d["residual_min_mm"] is None
    assert d["markers"] == [
        {
            "name": "A",
            "valid_fraction": 1.0,
            "gaps": 0,
            "longest_gap_frames": 0,
            "residual_min_mm": None,
            "residual_max_mm": None,
        }
    ]
    assert main(["info", str(t)]) == 0
    assert capsys.readouterr().out.startswith(f"{t}: trajectory (CSV), 1 markers, 4 frames")


def test_careless_users(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("hello")
    (tmp_path / "empty").mkdir()
    (tmp_path / "broken.c3d").write_bytes(b"not a c3d file at all" * 30)
    cases = [
        (tmp_path / "missing.c3d", "missing.c3d: no such file or folder; check the path"),
        (tmp_path / "notes.txt", "notes.txt: unknown suffix '.txt'; jcor info reads"),
        (tmp_path / "empty", "not a capture folder: it holds no camera folder of images"),
        (tmp_path / "broken.c3d", "broken.c3d"),
    ]
    for path, message in cases:
        assert main(["info", str(path)]) == 1, path
        err = capsys.readouterr().err
        assert err.startswith("jcor info: error: ") and message in err, err
        assert err.count("\n") == 1 and "Traceback" not in err
    with pytest.raises(SystemExit) as e:
        main(["info"])
    assert e.value.code == 2


def test_info_reads_and_never_writes(tmp_path):
    traj = Trajectory(markers=("A",), positions=np.ones((5, 1, 3)), rate_hz=60.0)
    t = write_trajectory(tmp_path / "t.trc", traj)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert main(["info", str(t)]) == 0
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    np.testing.assert_allclose(read_trajectory(t).positions, 1.0)


def test_rig_metadata_beyond_jcor_keys(tmp_path, capsys):
    """An anipose-style key (``adjusted``) and a TOML date survive into the JSON."""
    _rig, path = _jcor_rig(tmp_path)
    extra = "[metadata]\nadjusted = true\nday = 2024-05-01\n"
    text = path.read_text().replace("[metadata]\n", extra)
    path.write_text(text)
    info = describe(path)
    assert info.extra["adjusted"] is True
    assert "other metadata: adjusted = True; day = 2024-05-01" in info.format()
    assert main(["info", "--json", str(path)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["extra"] == {"adjusted": True, "day": "2024-05-01"}


@pytest.mark.realdata
def test_real_rig_calibrated_by_jcor(shared_data, tmp_path, capsys):
    """OpenCV's stereo pairs calibrated by jcor, written, then described."""
    import cv2

    from calib.board import Board
    from calib.calibrate import calibrate_board

    folder = shared_data / "opencv-stereo"
    board = Board.parse("chessboard:9x6:1")
    sides = [sorted(folder.glob(f"{side}*.jpg")) for side in ("left", "right")]
    obs = np.stack(
        [[board.detect(cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)) for p in s] for s in sides]
    )
    res = calibrate_board(board, obs, [(640, 480)] * 2, ["left", "right"])
    path = write_rig(tmp_path / "stereo.toml", res.rig)
    info = describe(path)
    assert [c.name for c in info.cameras] == ["left", "right"]
    assert info.rms_px == pytest.approx(res.report.rms_px, rel=1e-12) and info.rms_px < 0.448
    for c, q, cam in zip(info.cameras, res.report.cameras, res.rig.cameras, strict=True):
        assert c.rms_px == pytest.approx(q.rms_px, rel=1e-12) and c.views == q.n_views == 13
        assert c.focal_px == pytest.approx((cam.K[0, 0], cam.K[1, 1]), rel=1e-12)
        assert c.size == (640, 480)
    baseline = np.linalg.norm(np.subtract(*[c.center_mm for c in info.cameras]))
    assert baseline == pytest.approx(3.34, abs=0.05)  # squares, the data's reference figure
    assert info.world_frame == "first-camera" and info.wand_length_error_mean_mm is None
    assert main(["info", str(path)]) == 0
    assert "calibration RMS" in capsys.readouterr().out


def test_a_file_in_metres_is_read_once_and_warned_about_once(tmp_path, caplog):
    """The unit comes from the one read: the reader's warnings are not repeated per unit."""
    import logging
    import struct

    from recon.formats.c3d_format import encode_c3d_points

    data = bytearray(
        encode_c3d_points(
            labels=["A", "B"],
            positions=np.full((10, 2, 3), 0.25),
            codes=np.zeros((10, 2), int),
            residual_step=1.0,
            rate_hz=100.0,
            first_frame=1,
            units="m",
            software="jcor",
            version="1",
        )
    )
    struct.pack_into("<H", data, 8, 5)  # the header's last frame 5; POINT:FRAMES says 10
    path = tmp_path / "m.c3d"
    path.write_bytes(bytes(data))
    with caplog.at_level(logging.WARNING):
        info = describe(path)
    assert (info.units, info.n_frames) == ("m", 10)
    assert caplog.text.count("the frame counts disagree") == 1
    traj, units = read_with_units(path)
    assert units == "m" and np.all(traj.positions == 250.0)


def test_rig_time_offsets_in_frames_and_seconds(tmp_path, capsys):
    rig = four_camera_rig()
    meta = RigMetadata(
        frame_rate_hz=120.0,
        time_offset_s={"cam0": 0.0, "cam1": 0.4 / 120, "cam3": 2.7 / 120},
        time_offset_sd_s={"cam0": 0.0, "cam1": 0.002 / 120, "cam3": 0.004 / 120},
    )
    path = write_rig(tmp_path / "rig.toml", dataclasses.replace(rig, metadata=meta))
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "time offsets at 120 Hz (frames, relative to cam0): cam0 +0.000 ± 0.000, " in out
    assert "cam1 +0.400 ± 0.002, cam3 +2.700 ± 0.004" in out and "cam2 +" not in out
    assert main(["info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["frame_rate_hz"] == 120.0
    assert info["cameras"][3]["time_offset_s"] == pytest.approx(2.7 / 120)
    assert info["cameras"][2]["time_offset_s"] is None
    assert "time offsets" not in describe(write_rig(tmp_path / "plain.toml", rig)).format()
