"""jcor calibrate: option values out of range stop at parsing, naming the option."""

from __future__ import annotations

import pytest

from jcor.cli import main

BASE = ["calibrate", "capture", "--wand", "linear3", "-o", "rig.toml"]


@pytest.mark.parametrize(
    ("flag", "value"),
    [
        ("--loss-scale", "-1"),
        ("--loss-scale", "0"),
        ("--loss-scale", "nan"),
        ("--loss-scale", "inf"),
        ("--every", "0"),
        ("--every", "-3"),
        ("--origin-frame", "-1"),
        ("--origin-frame", "x"),
    ],
)
def test_a_value_out_of_range_is_refused_naming_the_option(capsys, flag, value):
    with pytest.raises(SystemExit) as exc:
        main([*BASE, f"{flag}={value}"])
    assert exc.value.code == 2
    assert f"argument {flag}: must be" in capsys.readouterr().err


def test_values_in_range_pass():
    from jcor.cli import _build_parser

    argv = [*BASE, "--loss-scale", "2.5", "--every", "2", "--origin-frame", "0"]
    parser, _ = _build_parser(argv)
    args = parser.parse_args(argv)
    assert (args.loss_scale_px, args.every, args.origin_frame) == (2.5, 2, 0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"bundle": {"loss_scale_px": float("nan")}}, "loss_scale_px"),
        ({"bundle": {"loss_scale_px": -1.0}}, "loss_scale_px"),
        ({"bundle": {"max_iterations": 0}}, "max_iterations"),
        ({"origin_frame": -1}, "origin_frame"),
        ({"outlier_px": float("nan")}, "outlier_px"),
    ],
)
def test_the_options_refuse_the_same_values(kwargs, field):
    from calib.bundle import BundleOptions
    from calib.calibrate import CalibrationOptions

    with pytest.raises(ValueError, match=f"^{field}: must be "):
        if "bundle" in kwargs:
            BundleOptions(**kwargs["bundle"])
        else:
            CalibrationOptions(**kwargs)


def test_a_wand_file_in_upper_case_counts_as_an_input_of_the_run(tmp_path, capsys):
    wand = tmp_path / "upper.TOML"
    wand.write_text("[markers]\nA = [0.0, 0, 0]\nB = [125.0, 0, 0]\nC = [400.0, 0, 0]\n")
    (tmp_path / "cap").mkdir()
    argv = ["calibrate", str(tmp_path / "cap"), "--wand", str(wand), "--intrinsics", "r.toml"]
    assert main([*argv, "-o", str(wand)]) == 1  # the rig file would overwrite the wand file
    assert "is an input of this run" in capsys.readouterr().err
