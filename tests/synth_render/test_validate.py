"""The closed loop: images → calibration → tracks → joint centres, against truth.

``test_fast_chain`` is CI's real render → calibrate → reconstruct → estimate chain on small
images; ``test_reduced_default_scene`` (slow) checks the validation targets at full resolution.
"""

import json

import numpy as np
import pytest

from jcor.cli import main
from synth_render.scene import load_scene, scene_from_dict
from synth_render.validate import ValidationOptions, run_validation
from synth_render.validation_report import stage_summary, write_report

FAST_SCENE = {
    "seed": 3,
    "motion": {"cycles": 1, "cycle_s": 0.3},
    "rig": {"width_px": 480, "height_px": 384, "focal_px": 675.0},
    "captures": {"board_frames": 20, "wand_frames": 40, "static_frames": 1},
}


def _stage(rows, name):
    return next(r["value"] for r in rows if r["stage"] == name)


@pytest.mark.render
def test_fast_chain(gl_context, tmp_path):
    v = run_validation(scene_from_dict(FAST_SCENE), tmp_path, ValidationOptions(n_trials=1))
    rows = stage_summary(v)
    # 480×384 images and 20 board views: a coarse rig, but every stage must work.
    # (Measured: 0.34°, 0.93 mm, 0.84 mm RMS, consistent |d| 0.03 mm and |L| 0.01 mm.)
    assert _stage(rows, "calibration: rotation") < 1.5
    assert _stage(rows, "calibration: position") < 5.0
    assert v.calibration_rms_px < 0.5
    assert abs(v.alignment.scale - 1) < 0.005  # the wand fixes the scale
    # the wand rig keeps the board's world, so the markers are compared in it, unaligned
    assert v.markers_in_world
    assert _stage(rows, "3D markers: RMS") < 2.5
    tr = v.trials[0]
    assert all(m.coverage > 0.95 for m in tr.markers)
    assert _stage(rows, "joint centres (consistent): max |d| error") < 0.3
    assert _stage(rows, "joint centres (consistent): max |L| error") < 0.2
    # The paper's model shows its bias, and the estimator alone is exact on true tracks.
    assert _stage(rows, "joint centres (paper): max |L| error") > 0.5
    assert max(abs(e) for e in tr.models["consistent"].d_error_from_true_markers_mm) < 1e-4
    written = write_report(v)
    report = (tmp_path / "report.md").read_text()
    assert "## 1. Calibration" in report and "mean − truth" in report
    assert "with no alignment" in report.split("## 2. 3D markers")[1].split("## 3.")[0]
    data = json.loads((tmp_path / "validation.json").read_text())
    assert data["trials"][0]["models"]["consistent"]["converged"] is True
    assert {p.name for p in written} >= {"pipeline_errors.png", "report.md", "validation.json"}
    assert (tmp_path / "trials" / "trial_1.c3d").stat().st_size > 1000
    assert (tmp_path / "calibration" / "calibrated_rig.toml").exists()


def test_validate_refuses_a_scene_without_calibration_frames(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text("[captures]\nboard_frames = 0\n")
    assert main(["validate", str(scene), "-o", str(tmp_path / "out"), "--trials", "1"]) == 1
    assert "board_frames ≥ 3" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.render
def test_reduced_default_scene(gl_context, tmp_path):
    """The validation targets on the default scene (1280×1024), with two short trials."""
    import dataclasses
    from importlib import resources

    with resources.as_file(resources.files("synth_render") / "scenes" / "default.toml") as p:
        scene = load_scene(p)
    scene = dataclasses.replace(scene, motion=dataclasses.replace(scene.motion, cycles=1))
    v = run_validation(scene, tmp_path, ValidationOptions(n_trials=2))
    rows = stage_summary(v)
    assert _stage(rows, "calibration: rotation") <= 0.2
    assert _stage(rows, "calibration: position") <= 0.5
    assert _stage(rows, "3D markers: RMS") <= 0.1
    assert _stage(rows, "joint centres (consistent): max |d| error") <= 0.2
    assert _stage(rows, "joint centres (consistent): max |L| error") <= 0.1
    assert np.isfinite(_stage(rows, "joint centres (paper): max |d| error"))


def test_sync_choice_follows_the_scene_unless_told():
    from synth_render.scene import scene_path
    from synth_render.validate import TimeSync, measures_offsets

    unsynced = load_scene(scene_path("unsynced"))
    assert unsynced.rig.time_offset_frames == (0.0, 0.4, -1.3, 2.7)
    assert measures_offsets(unsynced, ValidationOptions())
    assert not measures_offsets(unsynced.in_sync(), ValidationOptions())
    assert measures_offsets(unsynced.in_sync(), ValidationOptions(sync="measure"))
    assert not measures_offsets(unsynced, ValidationOptions(sync=TimeSync.OFF))
    with pytest.raises(ValueError, match="'sometimes' is not a valid TimeSync"):
        ValidationOptions(sync="sometimes")


def test_validate_refuses_a_board_calibration_of_unsynchronised_cameras(tmp_path, capsys):
    from synth_render.scene import scene_path

    scene = str(scene_path("unsynced"))
    args = ["validate", scene, "-o", str(tmp_path / "out"), "--trials", "1", "--no-progress"]
    assert main([*args, "--calibration", "board"]) == 1
    err = capsys.readouterr().err
    assert "not synchronised" in err and "--sync off" in err
    assert not (tmp_path / "out").exists()  # refused before anything was rendered
