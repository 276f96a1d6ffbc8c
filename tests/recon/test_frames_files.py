"""Captures: camera names that would leave the capture, and image files cut short."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from jcor.errors import InputFileError
from recon.frames import open_capture, truncation


def _image(k: int) -> np.ndarray:
    rng = np.random.default_rng(k)  # noise, so that a JPEG's scan data fills most of the file
    return rng.integers(0, 255, size=(240, 320), dtype=np.uint8)


def _write(folder, n, ext):
    folder.mkdir(parents=True, exist_ok=True)
    for k in range(n):
        assert cv2.imwrite(str(folder / f"f{k}.{ext}"), _image(k))


@pytest.mark.parametrize("name", ["x/../../elsewhere", "..", "/tmp", "a\x00b", "a\\b"])
def test_a_camera_name_leaving_the_capture_reads_nothing_outside_it(tmp_path, name):
    outside = tmp_path / "elsewhere"
    _write(outside, 2, "png")  # frames a crafted name would reach
    cap = tmp_path / "capture"
    _write(cap / "x", 2, "png")
    with pytest.raises(InputFileError, match=r"capture .*capture: camera name .*: ") as exc:
        open_capture(cap, ["x", name])
    assert "may hold only printable characters other than" in str(exc.value)


@pytest.mark.parametrize("ext", ["jpg", "png"])
def test_an_image_cut_in_half_is_skipped_with_a_reason(tmp_path, ext):
    _write(tmp_path / "a", 3, ext)
    f1 = tmp_path / "a" / f"f1.{ext}"
    data = f1.read_bytes()
    f1.write_bytes(data[: len(data) // 2])
    if ext == "jpg":  # OpenCV still decodes the half file: the check is what catches it
        assert cv2.imread(str(f1), cv2.IMREAD_UNCHANGED) is not None
    out = list(open_capture(tmp_path, ["a"]).streams[0].iter_frames())
    assert out[0][1] is not None and out[2][1] is not None
    assert out[1][1] is None
    kind = "JPEG (no end-of-image marker)" if ext == "jpg" else "PNG (no IEND chunk)"
    assert out[1][2].frame == 1 and out[1][2].path == f1
    assert out[1][2].reason == f"truncated {kind}: copy the file again"


@pytest.mark.parametrize("ext", ["jpg", "png", "bmp", "tif"])
def test_whole_images_pass_the_check(tmp_path, ext):
    _write(tmp_path / "a", 1, ext)
    f0 = tmp_path / "a" / f"f0.{ext}"
    assert truncation(f0) is None
    f0.write_bytes(f0.read_bytes() + b"\x00" * 16)  # zero padding after the end is allowed
    assert truncation(f0) is None
    _, img, skipped = next(open_capture(tmp_path, ["a"]).streams[0].iter_frames())
    assert skipped is None and np.array_equal(img, _image(0)) is (ext != "jpg")


def test_the_truncation_check_names_the_format(tmp_path):
    _write(tmp_path, 1, "jpg")
    _write(tmp_path, 1, "png")
    jpg, png = tmp_path / "f0.jpg", tmp_path / "f0.png"
    jpg.write_bytes(jpg.read_bytes()[:-2])
    png.write_bytes(png.read_bytes()[:-12])
    assert truncation(jpg) == "truncated JPEG (no end-of-image marker): copy the file again"
    assert truncation(png) == "truncated PNG (no IEND chunk): copy the file again"
