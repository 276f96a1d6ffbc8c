"""caliscope's four webcams are not synchronised: their frames paired by timestamps or by
measured time offsets, against pairing them by index (``caliscope-charuco4`` of the real data).

The webcams run at about 6 fps (167 ms between frames) and film a hand-held ChArUco board. The
recording's ``timestamps.csv`` says the frames of one index were stamped up to 43 ms apart,
3 ms at the median. Each rig is checked on the board (neighbouring corners, truth 54 mm, and
the reprojection RMS of the triangulated corners) with the corners paired the way that rig was
calibrated from them: by index as filmed, resampled to the first camera's instants by the
timestamps, or resampled by the timestamps plus the offsets that ``--sync`` measures.

Measured (``--fix-k3``; bundle-adjustment RMS | board check):
- by index:                 1.175 px | 54.061 ± 0.592 mm at 1.328 px (768 distances)
- by timestamps:            1.144 px | 54.039 ± 0.545 mm at 1.255 px (765), 2130 of 2196
  observations carried, the 66 others at the ends of a camera's track;
- by index, those 66 left out too: 1.173 px | 54.038 ± 0.544 mm at 1.269 px. Leaving out the
  track ends is most of what the timestamps do to the distances; the resampling lowers the
  reprojection RMS;
- timestamps and ``--sync``: 0.428 px | 54.003 ± 0.243 mm at 0.441 px (748), offsets
  −0.671, +0.142, +0.164 frames (−112, +24, +27 ms): the timestamps leave out a constant delay
  per camera that is far larger than their own spread.
The module takes about a minute on two shared cores (three detections, the ``--sync`` run
30-40 s).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from calib.board import Board
from calib.board_check import board_spacing
from calib.calibrate import CalibrationOptions, calibrate_board
from calib.rigfile import read_rig
from calib.sync import synchronise
from calib.timing import TimeAlignment, time_alignment
from jcor.cli import main
from recon.frames import open_capture
from recon.observations import board_detections
from tests.conftest import SHARED_DATA

FOLDER = SHARED_DATA / "caliscope-charuco4"
TABLE = FOLDER / "source" / "timestamps.csv"
SPEC = "charuco:4x5:54:40.5:DICT_4X4_1000"
NAMES = ["cam_0", "cam_1", "cam_2", "cam_3"]
RATE_HZ = 6.0


def _skip_without_data() -> None:
    if not FOLDER.is_dir():
        pytest.skip(f"real test data not found at {FOLDER} (it lives beside the checkout)")


@pytest.fixture(scope="module")
def filmed():
    """The capture with its timestamps, and the board corners as filmed (C, F, N, 2)."""
    _skip_without_data()
    capture = open_capture(FOLDER / "capture", NAMES, timestamps=TABLE)
    found = board_detections(capture, Board.parse(SPEC), 1, False)
    return capture, found


def _cli(out, *extra):
    report = out.parent / (out.stem + "_report")
    args = ["calibrate", str(FOLDER / "capture"), "--board", SPEC, "--fix-k3", "-o", str(out)]
    assert main([*args, "--no-progress", "--report", str(report), *extra]) == 0
    return read_rig(out), json.loads((report / "report.json").read_text())


@pytest.fixture(scope="module")
def runs(filmed, tmp_path_factory):
    """Per pairing: (bundle-adjustment RMS px, board check on the corners paired that way,
    rig, report notes or None)."""
    capture, found = filmed
    board = Board.parse(SPEC)
    corners, times = found.corners, capture.times
    out = {}

    def library(o):  # jcor calibrate without timestamps (tests/calib/test_caliscope.py)
        return calibrate_board(
            board,
            o,
            found.sizes,
            NAMES,
            options=CalibrationOptions(fix_k3=True),
            polarity_views=found.polarity_views,
        )

    index = library(corners)
    out["index"] = (index.report.rms_px, board_spacing(index.rig.cameras, board, corners))
    folder = tmp_path_factory.mktemp("caliscope_times")
    rig, report = _cli(folder / "timestamps.toml", "--timestamps", str(TABLE))
    resampled = synchronise(corners, times, np.zeros(4))[0]
    out["timestamps"] = (report["rms_px"], board_spacing(rig.cameras, board, resampled))
    out["timestamps notes"] = report["notes"]
    # by index, leaving out what the timestamps' resampling leaves out
    masked = np.where(np.isfinite(resampled), corners, np.nan)
    same = library(masked)
    out["index, same"] = (same.report.rms_px, board_spacing(same.rig.cameras, board, masked))
    rig, report = _cli(folder / "sync.toml", "--timestamps", str(TABLE), "--sync")
    offsets = np.array([rig.time_offset_s(n) for n in NAMES])
    synced = synchronise(corners, times, offsets)[0]
    out["sync"] = (report["rms_px"], board_spacing(rig.cameras, board, synced))
    out["sync rig"], out["sync notes"] = rig, report["notes"]
    return out


@pytest.mark.realdata
def test_the_timestamps_spread_as_the_data_says(shared_data, filmed):
    capture, found = filmed
    assert capture.clock == "common" and capture.times.shape == (4, 111)
    spread = capture.time_spread_s
    assert np.isfinite(spread).all()
    # the README: up to 43 ms apart, 3 ms at the median (measured 42.74 ms, 3.00 ms)
    assert spread.max() == pytest.approx(0.04274, abs=0.0002)
    assert np.median(spread) == pytest.approx(0.00300, abs=0.0002)
    # the frames the board is seen in by two or more cameras: 2.39 ms median, 22.42 ms at most;
    # each observation of cameras 1-3 from cam_0's instant: 1.18 ms median, 10.89 ms p95
    resampled = synchronise(found.corners, capture.times, np.zeros(4))[0]
    aligned = time_alignment(found.corners, capture.times, resampled)
    assert aligned.n_frames == 48
    assert aligned.median_spread_s == pytest.approx(0.00239, abs=0.0001)
    assert aligned.max_spread_s == pytest.approx(0.02242, abs=0.0001)
    lag = aligned.observation_lag_s
    assert lag.size == 1469
    assert np.median(lag) == pytest.approx(0.00118, abs=0.0001)
    assert np.percentile(lag, 95) == pytest.approx(0.01089, abs=0.0002)
    # resampled, every carried observation is at cam_0's instant: 66 cannot be carried
    assert (aligned.observed, aligned.carried) == (2196, 2130)


@pytest.mark.realdata
def test_timestamp_pairing_beats_pairing_by_index(shared_data, runs):
    rms_index, index = runs["index"]
    rms_times, times = runs["timestamps"]
    assert rms_index == pytest.approx(1.175, abs=0.01)
    assert rms_times == pytest.approx(1.144, abs=0.01)
    assert index.mean_mm == pytest.approx(54.061, abs=0.01)
    assert times.mean_mm == pytest.approx(54.039, abs=0.01)
    assert (index.sd_mm, times.sd_mm) == pytest.approx((0.592, 0.545), abs=0.01)
    assert (index.rms_px, times.rms_px) == pytest.approx((1.328, 1.255), abs=0.01)
    assert (index.distances_mm.size, times.distances_mm.size) == (768, 765)
    # the requirement: lower reprojection RMS, nearer 54 mm, no wider spread
    assert rms_times < rms_index
    assert times.rms_px < index.rms_px
    assert abs(times.mean_mm - 54.0) < abs(index.mean_mm - 54.0)
    assert times.sd_mm < index.sd_mm
    # and the report says what pairing by index would have left, and what was carried
    (note,) = [n for n in runs["timestamps notes"] if n.startswith("time spread:")]
    assert "up to 22.4 ms apart (2.4 ms at the median, over 48 frames" in note
    assert "resampled to cam_0's instants: 2130 of 2196 observations, 66 left out" in note


@pytest.mark.realdata
def test_the_resampling_not_only_the_left_out_track_ends_lowers_the_rms(shared_data, runs):
    rms_same, same = runs["index, same"]
    rms_times, times = runs["timestamps"]
    # the same observations by index: 1.173 px, 54.038 ± 0.544 mm at 1.269 px
    assert rms_same == pytest.approx(1.173, abs=0.01)
    assert same.mean_mm == pytest.approx(54.038, abs=0.01)
    assert same.rms_px == pytest.approx(1.269, abs=0.01)
    assert rms_times < rms_same - 0.02
    assert times.rms_px < same.rms_px
    assert same.distances_mm.size == times.distances_mm.size


@pytest.mark.realdata
def test_measured_offsets_hold_the_cameras_delay_the_timestamps_leave_out(shared_data, runs):
    rms_sync, synced = runs["sync"]
    rms_times, times = runs["timestamps"]
    rig = runs["sync rig"]
    # measured: -0.671 ± 0.014, +0.142 ± 0.015, +0.164 ± 0.004 frames at 6 Hz
    assert rig.metadata.frame_rate_hz == pytest.approx(RATE_HZ, rel=1e-3)
    offsets = np.array([rig.time_offset_s(n) for n in NAMES]) * RATE_HZ
    np.testing.assert_allclose(offsets, [0.0, -0.671, 0.142, 0.164], atol=0.03)
    sd_ms = 1000 * np.array([rig.metadata.time_offset_sd_s[n] for n in NAMES])
    assert sd_ms[0] == 0.0 and np.all(sd_ms[1:] < 4.0)
    # far beyond the timestamps' own spread: cam_1 is exposed about 112 ms earlier
    assert abs(offsets[1]) / RATE_HZ > 2 * 0.04274
    # measured: 0.428 px, 54.003 ± 0.243 mm at 0.441 px (748 distances)
    assert rms_sync == pytest.approx(0.428, abs=0.01)
    assert synced.mean_mm == pytest.approx(54.003, abs=0.01)
    assert synced.sd_mm == pytest.approx(0.243, abs=0.01)
    assert synced.rms_px == pytest.approx(0.441, abs=0.01)
    assert rms_sync < 0.5 * rms_times and synced.rms_px < 0.5 * times.rms_px
    assert synced.sd_mm < 0.5 * times.sd_mm
    assert abs(synced.mean_mm - 54.0) < abs(times.mean_mm - 54.0)
    # the report: by frame number the exposures were up to 158.5 ms apart (139.2 ms median)
    (note,) = [n for n in runs["sync notes"] if n.startswith("time spread:")]
    assert note.startswith(f"time spread: time offsets measured to {sd_ms.max():.1f} ms (sd); ")
    found = re.search(r"up to ([\d.]+) ms apart \(([\d.]+) ms at the median", note)
    assert found is not None, note
    # they follow the measured offsets, held above to 0.03 frame (5 ms at 6 Hz)
    assert float(found[1]) == pytest.approx(158.5, abs=6.0)
    assert float(found[2]) == pytest.approx(139.2, abs=6.0)
    carried = re.search(r"(\d+) of 2196 observations, (\d+) left out", note)
    assert carried is not None and abs(int(carried[1]) - 2120) <= 10, note


def test_time_alignment_on_a_hand_made_case():
    """Two frames seen by both cameras 5 and 20 ms apart, one by camera 1 alone."""
    pts = np.full((2, 3, 1, 2), np.nan)
    pts[0, 0], pts[1, 0] = 1.0, 2.0
    pts[0, 1], pts[1, 1] = 1.0, 2.0
    pts[1, 2] = 3.0
    times = np.array([[0.0, 1.0, 2.0], [0.005, 0.98, 2.5]])
    resampled = pts.copy()
    resampled[1, 0] = np.nan
    got = time_alignment(pts, times, resampled)
    assert isinstance(got, TimeAlignment)
    np.testing.assert_allclose(got.frame_spread_s, [0.005, 0.02, np.nan])
    np.testing.assert_allclose(np.sort(got.observation_lag_s), [0.005, 0.02])
    assert (got.observed, got.carried, got.n_frames) == (5, 4, 2)
    assert got.median_spread_s == pytest.approx(0.0125)
    text = got.to_text("cam_0")
    assert "up to 20.0 ms apart (12.5 ms at the median, over 2 frames" in text
    assert "4 of 5 observations, 1 left out" in text
    with pytest.raises(ValueError, match="times"):
        time_alignment(pts, times[:, :2], resampled)
