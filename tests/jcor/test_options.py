"""jcor.options: arguments whose defaults and choices come from an options dataclass."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from enum import StrEnum

import pytest

from jcor.options import add_option, enum_choice, option_default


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
