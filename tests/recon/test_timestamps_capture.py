"""A capture carries its frame times: found files, a named table, video containers, arrays."""

from __future__ import annotations

import json
import logging

import cv2
import numpy as np
import pytest

from jcor.cli import main
from jcor.errors import InputFileError
from recon.frames import VIDEO_GAP_REASON, Capture, open_capture
from recon.info import describe
from recon.timestamps import Clock, TimesKind

HEADER = "sync_index,cam_id,frame_index,frame_time\n"


def _images(folder, numbers):
    """Images whose grey level is their frame number."""
    folder.mkdir(parents=True, exist_ok=True)
    for n in numbers:
        assert cv2.imwrite(str(folder / f"f{n:04d}.png"), np.full((8, 8), n % 256, np.uint8))


def _video(path, n, fps=10.0, first_level=0):
    """An MJPG AVI of ``n`` frames whose grey level is 10 × (first_level + frame index)."""
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (32, 24))
    assert w.isOpened()
    for k in range(n):
        w.write(np.full((24, 32, 3), 10 * (first_level + k), np.uint8))
    w.release()
    return path


def _camera_csv(path, rows, clock=None):
    head = f"# clock: {clock}\n" if clock else ""
    path.write_text(head + "frame,time_s\n" + "".join(f"{f},{t!r}\n" for f, t in rows))


def _level(img):
    """The frame's grey level / 10 (the index it was written with), through MJPG's loss."""
    return round(float(img[..., 0].mean()) / 10)


def test_image_folders_with_per_camera_files(tmp_path, caplog):
    _images(tmp_path / "a", range(10, 16))
    _images(tmp_path / "b", [10, 11, 13, 14, 15, 16])  # no image of 12: a gap
    _camera_csv(tmp_path / "a.csv", [(n, 100 + 0.1 * (n - 10)) for n in range(10, 16)])
    # b is 4 ms late; it has a time for 12 (no image: not used) and for 16 (outside)
    _camera_csv(tmp_path / "b.csv", [(n, 100.004 + 0.1 * (n - 10)) for n in range(10, 17)])
    with caplog.at_level(logging.INFO, logger="recon.timestamps"):
        cap = open_capture(tmp_path, ["a", "b"])
    assert "frame times from a.csv, b.csv (found in the capture folder)" in caplog.text
    assert cap.frame_numbers.tolist() == list(range(10, 16)) and cap.gaps == {"b": (12,)}
    assert cap.clock is Clock.COMMON and cap.times.shape == (2, 6)
    np.testing.assert_allclose(cap.times[0], 100 + 0.1 * np.arange(6), atol=1e-12)
    b = cap.times[1]
    assert np.isnan(b[2]) and np.isfinite(np.delete(b, 2)).all()
    np.testing.assert_allclose(np.delete(b, 2), 100.004 + 0.1 * np.array([0, 1, 3, 4, 5]))
    spread = cap.time_spread_s
    assert spread.shape == (6,) and np.isnan(spread[2])
    np.testing.assert_allclose(np.delete(spread, 2), 0.004, atol=1e-9)
    assert cap.time_sources == {"a": tmp_path / "a.csv", "b": tmp_path / "b.csv"}
    assert cap.streams[1].times_kind is TimesKind.CAMERA_FILE
    with pytest.raises(ValueError, match="read-only"):
        cap.times[0, 0] = 0.0


def test_an_image_without_a_time_is_refused(tmp_path):
    _images(tmp_path / "a", range(5))
    _images(tmp_path / "b", range(5))
    _camera_csv(tmp_path / "a.csv", [(n, 0.1 * n) for n in range(5)])
    _camera_csv(tmp_path / "b.csv", [(n, 0.1 * n) for n in (0, 1, 4)])
    with pytest.raises(InputFileError) as e:
        open_capture(tmp_path, ["a", "b"])
    msg = str(e.value)
    assert msg.startswith("camera b: 2 frame(s) of the capture have no time in ")
    assert "b.csv: frame number(s) 2-3 (image(s) f0002.png, f0003.png); add a row" in msg
    (tmp_path / "b.csv").unlink()  # a has times, b none
    with pytest.raises(InputFileError, match=r"camera\(s\) b have no frame times .* while a have"):
        open_capture(tmp_path, ["a", "b"])
    (tmp_path / "a.csv").unlink()  # images only, no file: no times
    cap = open_capture(tmp_path, ["a", "b"])
    assert cap.times is None and cap.clock is None and cap.time_sources == {}
    assert np.isnan(cap.time_spread_s).all() and cap.time_spread_s.shape == (5,)


def test_a_table_with_image_folders_pairs_by_sync_index(tmp_path):
    _images(tmp_path / "cam_0", range(3, 6))
    _images(tmp_path / "cam_1", range(3, 6))
    rows = [(n, c, 100 + n, 5.0 + 0.5 * n + 0.01 * c) for n in range(3, 6) for c in (0, 1)]
    (tmp_path / "timestamps.csv").write_text(
        HEADER + "".join(f"{s},{c},{f},{t!r}\n" for s, c, f, t in rows)
    )
    cap = open_capture(tmp_path, ["cam_0", "cam_1"])
    assert cap.streams[0].times_kind is TimesKind.TABLE
    np.testing.assert_allclose(cap.times, [[6.5, 7.0, 7.5], [6.51, 7.01, 7.51]])
    np.testing.assert_allclose(cap.time_spread_s, 0.01, atol=1e-12)
    _camera_csv(tmp_path / "cam_0.csv", [(n, 0.1 * n) for n in range(3, 6)])
    with pytest.raises(InputFileError, match=r"holds both a timestamps table .* and per-camera"):
        open_capture(tmp_path, ["cam_0", "cam_1"])


def test_a_table_numbers_video_frames_by_sync_index_and_a_dropped_frame_is_a_gap(tmp_path):
    # cam_0 holds sync 10-15; cam_1 started later (12) and dropped sync 14
    _video(tmp_path / "cam_0.avi", 6, first_level=10)
    _video(tmp_path / "cam_1.avi", 3, first_level=12)  # its frames: sync 12, 13, 15
    rows = [(s, 0, s - 10, 50 + 0.1 * s) for s in range(10, 16)]
    rows += [(s, 1, k + 7, 50.002 + 0.1 * s) for k, s in enumerate([12, 13, 15])]
    table = tmp_path / "elsewhere.csv"
    table.write_text(HEADER + "".join(f"{s},{c},{f},{t!r}\n" for s, c, f, t in rows))
    cap = open_capture(tmp_path, ["cam_0", "cam_1"], timestamps=table)
    assert cap.frame_numbers.tolist() == [12, 13, 14, 15] and cap.first_number == 12
    assert cap.frame_counts == {"cam_0": 6, "cam_1": 3}
    assert cap.gaps == {"cam_1": (14,)}
    assert cap.streams[1].video_frames == (0, 1, None, 2)
    a = list(cap.streams[0].iter_frames())
    assert [_level(img) for _, img, _ in a] == [12, 13, 14, 15]  # the right video frames
    b = list(cap.streams[1].iter_frames())
    assert [None if img is None else _level(img) for _, img, _ in b] == [12, 13, None, 14]
    skip = b[2][2]
    assert (skip.frame, skip.number, skip.path, skip.reason) == (2, 14, None, VIDEO_GAP_REASON)
    assert skip.is_gap
    assert [k for k, img, _ in cap.streams[1].iter_frames(3, 4)] == [3]
    assert _level(next(cap.streams[1].iter_frames(3, 4))[1]) == 14
    np.testing.assert_allclose(cap.times[0], 50 + 0.1 * np.arange(12, 16))
    assert np.isnan(cap.times[1, 2])
    np.testing.assert_allclose(cap.time_spread_s[[0, 1, 3]], 0.002, atol=1e-9)
    assert cap.clock is Clock.COMMON and cap.time_sources["cam_1"] == table


def test_a_table_must_list_every_frame_of_a_video(tmp_path):
    _video(tmp_path / "cam_0.avi", 4)
    _video(tmp_path / "cam_1.avi", 4)
    rows = [(s, c, s, 1 + 0.1 * s) for s in range(4) for c in (0, 1) if (c, s) != (1, 3)]
    (tmp_path / "timestamps.csv").write_text(
        HEADER + "".join(f"{s},{c},{f},{t!r}\n" for s, c, f, t in rows)
    )
    with pytest.raises(InputFileError) as e:
        open_capture(tmp_path, ["cam_0", "cam_1"])
    assert str(e.value).startswith("camera cam_1: ")
    assert "lists 3 frames of the camera (lines 3-7) but its video" in str(e.value)
    assert "cam_1.avi holds 4" in str(e.value)


def test_videos_without_a_file_take_their_containers_times(tmp_path, caplog):
    _video(tmp_path / "a.avi", 8, fps=10.0)
    _video(tmp_path / "b.avi", 8, fps=20.0)
    with caplog.at_level(logging.INFO, logger="recon.frames"):
        cap = open_capture(tmp_path, ["a", "b"])
    assert "no file gives frame times; using the videos' container times" in caplog.text
    assert cap.clock is Clock.OWN and cap.times.shape == (2, 8)
    np.testing.assert_allclose(cap.times[0], np.arange(8) / 10.0, atol=1e-9)
    np.testing.assert_allclose(cap.times[1], np.arange(8) / 20.0, atol=1e-9)
    assert np.isnan(cap.time_spread_s).all()  # own clocks: no offset between cameras
    assert cap.streams[0].times_kind is TimesKind.CONTAINER
    # one camera with its own file on the common clock, the other its container's: mixed
    _camera_csv(tmp_path / "a.csv", [(k, 7.0 + 0.1 * k) for k in range(8)])
    cap = open_capture(tmp_path, ["a", "b"])
    assert [s.clock for s in cap.streams] == [Clock.COMMON, Clock.OWN] and cap.clock is Clock.OWN
    assert cap.times[0, 0] == 7.0 and cap.times[1, 1] == pytest.approx(0.05)
    assert np.isnan(cap.time_spread_s).all()  # one camera on the common clock only


def test_a_named_table_overrides_the_capture_files(tmp_path, caplog):
    _images(tmp_path / "cam_0", range(2))
    _images(tmp_path / "cam_1", range(2))
    _camera_csv(tmp_path / "cam_0.csv", [(0, 0.0), (1, 0.1)])
    table = tmp_path / "t.csv"
    table.write_text(HEADER + "0,0,0,9.0\n1,0,1,9.1\n0,1,0,9.03\n1,1,1,9.13\n")
    with caplog.at_level(logging.INFO, logger="recon.timestamps"):
        cap = open_capture(tmp_path, ["cam_0", "cam_1"], timestamps=table)
    assert "per-camera times cam_0.csv are not used (the timestamps table is)" in caplog.text
    np.testing.assert_allclose(cap.time_spread_s, 0.03, atol=1e-12)
    with pytest.raises(InputFileError, match=r"is one camera's times \(header frame,time_s\)"):
        open_capture(tmp_path, ["cam_0", "cam_1"], timestamps=tmp_path / "cam_0.csv")
    with pytest.raises(InputFileError, match=r"nope.csv does not exist"):
        open_capture(tmp_path, ["cam_0", "cam_1"], timestamps=tmp_path / "nope.csv")


def test_from_arrays_takes_times():
    frames = {"a": [np.zeros((4, 4), np.uint8)] * 3, "b": [np.zeros((4, 4), np.uint8)] * 4}
    cap = Capture.from_arrays(frames, times={"a": [1.0, 1.1, 1.2], "b": [0.9, 1.02, 1.13, 1.3]})
    assert cap.n_frames == 3 and cap.clock is Clock.COMMON
    np.testing.assert_allclose(cap.time_spread_s, [0.1, 0.08, 0.07], atol=1e-12)
    cap = Capture.from_arrays(frames, times={"a": [0, 1, 2], "b": [0, 1, 2, 3]}, clock="own")
    assert cap.clock is Clock.OWN and np.isnan(cap.time_spread_s).all()
    assert Capture.from_arrays(frames).times is None
    for times, msg in [
        ({"a": [1.0, 1.1, 1.2]}, r"no times for camera b"),
        ({"a": [1.0, 1.1], "b": [0, 1, 2, 3]}, r"times\['a'\]: expected shape \(3,\), got \(2,\)"),
        ({"a": [1.0, np.nan, 1.2], "b": [0, 1, 2, 3]}, r"times\['a'\]: frame 1 not finite"),
        ({"a": [1.0, 1.0, 1.2], "b": [0, 1, 2, 3]}, r"times\['a'\]: not increasing at frame 1"),
    ]:
        with pytest.raises(ValueError, match=msg):
            Capture.from_arrays(frames, times=times)
    with pytest.raises(ValueError, match="'mine' is not a valid Clock"):
        Capture.from_arrays(frames, times={"a": [0, 1, 2], "b": [0, 1, 2, 3]}, clock="mine")


def test_info_shows_the_times(tmp_path, capsys):
    _images(tmp_path / "a", range(6))
    _images(tmp_path / "b", range(6))
    _camera_csv(tmp_path / "a.csv", [(n, 10 + 0.04 * n) for n in range(6)])
    late = [0.001, 0.002, 0.003, 0.002, 0.002, 0.012]  # b behind a by these
    _camera_csv(tmp_path / "b.csv", [(n, 10 + 0.04 * n + d) for n, d in enumerate(late)])
    info = describe(tmp_path)
    assert (info.times, info.clock) == ("camera file", "common")
    assert info.time_spread_median_ms == pytest.approx(2.0, abs=1e-9)
    assert info.time_spread_max_ms == pytest.approx(12.0, abs=1e-9)
    assert info.time_spread_max_number == 5
    assert info.cameras[0].frame_interval_s == pytest.approx(0.04, abs=1e-12)
    # the median of b's steps 41, 41, 39, 40, 50 ms
    assert info.cameras[1].frame_interval_s == pytest.approx(0.041, abs=1e-12)
    text = info.format()
    assert "frame times: camera file (a.csv, b.csv); one clock shared by the cameras" in text
    assert "spread of one frame's times across cameras: median 2.0 ms, max 12.0 ms (frame 5)" in (
        text
    )
    assert main(["info", str(tmp_path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["clock"] == "common" and d["cameras"][1]["times_source"] == str(tmp_path / "b.csv")
    assert d["time_spread_max_ms"] == pytest.approx(12.0, abs=1e-9)
    # --timestamps is for captures
    assert main(["info", str(tmp_path / "a.csv"), "--timestamps", str(tmp_path / "b.csv")]) == 1
    assert "--timestamps gives the frame times of a capture folder" in capsys.readouterr().err
    # no times: no times line
    (tmp_path / "a.csv").unlink()
    (tmp_path / "b.csv").unlink()
    text = describe(tmp_path).format()
    assert "frame times" not in text and "spread" not in text and "interval" not in text


def test_a_found_file_that_is_something_else_says_to_move_it(tmp_path):
    _images(tmp_path / "a", range(2))
    _images(tmp_path / "b", range(2))
    (tmp_path / "timestamps.csv").write_text("when,what\n1,start\n")
    with pytest.raises(InputFileError) as e:
        open_capture(tmp_path, ["a", "b"])
    msg = str(e.value)
    assert "line 1: no column sync_index, cam_id, frame_index, frame_time" in msg
    assert msg.endswith(
        "(timestamps.csv was found in the capture folder and read as its frame times; if it is "
        "something else, move it out)"
    )
    (tmp_path / "timestamps.csv").unlink()
    (tmp_path / "a.csv").write_text("x,y\n")
    with pytest.raises(InputFileError, match=r"a\.csv was found in the capture folder"):
        open_capture(tmp_path, ["a", "b"])
