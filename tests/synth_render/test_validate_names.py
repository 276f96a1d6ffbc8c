"""``jcor validate`` takes a shipped scene's name as ``jcor render`` does."""

import json

import pytest

from jcor.cli import main
from synth_render.scene import builtin_scenes, load_scene, scene_path


def test_validate_refuses_an_unknown_scene_name_listing_the_shipped_ones(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["validate", "nosuch", "-o", str(out), "--trials", "1"]) != 0
    err = capsys.readouterr().err
    assert "no built-in scene 'nosuch'" in err
    assert f"built-in scenes: {', '.join(builtin_scenes())}" in err
    assert {"hard", "skinned", "small"} <= set(builtin_scenes())
    assert not out.exists()


def test_validate_of_a_scene_path_without_calibration_frames_names_the_stage(tmp_path, capsys):
    scene = tmp_path / "skinned"  # a file by that name is a path, not the shipped scene
    scene.write_text("[captures]\nboard_frames = 0\n")
    assert main(["validate", str(scene), "-o", str(tmp_path / "out"), "--trials", "1"]) == 1
    assert "board_frames ≥ 3" in capsys.readouterr().err


@pytest.mark.render
def test_validate_runs_a_shipped_scene_by_name(gl_context, tmp_path, capsys):
    out = tmp_path / "val"
    code = main(["validate", "small", "-o", str(out), "--trials", "1", "--no-progress"])
    assert code == 0, capsys.readouterr().err
    data = json.loads((out / "validation.json").read_text())
    assert data["scene"] == "shipped scene small (synth_render/scenes/small.toml)"
    truth = json.loads((out / "trials" / "trial_1" / "truth" / "truth.json").read_text())
    small = load_scene(scene_path("small"))
    assert truth["trial"]["n_frames"] == small.motion.n_frames == 60
    assert truth["scene"]["rig"]["width_px"] == 320
