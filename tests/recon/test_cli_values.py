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


POSITIONS = "[positions]\nTIP2 = [1.0, 2.0, 3.0]\nDIP2 = [4, 5, 6]\n"


@pytest.mark.parametrize(
    ("frame", "message"),
    [
        ("-1", "frame must be a whole number ≥ 0"),
        ("2.5", "frame must be a whole number ≥ 0"),
        ('"3"', "frame must be a whole number ≥ 0"),
        ("true", "frame must be a whole number ≥ 0"),
        ("nan", "frame must be a whole number ≥ 0"),
    ],
)
def test_a_labels_file_with_a_bad_frame_is_refused(tmp_path, frame, message):
    from jcor.errors import InputFileError
    from recon.cli import _labels

    p = tmp_path / "labels.toml"
    p.write_text(f"frame = {frame}\n{POSITIONS}")
    with pytest.raises(InputFileError, match=f"labels file .*labels.toml: {message}"):
        _labels(p)


@pytest.mark.parametrize(
    "value", ['["1", 2, 3]', "[1, nan, 3]", "[inf, 2, 3]", "[true, 2, 3]", "[1, 2]", '"x"']
)
def test_a_labels_file_with_a_bad_position_is_refused(tmp_path, value):
    from jcor.errors import InputFileError
    from recon.cli import _labels

    p = tmp_path / "labels.toml"
    p.write_text(f"frame = 3\n[positions]\nTIP2 = {value}\n")
    with pytest.raises(
        InputFileError, match=r"labels.toml: positions\.TIP2 must be \[x, y, z\], three finite"
    ):
        _labels(p)


def test_a_good_labels_file_is_read(tmp_path):
    from recon.cli import _labels

    p = tmp_path / "labels.toml"
    p.write_text(f"frame = 3\n{POSITIONS}")
    assert _labels(p) == ({"TIP2": [1.0, 2.0, 3.0], "DIP2": [4.0, 5.0, 6.0]}, 3)
    p.write_text(POSITIONS)
    assert _labels(p)[1] == 0


@pytest.mark.parametrize("suffix", [".TOML", ".toml"])
def test_markers_in_any_suffix_case_is_a_path(tmp_path, suffix):
    from recon.cli import _markerset
    from recon.markerset import _DIR

    p = tmp_path / f"set{suffix}"
    p.write_text((_DIR / "right_hand_7.toml").read_text())
    assert len(_markerset(str(p))) == 7


def test_an_unknown_marker_set_lists_the_builtin_sets():
    from jcor.errors import InputFileError, MissingInputError
    from recon.cli import _markerset

    with pytest.raises(InputFileError, match="built-in sets: right_hand_7, left_hand_7"):
        _markerset("right_hand_8")
    with pytest.raises(MissingInputError, match=r"not found: .*nowhere/set\.TOML"):
        _markerset("nowhere/set.TOML")
    assert len(_markerset("left_hand_7")) == 7 and len(_markerset(None)) == 7


NAN = float("nan")


@pytest.mark.parametrize(
    ("cls", "kwargs", "field"),
    [
        ("ReconOptions", {"max_gap_frames": -5}, "max_gap_frames"),
        ("ReconOptions", {"rate_hz": NAN}, "rate_hz"),
        ("ReconOptions", {"rate_hz": float("inf")}, "rate_hz"),
        ("ReconOptions", {"rate_hz": 0.0}, "rate_hz"),
        ("ReconOptions", {"workers": 0}, "workers"),
        ("ReconOptions", {"chunk_frames": 0}, "chunk_frames"),
        ("DetectOptions", {"threshold": NAN}, "threshold"),
        ("DetectOptions", {"threshold": float("inf")}, "threshold"),
        ("DetectOptions", {"threshold": -1.0}, "threshold"),
        ("DetectOptions", {"min_area_px": NAN}, "min_area_px"),
    ],
)
def test_the_options_refuse_the_same_values(cls, kwargs, field):
    from recon.detect import DetectOptions
    from recon.options import ReconOptions

    with pytest.raises(ValueError, match=f"^{field}: must be "):
        {"ReconOptions": ReconOptions, "DetectOptions": DetectOptions}[cls](**kwargs)
