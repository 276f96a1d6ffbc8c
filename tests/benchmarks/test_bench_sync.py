"""bench_sync's scoring on hand-made figures: the offset target, the 1.5× ratios against the
scene in sync, and the table's rows and columns (nothing is rendered here)."""

from __future__ import annotations

import re

import pytest

from benchmarks import bench_sync


def _row(offset, scale):
    figures = dict(rotation_deg=0.2, position_mm=0.9, marker_rms_mm=0.07, d_mm=0.06, L_mm=0.01)
    row = {k: v * scale for k, v in figures.items()}
    row["centre_rms_mm"] = 0.06 * scale
    row["offset_error_frames"] = offset
    return row


def _raw(corrected_scale, offset=0.0004):
    return {
        "rows": {
            bench_sync.REFERENCE: _row(None, 1.0),
            bench_sync.SAME_CHAIN: _row(0.002, 0.5),
            bench_sync.CORRECTED: _row(offset, corrected_scale),
            "unsynced, uncorrected: no sync step": _row(None, 40.0),
        },
        "offsets": {
            "names": ["cam0", "cam1"],
            "true_frames": [0.0, 0.4],
            "measured_frames": [0.0, 0.4004],
            "sd_frames": [0.0, 0.0003],
        },
    }


def test_targets_compare_the_corrected_run_with_the_scene_in_sync():
    met = bench_sync.targets(_raw(1.4))
    assert len(met) == 1 + len(bench_sync.COMPARED)
    assert all(t["met"] for t in met)
    assert met[0]["ratio"] == pytest.approx(0.0004 / 0.05)
    assert met[1]["ratio"] == pytest.approx(1.4 / 1.5)  # rotation: 1.4× the reference
    missed = bench_sync.targets(_raw(1.6, offset=0.06))
    assert not any(t["met"] for t in missed)
    assert "1.60×" in missed[2]["value"]  # position, with the reference beside it


def test_tables_have_a_row_per_run_and_a_column_per_figure():
    raw = _raw(0.5)
    lines = bench_sync.table(raw).splitlines()
    assert len(lines) == 2 + 4
    cells = re.split(r"(?<!\\)\|", lines[0])[1:-1]  # the | of |d| and |L| are escaped
    assert len(cells) == len(bench_sync.HEADER)
    assert lines[4].startswith(f"| {bench_sync.CORRECTED} | 0.0004 | 0.100 | 0.450 |")
    assert "| cam1 | +0.400 | +0.4004 ± 0.0003 | +0.0004 |" in bench_sync.offsets_table(raw)
