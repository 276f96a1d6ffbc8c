"""Camera times of a capture and blobs brought to the first camera's instants."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from recon.frames import Capture
from recon.timing import camera_times, reference_instants, synchronise_blobs, time_rate_hz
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
            per.append((px[k, order], np.full(4, 3.0), np.zeros(4, bool)))
        per[30] = None  # an unreadable frame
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
    assert dropped[1] > 0
