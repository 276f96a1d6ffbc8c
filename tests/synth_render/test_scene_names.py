"""Scenes: a name_prefix that would put rendered cameras outside their folder; the seed."""

from __future__ import annotations

import pytest

from jcor.errors import InputFileError
from synth_render.rig_generator import RigSpec
from synth_render.scene import Scene, load_scene


@pytest.mark.parametrize("prefix", ["../cam", "x/", "/abs", "..\\\\cam", "a\\u0000", ".", "c:"])
def test_a_bad_name_prefix_is_refused_naming_the_file_and_key(tmp_path, prefix):
    p = tmp_path / "scene.toml"
    p.write_text(f'[rig]\nname_prefix = "{prefix}"\n')
    with pytest.raises(
        InputFileError, match=r"scene\.toml: \[rig\] name_prefix .* makes the "
    ) as e:
        load_scene(p)
    assert "may hold only printable characters other than" in str(e.value) and "\n" not in str(
        e.value
    )


@pytest.mark.parametrize("prefix", ["cam", "", "Camera ", "lab2_cam-"])
def test_plain_prefixes_pass(prefix):
    assert RigSpec(name_prefix=prefix).name_prefix == prefix


def test_a_prefix_too_long_for_a_file_name_is_refused():
    with pytest.raises(ValueError, match="characters long"):
        RigSpec(name_prefix="c" * 100)


@pytest.mark.parametrize("seed", ["-5", "1.5", '"3"', "true"])
def test_a_bad_seed_in_the_file_is_refused(tmp_path, seed):
    p = tmp_path / "scene.toml"
    p.write_text(f"seed = {seed}\n")
    with pytest.raises(InputFileError, match=r"scene\.toml: seed: must be a whole number ≥ 0"):
        load_scene(p)


@pytest.mark.parametrize("seed", [-5, 1.5, float("nan")])
def test_the_scene_refuses_a_bad_seed(seed):
    with pytest.raises(ValueError, match="seed: must be a whole number ≥ 0"):
        Scene(seed=seed)


def test_a_scene_is_a_path_or_a_builtin_name(tmp_path):
    from jcor.errors import MissingInputError
    from synth_render.scene import builtin_scenes, scene_path

    assert "default" in builtin_scenes() and "demo" in builtin_scenes()
    assert scene_path("default").name == "default.toml" and scene_path("default").is_file()
    upper = tmp_path / "lab.TOML"
    upper.write_text("seed = 3\n")
    assert load_scene(scene_path(str(upper))).seed == 3
    with pytest.raises(MissingInputError, match=r"scene file not found: .*nowhere\.TOML"):
        load_scene(scene_path(str(tmp_path / "nowhere.TOML")))
    with pytest.raises(MissingInputError, match="built-in scenes: default, demo, "):
        scene_path("nope")
