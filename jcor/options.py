"""Command-line arguments derived from options dataclasses.

Every default and every choice of jcor lives in one place: the frozen options dataclass of the
library function that uses it (``ReconOptions``, ``SolverOptions``, ...). A ``cli.py`` adds an
argument with :func:`add_option`, which reads the default from the dataclass field and, for an
enum field, takes the enum's members as the choices. Changing a default in the dataclass
therefore changes the command line and its help text with it.

    add_option(parser, "--max-gap", ReconOptions, "max_gap_frames", metavar="FRAMES",
               help="longest gap filled by the cubic spline")
    # -> default=ReconOptions().max_gap_frames, help "... (default: 10)"

Only the standard library is imported here, so ``jcor --help`` stays instant.
"""

from __future__ import annotations

import argparse
import dataclasses
import enum
from typing import Any

_MISSING = object()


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

    Notes
    -----
    A bool field whose default is False becomes a ``store_true`` flag; one whose default is
    True needs a ``--no-...`` flag and becomes ``store_false``. An enum field gets
    ``type=``:func:`enum_choice` and ``choices`` of its members (or the subset passed as
    ``choices=``); other fields get the type of their default unless ``type=`` is given.
    """
    value = option_default(options_cls, name) if default is _MISSING else default
    flags = (flag,) if isinstance(flag, str) else tuple(flag)
    kwargs.setdefault("dest", name)
    if isinstance(value, bool) and "action" not in kwargs:
        if value and not any(f.startswith("--no-") for f in flags):
            raise ValueError(f"{flags[0]}: a field that defaults to True needs a --no-... flag")
        kwargs["action"] = "store_false" if value else "store_true"
        return parser.add_argument(*flags, default=value, help=help, **kwargs)
    enum_cls = kwargs.pop("enum", None) or (type(value) if isinstance(value, enum.Enum) else None)
    if enum_cls is not None:
        # The converter checks the choices (argparse's own check would print enum reprs).
        allowed = list(kwargs.pop("choices", None) or enum_cls)
        kwargs.setdefault("type", enum_choice(enum_cls, allowed))
        kwargs.setdefault("metavar", "{" + ",".join(str(m.value) for m in allowed) + "}")
    elif value is not None and "type" not in kwargs and kwargs.get("action") is None:
        item = value[0] if isinstance(value, tuple | list) and value else value
        if isinstance(item, int | float | str):
            kwargs["type"] = type(item)
    if value is not None and value is not False and kwargs.get("action") is None:
        help = f"{help} (default: {_shown(value)})"
    return parser.add_argument(*flags, default=value, help=help, **kwargs)


__all__ = ["add_option", "enum_choice", "option_default"]
