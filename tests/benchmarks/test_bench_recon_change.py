"""bench_recon_change's scoring on made-up figures: the ratio of the medians and per repeat, the
1.3× target met or missed, the table's rows and cells, the 3D error against truth by marker
name; and the base worktree removed even when the run fails (nothing is timed here)."""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest

from benchmarks import bench_recon_change as brc


def _code(runs, rms=0.01, max_mm=0.05, fraction=1.0, cpu=(3.0, 3.2, 3.1)):
    return {
        "runs_s": list(runs),
        "cpu_s": list(cpu),
        "rms_mm": rms,
        "max_mm": max_mm,
        "measured_fraction": fraction,
    }


def _raw(skinned_runs=(12.0, 13.0, 14.5)):
    return {
        "repeats": 3,
        "revisions": {
            "base": {"rev": "24173ca" + "0" * 33, "changed": []},
            "current": {"rev": "abcdef1" + "0" * 33, "changed": ["recon/detect.py"]},
        },
        "captures": {
            "clean": {
                "frames": 240,
                "base": _code((4.0, 5.0, 4.2), rms=0.0011, max_mm=0.004),
                "current": _code((4.4, 4.6, 4.4), rms=0.0011, max_mm=0.004),
            },
            "skinned": {
                "frames": 240,
                "base": _code((10.0, 11.0, 10.5), rms=0.1165, max_mm=0.957, fraction=0.857),
                "current": _code(
                    skinned_runs, rms=0.0138, max_mm=0.054, fraction=0.81, cpu=(3.6, 3.9, 3.7)
                ),
            },
        },
        "load_average": {"before": [1.0, 2.0, 3.0], "after": [1.5, 2.25, 3.0]},
    }


def test_ratio_is_of_the_medians_and_paired_ratios_per_repeat():
    raw = _raw()
    assert brc.ratio(raw["captures"]["clean"]) == pytest.approx(4.4 / 4.2)
    assert brc.ratio(raw["captures"]["skinned"]) == pytest.approx(13.0 / 10.5)
    assert brc.paired_ratios(raw["captures"]["skinned"]) == pytest.approx(
        [12.0 / 10.0, 13.0 / 11.0, 14.5 / 10.5]
    )


def test_target_met_below_1_3_and_missed_above_on_the_worst_capture():
    (met,) = brc.targets(_raw())
    assert met["met"] is True
    assert met["ratio"] == pytest.approx((13.0 / 10.5) / 1.3)
    assert "clean: 1.05×" in met["value"] and "skinned: 1.24×" in met["value"]
    (missed,) = brc.targets(_raw(skinned_runs=(13.0, 14.0, 15.0)))
    assert missed["met"] is False  # 14 / 10.5 = 1.33×
    assert missed["ratio"] == pytest.approx((14.0 / 10.5) / 1.3)
    assert "| MISSED |" in brc.targets_table([missed])
    assert "| met |" in brc.targets_table([met])


def test_table_has_a_row_per_capture_and_code_with_times_rates_and_errors():
    lines = brc.table(_raw()).splitlines()
    assert len(lines) == 2 + 4
    for line in lines:
        assert len(re.split(r"(?<!\\)\|", line)[1:-1]) == len(brc.HEADER)
    assert lines[2].startswith("| clean | base (24173ca) | 240 | 4.20 ± 0.50 |")
    # skinned current: median 13.0 s ± 1.25; 240 / 13 = 18.5 frame-sets/s; rates 20, 18.5, 16.6
    cells = [c.strip() for c in lines[5].split("|")[1:-1]]
    assert cells[:5] == ["skinned", "current (abcdef1)", "240", "13.00 ± 1.25", "18.5 ± 1.7"]
    assert cells[5] == "1.24×"
    assert cells[6] == "1.20 ± 0.10"  # per-repeat ratios 1.20, 1.18, 1.38: median 1.20
    assert cells[7:9] == ["3.70 ± 0.15", "1.19×"]  # CPU: median 3.7 s against the base's 3.1
    assert cells[9:] == ["0.0138", "0.054", "81.0"]
    assert [c.strip() for c in lines[4].split("|")[6:10]] == ["1 (reference)"] * 2 + [
        "3.10 ± 0.10",
        "1 (reference)",
    ]


def test_body_names_the_revisions_the_machine_line_and_the_load():
    raw = _raw()
    raw["machine"] = {"cpu": "Test CPU", "cores": 2, "python": "3.11", "versions": {}}
    raw["targets"] = brc.targets(raw)
    body = brc.body_markdown(raw, "python -m benchmarks.bench_recon_change")
    assert "`24173ca`" in body and "`abcdef1` plus uncommitted changes to recon/detect.py" in body
    assert "before: 1.00, 2.00, 3.00; after: 1.50, 2.25, 3.00." in body
    assert "### Targets" in body and "current ÷ base ≤ 1.3× on every capture" in body


def test_errors_vs_truth_match_markers_by_name_and_skip_gaps(tmp_path):
    truth = np.zeros((4, 2, 3))
    truth[:, 1, 0] = 10.0
    case = brc.CaptureCase(tmp_path, tmp_path / "rig.toml", ("A", "B"), truth)
    measured = np.zeros((4, 3, 3))  # reconstructed order: B, extra, A
    measured[:, 0] = truth[:, 1] + [0.0, 0.3, 0.0]
    measured[:, 2] = truth[:, 0] + [0.0, 0.0, 0.4]
    measured[1, 2] = np.nan  # A not measured in frame 1
    measured[:, 1] = 99.0  # a marker without truth is not scored
    e = brc.errors_vs_truth(["B", "X", "A"], measured, case)
    assert e["measured_fraction"] == pytest.approx(7 / 8)
    assert e["max_mm"] == pytest.approx(0.4)
    assert e["rms_mm"] == pytest.approx(np.sqrt((4 * 0.09 + 3 * 0.16) / 7))
    with pytest.raises(RuntimeError, match="reconstructed 3 frames, the truth has 4"):
        brc.errors_vs_truth(["A", "B"], measured[:3, :2], case)


def _worktrees() -> str:
    return subprocess.run(
        ["git", "-C", str(brc.REPO), "worktree", "list", "--porcelain"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout


def test_base_worktree_is_removed_even_when_the_run_fails(tmp_path):
    path = tmp_path / "base-tree"
    with pytest.raises(KeyError, match="made-up failure"):
        with brc.worktree("HEAD", path) as full:
            assert re.fullmatch(r"[0-9a-f]{40}", full)
            assert (path / "recon" / "__init__.py").is_file()
            assert str(path) in _worktrees()
            raise KeyError("made-up failure")
    assert not path.exists()
    assert str(path) not in _worktrees()
    with pytest.raises(RuntimeError, match="'no-such-revision' is not a commit"):
        with brc.worktree("no-such-revision", path):
            pass
