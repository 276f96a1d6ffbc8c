"""Reading a capture: one image folder or one video file per camera, frames in order.

A capture folder holds, for each camera of the rig, either a subfolder ``<camera>/`` of
images (PNG, TIFF, JPEG, BMP; 8 or 16 bit, grey or colour) that sort by file name (numbers
compared as numbers, so ``f2`` comes before ``f10``), or a single video ``<camera>.<ext>``
read through OpenCV. Cameras are synchronized by frame index.

Frames are read lazily. A frame that cannot be decoded is skipped and recorded as a
:class:`SkippedFrame` (camera, frame, file, reason); the other cameras' frames are still used.
So is a JPEG without its end-of-image marker or a PNG without its IEND chunk (a file cut short
in copying): OpenCV decodes such a file only in part, filling the rest with grey.
When the cameras hold different numbers of frames, the common range is used (with a warning)
or, with ``strict=True``, it is an error.

Heavy imports (OpenCV) happen inside the functions.
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import numpy as np

from jcor.errors import InputFileError, JcorError
from jcor.names import check_path_name

log = logging.getLogger(__name__)

__all__ = [
    "IMAGE_SUFFIXES",
    "VIDEO_SUFFIXES",
    "CameraStream",
    "Capture",
    "SkippedFrame",
    "SourceKind",
    "capture_rate_hz",
    "open_capture",
]

IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".jpg", ".jpeg", ".bmp")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".mpg", ".mpeg", ".wmv", ".webm")


class SourceKind(StrEnum):
    IMAGES = "images"
    VIDEO = "video"
    ARRAYS = "arrays"


@dataclass(frozen=True)
class SkippedFrame:
    """A frame of one camera that could not be used."""

    camera: str
    frame: int
    path: Path | None
    reason: str

    def __str__(self) -> str:
        where = f" ({self.path})" if self.path is not None else ""
        return f"camera {self.camera}, frame {self.frame}{where}: {self.reason}"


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


@dataclass(frozen=True)
class CameraStream:
    """The frames of one camera.

    Attributes
    ----------
    name : str
    kind : SourceKind
    path : Path or None
        The image folder or the video file (None for in-memory arrays).
    files : tuple of Path
        Image files in frame order (empty for videos and arrays).
    n_frames : int
    arrays : sequence of arrays or None
        In-memory frames (``kind == ARRAYS``).
    """

    name: str
    kind: SourceKind
    path: Path | None
    files: tuple[Path, ...]
    n_frames: int
    arrays: Sequence[np.ndarray] | None = None

    def iter_frames(
        self, start: int = 0, stop: int | None = None
    ) -> Iterator[tuple[int, np.ndarray | None, SkippedFrame | None]]:
        """Yield ``(frame, image or None, SkippedFrame or None)`` for frames [start, stop)."""
        stop = self.n_frames if stop is None else min(stop, self.n_frames)
        if self.kind is SourceKind.ARRAYS:
            for k in range(start, stop):
                yield k, np.asarray(self.arrays[k]), None
        elif self.kind is SourceKind.IMAGES:
            for k in range(start, stop):
                path = self.files[k]
                img, why = _read_image(path)
                if img is None:
                    yield k, None, SkippedFrame(self.name, k, path, why)
                else:
                    yield k, img, None
        else:
            yield from self._iter_video(start, stop)

    def _iter_video(self, start: int, stop: int):
        import cv2

        cap = cv2.VideoCapture(str(self.path))
        try:
            if not cap.isOpened():
                raise InputFileError(f"camera {self.name}: cannot open video {self.path}")
            if start > 0:
                cap.set(cv2.CAP_PROP_POS_FRAMES, start)
            for k in range(start, stop):
                ok, img = cap.read()
                if not ok or img is None:
                    yield k, None, SkippedFrame(self.name, k, self.path, "video frame unreadable")
                    # A broken stream does not recover: record the rest too.
                    for m in range(k + 1, stop):
                        yield m, None, SkippedFrame(self.name, m, self.path, "video ended early")
                    return
                yield k, img, None
        finally:
            cap.release()


@dataclass(frozen=True)
class Capture:
    """All cameras' streams, in rig order, and the common frame range.

    Attributes
    ----------
    streams : tuple of CameraStream
    n_frames : int
        Frames available in every camera (the common range).
    frame_counts : Mapping[str, int]
        Frames each camera holds.
    root : Path or None
    """

    streams: tuple[CameraStream, ...]
    n_frames: int
    frame_counts: Mapping[str, int]
    root: Path | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.streams)

    @classmethod
    def from_arrays(
        cls, frames: Mapping[str, Sequence[np.ndarray]], *, strict: bool = False
    ) -> Capture:
        """An in-memory capture: camera name -> sequence of images (for tests, benchmarks)."""
        streams = tuple(
            CameraStream(name, SourceKind.ARRAYS, None, (), len(seq), seq)
            for name, seq in frames.items()
        )
        return cls._common(streams, None, strict)

    @classmethod
    def _common(cls, streams, root, strict: bool) -> Capture:
        counts = {s.name: s.n_frames for s in streams}
        n = min(counts.values()) if counts else 0
        if len(set(counts.values())) > 1:
            detail = ", ".join(f"{k}: {v}" for k, v in counts.items())
            if strict:
                raise JcorError(
                    f"cameras hold different numbers of frames ({detail}); without --strict "
                    f"the common range of {n} frames would be used"
                )
            log.warning(
                "cameras hold different numbers of frames (%s); using the first %d", detail, n
            )
        return cls(tuple(streams), n, counts, root)


def _video_frame_count(path: Path, name: str) -> int:
    import cv2

    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise InputFileError(
                f"camera {name}: cannot open video {path} (unsupported codec or not a video); "
                "convert it, or export the frames as images into a folder named after the camera"
            )
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        if n <= 0:  # some containers do not say: count by reading
            n = 0
            while cap.grab():
                n += 1
        return n
    finally:
        cap.release()


def open_capture(
    root: str | os.PathLike, camera_names: Sequence[str], *, strict: bool = False
) -> Capture:
    """Find each camera's frames under ``root``.

    Parameters
    ----------
    root : path
        The capture folder.
    camera_names : sequence of str
        The rig's camera names, in rig order.
    strict : bool
        Make a frame-count mismatch an error instead of a warning.

    Raises
    ------
    InputFileError
        When a camera name is not one plain file name (see :func:`jcor.names.check_path_name`:
        a name like ``x/../../elsewhere`` would read frames outside the capture), the folder is
        missing, a camera has neither a folder nor a video, a folder holds
        no images, or a video cannot be opened. The message names the camera and the path.
    """
    base = Path(root)
    for name in camera_names:  # each names a folder or video inside the capture, never outside
        check_path_name(name, "camera name", f"capture {base}")
    if not base.is_dir():
        raise InputFileError(f"capture folder {base} does not exist or is not a folder")
    entries = {p.name: p for p in base.iterdir()}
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
    streams = []
    for name in camera_names:
        folder = base / name
        if folder.is_dir():
            files = sorted(
                (p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES),
                key=lambda p: _natural_key(p.name),
            )
            if not files:
                raise InputFileError(
                    f"camera {name}: folder {folder} holds no images (PNG, TIFF, JPEG or BMP)"
                )
            streams.append(CameraStream(name, SourceKind.IMAGES, folder, tuple(files), len(files)))
        else:
            path = videos[name]
            n = _video_frame_count(path, name)
            if n == 0:
                raise InputFileError(f"camera {name}: video {path} holds no frames")
            streams.append(CameraStream(name, SourceKind.VIDEO, path, (), n))
    return Capture._common(tuple(streams), base, strict)


def check_image_size(image: np.ndarray, expected_wh: tuple[int, int], camera: str, where) -> None:
    """Raise :class:`InputFileError` when ``image`` is not ``expected_wh`` = (width, height)."""
    h, w = image.shape[:2]
    if (w, h) != tuple(expected_wh):
        raise InputFileError(
            f"camera {camera}: image {where} is {w}×{h} px but the rig file says "
            f"{expected_wh[0]}×{expected_wh[1]}; check that the rig belongs to this capture"
        )


def capture_rate_hz(cap: Capture) -> float | None:
    """The frame rate of the first video of a capture (from its container), or None."""
    for s in cap.streams:
        if s.kind is SourceKind.VIDEO:
            import cv2

            v = cv2.VideoCapture(str(s.path))
            try:
                fps = float(v.get(cv2.CAP_PROP_FPS))
            finally:
                v.release()
            if fps > 0:
                return fps
    return None
