"""Wand files: diameters and coordinates out of range, and wand names against file paths."""

from __future__ import annotations

import numpy as np
import pytest

from calib.wand import Wand, builtin_wand_path, builtin_wands, load_wand
from jcor.errors import InputFileError, MissingInputError

MARKERS = "[markers]\nA = [0.0, 0, 0]\nB = [125.0, 0, 0]\nC = [400.0, 0, 0]\n"


@pytest.mark.parametrize("diameter", ["-14.0", "0", "0.0", "nan", "inf", '"14"', "true"])
def test_a_bad_marker_diameter_is_refused_naming_the_file_and_key(tmp_path, diameter):
    p = tmp_path / "w.toml"
    p.write_text(f"marker_diameter_mm = {diameter}\n{MARKERS}")
    with pytest.raises(InputFileError, match=r"w\.toml: marker_diameter_mm: must be"):
        load_wand(p)


@pytest.mark.parametrize("value", ["[0.0, nan, 0]", "[inf, 0, 0]", "[0.0, 0, -inf]"])
def test_non_finite_coordinates_are_refused_naming_the_marker(tmp_path, value):
    p = tmp_path / "w.toml"
    p.write_text(f"[markers]\nA = {value}\nB = [125.0, 0, 0]\nC = [400.0, 0, 0]\n")
    with pytest.raises(InputFileError, match=r"w\.toml: markers\.A: coordinates must be finite"):
        load_wand(p)


@pytest.mark.parametrize("diameter", [-1.0, 0.0, float("nan"), float("inf")])
def test_the_wand_itself_refuses_a_bad_diameter(diameter):
    pts = np.array([[0.0, 0, 0], [125, 0, 0], [400, 0, 0]])
    with pytest.raises(ValueError, match="marker_diameter_mm must be a finite number > 0"):
        Wand(name="w", marker_names=("A", "B", "C"), points=pts, marker_diameter_mm=diameter)


@pytest.mark.parametrize("suffix", [".TOML", ".Toml", ".toml"])
def test_a_toml_suffix_in_any_case_is_a_path(tmp_path, suffix):
    folder = tmp_path / "wands"
    folder.mkdir()
    p = folder / f"upper{suffix}"
    p.write_text(f'name = "upper"\n{MARKERS}')
    assert load_wand(p).name == "upper"
    assert load_wand(str(p)).n_markers == 3


def test_a_missing_wand_file_is_named_not_taken_for_a_builtin(tmp_path):
    with pytest.raises(MissingInputError, match=r"wand file not found: .*upper\.TOML"):
        load_wand(tmp_path / "wands" / "upper.TOML")


def test_an_unknown_builtin_lists_the_builtin_wands():
    assert builtin_wands() == ("lframe4", "linear3", "tee5")
    for spec in ("nope", "upper"):
        with pytest.raises(
            InputFileError, match=r"no built-in wand .*; built-in wands: lframe4, linear3, tee5"
        ):
            load_wand(spec)
    with pytest.raises(InputFileError, match="built-in wands: lframe4, linear3, tee5"):
        builtin_wand_path("wands/upper")
    assert load_wand("linear3").n_markers == 3
