"""Camera times of a capture and blobs brought to the first camera's instants."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from recon.frames import Capture
from recon.timing import (
    blob_tracks,
    camera_times,
    capture_times,
    reference_instants,
    synchronise_blobs,
    time_rate_hz,
)
from synth_render.rig_generator import RigSpec, make_rig

RATE = 120.0
OFFSETS = np.array([0.0, 0.4, -1.3, 2.7])  # frames


def _markers(t):
    """(T, 4, 3) mm: four markers on a moving hand, 40 mm apart."""
    centre = np.stack([120 * np.sin(3.0 * t), 60 * np.cos(2.0 * t), 40 * np.sin(5.0 * t)], -1)
    return centre[:, None, :] + np.array([[0, 0, 0], [40, 0, 0], [0, 40, 0], [40, 40, 20.0]])


@pytest.fixture(scope="module")
def unsynced():
    rig = make_rig(RigSpec())
    meta = replace(
        rig.metadata,
        frame_rate_hz=RATE,
        time_offset_s={n: o / RATE for n, o in zip(rig.names, OFFSETS, strict=True)},
    )
    return replace(rig, metadata=meta)


def test_times_of_an_unsynchronised_rig_and_none_for_a_synchronised_one(unsynced):
    cap = Capture.from_arrays({n: [np.zeros((4, 4), np.uint8)] * 5 for n in unsynced.names})
    times = camera_times(cap, unsynced, RATE)
    np.testing.assert_allclose(times[2], (np.arange(5) - 1.3) / RATE)
    assert (
        camera_times(
            cap, replace(unsynced, metadata=replace(unsynced.metadata, time_offset_s={})), RATE
        )
        is None
    )
    ref = np.array([[0.0, np.nan, 0.2, 0.3]])
    np.testing.assert_allclose(reference_instants(ref), [0.0, 0.1, 0.2, 0.3])


def test_rate_of_the_times_is_the_rigs(unsynced, caplog):
    assert time_rate_hz(unsynced, 100.0, 120.0) == RATE
    assert "measured at 120 Hz" in caplog.text
    plain = replace(unsynced, metadata=replace(unsynced.metadata, time_offset_s={}))
    assert time_rate_hz(plain, 100.0, 120.0) == 100.0
    assert time_rate_hz(plain, None, 90.0) == 90.0


def test_blobs_reach_the_reference_instants(unsynced):
    T = 60
    times = np.array([(np.arange(T) + o) / RATE for o in OFFSETS])
    blobs = []
    rng = np.random.default_rng(3)
    for c, cam in enumerate(unsynced.cameras):
        px = cam.project(_markers(times[c]).reshape(-1, 3)).reshape(T, -1, 2)
        per = []
        for k in range(T):
            order = rng.permutation(4)
            per.append((px[k, order], np.full(4, 3.0), np.zeros(4, bool), np.zeros(4, bool)))
        per[30] = None  # an unreadable frame
        if c == 1:  # a reflection in one frame: no track carries it to another instant
            xy, r, m, cv = per[10]
            per[10] = (
                np.vstack([xy, [[5.0, 5.0]]]),
                np.append(r, 3.0),
                np.append(m, False),
                np.append(cv, False),
            )
        blobs.append(per)
    at = reference_instants(times)
    out, dropped = synchronise_blobs(blobs, times, at, max_step_px=25.0)
    for c, cam in enumerate(unsynced.cameras):
        truth = cam.project(_markers(at).reshape(-1, 3)).reshape(T, -1, 2)
        full = 0
        for k in range(T):
            xy = out[c][k][0]
            if len(xy) == 0:
                continue
            d = np.linalg.norm(xy[:, None] - truth[k][None], axis=-1).min(axis=1)
            assert d.max() < 0.05, (c, k)  # px
            full += len(xy) == 4
        # most frames keep all four markers; only the track ends and the unreadable frame lose
        assert full >= T - 12
    assert [len(b[0]) for b in out[0]] == [0 if b is None else 4 for b in blobs[0]]
    assert dropped == {1: 1, 2: 0, 3: 0}


def test_tracks_that_do_not_overlap_share_a_column():
    # marker a in frames 0-9, marker b in frames 12-19, a reflection in frame 5 only
    T = 20
    per = []
    for k in range(T):
        pts = []
        if k < 10:
            pts.append([100 + 2.0 * k, 100])
        if k >= 12:
            pts.append([300 + 2.0 * k, 200])
        if k == 5:
            pts.append([500.0, 500])
        xy = np.array(pts).reshape(-1, 2)
        per.append((xy, np.full(len(xy), 3.0), np.zeros(len(xy), bool)))
    (arr,) = blob_tracks([per], max_step_px=10.0)
    assert arr.shape == (T, 1, 2)  # one column: a and b in turn, the reflection left out
    np.testing.assert_allclose(arr[3, 0], [106, 100])
    np.testing.assert_allclose(arr[15, 0], [330, 200])
    assert np.isnan(arr[10:12, 0]).all()


def test_own_clock_times_keep_their_spacing_on_the_frame_numbers():
    frames = {n: [np.zeros((4, 4), np.uint8)] * 6 for n in ("a", "b")}
    even = 1000.0 + np.arange(6) / RATE  # a camera's uptime: evenly spaced
    uneven = np.array([0.0, 1.0, 2.5, 3.0, 4.0, 5.0]) / RATE  # a frame exposed late
    cap = Capture.from_arrays(frames, times={"a": even, "b": uneven}, clock="own")
    got = capture_times(cap, RATE)
    np.testing.assert_allclose(got[0], np.arange(6) / RATE)  # even: the frame numbers
    np.testing.assert_allclose(got[1], uneven)  # uneven: its own spacing, from frame 0
    ref = np.array([[np.nan, 1.0, 2.0, 3.0, np.nan]])
    np.testing.assert_allclose(reference_instants(ref), [0.0, 1.0, 2.0, 3.0, 4.0])


def test_offsets_measured_against_another_time_base_are_questioned(unsynced, caplog):
    frames = {n: [np.zeros((4, 4), np.uint8)] * 5 for n in unsynced.names}
    stamped = Capture.from_arrays(
        frames, times={n: 100.0 + np.arange(5) / RATE for n in unsynced.names}, clock="common"
    )
    numbered = Capture.from_arrays(frames)
    on_numbers = replace(unsynced, metadata=replace(unsynced.metadata, time_base="frame-numbers"))
    camera_times(numbered, on_numbers, RATE)
    assert "measured against" not in caplog.text
    camera_times(stamped, on_numbers, RATE)
    assert "measured against frame numbers, but this capture's frames are timed by " in caplog.text
    assert "timestamps" in caplog.text and "jcor sync" in caplog.text
