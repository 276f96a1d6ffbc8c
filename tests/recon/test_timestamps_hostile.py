"""Mutated times files are read or refused with InputFileError: never another exception."""

from __future__ import annotations

import numpy as np
import pytest

from jcor.errors import InputFileError
from recon.timestamps import read_camera_times, read_timestamps_table
from tests.fuzz.mutations import mutate_bytes, mutate_text

SEED = 20261217
CASES = 300


def _table_bytes() -> bytes:
    rows = [(s, c, s, 50 + 0.1 * s + 0.003 * c) for s in range(40) for c in range(3)]
    text = "sync_index,cam_id,frame_index,frame_time\n"
    return (text + "".join(f"{s},{c},{f},{t!r}\n" for s, c, f, t in rows)).encode()


def _camera_bytes() -> bytes:
    return (
        "# clock: own\nframe,time_s\n" + "".join(f"{k},{0.04 * k!r}\n" for k in range(60))
    ).encode()


def _fuzz(tmp_path, data: bytes, read) -> tuple[int, int]:
    rng = np.random.default_rng(SEED)
    path = tmp_path / "t.csv"
    read_ok = refused = 0
    for case in range(CASES):
        mutated, how = (mutate_text if case % 2 else mutate_bytes)(data, rng)
        path.write_bytes(mutated)
        try:
            read(path)
            read_ok += 1
        except InputFileError as exc:
            assert str(path) in str(exc), (case, how, str(exc))
            refused += 1
        except Exception as exc:  # the test: nothing else escapes
            pytest.fail(f"case {case} ({how}): {type(exc).__name__}: {exc}")
    return read_ok, refused


def test_mutated_tables(tmp_path):
    ok, refused = _fuzz(tmp_path, _table_bytes(), lambda p: read_timestamps_table(p, ["cam_0"]))
    assert ok + refused == CASES and refused > 50 and ok > 10


def test_mutated_camera_files(tmp_path):
    ok, refused = _fuzz(tmp_path, _camera_bytes(), lambda p: read_camera_times(p, "a"))
    assert ok + refused == CASES and refused > 50 and ok > 10


@pytest.mark.realdata
def test_mutated_real_table(tmp_path, shared_data):
    data = (shared_data / "caliscope-charuco4" / "source" / "timestamps.csv").read_bytes()
    names = ["cam_0", "cam_1", "cam_2", "cam_3"]
    ok, refused = _fuzz(tmp_path, data, lambda p: read_timestamps_table(p, names))
    assert ok + refused == CASES and refused > 50
