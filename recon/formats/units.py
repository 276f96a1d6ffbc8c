"""Length units declared by trajectory files, and their conversion to millimetres."""

from __future__ import annotations

import pathlib

from jcor.errors import InputFileError

#: Millimetres per unit, for the units a trajectory file may declare.
MM_PER_UNIT = {"mm": 1.0, "cm": 10.0, "m": 1000.0}

_UNIT_NAMES = {"mm": "millimetres", "cm": "centimetres", "m": "metres"}


def mm_per_unit(
    units: str, path: pathlib.Path, *, expect_units: str = "mm", convert_units: bool = False
) -> float:
    """Factor that turns coordinates in the file's ``units`` into mm.

    The file must declare ``expect_units``; any other (known) unit is an error unless
    ``convert_units`` is True, in which case it is converted.

    Raises
    ------
    InputFileError
        For unknown units, or units that differ from ``expect_units`` without
        ``convert_units``; the message names the file and says how to convert.
    ValueError
        When ``expect_units`` itself is not a known unit.
    """
    if expect_units not in MM_PER_UNIT:
        raise ValueError(
            f"expect_units: expected one of {', '.join(MM_PER_UNIT)}, got {expect_units!r}"
        )
    declared = units.strip()
    key = declared.lower()
    if key not in MM_PER_UNIT:
        raise InputFileError(
            f"{path}: unknown length units {declared!r}; expected one of {', '.join(MM_PER_UNIT)}"
        )
    if key != expect_units and not convert_units:
        raise InputFileError(
            f"{path}: positions are in {_UNIT_NAMES[key]} ({key!r}) but "
            f"{_UNIT_NAMES[expect_units]} ({expect_units!r}) were expected; pass "
            f"convert_units=True to convert them to mm on reading, or re-export the file in "
            f"{expect_units}"
        )
    return MM_PER_UNIT[key]
