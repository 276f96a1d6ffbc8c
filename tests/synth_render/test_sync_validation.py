"""Cameras that are not synchronised through the whole chain (slow): the unsynced scene's time
offsets recovered from its wand, and with them corrected, the calibration, the 3D markers and
the joint centres as good as those of the same scene rendered in sync (``Scene.in_sync()``,
the same seed), while the uncorrected chain is far worse."""

from __future__ import annotations

import json

import numpy as np
import pytest

from synth_render.scene import load_scene, scene_path
from synth_render.validate import ValidationOptions, run_validation
from synth_render.validation_report import joint_errors, stage_summary, timing_rows, write_report

pytestmark = [pytest.mark.slow, pytest.mark.render]

TRUE_OFFSETS = [0.0, 0.4, -1.3, 2.7]  # frames, synth_render/scenes/unsynced.toml
RATIO = 1.5


def _figures(v, trials=None, cameras=None) -> dict[str, float]:
    trials = v.trials if trials is None else trials
    cameras = v.cameras if cameras is None else cameras
    return {
        "rotation_deg": max(c.rotation_deg for c in cameras),
        "position_mm": max(c.position_mm for c in cameras),
        "marker_rms_mm": max(tr.marker_rms_mm for tr in trials),
        **joint_errors(trials),
    }


@pytest.fixture(scope="module")
def runs(gl_context, tmp_path_factory):
    scene = load_scene(scene_path("unsynced"))
    opts = ValidationOptions(n_trials=2)
    in_sync = run_validation(scene.in_sync(), tmp_path_factory.mktemp("in_sync"), opts)
    unsynced = run_validation(scene, tmp_path_factory.mktemp("unsynced"), opts)
    return in_sync, unsynced


def test_offsets_are_recovered_within_a_twentieth_of_a_frame(runs):
    _, v = runs
    t = v.timing
    np.testing.assert_allclose(t.true_offset_frames, TRUE_OFFSETS, atol=1e-9)
    assert t.offset_frames[0] == 0.0
    np.testing.assert_allclose(t.offset_frames, TRUE_OFFSETS, atol=0.05)
    # the jackknife's uncertainty is honest: each error within 4 sd (or 0.01 frame)
    for err, sd in zip(t.offset_error_frames[1:], t.sd_frames[1:], strict=True):
        assert 0 < sd < 0.05
        assert abs(err) <= max(4 * sd, 0.01)
    # the calibrated rig carries them, in seconds
    rows = {r["stage"]: r for r in stage_summary(v)}
    assert rows["time offsets: max error"]["met"] is True


def test_corrected_errors_are_within_1_5x_of_the_scene_in_sync(runs):
    ref, v = runs
    want, got = _figures(ref), _figures(v)
    for key in ("rotation_deg", "position_mm", "marker_rms_mm", "centre_rms_mm", "d_mm", "L_mm"):
        assert got[key] <= RATIO * want[key], (key, got[key], want[key])
    # and within the absolute figures the scene in sync reaches (640×512 images)
    assert got["position_mm"] < 1.5 and got["marker_rms_mm"] < 0.15
    assert v.calibration_rms_px < 0.05


def test_uncorrected_chain_is_far_worse(runs):
    _, v = runs
    corrected = _figures(v)
    t = v.timing
    no_sync = t.uncorrected[0]
    assert no_sync.label.startswith("no sync step")
    bent = _figures(v, no_sync.trials, t.uncorrected_cameras) if no_sync.trials else None
    # the wand calibration bends to absorb the offsets: cameras centimetres off, pixels of RMS
    assert max(c.position_mm for c in t.uncorrected_cameras) > 20 * corrected["position_mm"]
    assert t.uncorrected_rms_px > 20 * v.calibration_rms_px
    if bent is not None:
        assert bent["marker_rms_mm"] > 10 * corrected["marker_rms_mm"]
    # the right rig, but the trials' frames paired by number: the markers millimetres off
    unapplied = _figures(v, t.uncorrected[1].trials)
    assert unapplied["marker_rms_mm"] > 10 * corrected["marker_rms_mm"]


def test_scene_in_sync_runs_the_chain_of_cameras_in_sync(runs):
    ref, _ = runs
    assert ref.timing is None
    assert timing_rows(ref) == []
    assert not any(r["stage"].startswith("time offsets") for r in stage_summary(ref))
    assert ref.calibration_method == "wand"


def test_report_shows_offsets_curves_and_uncorrected_errors(runs, capsys):
    from synth_render.validate_cli import print_summary

    _, v = runs
    print_summary(v)
    printed = capsys.readouterr().out
    assert "time offsets (frames at 120 Hz, relative to cam0)" in printed
    assert "offsets measured and applied" in printed and "time offsets: max error" in printed
    written = write_report(v)
    names = {p.name for p in written}
    assert {"sync_curves.png", "report.md", "validation.json"} <= names
    assert (v.out_dir / "figures" / "sync_curves.png").read_bytes()[:4] == b"\x89PNG"
    report = (v.out_dir / "report.md").read_text()
    section = report.split("## Time offsets")[1].split("## 1. Calibration")[0]
    assert "no sync step, frames paired by number" in section
    assert "+2.700" in section  # cam3's true offset
    data = json.loads((v.out_dir / "validation.json").read_text())
    cams = data["timing"]["cameras"]
    assert [c["name"] for c in cams] == list(v.timing.names)
    assert max(abs(c["error_frames"]) for c in cams) < 0.05
    assert len(data["timing"]["comparison"]) == 3
    assert (v.out_dir / "calibration" / "uncorrected_rig.toml").exists()
