"""jcor reconstruct: option values out of range stop at parsing, naming the option."""

from __future__ import annotations

import pytest

from jcor.cli import main

BASE = ["reconstruct", "capture", "--rig", "rig.toml", "-o", "out.c3d"]


@pytest.mark.parametrize(
    ("flag", "value"),
    [
        ("--max-gap", "-5"),
        ("--max-gap", "1.5"),
        ("--rate", "0"),
        ("--rate", "-120"),
        ("--rate", "nan"),
        ("--rate", "inf"),
        ("--threshold", "nan"),
        ("--threshold", "inf"),
        ("--threshold", "-1"),
        ("--workers", "0"),
        ("--workers", "-2"),
    ],
)
def test_a_value_out_of_range_is_refused_naming_the_option(capsys, flag, value):
    with pytest.raises(SystemExit) as exc:
        main([*BASE, f"{flag}={value}"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {flag}: must be" in err
    assert len(err.strip().splitlines()[-1]) < 200


def test_values_in_range_pass():
    from jcor.cli import _build_parser

    argv = [*BASE, "--max-gap", "0", "--rate", "240", "--threshold", "0", "--workers", "1"]
    parser, _ = _build_parser(argv)
    args = parser.parse_args(argv)
    assert (args.max_gap_frames, args.rate_hz, args.threshold, args.workers) == (0, 240.0, 0.0, 1)
