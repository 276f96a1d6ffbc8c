"""jcor render / validate / demo: option values out of range stop at parsing."""

from __future__ import annotations

import pytest

from jcor.cli import main


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["render", "default", "-o", "out", "--seed", "-5"], "--seed"),
        (["render", "default", "-o", "out", "--seed", "1.5"], "--seed"),
        (["validate", "scene.toml", "-o", "out", "--trials", "0"], "--trials"),
        (["demo", "--trials", "0"], "--trials"),
        (["demo", "--trials", "-1"], "--trials"),
    ],
)
def test_a_value_out_of_range_is_refused_naming_the_option(capsys, argv, flag):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert f"argument {flag}: must be" in capsys.readouterr().err


@pytest.mark.parametrize("n", [0, -1, 1.5, float("nan")])
def test_the_validation_options_refuse_the_same_values(n):
    from synth_render.validate import ValidationOptions

    with pytest.raises(ValueError, match=r"^n_trials: must be a whole number ≥ 1"):
        ValidationOptions(n_trials=n)
