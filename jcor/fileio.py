"""Files in and out, the same way everywhere.

- Atomic output: every file jcor writes goes to a temporary name and is renamed into place, so
  a run that fails half-way never leaves a truncated output behind, and an existing file is
  replaced only by a complete one (:func:`atomic_path`, :func:`write_text_atomic`,
  :func:`write_bytes_atomic`).
- :func:`write_json`: the one JSON writer. Strict JSON: NaN and infinities become ``null``,
  NumPy scalars and arrays become numbers and lists, enums their values, paths strings.
- :func:`read_toml`: the one TOML reader, whose errors name the file and what it was meant
  to be.
"""

from __future__ import annotations

import contextlib
import enum
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from jcor.errors import InputFileError, MissingInputError


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    For writers that insist on a file name of their own (ezc3d, matplotlib, OpenCV). The
    temporary file keeps ``path``'s suffix (or ``suffix``) so that such writers pick the
    right format. On an exception the temporary file is removed and ``path`` is untouched.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{target.name}.", suffix=suffix or target.suffix, dir=target.parent
    )
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp makes the file private (0600); give it the permissions a plain open() would.
        os.chmod(tmp_path, 0o666 & ~_umask())
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def json_ready(value: Any) -> Any:
    """``value`` as plain JSON data: non-finite floats to None, NumPy to Python, recursively.

    Mappings become dicts (keys as strings), sequences and arrays lists, enums their values,
    paths strings. Anything else that JSON cannot hold raises TypeError naming its type.
    """
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, enum.Enum):
        return json_ready(value.value)
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, Mapping):
        return {str(json_ready(k)): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [json_ready(v) for v in value]
    if hasattr(value, "tolist"):  # NumPy scalars and arrays, without importing NumPy here
        return json_ready(value.tolist())
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def json_text(value: Any, *, indent: int | None = 2) -> str:
    """Strict JSON text of :func:`json_ready` ``(value)``, ending in a newline."""
    return json.dumps(json_ready(value), indent=indent, allow_nan=False) + "\n"


def write_json(path: str | os.PathLike, value: Any, *, indent: int | None = 2) -> Path:
    """Write ``value`` as strict JSON (see :func:`json_ready`) to ``path`` atomically."""
    return write_text_atomic(path, json_text(value, indent=indent))


def read_toml(path: str | os.PathLike, what: str) -> dict:
    """Read a TOML file into a dict.

    Parameters
    ----------
    path : path-like
    what : str
        What the file is meant to be (``"marker set"``, ``"wand file"``), for the messages.

    Raises
    ------
    MissingInputError
        The file does not exist (a :class:`FileNotFoundError` too).
    InputFileError
        It is a folder, cannot be read, is not UTF-8 or not valid TOML; the message names the
        file and says what was wrong.
    """
    import tomllib

    p = Path(path)
    if not p.exists():
        raise MissingInputError(f"{what} not found: {p}")
    if p.is_dir():
        raise InputFileError(f"{what} {p}: is a folder; give the path of a .toml file")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputFileError(f"{what} {p}: not a UTF-8 text file ({exc.reason})") from None
    except OSError as exc:
        raise InputFileError(f"{what} {p}: cannot be read ({exc.strerror})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(f"{what} {p}: not valid TOML ({exc})") from None
