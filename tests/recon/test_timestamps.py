"""Frame times read from timestamp tables, per-camera files and video containers."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from jcor.errors import InputFileError, MissingInputError
from recon import timestamps as ts
from recon.timestamps import (
    Clock,
    TimesKind,
    container_times,
    median_interval_s,
    read_camera_times,
    read_timestamps_table,
)

HEADER = "sync_index,cam_id,frame_index,frame_time\n"


def _table(path, rows, header=HEADER):
    path.write_text(header + "".join(",".join(str(c) for c in r) + "\n" for r in rows))
    return path


def _video(path, n, fps=25.0, size=(32, 24)):
    """An MJPG AVI of ``n`` frames whose grey level is 10 × the frame index."""
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, size)
    assert w.isOpened()
    for k in range(n):
        w.write(np.full((size[1], size[0], 3), (10 * k) % 256, np.uint8))
    w.release()
    return path


def test_table_gives_each_camera_its_rows_in_frame_index_order(tmp_path):
    # rows out of order, as caliscope writes them (all cameras of one sync_index together)
    rows = [
        (5, 1, 40, 10.004),
        (5, 0, 12, 10.001),
        (6, 0, 13, 10.101),
        (7, 0, 14, 10.199),
        (7, 1, 42, 10.205),  # camera 1 dropped sync_index 6
        (6, 2, 0, 10.1),  # a camera not in the rig
    ]
    times = read_timestamps_table(_table(tmp_path / "t.csv", rows), ["cam_1", "cam_0"])
    assert list(times) == ["cam_1", "cam_0"]
    c0, c1 = times["cam_0"], times["cam_1"]
    assert c0.numbers.tolist() == [5, 6, 7] and c0.times_s.tolist() == [10.001, 10.101, 10.199]
    assert c0.lines.tolist() == [3, 4, 5]  # the header is line 1
    assert c1.numbers.tolist() == [5, 7] and c1.times_s.tolist() == [10.004, 10.205]
    assert (c0.clock, c0.kind, c0.positional) == (Clock.COMMON, TimesKind.TABLE, True)
    assert c0.by_number == {5: 10.001, 6: 10.101, 7: 10.199}
    assert median_interval_s(c1.numbers, c1.times_s) == pytest.approx((10.205 - 10.004) / 2)


def test_table_columns_in_any_order_and_the_older_port_column(tmp_path):
    p = _table(
        tmp_path / "t.csv",
        [(1.0, 3, "7.0", 1), (2, 4, 8, 1)],  # a whole number written as 7.0 is one
        header="\ufeffframe_time, frame_index ,sync_index,port\n",
    )
    t = read_timestamps_table(p, ["port_1"])["port_1"]  # port 1 -> camera port_1
    assert t.numbers.tolist() == [7, 8] and t.times_s.tolist() == [1.0, 2.0]


def test_camera_file_in_any_row_order_with_its_clock(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text("# clock: own\nframe,time_s\n2,0.2\n0,0.0\n1,0.1\n\n")
    t = read_camera_times(p, "a")
    assert t.numbers.tolist() == [0, 1, 2] and t.times_s.tolist() == [0.0, 0.1, 0.2]
    assert t.lines.tolist() == [4, 5, 3] and t.positional is False
    assert (t.clock, t.kind, t.source) == (Clock.OWN, TimesKind.CAMERA_FILE, p)
    p.write_text("time_s,frame\n1.5e0,10\n1.6,11\n")
    t = read_camera_times(p, "a")
    assert (t.clock, t.numbers.tolist(), t.times_s.tolist()) == (Clock.COMMON, [10, 11], [1.5, 1.6])


TABLE_REFUSALS = [
    ("sync_index,cam_id,frame_time\n0,0,1.0\n", r"line 1: no column frame_index"),
    (HEADER.strip() + ",exposure\n0,0,0,1.0,3\n", r"line 1: unknown column\(s\) exposure"),
    ("sync_index,cam_id,cam_id,frame_index,frame_time\n", r"line 1: column 'cam_id' appears twice"),
    (HEADER + "0,0,0,1.0\n1,0,1\n", r"line 3: 3 cells where the header has 4 columns"),
    (HEADER + "0,0,0,1.0\n1,0,1,1.1,9\n", r"line 3: 5 cells"),
    (HEADER + "0,0,x,1.0\n", r"line 2: frame_index 'x' is not a whole number"),
    (HEADER + "0,0,1.5,1.0\n", r"line 2: frame_index '1.5' is not a whole number"),
    (HEADER + "0,0,0,abc\n", r"line 2: frame_time 'abc' is not a number"),
    (HEADER + "0,0,0,1.0\n1,0,1,nan\n", r"line 3: frame_time 'nan' is not finite"),
    (HEADER + "0,0,0,-inf\n", r"line 2: frame_time '-inf' is not finite"),
    (HEADER + "0,0,0,1e999\n", r"line 2: frame_time '1e999' is not finite"),
    (HEADER + "0,0,0,\n", r"line 2: frame_time '' is not a number"),
    (HEADER + "0,-1,0,1.0\n", r"line 2: cam_id -1 is negative"),
    (HEADER + "0,0,0," + "9" * 30 + "\n", None),  # finite, valid: one row, no interval
    (
        HEADER + "0,0,0,1.0\n1,0,0,1.1\n",
        r"lines 2 and 3: camera cam_0 has two rows of frame_index 0",
    ),
    (
        HEADER + "0,0,0,1.0\n0,0,1,1.1\n",
        r"lines 2 and 3: camera cam_0's sync_index two frames in one",
    ),
    (HEADER + "5,0,0,1.0\n4,0,1,1.1\n", r"lines 2 and 3: camera cam_0's sync_index goes down"),
    (HEADER + "0,0,0,1.0\n1,0,1,0.9\n", r"line 3: camera cam_0's time goes back \(1 s at"),
    (HEADER + "0,0,0,1.0\n1,0,1,1.0\n", r"line 3: camera cam_0's time repeats"),
    (HEADER + "0,0,0,1000\n1,0,1,1167\n2,0,2,1333\n", r"166.5 s apart \(median\).*in seconds"),
    (HEADER + "0,0,0,1e-9\n1,0,1,2e-9\n", r"1e-09 s apart"),
    (HEADER, r"header only, no rows"),
    ("", r"empty \(no header line\)"),
    ("# a comment\n\n", r"empty \(no header line\)"),
    (HEADER + "0,1,0,1.0\n", r"no rows of camera\(s\) cam_0 of the rig; the table holds cam_1"),
]


@pytest.mark.parametrize(("text", "message"), TABLE_REFUSALS)
def test_table_refusals_name_the_file_and_line(tmp_path, text, message):
    p = tmp_path / "timestamps.csv"
    p.write_text(text)
    if message is None:
        assert read_timestamps_table(p, ["cam_0"])["cam_0"].times_s.tolist() == [float("9" * 30)]
        return
    with pytest.raises(InputFileError, match=message) as e:
        read_timestamps_table(p, ["cam_0"])
    assert str(p) in str(e.value)


CAMERA_REFUSALS = [
    ("frame,time\n0,1\n", r"line 1: no column time_s and unknown column\(s\) time"),
    ("frame,time_s\n0,1\n0,1.1\n", r"lines 2 and 3: two rows of frame 0"),
    ("frame,time_s\n3,1\n0,1.1\n", r"line 2: camera a's time goes back"),
    ("frame,time_s\n0,1,2\n", r"line 2: 3 cells"),
    ("frame,time_s\n0,0x10\n", r"line 2: time_s '0x10' is not a number"),
    ("frame,time_s\n0,1_000\n", r"line 2: time_s '1_000' is not a number"),
    ("frame,time_s\n0,inf\n", r"line 2: time_s 'inf' is not finite"),
    ("# clock: mine\nframe,time_s\n0,1\n", r"line 1: clock 'mine' is neither 'common'"),
    ("frame,time_s\n" + "1" * 19 + ",1\n", r"line 2: frame '1{19}' is not a whole number"),
]


@pytest.mark.parametrize(("text", "message"), CAMERA_REFUSALS)
def test_camera_file_refusals_name_the_file_and_line(tmp_path, text, message):
    p = tmp_path / "a.csv"
    p.write_text(text)
    with pytest.raises(InputFileError, match=message) as e:
        read_camera_times(p, "a")
    assert f"camera a's times {p}" in str(e.value)


def test_binary_and_missing_files(tmp_path):
    p = tmp_path / "t.csv"
    p.write_bytes(HEADER.encode() + b"0,0,0,1.0\n\xff\xfe\n")
    with pytest.raises(InputFileError, match=r"line 3: not text \(byte 0xff\)"):
        read_timestamps_table(p, ["cam_0"])
    p.write_bytes(HEADER.encode() + b"0,0,0,1.0\x00\n")
    with pytest.raises(InputFileError, match=r"line 2: holds a NUL byte"):
        read_timestamps_table(p, ["cam_0"])
    with pytest.raises(MissingInputError, match=r"nothing.csv does not exist"):
        read_timestamps_table(tmp_path / "nothing.csv", ["cam_0"])
    with pytest.raises(InputFileError, match=r"is not a file"):
        read_camera_times(tmp_path, "a")


def test_absurd_sizes_are_refused_before_reading(tmp_path, monkeypatch):
    p = _table(tmp_path / "t.csv", [(k, 0, k, 1.0 + 0.01 * k) for k in range(200)])
    monkeypatch.setattr(ts, "MAX_FILE_BYTES", 1000)
    with pytest.raises(InputFileError, match=r"MiB, more than the 0 MiB a times file may be"):
        read_timestamps_table(p, ["cam_0"])
    monkeypatch.setattr(ts, "MAX_FILE_BYTES", 10**6)
    monkeypatch.setattr(ts, "MAX_ROWS", 100)
    with pytest.raises(InputFileError, match=r"more than 100 rows"):
        read_timestamps_table(p, ["cam_0"])
    monkeypatch.setattr(ts, "MAX_ROWS", 1000)
    assert read_timestamps_table(p, ["cam_0"])["cam_0"].times_s.size == 200


def test_a_video_container_gives_times_at_one_over_its_rate(tmp_path):
    path = _video(tmp_path / "a.avi", 12, fps=25.0)
    t = container_times(path, "a")
    assert (t.clock, t.kind, t.source, t.positional) == (
        Clock.OWN,
        TimesKind.CONTAINER,
        path,
        False,
    )
    assert t.numbers.tolist() == list(range(12))
    np.testing.assert_allclose(t.times_s, np.arange(12) / 25.0, atol=1e-9)
    assert median_interval_s(t.numbers, t.times_s) == pytest.approx(0.04, abs=1e-12)
    with pytest.raises(InputFileError, match=r"holds more than 5 frames"):
        container_times(path, "a", max_frames=5)
    junk = tmp_path / "b.avi"
    junk.write_bytes(b"not a video at all" * 10)
    with pytest.raises(InputFileError, match=r"camera b: cannot open video .*b\.avi"):
        container_times(junk, "b")


def test_median_interval_counts_frames_across_a_gap():
    assert median_interval_s([0, 1, 3, 4], [0.0, 0.1, 0.3, 0.4]) == pytest.approx(0.1)
    assert median_interval_s([0, 1, 2], [0.0, np.nan, 0.2]) == pytest.approx(0.1)
    assert np.isnan(median_interval_s([0], [0.0]))


def test_windows_line_ends_and_blank_lines_keep_the_line_numbers(tmp_path):
    p = tmp_path / "t.csv"
    p.write_bytes(HEADER.replace("\n", "\r\n").encode() + b"0,0,0,1.0\r\n\r\n1,0,1,oops\r\n")
    with pytest.raises(InputFileError, match=r"line 4: frame_time 'oops' is not a number"):
        read_timestamps_table(p, ["cam_0"])
    p.write_bytes(HEADER.encode() + b"0,0,0,1.0\r\n\r\n1,0,1,1.1\r\n")
    assert read_timestamps_table(p, ["cam_0"])["cam_0"].lines.tolist() == [2, 4]
