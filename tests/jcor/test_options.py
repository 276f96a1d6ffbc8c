"""jcor.options: arguments whose defaults and choices come from an options dataclass."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from enum import StrEnum

import pytest

from jcor.options import (
    FINITE,
    NON_NEGATIVE,
    POSITIVE,
    add_option,
    at_least,
    between,
    check_ranges,
    checked,
    enum_choice,
    field_range,
    option_default,
)


class Colour(StrEnum):
    RED = "red"
    BLUE = "blue"


@dataclass(frozen=True, kw_only=True)
class Opts:
    colour: Colour = Colour.BLUE
    gap_frames: int = 10
    scale: float = 1.5
    sizes: tuple[float, float] = (12.0, 16.5)
    strict: bool = False
    fill: bool = True
    rate_hz: float | None = None
    names: list = field(default_factory=lambda: ["a"])
    required: int = 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="t", exit_on_error=False)
    add_option(p, "--colour", Opts, "colour", help="colour")
    add_option(p, "--gap", Opts, "gap_frames", help="gap")
    add_option(p, "--scale", Opts, "scale", help="scale")
    add_option(p, "--sizes", Opts, "sizes", nargs=2, help="sizes")
    add_option(p, "--strict", Opts, "strict", help="strict")
    add_option(p, "--no-fill", Opts, "fill", help="no fill")
    add_option(p, "--rate", Opts, "rate_hz", type=float, help="rate")
    return p


def test_defaults_come_from_the_dataclass():
    a = _parser().parse_args([])
    assert (a.colour, a.gap_frames, a.scale, a.sizes) == (Colour.BLUE, 10, 1.5, (12.0, 16.5))
    assert (a.strict, a.fill, a.rate_hz) == (False, True, None)
    assert option_default(Opts, "names") == ["a"]


def test_values_are_converted_to_the_fields_types():
    a = _parser().parse_args(
        ["--colour", "red", "--gap", "3", "--scale", "2", "--sizes", "1", "2", "--strict"]
    )
    assert a.colour is Colour.RED
    assert (a.gap_frames, a.scale, a.sizes, a.strict) == (3, 2.0, [1.0, 2.0], True)
    assert _parser().parse_args(["--no-fill"]).fill is False


def test_help_shows_choices_and_default():
    text = _parser().format_help()
    assert "--colour {red,blue}" in text
    assert "colour (default: blue)" in text
    assert "gap (default: 10)" in text
    assert "sizes (default: 12 16.5)" in text
    assert "strict (default" not in text  # a False flag shows no default
    assert "rate (default" not in text  # nor does None


def test_a_wrong_choice_lists_the_allowed_values():
    with pytest.raises(
        argparse.ArgumentError, match=r"invalid choice: 'green' \(choose from red, blue\)"
    ):
        _parser().parse_args(["--colour", "green"])
    assert enum_choice(Colour)("red") is Colour.RED


def test_choices_can_be_a_subset_of_the_enum():
    p = argparse.ArgumentParser(prog="t", exit_on_error=False)
    add_option(p, "--colour", Opts, "colour", choices=[Colour.BLUE], help="colour")
    assert "--colour {blue}" in p.format_help()
    assert p.parse_args(["--colour", "blue"]).colour is Colour.BLUE
    with pytest.raises(argparse.ArgumentError, match=r"invalid choice: 'red' \(choose from blue\)"):
        p.parse_args(["--colour", "red"])


def test_misuse_is_refused():
    p = argparse.ArgumentParser()
    with pytest.raises(ValueError, match=r"needs a --no-\.\.\. flag"):
        add_option(p, "--fill", Opts, "fill", help="x")
    with pytest.raises(AttributeError, match="has no field 'nope'"):
        add_option(p, "--nope", Opts, "nope", help="x")
    with pytest.raises(TypeError, match="is not a dataclass"):
        option_default(int, "x")


@dataclass(frozen=True, kw_only=True)
class Ranged:
    gap_frames: int = field(default=10, metadata={"range": at_least(0)})
    rate_hz: float | None = field(default=None, metadata={"range": POSITIVE})
    sizes: tuple[float, float] = field(default=(1.0, 2.0), metadata={"range": POSITIVE})
    level: float = field(default=0.0, metadata={"range": NON_NEGATIVE})
    offset: float = field(default=0.0, metadata={"range": FINITE})

    def __post_init__(self) -> None:
        check_ranges(self)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"gap_frames": -1}, "gap_frames: must be a whole number ≥ 0, got -1"),
        ({"gap_frames": 1.5}, "gap_frames: must be a whole number ≥ 0, got 1.5"),
        ({"rate_hz": 0.0}, "rate_hz: must be a number > 0, got 0.0"),
        ({"rate_hz": float("nan")}, "rate_hz: must be a number > 0, got nan"),
        ({"rate_hz": float("inf")}, "rate_hz: must be a number > 0, got inf"),
        ({"sizes": (1.0, -2.0)}, "sizes: must be a number > 0, got -2.0"),
        ({"level": -0.5}, "level: must be a number ≥ 0, got -0.5"),
        ({"offset": float("-inf")}, "offset: must be a finite number, got -inf"),
        ({"gap_frames": True}, "gap_frames: must be a whole number ≥ 0, got True"),
    ],
)
def test_the_dataclass_refuses_values_out_of_range(kwargs, message):
    with pytest.raises(ValueError, match=f"^{message}$"):
        Ranged(**kwargs)


def test_none_and_values_in_range_pass():
    r = Ranged(gap_frames=0, rate_hz=None, sizes=(0.5, 3.0), level=0.0, offset=-4.0)
    assert r.gap_frames == 0 and r.rate_hz is None


def _ranged_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="t", exit_on_error=False)
    add_option(p, "--gap", Ranged, "gap_frames", help="gap")
    add_option(p, "--rate", Ranged, "rate_hz", type=float, help="rate")
    add_option(p, "--sizes", Ranged, "sizes", nargs=2, help="sizes")
    add_option(p, "--scale", Opts, "scale", check=POSITIVE, help="scale")
    return p


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--gap", "-5"], r"argument --gap: must be a whole number ≥ 0, got -5"),
        (["--gap", "2.5"], r"argument --gap: must be a whole number ≥ 0, got '2.5'"),
        (["--rate", "0"], r"argument --rate: must be a number > 0, got 0.0"),
        (["--rate", "nan"], r"argument --rate: must be a number > 0, got nan"),
        (["--rate", "inf"], r"argument --rate: must be a number > 0, got inf"),
        (["--sizes", "1", "0"], r"argument --sizes: must be a number > 0, got 0.0"),
        (["--scale", "-1"], r"argument --scale: must be a number > 0, got -1.0"),
    ],
)
def test_the_parser_refuses_the_same_values(argv, message):
    with pytest.raises(argparse.ArgumentError, match=f"^{message}$"):
        _ranged_parser().parse_args(argv)


def test_the_parser_and_the_dataclass_share_the_range():
    a = _ranged_parser().parse_args(["--gap", "0", "--rate", "240", "--sizes", "1", "2"])
    assert Ranged(gap_frames=a.gap_frames, rate_hz=a.rate_hz, sizes=tuple(a.sizes)).rate_hz == 240
    assert field_range(Ranged, "rate_hz") is POSITIVE and field_range(Opts, "scale") is None


def test_checked_converts_plain_arguments():
    convert = checked(int, at_least(1))
    assert convert("3") == 3
    with pytest.raises(argparse.ArgumentTypeError, match=r"must be a whole number ≥ 1, got 0"):
        convert("0")
    assert between(0, 1).describe() == "a number ≥ 0 and ≤ 1"


def test_a_range_on_a_field_without_a_numeric_type_is_a_programming_error():
    with pytest.raises(TypeError, match="needs type=int or type=float"):
        add_option(argparse.ArgumentParser(), "--rate", Ranged, "rate_hz", help="rate")
