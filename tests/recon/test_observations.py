"""recon.observations: a capture folder to the board and wand arrays that calib takes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from calib.board import Board
from calib.camera import Camera
from calib.wand import builtin_wand_path, read_wand
from jcor.errors import InputFileError, JcorError
from recon.frames import open_capture
from recon.observations import (
    board_observations,
    camera_names,
    read_detections,
    wand_observations,
)

SIZE = (480, 360)
BOARD = Board.parse("charuco:5x4:30:22:DICT_4X4_50")
PPM = 5.0  # board picture pixels per mm
K = np.array([[500.0, 0, 239.5], [0, 500.0, 179.5], [0, 0, 1]])


def _board_capture(root, n_frames=3):
    """Two pinhole cameras looking at a fronto-parallel board; returns the true corners."""
    picture = BOARD.image((int(5 * 30 * PPM), int(4 * 30 * PPM)))
    board_from_pic = np.array([[1 / PPM, 0, 0.5 / PPM], [0, 1 / PPM, 0.5 / PPM], [0, 0, 1]])
    truth = np.zeros((2, n_frames, BOARD.n_corners, 2))
    for c, name in enumerate(("left", "right")):
        (root / name).mkdir(parents=True)
        for f in range(n_frames):
            shift = np.array([-75.0 + 5 * f + 10 * c, -60.0, 420.0])
            T = np.eye(4)
            T[:3, 3] = shift
            H = K @ T[:3, [0, 1, 3]] @ board_from_pic
            img = cv2.warpPerspective(picture, H, SIZE, flags=cv2.INTER_AREA, borderValue=128)
            cv2.imwrite(str(root / name / f"frame_{f:03d}.png"), img)
            X = BOARD.object_points + shift
            truth[c, f] = (X[:, :2] / X[:, 2:]) * 500.0 + [239.5, 179.5]
    return truth


def test_board_observations_find_every_corner_where_it_projects(tmp_path):
    truth = _board_capture(tmp_path)
    names = camera_names(tmp_path)
    assert names == ["left", "right"]
    corners, sizes = board_observations(open_capture(tmp_path, names), BOARD, progress=False)
    assert corners.shape == (2, 3, BOARD.n_corners, 2)
    assert sizes == [SIZE, SIZE]
    assert np.isfinite(corners).all()
    assert np.abs(corners - truth).max() < 0.5  # px; a wrong corner order is ≥ 30 px off


def test_every_nth_frame(tmp_path):
    _board_capture(tmp_path)
    corners, _ = board_observations(open_capture(tmp_path, ["left"]), BOARD, 2, False)
    assert corners.shape == (1, 2, BOARD.n_corners, 2)  # frames 0 and 2


def test_camera_names_skip_folders_without_images_and_name_the_folder(tmp_path):
    _board_capture(tmp_path, n_frames=1)
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "readme.txt").write_text("x")
    assert camera_names(tmp_path) == ["left", "right"]
    with pytest.raises(InputFileError, match="does not exist"):
        camera_names(tmp_path / "missing")
    with pytest.raises(InputFileError, match="no camera folders"):
        camera_names(tmp_path / "notes")


def test_frames_of_one_camera_must_share_one_size(tmp_path):
    _board_capture(tmp_path, n_frames=2)
    cv2.imwrite(str(tmp_path / "left" / "frame_001.png"), np.zeros((100, 100), np.uint8))
    with pytest.raises(InputFileError, match=r"camera left: frame 1 is 100x100 px"):
        read_detections(open_capture(tmp_path, ["left"]), lambda c, img: img, progress=False)


def test_wand_frames_must_match_the_intrinsics(tmp_path):
    _board_capture(tmp_path, n_frames=1)
    wand = read_wand(builtin_wand_path("linear3"))
    cams = [Camera(name=n, size=(640, 480), K=K, dist=np.zeros(5)) for n in ("left", "right")]
    with pytest.raises(JcorError, match=r"camera left: frames are 480x360 px .* 640x480"):
        wand_observations(open_capture(tmp_path, ["left", "right"]), wand, cams, progress=False)
