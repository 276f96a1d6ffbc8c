"""Reading a capture: one image folder or one video file per camera, frames paired by number.

A capture folder holds, for each camera of the rig, either a subfolder ``<camera>/`` of
images (PNG, TIFF, JPEG, BMP; 8 or 16 bit, grey or colour) or a single video
``<camera>.<ext>`` read through OpenCV.

The frame number of an image is the trailing integer of its file stem (``f0005.png`` -> 5,
``cam0_000123.tif`` -> 123, ``left05.jpg`` -> 5), and the cameras' images are paired by that
number, not by their position in the folder: a frame missing from one camera's folder is a
gap in that camera only. Entries that are not frame images (hidden files such as macOS
``._x.jpg``, folders, files with other suffixes) are left out and listed once per camera. A
folder none of whose images ends in a number is read in natural file-name order (numbers
compared as numbers, so ``f2`` comes before ``f10``), its images numbered 0, 1, ...; a folder
mixing numbered and unnumbered images, or holding two images of one number, is refused.
Videos and in-memory arrays number their frames 0, 1, ...

The capture's timeline (:attr:`Capture.frame_numbers`) is every frame number from the
largest first number to the smallest last number over the cameras. Frames outside that
common range are left out with a warning (an error with ``strict=True``); cameras whose
ranges do not overlap are refused. Frame ``k`` of the capture (0-based, what
:meth:`CameraStream.iter_frames` yields) is frame number ``frame_numbers[k]``.

Frame times (:mod:`recon.timestamps`): a capture carries the capture time of each camera's
frames when a file gives them (a timestamps table for all cameras, named by ``timestamps`` or
found as ``timestamps.csv`` in the capture folder; or one ``<camera>.csv`` per camera), or, for
a capture of videos only, from the videos' containers. With a timestamps table a video's k-th
frame takes the table's k-th ``sync_index`` of that camera as its frame number (a camera without
a row for a ``sync_index`` dropped that frame: a gap). :attr:`Capture.times` gives them per
camera and frame, :attr:`Capture.clock` whether they compare across cameras.

Frames are read lazily. A frame that cannot be used is skipped and recorded as a
:class:`SkippedFrame` (camera, frame, file, reason); the other cameras' frames are still used.
So is a frame number a camera has no image for ("no image for frame 57"), a file that
cannot be decoded, and a JPEG without its end-of-image marker or a PNG without its IEND chunk
(a file cut short in copying): OpenCV decodes such a file only in part, filling the rest with
grey.

Heavy imports (OpenCV) happen inside the functions.
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum
from pathlib import Path

import numpy as np

from jcor.errors import InputFileError, JcorError
from jcor.names import check_path_name
from recon.timestamps import CameraTimes, Clock, TimesKind, check_array_times, container_times
from recon.timestamps import file_times as _file_times

log = logging.getLogger(__name__)

__all__ = [
    "GAP_REASON",
    "IMAGE_SUFFIXES",
    "VIDEO_GAP_REASON",
    "VIDEO_SUFFIXES",
    "CameraStream",
    "Capture",
    "SkippedFrame",
    "SourceKind",
    "capture_rate_hz",
    "number_ranges",
    "open_capture",
    "video_properties",
]

IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".jpg", ".jpeg", ".bmp")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".mpg", ".mpeg", ".wmv", ".webm")


class SourceKind(StrEnum):
    IMAGES = "images"
    VIDEO = "video"
    ARRAYS = "arrays"


GAP_REASON = "no image of this frame number in the camera's folder"
VIDEO_GAP_REASON = "no video frame of this frame number (the camera dropped it)"
_GAP_REASONS = (GAP_REASON, VIDEO_GAP_REASON)


@dataclass(frozen=True)
class SkippedFrame:
    """A frame of one camera that could not be used.

    ``frame`` is the capture's frame index (0-based, as :meth:`CameraStream.iter_frames`
    yields it); ``number`` its frame number (see :attr:`Capture.frame_numbers`), None when
    unknown. A frame number the camera has no image for has ``path`` None and the reason
    :data:`GAP_REASON` (:data:`VIDEO_GAP_REASON` for a video that dropped it; :attr:`is_gap`).
    """

    camera: str
    frame: int
    path: Path | None
    reason: str
    number: int | None = None

    @property
    def is_gap(self) -> bool:
        """Whether the camera has no image of this frame number."""
        return self.path is None and self.reason in _GAP_REASONS

    def __str__(self) -> str:
        where = f" ({self.path})" if self.path is not None else ""
        shown = self.frame if self.number is None else self.number
        return f"camera {self.camera}, frame {shown}{where}: {self.reason}"


def number_ranges(numbers) -> str:
    """``[3, 4, 5, 9]`` as ``"3-5, 9"``: runs of consecutive integers."""
    runs: list[list[int]] = []
    for n in sorted(int(x) for x in numbers):
        if runs and n == runs[-1][1] + 1:
            runs[-1][1] = n
        else:
            runs.append([n, n])
    return ", ".join(f"{lo}" if lo == hi else f"{lo}-{hi}" for lo, hi in runs)


_TAIL_BYTES = 4096


def truncation(path: Path) -> str | None:
    """Why the image file ``path`` is cut short, or None when its end is there.

    A JPEG must end with its end-of-image marker (FF D9), a PNG with its IEND chunk (trailing
    zero padding is allowed). Other formats, and files that are neither, are not checked.
    """
    try:
        with open(path, "rb") as f:
            head = f.read(8)
            size = f.seek(0, os.SEEK_END)
            f.seek(max(0, size - _TAIL_BYTES))
            tail = f.read()
    except OSError as exc:
        return f"cannot be read ({exc.strerror})"
    return _truncation(head, tail)


def _truncation(head: bytes, tail: bytes) -> str | None:
    """:func:`truncation` on a file's first 8 bytes and its last bytes."""
    tail = tail.rstrip(b"\x00")
    if head.startswith(b"\xff\xd8"):
        if not tail.endswith(b"\xff\xd9"):
            return "truncated JPEG (no end-of-image marker): copy the file again"
    elif head.startswith(b"\x89PNG\r\n\x1a\n"):
        if not tail.endswith(b"IEND\xaeB`\x82"):
            return "truncated PNG (no IEND chunk): copy the file again"
    return None


def _read_image(path: Path) -> tuple[np.ndarray | None, str | None]:
    """The decoded image, or None and why not; the file is read once."""
    import cv2

    try:
        buf = np.fromfile(path, np.uint8)
    except OSError as exc:
        return None, f"cannot be read ({exc.strerror})"
    # before decoding: OpenCV decodes a cut file in part
    why = _truncation(buf[:8].tobytes(), buf[-_TAIL_BYTES:].tobytes())
    if why is not None:
        return None, why
    try:
        img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    except cv2.error:
        img = None
    if img is None or img.size == 0:
        return None, "cannot be decoded as an image"
    return img, None


def _natural_key(name: str):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", name)]


_TRAILING_INT = re.compile(r"(\d+)$")
_MAX_NUMBER_DIGITS = 18  # beyond this a name's digits are not a frame number
_SHOWN = 5  # names shown in a message


def _shown(names: Sequence[str]) -> str:
    more = f" and {len(names) - _SHOWN} more" if len(names) > _SHOWN else ""
    return ", ".join(names[:_SHOWN]) + more


@dataclass(frozen=True)
class CameraStream:
    """The frames of one camera.

    Attributes
    ----------
    name : str
    kind : SourceKind
    path : Path or None
        The image folder or the video file (None for in-memory arrays).
    files : tuple of Path or None
        Image files in frame order (empty for videos and arrays). In a stream of a
        :class:`Capture` there is one entry per frame of the capture's timeline, None where the
        camera has no image of that frame number (a gap, yielded as a :class:`SkippedFrame`).
    n_frames : int
        Frames the stream yields: ``len(files)`` for images, the frames of the video or arrays.
    arrays : sequence of arrays or None
        In-memory frames (``kind == ARRAYS``).
    numbers : tuple of int
        The frame number of each entry of ``files``, or of each frame of a video whose frame
        numbers a timestamps table gives (empty for other videos and arrays).
    offset : int
        For videos and arrays numbered 0, 1, ...: the stream's own index of the capture's first
        frame.
    video_frames : tuple of int or None
        For a video whose frame numbers a timestamps table gives, in a :class:`Capture`: the
        video's own frame index of each frame of the timeline, None where the camera dropped
        that frame (a gap). Empty otherwise.
    times : (n_frames,) float64 or None
        In a :class:`Capture`: the capture time of each frame of the timeline, s; NaN where
        the camera has no frame (a gap). None when the capture has no times.
    clock : Clock or None
        What ``times`` are on: ``"common"``, one clock shared by the cameras, or ``"own"``, the
        camera's own clock (they give the spacing of its frames, not its offset from the
        others). None without times.
    times_source : Path or None
        The file the times come from (the video itself for container times).
    times_kind : TimesKind or None
    """

    name: str
    kind: SourceKind
    path: Path | None
    files: tuple[Path | None, ...]
    n_frames: int
    arrays: Sequence[np.ndarray] | None = None
    numbers: tuple[int, ...] = ()
    offset: int = 0
    video_frames: tuple[int | None, ...] = ()
    times: np.ndarray | None = field(default=None, compare=False, repr=False)
    clock: Clock | None = None
    times_source: Path | None = None
    times_kind: TimesKind | None = None

    @property
    def frame_range(self) -> tuple[int, int] | None:
        """The first and last frame number the stream holds, or None when it holds none."""
        if self.numbers:
            return self.numbers[0], self.numbers[-1]
        if self.n_frames - self.offset <= 0:
            return None
        return self.offset, self.n_frames - 1

    def iter_frames(
        self, start: int = 0, stop: int | None = None
    ) -> Iterator[tuple[int, np.ndarray | None, SkippedFrame | None]]:
        """Yield ``(frame, image or None, SkippedFrame or None)`` for frames [start, stop).

        ``frame`` counts from the capture's first frame (its number is ``numbers[frame]`` for
        images, ``frame + offset`` for videos and arrays).
        """
        end = self.n_frames - self.offset
        stop = end if stop is None else min(stop, end)
        if self.kind is SourceKind.ARRAYS:
            for k in range(start, stop):
                yield k, np.asarray(self.arrays[k + self.offset]), None
        elif self.kind is SourceKind.IMAGES:
            for k in range(start, stop):
                path = self.files[k]
                number = self.numbers[k] if self.numbers else k
                if path is None:
                    yield k, None, SkippedFrame(self.name, k, None, GAP_REASON, number)
                    continue
                img, why = _read_image(path)
                if img is None:
                    yield k, None, SkippedFrame(self.name, k, path, why, number)
                else:
                    yield k, img, None
        else:
            yield from self._iter_video(start, stop)

    def _iter_video(self, start: int, stop: int):
        import cv2

        if self.video_frames:  # frame numbers from a timestamps table; None: dropped
            index = list(self.video_frames[start:stop])
            number = [self.numbers[k] for k in range(start, stop)]
        else:
            index = [k + self.offset for k in range(start, stop)]
            number = index
        cap = cv2.VideoCapture(str(self.path))
        try:
            if not cap.isOpened():
                raise InputFileError(f"camera {self.name}: cannot open video {self.path}")
            first = next((i for i in index if i is not None), None)
            if first is not None and first > 0:
                cap.set(cv2.CAP_PROP_POS_FRAMES, first)
            pos = first
            for j, (i, n) in enumerate(zip(index, number, strict=True)):
                k = start + j
                if i is None:
                    yield k, None, SkippedFrame(self.name, k, None, VIDEO_GAP_REASON, n)
                    continue
                ok = True
                while ok and pos < i:  # frames of the video outside the timeline
                    ok = cap.grab()
                    pos += 1
                ok, img = cap.read() if ok else (False, None)
                pos += 1
                if not ok or img is None:
                    yield (
                        k,
                        None,
                        SkippedFrame(self.name, k, self.path, "video frame unreadable", n),
                    )
                    # A broken stream does not recover: record the rest too.
                    for m in range(j + 1, len(index)):
                        if index[m] is None:
                            why, where = VIDEO_GAP_REASON, None
                        else:
                            why, where = "video ended early", self.path
                        yield (
                            start + m,
                            None,
                            SkippedFrame(self.name, start + m, where, why, number[m]),
                        )
                    return
                yield k, img, None
        finally:
            cap.release()


@dataclass(frozen=True)
class Capture:
    """All cameras' streams, in rig order, on one timeline of frame numbers.

    Attributes
    ----------
    streams : tuple of CameraStream
        Image streams hold one file (or None, a gap) per frame of the timeline.
    n_frames : int
        Frames of the timeline (the frame numbers common to every camera).
    frame_counts : Mapping[str, int]
        Frames (images) each camera holds, inside the timeline or not.
    root : Path or None
    first_number : int
        The frame number of the capture's first frame.

    Frame times, when the capture has them, are in each stream (:attr:`CameraStream.times`);
    :attr:`times`, :attr:`clock` and :attr:`time_spread_s` gather them.
    """

    streams: tuple[CameraStream, ...]
    n_frames: int
    frame_counts: Mapping[str, int]
    root: Path | None = None
    first_number: int = 0

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.streams)

    @property
    def gaps(self) -> dict[str, tuple[int, ...]]:
        """Per camera with gaps, the frame numbers of the timeline it has no image of."""
        out = {}
        for s in self.streams:
            held = s.files if s.kind is SourceKind.IMAGES else s.video_frames
            missing = tuple(self.first_number + k for k, f in enumerate(held) if f is None)
            if missing:
                out[s.name] = missing
        return out

    @property
    def times(self) -> np.ndarray | None:
        """(C, T) float64: the capture time of each camera's frame of the timeline, s.

        NaN where a camera has no frame (a gap). None when the capture has no times. Compare
        them across cameras only when :attr:`clock` is ``"common"``.
        """
        if not self.streams or any(s.times is None for s in self.streams):
            return None
        out = np.stack([np.asarray(s.times, np.float64) for s in self.streams])
        out.flags.writeable = False
        return out

    @property
    def clock(self) -> Clock | None:
        """``"common"`` when every camera's times are on one shared clock; ``"own"`` when some
        camera's are on its own clock (their offsets from the others are unknown); None
        without times."""
        if not self.streams or any(s.times is None for s in self.streams):
            return None
        if all(s.clock is Clock.COMMON for s in self.streams):
            return Clock.COMMON
        return Clock.OWN

    @property
    def time_spread_s(self) -> np.ndarray:
        """(T,) float64: per frame, the latest minus the earliest camera's time, s.

        Over the cameras whose times are on the common clock and that have that frame; NaN
        where fewer than two do (and everywhere without times).
        """
        T = self.n_frames
        rows = [
            np.asarray(s.times, np.float64)
            for s in self.streams
            if s.times is not None and s.clock is Clock.COMMON
        ]
        if len(rows) < 2:
            return np.full(T, np.nan)
        t = np.stack(rows)
        ok = np.isfinite(t)
        hi = np.where(ok, t, -np.inf).max(axis=0)
        lo = np.where(ok, t, np.inf).min(axis=0)
        return np.where(ok.sum(axis=0) >= 2, hi - lo, np.nan)

    @property
    def time_sources(self) -> dict[str, Path | None]:
        """Per camera with times, the file they come from (the video for container times)."""
        return {s.name: s.times_source for s in self.streams if s.times is not None}

    @property
    def frame_numbers(self) -> np.ndarray:
        """(T,) int: the frame number of each frame of the capture."""
        return np.arange(self.first_number, self.first_number + self.n_frames, dtype=np.int64)

    @classmethod
    def from_arrays(
        cls,
        frames: Mapping[str, Sequence[np.ndarray]],
        *,
        strict: bool = False,
        times: Mapping[str, Sequence[float]] | None = None,
        clock: Clock | str = Clock.COMMON,
    ) -> Capture:
        """An in-memory capture: camera name -> sequence of images (for tests, benchmarks).

        Parameters
        ----------
        frames : mapping of str -> sequence of (H, W) or (H, W, 3) arrays
        strict : bool
            As :func:`open_capture`.
        times : mapping of str -> (F,) float, optional
            Per camera, the capture time of each of its frames, s: finite and increasing.
        clock : Clock or str
            The clock ``times`` are on (``"common"`` or ``"own"``).

        Raises
        ------
        ValueError
            Times missing for a camera, of another length than its frames, not finite or not
            increasing; a clock that is neither.
        """
        streams = tuple(
            CameraStream(name, SourceKind.ARRAYS, None, (), len(seq), seq)
            for name, seq in frames.items()
        )
        cap = cls._common(streams, None, strict)
        if times is None:
            return cap
        clock = Clock(clock)
        checked = check_array_times(times, {s.name: s.n_frames for s in streams})
        given = {
            name: CameraTimes(
                name,
                np.arange(t.size, dtype=np.int64),
                t,
                clock,
                TimesKind.ARRAYS,
                None,
                np.arange(1, t.size + 1, dtype=np.int64),
            )
            for name, t in checked.items()
        }
        return _with_times(cap, given)

    @classmethod
    def _common(cls, streams, root, strict: bool) -> Capture:
        """The capture of ``streams`` on the frame numbers they have in common."""
        counts = {s.name: s.n_frames for s in streams}  # fresh streams: no gaps yet
        ranges = {s.name: s.frame_range for s in streams}
        if not streams or any(r is None for r in ranges.values()):  # an empty in-memory camera
            return cls(tuple(streams), 0, counts, root)
        lo = max(r[0] for r in ranges.values())
        hi = min(r[1] for r in ranges.values())
        detail = ", ".join(f"{k}: {counts[k]} (frames {r[0]}-{r[1]})" for k, r in ranges.items())
        where = f"capture {root}: " if root is not None else ""
        if lo > hi:
            raise InputFileError(
                f"{where}the cameras hold no frame number in common ({detail}); check that the "
                "folders belong to one capture and that the file names end in the frame number"
            )
        if len(set(ranges.values())) > 1:
            if strict:
                raise JcorError(
                    f"{where}cameras hold different numbers of frames ({detail}); without "
                    f"--strict the common frames {lo}-{hi} ({hi - lo + 1} frames) would be used"
                )
            log.warning(
                "%scameras hold different numbers of frames (%s); using frames %d-%d, common to "
                "all (%d frames)",
                where,
                detail,
                lo,
                hi,
                hi - lo + 1,
            )
        T = hi - lo + 1
        inside = {
            s.name: sum(lo <= n <= hi for n in s.numbers) if s.numbers else T for s in streams
        }
        most = max(inside.values())
        if T > 10 * most + 100:  # a timeline of mostly empty frames: the numbers are not frames
            held = ", ".join(f"{k}: {v} images" for k, v in inside.items())
            raise InputFileError(
                f"{where}the frame numbers {lo}-{hi} common to the cameras span {T} frames but "
                f"the cameras hold only {held} in them ({detail}); the numbers at the end of the "
                "file names are not frame numbers: rename the files (f0000.png, f0001.png, ...)"
            )
        out = []
        for s in streams:
            if s.kind is SourceKind.IMAGES:
                files: list[Path | None] = [None] * T
                for n, f in zip(s.numbers, s.files, strict=True):
                    if lo <= n <= hi:
                        files[n - lo] = f
                missing = tuple(lo + k for k, f in enumerate(files) if f is None)
                if missing:
                    log.warning(
                        "camera %s: no image of %d frame number(s) in %d-%d (%s); those frames "
                        "are gaps in this camera only",
                        s.name,
                        len(missing),
                        lo,
                        hi,
                        _shown(number_ranges(missing).split(", ")),
                    )
                s = replace(s, files=tuple(files), n_frames=T, numbers=tuple(range(lo, hi + 1)))
            elif s.numbers:  # a video numbered by a timestamps table
                index = {n: i for i, n in enumerate(s.numbers)}
                frames = tuple(index.get(n) for n in range(lo, hi + 1))
                dropped = [lo + k for k, i in enumerate(frames) if i is None]
                if dropped:
                    log.warning(
                        "camera %s: no video frame of %d frame number(s) in %d-%d (%s); the "
                        "camera dropped them: gaps in this camera only",
                        s.name,
                        len(dropped),
                        lo,
                        hi,
                        _shown(number_ranges(dropped).split(", ")),
                    )
                s = replace(s, video_frames=frames, n_frames=T, numbers=tuple(range(lo, hi + 1)))
            else:
                s = replace(s, offset=lo)
            out.append(s)
        return cls(tuple(out), T, counts, root, lo)


def _with_times(cap: Capture, given: Mapping[str, CameraTimes]) -> Capture:
    """``cap`` with each stream's times on the timeline, from ``given`` (camera -> times).

    Raises
    ------
    InputFileError
        When a frame a camera has (an image or a video frame) has no time.
    """
    lo = cap.first_number
    numbers = np.arange(lo, lo + cap.n_frames, dtype=np.int64)
    out = []
    for s in cap.streams:
        ct = given[s.name]
        if s.kind is SourceKind.IMAGES:
            present = np.array([f is not None for f in s.files], bool)
        elif s.video_frames:
            present = np.array([i is not None for i in s.video_frames], bool)
        else:
            present = np.ones(cap.n_frames, bool)
        at = np.searchsorted(ct.numbers, numbers)
        at_c = np.minimum(at, max(ct.numbers.size - 1, 0))
        found = (at < ct.numbers.size) & (ct.numbers[at_c] == numbers)
        lacking = np.flatnonzero(present & ~found)
        if lacking.size:
            shown = [str(int(numbers[k])) for k in lacking]
            if s.kind is SourceKind.IMAGES:
                names = [s.files[k].name for k in lacking[:_SHOWN]]
                what = f"image(s) {_shown(names)}"
            elif s.kind is SourceKind.VIDEO:
                what = f"frames of video {s.path.name}"
            else:
                what = "frames"
            raise InputFileError(
                f"camera {s.name}: {len(shown)} frame(s) of the capture have no time in "
                f"{ct.where}: frame number(s) {_shown(number_ranges(shown).split(', '))} "
                f"({what}); add a row for each (a frame without a time cannot be placed in time), "
                "or move the frames out of the capture"
            )
        t = (
            np.where(present & found, ct.times_s[at_c], np.nan)
            if ct.numbers.size
            else (np.full(cap.n_frames, np.nan))
        )
        t.flags.writeable = False
        out.append(replace(s, times=t, clock=ct.clock, times_source=ct.source, times_kind=ct.kind))
    return replace(cap, streams=tuple(out))


def _video_frame_count(path: Path, name: str, *, by_reading: bool = False) -> int:
    import cv2

    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise InputFileError(
                f"camera {name}: cannot open video {path} (unsupported codec or not a video); "
                "convert it, or export the frames as images into a folder named after the camera"
            )
        n = 0 if by_reading else int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        if n <= 0:  # some containers do not say (or only estimate): count by reading
            n = 0
            while cap.grab():
                n += 1
        return n
    finally:
        cap.release()


def _image_stream(name: str, folder: Path) -> CameraStream:
    """One camera's image folder: its frame images ordered by frame number."""
    try:
        entries = sorted(folder.iterdir(), key=lambda p: _natural_key(p.name))
        kinds = [(p, p.is_file()) for p in entries]
    except OSError as exc:
        raise InputFileError(
            f"camera {name}: folder {folder} cannot be read ({exc.strerror}); check its permissions"
        ) from None
    images, other = [], []
    for p, is_file in kinds:
        if p.name.startswith("."):
            other.append(p.name)
        elif not is_file:  # a folder (shown with a slash), a broken link, a device
            other.append(p.name + "/" if p.is_dir() else p.name)
        elif p.suffix.lower() not in IMAGE_SUFFIXES:
            other.append(p.name)
        else:
            images.append(p)
    if other:
        one = len(other) == 1
        log.warning(
            "camera %s: %d %s of folder %s %s (hidden, a folder or another suffix) and %s "
            "left out: %s",
            name,
            len(other),
            "entry" if one else "entries",
            folder,
            "is not a frame image" if one else "are not frame images",
            "is" if one else "are",
            _shown(other),
        )
    if not images:
        raise InputFileError(
            f"camera {name}: folder {folder} holds no images (PNG, TIFF, JPEG or BMP)"
        )
    numbered: dict[int, list[Path]] = {}
    unnumbered = []
    for p in images:
        m = _TRAILING_INT.search(p.stem)
        if m is None:
            unnumbered.append(p)
            continue
        if len(m.group(1).lstrip("0")) > _MAX_NUMBER_DIGITS:
            raise InputFileError(
                f"camera {name}: image {p} ends in a number of {len(m.group(1))} digits, too "
                "long for a frame number; rename the files with their frame numbers "
                "(f0000.png, f0001.png, ...)"
            )
        numbered.setdefault(int(m.group(1)), []).append(p)
    if numbered and unnumbered:
        some = [p.name for ps in numbered.values() for p in ps]
        plain = [p.name for p in unnumbered]
        raise InputFileError(
            f"camera {name}: folder {folder} mixes images whose names end in a frame number "
            f"({_shown(some)}) with images whose names do not ({_shown(plain)}); "
            "frames are paired across cameras by that number: rename the latter with their "
            "frame numbers or move them out of the folder"
        )
    if not numbered:
        log.info(
            "camera %s: no image name in folder %s ends in a frame number; its %d images are "
            "taken in file-name order as frames 0-%d",
            name,
            folder,
            len(images),
            len(images) - 1,
        )
        return CameraStream(
            name,
            SourceKind.IMAGES,
            folder,
            tuple(images),
            len(images),
            numbers=tuple(range(len(images))),
        )
    twice = {n: ps for n, ps in numbered.items() if len(ps) > 1}
    if twice:
        n, ps = min(twice.items())
        raise InputFileError(
            f"camera {name}: folder {folder} holds {len(ps)} images of frame number {n} "
            f"({', '.join(p.name for p in ps)})"
            + (f" and more of {len(twice) - 1} other frame number(s)" if len(twice) > 1 else "")
            + "; keep one image per frame number (move the others out of the folder)"
        )
    order = sorted(numbered)
    files = tuple(numbered[n][0] for n in order)
    return CameraStream(name, SourceKind.IMAGES, folder, files, len(files), numbers=tuple(order))


def open_capture(
    root: str | os.PathLike,
    camera_names: Sequence[str],
    *,
    strict: bool = False,
    timestamps: str | os.PathLike | None = None,
) -> Capture:
    """Find each camera's frames under ``root``, pair them by frame number, give them times.

    Parameters
    ----------
    root : path
        The capture folder.
    camera_names : sequence of str
        The rig's camera names, in rig order.
    strict : bool
        Make cameras holding different frame ranges an error instead of a warning, and
        video container times that cannot be used an error instead of a capture without times.
    timestamps : path, optional
        A timestamps table for all cameras (:func:`recon.timestamps.read_timestamps_table`).
        Without it, ``root/timestamps.csv`` or ``root/<camera>.csv`` files give the times when
        present (:func:`recon.timestamps.file_times`); a capture of videos only otherwise takes
        its videos' container times (each camera's own clock), and other captures have none.

    Frame times: with a timestamps table, a video's k-th frame is the camera's k-th row, and
    its frame number that row's ``sync_index`` (the video must hold one frame per row). Every
    frame a camera has in the timeline needs a time; frame numbers without an image (or a
    dropped video frame) have none (NaN in :attr:`CameraStream.times`).

    Raises
    ------
    InputFileError
        When a camera name is not one plain file name (see :func:`jcor.names.check_path_name`:
        a name like ``x/../../elsewhere`` would read frames outside the capture), the folder is
        missing, a camera has neither a folder nor a video, a folder holds no images, mixes
        numbered and unnumbered images or holds two images of one frame number, the cameras'
        frame numbers do not overlap, or a video cannot be opened. The message names the
        camera and the path. Also every refusal of the times files
        (:mod:`recon.timestamps`), a frame without a time, a video whose frames are not the
        timestamps table's rows, and a capture where some cameras have times and an image
        folder has none.
    """
    base = Path(root)
    for name in camera_names:  # each names a folder or video inside the capture, never outside
        check_path_name(name, "camera name", f"capture {base}")
    if not base.is_dir():
        raise InputFileError(f"capture folder {base} does not exist or is not a folder")
    try:
        entries = {p.name: p for p in base.iterdir()}
    except OSError as exc:
        raise InputFileError(
            f"capture folder {base} cannot be read ({exc.strerror}); check its permissions"
        ) from None
    videos = {
        p.stem: p for p in entries.values() if p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES
    }
    missing = [n for n in camera_names if not (base / n).is_dir() and n not in videos]
    if missing:
        found = sorted({p.name for p in entries.values() if p.is_dir()} | set(videos))
        raise InputFileError(
            f"capture {base}: no folder or video for camera(s) {', '.join(missing)} of the rig; "
            f"found: {', '.join(found) if found else '(nothing)'}. Name each camera's folder "
            "(or video <camera>.<ext>) as in the rig file"
        )
    given = dict(_file_times(base, camera_names, timestamps))
    streams = []
    for name in camera_names:
        folder = base / name
        if folder.is_dir():
            streams.append(_image_stream(name, folder))
        else:
            path = videos[name]
            n = _video_frame_count(path, name)
            if n == 0:
                raise InputFileError(f"camera {name}: video {path} holds no frames")
            ct = given.get(name)
            numbers: tuple[int, ...] = ()
            if ct is not None and ct.positional:
                if ct.numbers.size != n:  # the container's count may be an estimate
                    n = _video_frame_count(path, name, by_reading=True)
                if ct.numbers.size != n:
                    raise InputFileError(
                        f"camera {name}: {ct.where} lists {ct.numbers.size} frames of the "
                        f"camera (lines {ct.lines[0]}-{ct.lines[-1]}) but its video {path} "
                        f"holds {n}; the k-th video frame takes the k-th row's time, so they "
                        "must be as many: give the timestamps table of this capture"
                    )
                numbers = tuple(ct.numbers.tolist())
            streams.append(CameraStream(name, SourceKind.VIDEO, path, (), n, numbers=numbers))
    lacking = [s for s in streams if s.name not in given]
    images = [s.name for s in lacking if s.kind is SourceKind.IMAGES]
    if given and images:
        have = ", ".join(n for n in camera_names if n in given)
        raise InputFileError(
            f"capture {base}: camera(s) {', '.join(images)} have no frame times (images carry "
            f"none) while {have} have; write {', '.join(f'{n}.csv' for n in images)} (header "
            "frame,time_s) in the capture folder, or remove the other cameras' times"
        )
    if lacking and not images:  # videos without a file: their containers' times
        if not given:
            log.info(
                "capture %s: no file gives frame times; using the videos' container times "
                "(each camera's own clock: the spacing of its frames, not the offsets between "
                "cameras)",
                base,
            )
        from_files = bool(given)
        for k, s in enumerate(streams):
            if s.name in given:
                continue
            try:
                ct = container_times(s.path, s.name)
            except InputFileError as exc:
                if strict or from_files:
                    raise
                log.warning("%s; the capture has no frame times", exc)
                given = {}
                break
            if ct.numbers.size != s.n_frames:  # the count read, not the container's estimate
                streams[k] = replace(s, n_frames=int(ct.numbers.size))
            given[s.name] = ct
    cap = Capture._common(tuple(streams), base, strict)
    return _with_times(cap, given) if given and len(given) == len(streams) else cap


def check_image_size(image: np.ndarray, expected_wh: tuple[int, int], camera: str, where) -> None:
    """Raise :class:`InputFileError` when ``image`` is not ``expected_wh`` = (width, height)."""
    h, w = image.shape[:2]
    if (w, h) != tuple(expected_wh):
        raise InputFileError(
            f"camera {camera}: image {where} is {w}×{h} px but the rig file says "
            f"{expected_wh[0]}×{expected_wh[1]}; check that the rig belongs to this capture"
        )


def video_properties(path: Path) -> tuple[tuple[int, int] | None, float | None]:
    """A video's frame size (width, height) px and frame rate Hz, as its container says
    (None where it says nothing)."""
    import cv2

    cap = cv2.VideoCapture(str(path))
    try:
        w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        fps = float(cap.get(cv2.CAP_PROP_FPS))
    finally:
        cap.release()
    return ((w, h) if w > 0 and h > 0 else None), (fps if fps > 0 else None)


def capture_rate_hz(cap: Capture) -> float | None:
    """The frame rate of the first video of a capture (from its container), or None."""
    for s in cap.streams:
        if s.kind is SourceKind.VIDEO:
            _, fps = video_properties(s.path)
            if fps is not None:
                return fps
    return None
