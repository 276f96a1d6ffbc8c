"""Frame times of a real unsynchronised capture: caliscope's timestamps.csv and its four mp4s."""

from __future__ import annotations

import csv

import cv2
import numpy as np
import pytest

from jcor.cli import main
from recon.frames import open_capture
from recon.info import describe
from recon.timestamps import Clock, median_interval_s, read_timestamps_table

NAMES = ["cam_0", "cam_1", "cam_2", "cam_3"]
pytestmark = pytest.mark.realdata


def _paths(shared_data):
    base = shared_data / "caliscope-charuco4"
    return base / "capture", base / "source" / "timestamps.csv"


def _plain_rows(table):
    """The table parsed with the csv module, as a cross-check: cam_id -> rows."""
    out: dict[int, list[dict]] = {}
    with open(table, newline="") as f:
        for r in csv.DictReader(f):
            out.setdefault(int(r["cam_id"]), []).append(r)
    return out


def test_the_table_against_a_plain_parse(shared_data):
    _, table = _paths(shared_data)
    times = read_timestamps_table(table, NAMES)
    plain = _plain_rows(table)
    for c, name in enumerate(NAMES):
        t = times[name]
        rows = sorted(plain[c], key=lambda r: int(r["frame_index"]))
        # 111 rows per camera; here sync_index equals frame_index, 26-136, nothing dropped
        assert t.numbers.tolist() == [int(r["sync_index"]) for r in rows] == list(range(26, 137))
        assert [int(r["frame_index"]) for r in rows] == list(range(26, 137))
        assert t.times_s.tolist() == [float(r["frame_time"]) for r in rows]
        assert t.clock is Clock.COMMON and t.positional
    assert times["cam_0"].by_number[26] == 123.337921
    assert times["cam_3"].by_number[136] == 141.6679703
    intervals = [median_interval_s(times[n].numbers, times[n].times_s) for n in NAMES]
    np.testing.assert_allclose(
        intervals, [0.16668485, 0.16693903, 0.1667338, 0.16701247], atol=1e-8
    )


def test_the_capture_takes_the_tables_times_and_sync_index(shared_data):
    capture, table = _paths(shared_data)
    cap = open_capture(capture, NAMES, timestamps=table)
    assert cap.n_frames == 111 and cap.frame_numbers.tolist() == list(range(26, 137))
    assert cap.gaps == {} and cap.clock is Clock.COMMON and cap.times.shape == (4, 111)
    assert cap.times[0, 0] == 123.337921  # frame 26 of cam_0
    spread = cap.time_spread_s
    assert np.median(spread) == pytest.approx(3.0018e-3, abs=1e-7)
    assert spread.max() == pytest.approx(42.73515e-3, abs=1e-8)
    assert cap.frame_numbers[np.argmax(spread)] == 49
    assert int((spread > 0.010).sum()) == 22
    # frame 26 is each video's first frame: the same image as reading the video directly
    for s in cap.streams:
        v = cv2.VideoCapture(str(s.path))
        ok, first = v.read()
        v.release()
        _, img, skip = next(s.iter_frames(0, 1))
        assert ok and skip is None and np.array_equal(img, first)


def test_the_videos_own_container_times(shared_data):
    capture, _ = _paths(shared_data)
    cap = open_capture(capture, NAMES)
    assert cap.clock is Clock.OWN and cap.frame_numbers.tolist() == list(range(111))
    for s in cap.streams:  # 6 fps containers: k / 6 s from 0, whatever the cameras' offsets
        np.testing.assert_allclose(s.times, np.arange(111) / 6.0, atol=1e-9)
    assert np.isnan(cap.time_spread_s).all()


def test_info_with_the_table(shared_data, capsys):
    capture, table = _paths(shared_data)
    info = describe(capture, timestamps=table)
    assert (info.times, info.clock, info.first_number) == ("timestamps table", "common", 26)
    assert info.time_spread_median_ms == pytest.approx(3.0018, abs=1e-4)
    assert info.time_spread_max_ms == pytest.approx(42.73515, abs=1e-5)
    assert [round(c.frame_interval_s * 1000, 2) for c in info.cameras] == [
        166.68,
        166.94,
        166.73,
        167.01,
    ]
    assert main(["info", str(capture), "--timestamps", str(table)]) == 0
    out = capsys.readouterr().out
    assert f"frame times: timestamps table {table}; one clock shared by the cameras" in out
    assert "spread of one frame's times across cameras: median 3.0 ms, max 42.7 ms (frame 49)" in (
        out
    )
    assert "111 frames (numbers 26-136) in every camera" in out
