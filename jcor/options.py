"""Command-line arguments derived from options dataclasses.

Every default and every choice of jcor lives in one place: the frozen options dataclass of the
library function that uses it (``ReconOptions``, ``SolverOptions``, ...). A ``cli.py`` adds an
argument with :func:`add_option`, which reads the default from the dataclass field and, for an
enum field, takes the enum's members as the choices. Changing a default in the dataclass
therefore changes the command line and its help text with it.

    add_option(parser, "--max-gap", ReconOptions, "max_gap_frames", metavar="FRAMES",
               help="longest gap filled by the cubic spline")
    # -> default=ReconOptions().max_gap_frames, help "... (default: 10)"

The range of a number is written once too, in the field's metadata::

    max_gap_frames: int = field(default=10, metadata={"range": at_least(0)})
    rate_hz: float | None = field(default=None, metadata={"range": POSITIVE})

The dataclass calls :func:`check_ranges` in ``__post_init__`` (a ValueError naming the field),
and :func:`add_option` turns the same range into the argument's ``type=`` converter, so that
``--max-gap -5`` or ``--rate nan`` stops at parsing with argparse's one-line error naming the
option (exit status 2). NaN and infinities are outside every range. An argument that is no
dataclass field takes ``type=checked(int, at_least(1))``.

Only the standard library is imported here, so ``jcor --help`` stays instant.
"""

from __future__ import annotations

import argparse
import dataclasses
import enum
import math
from typing import Any

_MISSING = object()


@dataclasses.dataclass(frozen=True)
class Range:
    """The values a number may take: finite, and within ``low`` .. ``high``.

    ``low_open``/``high_open`` exclude the bound itself; ``whole`` asks for a whole number.
    A field carries its range as ``metadata={"range": r}``.
    """

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    whole: bool = False

    def describe(self) -> str:
        """``"a number > 0"``, ``"a whole number ≥ 1"``, ``"a finite number"``."""
        kind = "a whole number" if self.whole else "a number"
        parts = []
        if self.low is not None:
            parts.append(f"{'>' if self.low_open else '≥'} {_shown(self.low)}")
        if self.high is not None:
            parts.append(f"{'<' if self.high_open else '≤'} {_shown(self.high)}")
        if not parts:
            return "a finite number" if not self.whole else kind
        return f"{kind} {' and '.join(parts)}"

    def contains(self, value: Any) -> bool:
        """Whether ``value`` (a number) is in the range; NaN and infinities never are."""
        if isinstance(value, bool):
            return False
        try:
            x = float(value)
        except (TypeError, ValueError):
            return False
        if not math.isfinite(x):
            return False
        if self.whole and not x.is_integer():
            return False
        if self.low is not None and (x <= self.low if self.low_open else x < self.low):
            return False
        if self.high is not None and (x >= self.high if self.high_open else x > self.high):
            return False
        return True

    def problem(self, value: Any) -> str | None:
        """None if ``value`` is in the range, else ``"must be a number > 0, got nan"``."""
        if self.contains(value):
            return None
        return f"must be {self.describe()}, got {_shown_value(value)}"


FINITE = Range()
POSITIVE = Range(low=0, low_open=True)
NON_NEGATIVE = Range(low=0)


def at_least(low: float) -> Range:
    """``≥ low``; a whole number when ``low`` is an int (``at_least(1)`` for counts)."""
    return Range(low=low, whole=isinstance(low, int) and not isinstance(low, bool))


def between(low: float, high: float, *, whole: bool = False) -> Range:
    """``low ≤ x ≤ high``."""
    return Range(low=low, high=high, whole=whole)


def field_range(options_cls: type, name: str) -> Range | None:
    """The range in the metadata of field ``name`` of ``options_cls`` (None if it has none)."""
    for f in dataclasses.fields(options_cls):
        if f.name == name:
            r = f.metadata.get("range")
            return r if isinstance(r, Range) else None
    raise AttributeError(f"{options_cls.__name__} has no field {name!r}")


def check_ranges(options: Any) -> None:
    """Check every field of the dataclass instance ``options`` that carries a range.

    None passes (an optional field); a tuple or list is checked item by item. A field whose
    default is an int must hold a whole number.

    Raises
    ------
    ValueError
        ``"rate_hz: must be a number > 0, got nan"``: the first field out of its range.
    """
    for f in dataclasses.fields(options):
        r = f.metadata.get("range")
        if not isinstance(r, Range):
            continue
        if not r.whole and isinstance(f.default, int) and not isinstance(f.default, bool):
            r = dataclasses.replace(r, whole=True)
        value = getattr(options, f.name)
        if value is None:
            continue
        items = list(value) if isinstance(value, tuple | list) else [value]
        for item in items:
            why = r.problem(item)
            if why is not None:
                raise ValueError(f"{f.name}: {why}")


def checked(base: type, value_range: Range):
    """An argparse ``type=``: ``base(text)`` (int or float) that must lie in ``value_range``.

    A value outside it (NaN and infinities included) gives argparse's one-line error naming
    the option: ``argument --rate: must be a number > 0, got nan``.
    """
    whole = value_range.whole or base is int
    r = dataclasses.replace(value_range, whole=whole) if whole != value_range.whole else value_range

    def convert(text: str):
        try:
            value = base(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"must be {r.describe()}, got {text!r}") from None
        why = r.problem(value)
        if why is not None:
            raise argparse.ArgumentTypeError(why)
        return value

    convert.__name__ = getattr(base, "__name__", "value")
    return convert


def _shown_value(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return repr(value) if isinstance(value, str) else str(value)


def option_default(options_cls: type, name: str) -> Any:
    """The default of field ``name`` of the dataclass ``options_cls``.

    Raises
    ------
    TypeError
        When ``options_cls`` is not a dataclass, or the field has no default.
    AttributeError
        When the dataclass has no field ``name``.
    """
    if not dataclasses.is_dataclass(options_cls):
        raise TypeError(f"{options_cls!r} is not a dataclass")
    for f in dataclasses.fields(options_cls):
        if f.name == name:
            if f.default is not dataclasses.MISSING:
                return f.default
            if f.default_factory is not dataclasses.MISSING:
                return f.default_factory()
            raise TypeError(f"{options_cls.__name__}.{name} has no default")
    raise AttributeError(f"{options_cls.__name__} has no field {name!r}")


def enum_choice(enum_cls: type[enum.Enum], allowed=None):
    """An argparse ``type=`` that turns a value into a member of ``enum_cls``.

    ``allowed`` restricts it to some members. A wrong value gives argparse's usual one-line
    error listing the allowed values.
    """
    members = list(enum_cls) if allowed is None else [enum_cls(m) for m in allowed]

    def convert(text: str) -> enum.Enum:
        try:
            value = enum_cls(text)
        except ValueError:
            value = None
        if value not in members:
            names = ", ".join(str(m.value) for m in members)
            raise argparse.ArgumentTypeError(f"invalid choice: {text!r} (choose from {names})")
        return value

    convert.__name__ = enum_cls.__name__
    return convert


def _shown(value: Any) -> str:
    if isinstance(value, enum.Enum):
        return str(value.value)
    if isinstance(value, tuple | list):
        return " ".join(_shown(v) for v in value)
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def add_option(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    flag: str | tuple[str, ...],
    options_cls: type,
    name: str,
    *,
    help: str,
    default: Any = _MISSING,
    check: Range | None = None,
    **kwargs: Any,
) -> argparse.Action:
    """Add the argument ``flag`` for the field ``name`` of ``options_cls``.

    Parameters
    ----------
    parser : argparse parser or argument group
    flag : str or tuple of str
        ``"--max-gap"``, or ``("-o", "--output")``.
    options_cls : dataclass type
        Where the default (and, for an enum field, the choices) come from.
    name : str
        The dataclass field; also the argument's ``dest`` unless ``dest=`` is given.
    help : str
        Help text; ``(default: X)`` is appended for a default that is not None or False.
    default : optional
        Overrides the dataclass default, for arguments whose command-line default differs
        on purpose (say so in ``help``).
    **kwargs
        Passed to ``add_argument`` (``metavar``, ``nargs``, ``type``, ``action``...).
    check : Range, optional
        The values allowed; by default the field's own range (its ``metadata``), if any.
        Values outside it are refused when parsed (see :func:`checked`).

    Notes
    -----
    A bool field whose default is False becomes a ``store_true`` flag; one whose default is
    True needs a ``--no-...`` flag and becomes ``store_false``. An enum field gets
    ``type=``:func:`enum_choice` and ``choices`` of its members (or the subset passed as
    ``choices=``); other fields get the type of their default unless ``type=`` is given.
    A field with a range (or ``check=``) gets a converter that refuses values outside it;
    a field whose default is None then needs ``type=``.
    """
    value = option_default(options_cls, name) if default is _MISSING else default
    flags = (flag,) if isinstance(flag, str) else tuple(flag)
    kwargs.setdefault("dest", name)
    if isinstance(value, bool) and "action" not in kwargs:
        if value and not any(f.startswith("--no-") for f in flags):
            raise ValueError(f"{flags[0]}: a field that defaults to True needs a --no-... flag")
        kwargs["action"] = "store_false" if value else "store_true"
        return parser.add_argument(*flags, default=value, help=help, **kwargs)
    enum_cls = type(value) if isinstance(value, enum.Enum) else None
    if enum_cls is not None:
        # The converter checks the choices (argparse's own check would print enum reprs).
        allowed = list(kwargs.pop("choices", None) or enum_cls)
        kwargs.setdefault("type", enum_choice(enum_cls, allowed))
        kwargs.setdefault("metavar", "{" + ",".join(str(m.value) for m in allowed) + "}")
    elif value is not None and "type" not in kwargs and kwargs.get("action") is None:
        item = value[0] if isinstance(value, tuple | list) and value else value
        if isinstance(item, int | float | str):
            kwargs["type"] = type(item)
    value_range = check if check is not None else field_range(options_cls, name)
    if value_range is not None and enum_cls is None and kwargs.get("action") is None:
        base = kwargs.get("type")
        if base not in (int, float):
            raise TypeError(
                f"{flags[0]}: a range needs type=int or type=float (the field "
                f"{options_cls.__name__}.{name} defaults to {value!r})"
            )
        kwargs["type"] = checked(base, value_range)
    if value is not None and value is not False and kwargs.get("action") is None:
        help = f"{help} (default: {_shown(value)})"
    return parser.add_argument(*flags, default=value, help=help, **kwargs)


__all__ = [
    "FINITE",
    "NON_NEGATIVE",
    "POSITIVE",
    "Range",
    "add_option",
    "at_least",
    "between",
    "check_ranges",
    "checked",
    "enum_choice",
    "field_range",
    "option_default",
]
