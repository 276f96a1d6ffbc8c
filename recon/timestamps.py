"""Capture times of each camera's frames: timestamp tables, per-camera files, video containers.

Cameras that are not hardware-synchronised take their frames at slightly different instants.
This module reads, per camera, the capture time in seconds of each of its frames, keyed by the
frame number the capture pairs frames by (:mod:`recon.frames`). Three sources:

- a **timestamps table** for all cameras, as caliscope writes it (``timestamps.csv``), columns
  ``sync_index,cam_id,frame_index,frame_time``. Camera ``cam_id`` 3 is the camera named
  ``cam_3``, as caliscope names its videos (older caliscope files name the column ``port``:
  camera ``port_3``). ``frame_time`` is seconds on one wall clock shared by the cameras
  (:attr:`Clock.COMMON`). ``frame_index`` is the camera's own frame counter: the k-th frame of
  the camera's video is its k-th row in ``frame_index`` order. ``sync_index`` groups the frames
  of the cameras taken closest together, and is the frame number the capture pairs them by; a
  camera without a row for a ``sync_index`` dropped that frame (a gap in that camera only).
- a **per-camera file** ``<camera>.csv`` in the capture folder, header ``frame,time_s``, one row
  per frame: ``frame`` is the frame number of the image file name, or the 0-based frame index
  of the video. Its times are taken to be on the clock shared by the cameras; a line
  ``# clock: own`` before the header says they are on the camera's own clock instead.
- a video's **container times**: the presentation time of each frame, as OpenCV reports it
  (``CAP_PROP_POS_MSEC`` after each ``grab()``). They start near 0 in every video: they are on
  each camera's own clock (:attr:`Clock.OWN`), and give the spacing of its frames but not the
  offset between cameras.

Every reader refuses what it cannot use with an :class:`jcor.errors.InputFileError` naming the
file, the line and what to do: missing, repeated or unknown columns, cells that are not numbers
or are not finite, a frame listed twice, times that do not increase with the frame, times that
are not in seconds (a median frame interval outside 1 µs - 60 s), files beyond
:data:`MAX_FILE_BYTES` or :data:`MAX_ROWS`.

Heavy imports (OpenCV) happen inside the functions.
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import numpy as np

from jcor.errors import InputFileError, MissingInputError

log = logging.getLogger(__name__)

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_INTERVAL_S",
    "MAX_ROWS",
    "MIN_INTERVAL_S",
    "TABLE_NAME",
    "CameraTimes",
    "Clock",
    "TimesKind",
    "check_array_times",
    "container_times",
    "file_times",
    "median_interval_s",
    "read_camera_times",
    "read_timestamps_table",
]

TABLE_NAME = "timestamps.csv"
"""The timestamps table found in a capture folder without being named."""

MAX_FILE_BYTES = 512 * 1024 * 1024
"""A times file larger than this is refused (about 12 million rows of a timestamps table)."""

MAX_ROWS = 20_000_000
"""A times file with more rows than this is refused."""

MIN_INTERVAL_S = 1e-6
MAX_INTERVAL_S = 60.0
"""The median frame interval a camera's times may have; outside it they are not seconds."""

_MAX_INT_DIGITS = 18
_INT = re.compile(r"[+-]?\d+(\.0*)?")
_FLOAT = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")
_CLOCK_LINE = re.compile(r"#\s*clock\s*[:=]\s*(\S+)\s*$", re.IGNORECASE)


class Clock(StrEnum):
    """Which clock a camera's times are on.

    ``COMMON``: one clock shared by the cameras (caliscope's wall clock), so times of different
    cameras compare. ``OWN``: the camera's own clock (a video container's times, starting near
    0), so only the spacing of the camera's frames is known, not its offset from the others.
    """

    COMMON = "common"
    OWN = "own"


class TimesKind(StrEnum):
    """Where a camera's times come from."""

    TABLE = "timestamps table"
    CAMERA_FILE = "camera file"
    CONTAINER = "video container"
    ARRAYS = "arrays"


@dataclass(frozen=True, eq=False)
class CameraTimes:
    """The capture times of one camera's frames.

    Attributes
    ----------
    camera : str
    numbers : (N,) int64
        The frame number of each time, strictly increasing: ``sync_index`` for a timestamps
        table, the image's file-name number or the video's frame index for a camera file, the
        video's frame index for container times.
    times_s : (N,) float64
        Seconds, strictly increasing with ``numbers``.
    clock : Clock
    kind : TimesKind
    source : Path or None
        The file the times were read from (the video for container times).
    lines : (N,) int64
        The line of the file each time is on (1-based; the frame index + 1 for a video).
    positional : bool
        True when the k-th time belongs to the camera's k-th video frame (a timestamps table):
        then ``numbers`` give the video's frames their frame numbers.
    """

    camera: str
    numbers: np.ndarray
    times_s: np.ndarray
    clock: Clock
    kind: TimesKind
    source: Path | None
    lines: np.ndarray
    positional: bool = False

    def __post_init__(self) -> None:
        n = np.asarray(self.numbers)
        if n.ndim != 1 or np.asarray(self.times_s).shape != n.shape:
            raise ValueError(
                f"camera {self.camera}: numbers and times_s must be (N,) arrays of one length, "
                f"got {n.shape} and {np.asarray(self.times_s).shape}"
            )
        if np.asarray(self.lines).shape != n.shape:
            raise ValueError(f"camera {self.camera}: lines must be (N,), got {self.lines.shape}")

    @property
    def by_number(self) -> dict[int, float]:
        """Frame number -> seconds."""
        return dict(zip(self.numbers.tolist(), self.times_s.tolist(), strict=True))

    @property
    def where(self) -> str:
        """The source as a message names it."""
        return str(self.source) if self.source is not None else f"the times of {self.camera}"


def median_interval_s(numbers, times_s) -> float:
    """The median time per frame number between consecutive frames, s (NaN with < 2 frames).

    Across a gap (frame numbers ``a`` and ``b > a + 1``) the step counts ``b - a`` frames.
    """
    n = np.asarray(numbers, dtype=np.float64)
    t = np.asarray(times_s, dtype=np.float64)
    ok = np.isfinite(t) & np.isfinite(n)
    n, t = n[ok], t[ok]
    if n.size < 2:
        return float("nan")
    return float(np.median(np.diff(t) / np.diff(n)))


# ---------------------------------------------------------------------------------------
# reading a CSV file, bounded


def _read_lines(path: Path, what: str) -> list[tuple[int, str]]:
    """The file's non-blank lines as (line number, text), read within the size bounds."""
    if not path.exists():
        raise MissingInputError(f"{what} {path} does not exist; check the path")
    if not path.is_file():
        raise InputFileError(f"{what} {path} is not a file")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise InputFileError(
                f"{what} {path} is {size / 2**20:.0f} MiB, more than the "
                f"{MAX_FILE_BYTES / 2**20:.0f} MiB a times file may be; check that it is the "
                "right file"
            )
        with open(path, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise InputFileError(f"{what} {path} cannot be read ({exc.strerror})") from None
    if len(data) > MAX_FILE_BYTES:  # grew while being read, or a device
        raise InputFileError(
            f"{what} {path} holds more than {MAX_FILE_BYTES / 2**20:.0f} MiB; check that it is "
            "the right file"
        )
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputFileError(
            f"{what} {path}, line {line}: not text (byte {data[exc.start]:#04x}); a times file "
            "is a CSV text file"
        ) from None
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise InputFileError(f"{what} {path}, line {line}: holds a NUL byte; not a CSV text file")
    out = []
    for i, raw in enumerate(text.split("\n"), start=1):  # line numbers as an editor counts
        s = raw.strip()
        if s:
            out.append((i, s))
            if len(out) > MAX_ROWS + 1:
                raise InputFileError(
                    f"{what} {path}: more than {MAX_ROWS} rows; check that it is the right file"
                )
    return out


def _header(
    path: Path, what: str, lines: list[tuple[int, str]], expected: Sequence[Sequence[str]]
) -> tuple[int, dict[str, int], int, list[tuple[int, str]]]:
    """Find the header among ``lines`` (after ``#`` comments).

    ``expected`` lists the columns, each as its accepted names (the first is the canonical
    one). Returns (header line, canonical name -> cell index, which alias of each column
    group's first alternative was used (index), the comment lines).
    """
    comments = []
    k = 0
    while k < len(lines) and lines[k][1].startswith("#"):
        comments.append(lines[k])
        k += 1
    want = ", ".join(names[0] for names in expected)
    if k == len(lines):
        raise InputFileError(f"{what} {path}: empty (no header line); its header is: {want}")
    line, text = lines[k]
    cells = [c.strip().strip('"').strip().lower() for c in text.split(",")]
    columns: dict[str, int] = {}
    alias = 0
    unknown = []
    for i, c in enumerate(cells):
        group = next((g for g in expected if c in g), None)
        if group is None:
            unknown.append(c or "(empty)")
            continue
        if group[0] in columns:
            raise InputFileError(
                f"{what} {path}, line {line}: column {c!r} appears twice; its header is: {want}"
            )
        columns[group[0]] = i
        if len(group) > 1:
            alias = group.index(c)
    missing = [g[0] for g in expected if g[0] not in columns]
    if missing or unknown:
        parts = []
        if missing:
            parts.append(f"no column {', '.join(missing)}")
        if unknown:
            parts.append(f"unknown column(s) {', '.join(unknown)}")
        raise InputFileError(
            f"{what} {path}, line {line}: {' and '.join(parts)} in the header {text!r}; its "
            f"header is: {want}"
        )
    return line, columns, alias, comments


def _cells(path: Path, what: str, line: int, text: str, n: int) -> list[str]:
    cells = [c.strip().strip('"').strip() for c in text.split(",")]
    if len(cells) != n:
        raise InputFileError(
            f"{what} {path}, line {line}: {len(cells)} cells where the header has {n} columns; "
            "give one value per column"
        )
    return cells


def _int(path: Path, what: str, line: int, column: str, cell: str) -> int:
    if not _INT.fullmatch(cell) or len(cell.split(".")[0].lstrip("+-").lstrip("0")) > (
        _MAX_INT_DIGITS
    ):
        raise InputFileError(
            f"{what} {path}, line {line}: {column} {cell!r} is not a whole number; correct the line"
        )
    value = int(cell.split(".")[0])
    if value < 0:
        raise InputFileError(
            f"{what} {path}, line {line}: {column} {value} is negative; frame numbers and "
            "camera ids count from 0"
        )
    return value


def _seconds(path: Path, what: str, line: int, column: str, cell: str) -> float:
    if not _FLOAT.fullmatch(cell):
        kind = "not finite" if cell.lower().lstrip("+-") in ("nan", "inf", "infinity") else None
        raise InputFileError(
            f"{what} {path}, line {line}: {column} {cell!r} is "
            f"{kind or 'not a number'}; every frame needs a time in seconds (remove the rows "
            "of frames without one)"
        )
    value = float(cell)
    if not np.isfinite(value):
        raise InputFileError(
            f"{what} {path}, line {line}: {column} {cell!r} is not finite; give the time in seconds"
        )
    return value


def _checked(
    camera: str,
    numbers: np.ndarray,
    times: np.ndarray,
    lines: np.ndarray,
    where: str,
    number_name: str,
) -> None:
    """Refuse a frame listed twice, times that do not increase, times not in seconds.

    ``numbers`` must already be in the order the times must increase in.
    """
    if numbers.size >= 2:
        same = np.flatnonzero(np.diff(numbers) == 0)
        if same.size:
            k = int(same[0])
            raise InputFileError(
                f"{where}, lines {lines[k]} and {lines[k + 1]}: camera {camera} has two rows of "
                f"{number_name} {numbers[k]}; keep one row per frame"
            )
        back = np.flatnonzero(np.diff(times) <= 0)
        if back.size:
            k = int(back[0])
            verb = "repeats" if times[k + 1] == times[k] else "goes back"
            raise InputFileError(
                f"{where}, line {lines[k + 1]}: camera {camera}'s time {verb} "
                f"({times[k]:.9g} s at {number_name} {numbers[k]}, line {lines[k]}, then "
                f"{times[k + 1]:.9g} s at {number_name} {numbers[k + 1]}); a camera's times must "
                f"increase with its frames: correct the line or remove it"
            )
        dt = median_interval_s(numbers, times)
        if not MIN_INTERVAL_S <= dt <= MAX_INTERVAL_S:
            raise InputFileError(
                f"{where}: camera {camera}'s frames are {dt:.6g} s apart (median), outside "
                f"{MIN_INTERVAL_S:g}-{MAX_INTERVAL_S:g} s; the times must be in seconds (not "
                "milliseconds, microseconds or nanoseconds): convert them"
            )


# ---------------------------------------------------------------------------------------
# the timestamps table (caliscope)


_TABLE_COLUMNS = (("sync_index",), ("cam_id", "port"), ("frame_index",), ("frame_time",))
_TABLE_PREFIX = ("cam_", "port_")


def read_timestamps_table(
    path: str | os.PathLike, camera_names: Sequence[str]
) -> dict[str, CameraTimes]:
    """The frame times of the cameras ``camera_names`` from a timestamps table.

    Parameters
    ----------
    path : path
        A CSV with columns ``sync_index, cam_id, frame_index, frame_time`` (caliscope's
        ``timestamps.csv``; ``port`` instead of ``cam_id`` as older caliscope writes it), in any
        order. Camera ``cam_id`` k is ``cam_k`` (``port_k``).
    camera_names : sequence of str
        The rig's cameras; each must have rows in the table. Other cameras of the table are
        left out (logged).

    Returns
    -------
    dict of str -> CameraTimes
        Per camera in ``camera_names`` order: ``numbers`` the ``sync_index`` of each row, in
        ``frame_index`` order (the k-th row is the camera's k-th video frame, ``positional``),
        ``times_s`` its ``frame_time``, on :attr:`Clock.COMMON`.

    Raises
    ------
    InputFileError
        Missing, repeated or unknown columns; a row with too few or too many cells, a cell that
        is not a number, a negative id or frame, a time that is NaN or infinite; two rows of
        one camera with one ``frame_index`` or one ``sync_index``; ``sync_index`` or
        ``frame_time`` not increasing with ``frame_index``; times not in seconds; a camera of
        the rig without rows; a file beyond the size bounds. The message names the file and
        the line.
    """
    path = Path(path)
    what = "timestamps table"
    lines = _read_lines(path, what)
    head, col, alias, _ = _header(path, what, lines, _TABLE_COLUMNS)
    prefix = _TABLE_PREFIX[alias]
    id_name = _TABLE_COLUMNS[1][alias]
    ncol = len(_TABLE_COLUMNS)
    rows: dict[int, list[tuple[int, int, int, float]]] = {}
    for line, text in lines:
        if line <= head or text.startswith("#"):
            continue
        c = _cells(path, what, line, text, ncol)
        sync = _int(path, what, line, "sync_index", c[col["sync_index"]])
        cam = _int(path, what, line, id_name, c[col["cam_id"]])
        index = _int(path, what, line, "frame_index", c[col["frame_index"]])
        t = _seconds(path, what, line, "frame_time", c[col["frame_time"]])
        rows.setdefault(cam, []).append((index, sync, line, t))
    if not rows:
        raise InputFileError(
            f"{what} {path}: header only, no rows; it needs one row per frame of every camera"
        )
    held = {f"{prefix}{cam}": cam for cam in sorted(rows)}
    missing = [n for n in camera_names if n not in held]
    if missing:
        raise InputFileError(
            f"{what} {path}: no rows of camera(s) {', '.join(missing)} of the rig; the table "
            f"holds {', '.join(held)} ({id_name} k is camera {prefix}k, as caliscope names its "
            "videos); name the cameras so in the rig, or give the table of this capture"
        )
    extra = [n for n in held if n not in camera_names]
    if extra:
        log.info("%s %s: cameras %s are not in the rig, left out", what, path, ", ".join(extra))
    out = {}
    for name in camera_names:
        r = sorted(rows[held[name]])
        index = np.array([x[0] for x in r], np.int64)
        sync = np.array([x[1] for x in r], np.int64)
        at = np.array([x[2] for x in r], np.int64)
        t = np.array([x[3] for x in r], np.float64)
        same = np.flatnonzero(np.diff(index) == 0)
        if same.size:
            k = int(same[0])
            a, b = sorted((int(at[k]), int(at[k + 1])))
            raise InputFileError(
                f"{what} {path}, lines {a} and {b}: camera {name} has two rows of frame_index "
                f"{index[k]}; keep one row per frame"
            )
        down = np.flatnonzero(np.diff(sync) <= 0)
        if down.size:
            k = int(down[0])
            a, b = int(at[k]), int(at[k + 1])
            how = "two frames in one sync_index" if sync[k] == sync[k + 1] else "goes down"
            raise InputFileError(
                f"{what} {path}, lines {a} and {b}: camera {name}'s sync_index {how} "
                f"({sync[k]} at frame_index {index[k]}, then {sync[k + 1]} at frame_index "
                f"{index[k + 1]}); each camera has at most one frame per sync_index, in "
                "frame_index order: correct the lines"
            )
        _checked(name, index, t, at, f"{what} {path}", "frame_index")
        out[name] = CameraTimes(
            camera=name,
            numbers=sync,
            times_s=t,
            clock=Clock.COMMON,
            kind=TimesKind.TABLE,
            source=path,
            lines=at,
            positional=True,
        )
    return out


# ---------------------------------------------------------------------------------------
# a camera's own file


_CAMERA_COLUMNS = (("frame",), ("time_s",))


def read_camera_times(path: str | os.PathLike, camera: str) -> CameraTimes:
    """The frame times of one camera from its file ``<camera>.csv``.

    Parameters
    ----------
    path : path
        A CSV with header ``frame,time_s`` (either order) and one row per frame: ``frame`` the
        frame number of the image file name or the video's 0-based frame index, ``time_s``
        seconds. Rows may come in any order. A line ``# clock: own`` (or ``common``, the
        default) before the header says which clock the times are on.
    camera : str

    Raises
    ------
    InputFileError
        As :func:`read_timestamps_table`, naming the file and the line; also a clock line that
        is neither ``own`` nor ``common``.
    """
    path = Path(path)
    what = f"camera {camera}'s times"
    lines = _read_lines(path, what)
    head, col, _, comments = _header(path, what, lines, _CAMERA_COLUMNS)
    clock = Clock.COMMON
    for line, text in comments:
        m = _CLOCK_LINE.match(text)
        if m is not None:
            try:
                clock = Clock(m.group(1).lower())
            except ValueError:
                raise InputFileError(
                    f"{what} {path}, line {line}: clock {m.group(1)!r} is neither 'common' (one "
                    "clock shared by the cameras) nor 'own' (the camera's own clock)"
                ) from None
    rows = []
    for line, text in lines:
        if line <= head or text.startswith("#"):
            continue
        c = _cells(path, what, line, text, len(_CAMERA_COLUMNS))
        frame = _int(path, what, line, "frame", c[col["frame"]])
        t = _seconds(path, what, line, "time_s", c[col["time_s"]])
        rows.append((frame, line, t))
    if not rows:
        raise InputFileError(f"{what} {path}: header only, no rows; give one row per frame")
    rows.sort()
    numbers = np.array([r[0] for r in rows], np.int64)
    at = np.array([r[1] for r in rows], np.int64)
    t = np.array([r[2] for r in rows], np.float64)
    if numbers.size >= 2:
        same = np.flatnonzero(np.diff(numbers) == 0)
        if same.size:
            k = int(same[0])
            a, b = sorted((int(at[k]), int(at[k + 1])))
            raise InputFileError(
                f"{what} {path}, lines {a} and {b}: two rows of frame {numbers[k]}; keep one row "
                "per frame"
            )
    _checked(camera, numbers, t, at, f"{what} {path}", "frame")
    return CameraTimes(camera, numbers, t, clock, TimesKind.CAMERA_FILE, path, at)


# ---------------------------------------------------------------------------------------
# a video's container times


def container_times(
    path: str | os.PathLike, camera: str, *, max_frames: int = MAX_ROWS
) -> CameraTimes:
    """The presentation time of each frame of the video ``path``, on the camera's own clock.

    Each frame is grabbed (not decoded into an image) and its time read as OpenCV reports it
    (``CAP_PROP_POS_MSEC``, ms from the stream's start). ``numbers`` are the frame indices
    0, 1, ...

    Raises
    ------
    InputFileError
        When the video cannot be opened, holds no frames or more than ``max_frames``, or its
        times are not finite or do not increase (a container without usable times); the
        message names the video and the frame.
    """
    import cv2

    path = Path(path)
    cap = cv2.VideoCapture(str(path))
    ms = []
    try:
        if not cap.isOpened():
            raise InputFileError(
                f"camera {camera}: cannot open video {path} (unsupported codec or not a video)"
            )
        while cap.grab():
            ms.append(cap.get(cv2.CAP_PROP_POS_MSEC))
            if len(ms) > max_frames:
                raise InputFileError(
                    f"camera {camera}: video {path} holds more than {max_frames} frames"
                )
    finally:
        cap.release()
    if not ms:
        raise InputFileError(f"camera {camera}: video {path} holds no frames")
    t = np.asarray(ms, np.float64) / 1000.0
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise InputFileError(
            f"camera {camera}: video {path}, frame {bad[0]}: the container gives no time; "
            "give the frame times in a file (<camera>.csv: frame,time_s)"
        )
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        k = int(back[0])
        raise InputFileError(
            f"camera {camera}: video {path}, frame {k + 1}: the container's time "
            f"{t[k + 1] * 1000:.3f} ms does not come after frame {k}'s {t[k] * 1000:.3f} ms; "
            "give the frame times in a file (<camera>.csv: frame,time_s)"
        )
    n = np.arange(t.size, dtype=np.int64)
    return CameraTimes(camera, n, t, Clock.OWN, TimesKind.CONTAINER, path, n + 1)


# ---------------------------------------------------------------------------------------
# finding the files of a capture


def _sniff_header(path: Path) -> str | None:
    """The first line of ``path`` that is not blank or a comment, lower-cased (None if none)."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError:
        return None
    for raw in head.decode("utf-8", "replace").lstrip("\ufeff").splitlines():
        s = raw.strip()
        if s and not s.startswith("#"):
            return s.lower().replace(" ", "").replace('"', "")
    return None


@contextmanager
def _found(path: Path):
    """Refusals of a file found in the capture folder say how to do without it."""
    try:
        yield
    except InputFileError as exc:
        raise type(exc)(
            f"{exc} ({path.name} was found in the capture folder and read as its frame times; "
            "if it is something else, move it out)"
        ) from None


def file_times(
    root: str | os.PathLike,
    camera_names: Sequence[str],
    timestamps: str | os.PathLike | None = None,
) -> dict[str, CameraTimes]:
    """The frame times that files give the capture ``root``: camera -> CameraTimes.

    ``timestamps`` names a timestamps table for all cameras; without it, ``root/timestamps.csv``
    (a table) and ``root/<camera>.csv`` (per-camera files) are used when present, as the log
    says (INFO). A capture holding both is refused: it is not clear which to use. Cameras
    without a file are not in the result (an empty dict when no file gives times).

    Raises
    ------
    InputFileError
        A named table that does not exist, is a per-camera file, or any refusal of
        :func:`read_timestamps_table` and :func:`read_camera_times`.
    """
    base = Path(root)
    if timestamps is not None:
        path = Path(timestamps)
        header = _sniff_header(path) if path.is_file() else None
        if header is not None and header.split(",") in (["frame", "time_s"], ["time_s", "frame"]):
            raise InputFileError(
                f"timestamps table {path} is one camera's times (header frame,time_s), not a "
                "table for all cameras (sync_index,cam_id,frame_index,frame_time); put each "
                "camera's file in the capture folder as <camera>.csv instead"
            )
        times = read_timestamps_table(path, camera_names)
        own = [n for n in camera_names if n != "timestamps" and (base / f"{n}.csv").is_file()]
        log.info("capture %s: frame times from the timestamps table %s", base, path)
        if own:
            log.info(
                "capture %s: the per-camera times %s are not used (the timestamps table is)",
                base,
                ", ".join(f"{n}.csv" for n in own),
            )
        return times
    table = base / TABLE_NAME
    own = [n for n in camera_names if (base / f"{n}.csv").is_file()]
    has_table = table.is_file() and "timestamps" not in camera_names
    if has_table and own:
        raise InputFileError(
            f"capture {base} holds both a timestamps table {table} and per-camera times "
            f"({', '.join(f'{n}.csv' for n in own)}); keep one of them (move the other out of "
            "the capture folder), or name the table to use"
        )
    if has_table:
        log.info("capture %s: frame times from %s (found in the capture folder)", base, table)
        with _found(table):
            return read_timestamps_table(table, camera_names)
    out = {}
    for name in own:
        with _found(base / f"{name}.csv"):
            out[name] = read_camera_times(base / f"{name}.csv", name)
    if out:
        log.info(
            "capture %s: frame times from %s (found in the capture folder)",
            base,
            ", ".join(f"{n}.csv" for n in out),
        )
    return out


def check_array_times(
    times: Mapping[str, Sequence[float]], counts: Mapping[str, int]
) -> dict[str, np.ndarray]:
    """In-memory times, one per frame of each camera, finite and increasing: name -> (F,).

    Raises
    ------
    ValueError
        Naming the camera: a camera without times, a count that is not the camera's frames,
        a time that is not finite, or times that do not increase.
    """
    out = {}
    for name, n in counts.items():
        if name not in times:
            raise ValueError(f"times: no times for camera {name}")
        t = np.asarray(times[name], dtype=np.float64)
        if t.shape != (n,):
            raise ValueError(f"times[{name!r}]: expected shape ({n},), got {t.shape}")
        if not np.isfinite(t).all():
            raise ValueError(f"times[{name!r}]: frame {int(np.argmin(np.isfinite(t)))} not finite")
        if t.size > 1 and (np.diff(t) <= 0).any():
            raise ValueError(
                f"times[{name!r}]: not increasing at frame {int(np.argmax(np.diff(t) <= 0)) + 1}"
            )
        out[name] = t
    extra = [k for k in times if k not in counts]
    if extra:
        raise ValueError(f"times: cameras {', '.join(extra)} have no frames")
    return out
