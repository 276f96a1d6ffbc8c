"""``jcor calibrate`` on a small two-camera ChArUco capture made by warping the board picture
(pinhole cameras, so a homography per view is exact)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from calib.board import Board
from calib.camera import Camera
from calib.rig import Rig
from calib.rigfile import read_rig, write_rig
from calib.transform import RigidTransform
from jcor.cli import main

SIZE = (640, 480)
BOARD = "charuco:6x5:30:22:DICT_4X4_50"
PPM = 6.0  # picture pixels per mm


def _cameras() -> list[Camera]:
    K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])
    left = Camera(name="left", size=SIZE, K=K, dist=np.zeros(5))
    R = RigidTransform.from_rvec(np.array([0.0, 0.25, 0.0]), np.zeros(3)).rotation
    c = np.array([150.0, 0.0, 0.0])
    right = Camera(
        name="right",
        size=SIZE,
        K=K * [[1.02, 1, 1], [1, 1.02, 1], [1, 1, 1]],
        dist=np.zeros(5),
        cam_from_world=RigidTransform(R, -R @ c),
    )
    return [left, right]


def _capture(root, rng, n_frames=12):
    board = Board.parse(BOARD)
    picture = board.image((int(6 * 30 * PPM), int(5 * 30 * PPM)))
    board_from_pic = np.array([[1 / PPM, 0, 0.5 / PPM], [0, 1 / PPM, 0.5 / PPM], [0, 0, 1]])
    cams = _cameras()
    for cam in cams:
        (root / cam.name).mkdir(parents=True)
    for f in range(n_frames):
        rvec = rng.uniform(-0.45, 0.45, size=3)
        centre = np.array([rng.uniform(-60, 130), rng.uniform(-50, 50), rng.uniform(330, 450)])
        R = RigidTransform.from_rvec(rvec, np.zeros(3)).rotation
        world_from_board = RigidTransform(R, centre - R @ np.array([90.0, 75.0, 0.0]))
        for cam in cams:
            T = (cam.cam_from_world @ world_from_board).matrix
            H = cam.K @ T[:3, [0, 1, 3]] @ board_from_pic
            img = cv2.warpPerspective(picture, H, SIZE, flags=cv2.INTER_AREA, borderValue=128)
            cv2.imwrite(str(root / cam.name / f"frame_{f:03d}.png"), img)
    return cams


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    root = tmp_path_factory.mktemp("cap") / "capture"
    cams = _capture(root, np.random.default_rng(7))
    (root / "right" / "frame_005.png").write_bytes(b"not a png")  # unreadable: skipped
    return root, cams


def test_calibrate_board_capture(capture, tmp_path, caplog):
    root, _ = capture
    out = tmp_path / "rig.toml"
    rep = tmp_path / "report"
    code = main(
        [
            "calibrate",
            str(root),
            "--board",
            BOARD,
            "-o",
            str(out),
            "--report",
            str(rep),
            "--no-progress",
        ]
    )
    assert code == 0
    rig = read_rig(out)
    assert rig.names == ("left", "right")
    baseline = np.linalg.norm(rig.camera("right").center_world - rig.camera("left").center_world)
    assert baseline == pytest.approx(150.0, abs=1.5)
    assert rig.camera("right").K[0, 0] == pytest.approx(612.0, rel=0.01)
    assert rig.metadata.rms_px < 0.5
    assert (rep / "coverage_left.png").is_file() and (rep / "report.json").is_file()
    assert "skipped 1 unreadable frame" in caplog.text and "frame_005.png" in caplog.text


def test_wand_needs_intrinsics(capture, tmp_path, capsys):
    root, _ = capture
    code = main(
        [
            "calibrate",
            str(root),
            "--wand",
            "linear3",
            "-o",
            str(tmp_path / "r.toml"),
            "--no-progress",
        ]
    )
    assert code == 1
    assert "needs intrinsics" in capsys.readouterr().err


def test_image_sizes_must_match_within_a_camera(tmp_path, capsys):
    root = tmp_path / "cap"
    _capture(root, np.random.default_rng(8), n_frames=3)
    cv2.imwrite(str(root / "left" / "frame_001.png"), np.zeros((100, 120), np.uint8))
    code = main(
        ["calibrate", str(root), "--board", BOARD, "-o", str(tmp_path / "r.toml"), "--no-progress"]
    )
    assert code == 1
    err = capsys.readouterr().err
    assert "camera left: frame 1 is 120x100 px" in err


def test_bad_board_spec(capture, tmp_path, capsys):
    root, _ = capture
    code = main(["calibrate", str(root), "--board", "charuco:6x5", "-o", str(tmp_path / "r.toml")])
    assert code == 1 and "--board" in capsys.readouterr().err


def test_intrinsics_file_sets_camera_names(capture, tmp_path, capsys):
    root, cams = capture
    intr = tmp_path / "intr.toml"
    write_rig(intr, Rig(cameras=(cams[0].__class__(name="middle", size=SIZE, K=cams[0].K),)))
    code = main(
        [
            "calibrate",
            str(root),
            "--board",
            BOARD,
            "--intrinsics",
            str(intr),
            "-o",
            str(tmp_path / "r.toml"),
            "--no-progress",
        ]
    )
    assert code == 1
    assert "middle" in capsys.readouterr().err


def _draw_markers(size, pixels, radius_px=4.0, ss=4):
    """Bright anti-aliased discs on black (drawn at ``ss``× and averaged down)."""
    w, h = size
    big = np.zeros((h * ss, w * ss), np.uint8)
    shift = 4
    for x, y in pixels:
        if np.isfinite(x):
            cx, cy = (
                round(((x + 0.5) * ss - 0.5) * 2**shift),
                round(((y + 0.5) * ss - 0.5) * 2**shift),
            )
            cv2.circle(big, (cx, cy), round(radius_px * ss * 2**shift), 255, -1, cv2.LINE_AA, shift)
    return cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)


def test_calibrate_wand_capture(tmp_path):
    pytest.importorskip("recon.detect")
    from dataclasses import replace

    from calib.wand import builtin_wand_path, read_wand
    from synth_render.fixtures.observations import project_wand
    from synth_render.fixtures.rigs import ring_cameras

    cams = [
        replace(c, size=(640, 512), K=c.K * [[0.5, 1, 0.5], [1, 0.5, 0.5], [1, 1, 1]])
        for c in ring_cameras(3)
    ]
    wand = read_wand(builtin_wand_path("linear3"))
    obs = project_wand(cams, wand.points, 30, np.random.default_rng(5), noise_px=0.0)
    root = tmp_path / "wandcap"
    for c, cam in enumerate(cams):
        (root / cam.name).mkdir(parents=True)
        for f in range(obs.shape[1]):
            img = _draw_markers(cam.size, obs[c, f])
            cv2.imwrite(str(root / cam.name / f"{f:04d}.png"), img)
    intr = tmp_path / "intrinsics.toml"
    write_rig(
        intr, Rig(cameras=tuple(replace(c, cam_from_world=RigidTransform.identity()) for c in cams))
    )
    out = tmp_path / "rig.toml"
    code = main(
        [
            "calibrate",
            str(root),
            "--wand",
            "linear3",
            "--intrinsics",
            str(intr),
            "-o",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    rig = read_rig(out)
    for est, true in zip(rig, cams, strict=True):
        d_est = np.linalg.norm(est.center_world - rig.cameras[0].center_world)
        d_true = np.linalg.norm(true.center_world - cams[0].center_world)
        assert d_est == pytest.approx(d_true, abs=2.0)
    assert abs(rig.metadata.wand_length_error_mean_mm) < 0.5
    assert rig.metadata.rms_px < 0.3
