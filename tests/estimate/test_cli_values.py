"""jcor estimate: option values out of range stop at parsing, naming the option."""

from __future__ import annotations

import pytest

from jcor.cli import main


@pytest.mark.parametrize(
    "args",
    [
        ["--thickness", "-1", "16", "22"],
        ["--thickness", "12", "nan", "22"],
        ["--thickness", "12", "16", "0"],
        ["--finger-length", "0"],
        ["--finger-length", "nan"],
        ["--min-flexion-range", "-10"],
        ["--min-flexion-range", "nan"],
        ["--max-gap", "-1"],
    ],
)
def test_a_value_out_of_range_is_refused_naming_the_option(capsys, args):
    with pytest.raises(SystemExit) as exc:
        main(["estimate", "trial.c3d", *args])
    assert exc.value.code == 2
    assert f"argument {args[0]}: must be" in capsys.readouterr().err
