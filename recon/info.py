"""What a trajectory file, a rig file or a capture folder holds: ``jcor info``.

:func:`describe` picks the kind from the path (a folder is a capture; the suffix of a file says
whether it is a trajectory or a rig) and returns one of :class:`TrajectoryInfo`,
:class:`RigInfo` or :class:`CaptureInfo`. Each has ``format()``, the text ``jcor info``
prints, and ``to_dict()``, what ``jcor info --json`` prints. Nothing is written, and the
input is only read.

Gaps: a gap is a run of frames where a marker has no position. ``valid_fraction`` is the share
of frames where it has one; ``longest_gap_frames`` the longest run without (the whole trial for
a marker never seen). Residuals are reported over the samples that hold a positive one: by the
C3D convention a residual of 0 marks a sample with none recorded (interpolated, or a file that
stores none).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from jcor.errors import InputFileError
from recon.formats import read_with_units

log = logging.getLogger(__name__)

__all__ = [
    "CameraInfo",
    "CaptureInfo",
    "MarkerInfo",
    "RigInfo",
    "StreamInfo",
    "TrajectoryInfo",
    "describe",
    "describe_capture",
    "describe_rig",
    "describe_trajectory",
    "longest_run",
    "read_with_units",
]


def longest_run(mask) -> int:
    """Length of the longest run of True in a 1-D bool array (0 when there is none)."""
    m = np.asarray(mask, dtype=bool).reshape(-1)
    if not m.any():
        return 0
    edges = np.diff(np.concatenate([[0], m.view(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return int((stops - starts).max())


def _fmt(v: float | None, spec: str = ".3f") -> str:
    return "-" if v is None or not np.isfinite(v) else format(v, spec)


# ---------------------------------------------------------------------------------------
# trajectories


@dataclass(frozen=True)
class MarkerInfo:
    """One marker of a trajectory.

    Attributes
    ----------
    name : str
    valid_fraction : float
        Share of the frames with a position, 0–1.
    gaps : int
        Runs of frames without a position.
    longest_gap_frames : int
    residual_min_mm, residual_max_mm : float or None
        Over the samples with a positive residual (None when there is none), mm (the readers
        scale residuals with the positions).
    """

    name: str
    valid_fraction: float
    gaps: int
    longest_gap_frames: int
    residual_min_mm: float | None
    residual_max_mm: float | None


@dataclass(frozen=True)
class TrajectoryInfo:
    """What a trajectory file holds.

    Attributes
    ----------
    path : Path
    file_format : str
        The suffix that picked the reader (``.c3d``, ``.trc``, ...).
    units : str
        The length unit the file declares (positions are reported as read, in mm).
    n_frames, first_frame : int
    rate_hz, duration_s : float
        ``duration_s`` = frames / rate.
    markers : tuple of MarkerInfo
    residual_min_mm, residual_max_mm : float or None
        Over every marker (see :class:`MarkerInfo`).
    """

    path: Path
    file_format: str
    units: str
    n_frames: int
    first_frame: int
    rate_hz: float
    duration_s: float
    markers: tuple[MarkerInfo, ...]
    residual_min_mm: float | None
    residual_max_mm: float | None
    kind: str = field(default="trajectory", init=False)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["path"] = str(self.path)
        return d

    def format(self) -> str:
        """The text ``jcor info`` prints."""
        last = self.first_frame + self.n_frames - 1
        kind = self.file_format[1:].upper()
        lines = [
            f"{self.path}: trajectory ({kind}), {len(self.markers)} markers, "
            f"{self.n_frames} frames ({self.first_frame}–{last}) at {self.rate_hz:g} Hz, "
            f"{self.duration_s:.3f} s; positions in {self.units}"
            + ("" if self.units == "mm" else " (shown in mm)"),
        ]
        if self.residual_min_mm is not None:
            lines.append(
                f"residuals {self.residual_min_mm:.4g}–{self.residual_max_mm:.4g} mm "
                "(samples with a positive residual)"
            )
        else:
            lines.append("no residuals recorded")
        if self.markers:
            width = max(8, *(len(m.name) for m in self.markers))
            lines.append(
                f"{'marker':<{width}} {'valid':>7} {'gaps':>5} {'longest gap':>11} "
                f"{'res min mm':>10} {'res max mm':>10}"
            )
            for m in self.markers:
                lines.append(
                    f"{m.name:<{width}} {100 * m.valid_fraction:6.1f}% {m.gaps:5d} "
                    f"{m.longest_gap_frames:11d} {_fmt(m.residual_min_mm):>10} "
                    f"{_fmt(m.residual_max_mm):>10}"
                )
        return "\n".join(lines)


def describe_trajectory(path: str | os.PathLike, *, keep_prefix: bool = False) -> TrajectoryInfo:
    """What the trajectory file ``path`` holds (any format of :mod:`recon.formats`).

    Raises
    ------
    InputFileError
        When the file cannot be read as a trajectory (the reader's message).
    """
    path = Path(path)
    traj, units = read_with_units(path, keep_prefix=keep_prefix)
    valid = traj.valid
    res = None if traj.residuals is None else np.where(traj.residuals > 0, traj.residuals, np.nan)
    rows = []
    for m, name in enumerate(traj.markers):
        gap = ~valid[:, m]
        starts = int(np.count_nonzero(np.diff(np.concatenate([[0], gap.view(np.int8)])) == 1))
        r = None if res is None else res[:, m][np.isfinite(res[:, m])]
        rows.append(
            MarkerInfo(
                name=name,
                valid_fraction=float(valid[:, m].mean()),
                gaps=starts,
                longest_gap_frames=longest_run(gap),
                residual_min_mm=None if r is None or not r.size else float(r.min()),
                residual_max_mm=None if r is None or not r.size else float(r.max()),
            )
        )
    finite = None if res is None else res[np.isfinite(res)]
    has = finite is not None and finite.size > 0
    return TrajectoryInfo(
        path=path,
        file_format=path.suffix.lower(),
        units=units,
        n_frames=traj.n_frames,
        first_frame=traj.first_frame,
        rate_hz=traj.rate_hz,
        duration_s=traj.n_frames / traj.rate_hz,
        markers=tuple(rows),
        residual_min_mm=float(finite.min()) if has else None,
        residual_max_mm=float(finite.max()) if has else None,
    )


# ---------------------------------------------------------------------------------------
# rigs


@dataclass(frozen=True)
class CameraInfo:
    """One camera of a rig.

    Attributes
    ----------
    name : str
    size : (int, int)
        Image width, height, px.
    focal_px : (float, float)
        fx, fy.
    principal_point_px : (float, float)
    distortion_model : str
    distortion : tuple of float
        The model's coefficients, in OpenCV's order.
    center_mm : (float, float, float)
        Optical centre in the world frame.
    rms_px : float or None
        The calibration's reprojection RMS of this camera, from the rig metadata.
    views : int or None
        Views (frames) the calibration used for this camera.
    time_offset_s, time_offset_sd_s : float or None
        When the camera exposes relative to the first camera, and its uncertainty, s (None:
        not measured).
    """

    name: str
    size: tuple[int, int]
    focal_px: tuple[float, float]
    principal_point_px: tuple[float, float]
    distortion_model: str
    distortion: tuple[float, ...]
    center_mm: tuple[float, float, float]
    rms_px: float | None
    views: int | None
    time_offset_s: float | None = None
    time_offset_sd_s: float | None = None


@dataclass(frozen=True)
class RigInfo:
    """What a rig file holds: its cameras and its metadata.

    Attributes
    ----------
    path : Path
    cameras : tuple of CameraInfo
    units : str
    world_frame, up_axis, method : str
        How the world frame was fixed, which world axis is up, what made the rig.
    rms_px : float or None
        The calibration's overall reprojection RMS.
    wand_length_error_mean_mm, wand_length_error_sd_mm : float or None
    frame_rate_hz : float or None
        The rate the cameras' time offsets refer to.
    extra : mapping
        Other metadata keys of the file.
    """

    path: Path
    cameras: tuple[CameraInfo, ...]
    units: str
    world_frame: str
    up_axis: str
    method: str
    rms_px: float | None
    wand_length_error_mean_mm: float | None
    wand_length_error_sd_mm: float | None
    extra: Mapping[str, object]
    frame_rate_hz: float | None = None
    kind: str = field(default="rig", init=False)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["path"] = str(self.path)
        # TOML values that JSON lacks (dates and times) as their ISO text
        d["extra"] = {
            k: v.isoformat() if hasattr(v, "isoformat") else v for k, v in self.extra.items()
        }
        return d

    def format(self) -> str:
        """The text ``jcor info`` prints."""
        up = "" if self.up_axis == "none" else f", {self.up_axis} up"
        lines = [
            f"{self.path}: rig, {len(self.cameras)} camera{'s' if len(self.cameras) != 1 else ''}"
            f" ({', '.join(c.name for c in self.cameras)}); units {self.units}; world frame "
            f"{self.world_frame}{up}; made by {self.method or '(not recorded)'}",
            "calibration RMS "
            + (f"{self.rms_px:.3f} px" if self.rms_px is not None else "not recorded"),
        ]
        if self.wand_length_error_mean_mm is not None:
            sd = self.wand_length_error_sd_mm
            lines[-1] += f"; wand length error {self.wand_length_error_mean_mm:+.3f} mm" + (
                f" ± {sd:.3f} mm (sd)" if sd is not None else ""
            )
        if self.extra:
            lines.append(
                "other metadata: " + "; ".join(f"{k} = {v}" for k, v in self.extra.items())
            )
        timed = [c for c in self.cameras if c.time_offset_s is not None]
        if timed and self.frame_rate_hz:
            rate = self.frame_rate_hz
            lines.append(
                f"time offsets at {rate:g} Hz (frames, relative to {self.cameras[0].name}): "
                + ", ".join(
                    f"{c.name} {c.time_offset_s * rate:+.3f}"
                    + ("" if c.time_offset_sd_s is None else f" ± {c.time_offset_sd_s * rate:.3f}")
                    for c in timed
                )
            )
        width = max(6, *(len(c.name) for c in self.cameras))
        lines.append(
            f"{'camera':<{width}} {'size':>10} {'fx':>9} {'fy':>9} {'model':>9} "
            f"{'RMS px':>7} {'views':>5}  centre mm"
        )
        for c in self.cameras:
            size = f"{c.size[0]}×{c.size[1]}"
            views = "-" if c.views is None else str(c.views)
            centre = ", ".join(f"{v:.1f}" for v in c.center_mm)
            lines.append(
                f"{c.name:<{width}} {size:>10} {c.focal_px[0]:9.2f} {c.focal_px[1]:9.2f} "
                f"{c.distortion_model:>9} {_fmt(c.rms_px):>7} {views:>5}  ({centre})"
            )
        return "\n".join(lines)


def describe_rig(path: str | os.PathLike) -> RigInfo:
    """What the rig file ``path`` holds (any format :func:`calib.rigfile.read_rig` reads).

    Raises
    ------
    InputFileError
        When the file cannot be read as a rig (the reader's message).
    """
    from calib.rigfile import read_rig

    path = Path(path)
    rig = read_rig(path)
    meta = rig.metadata
    cams = []
    for c in rig.cameras:
        K = c.K
        cams.append(
            CameraInfo(
                name=c.name,
                size=(int(c.size[0]), int(c.size[1])),
                focal_px=(float(K[0, 0]), float(K[1, 1])),
                principal_point_px=(float(K[0, 2]), float(K[1, 2])),
                distortion_model=str(c.model),
                distortion=tuple(float(v) for v in c.dist),
                center_mm=tuple(float(v) for v in c.center_world),
                rms_px=meta.camera_rms_px.get(c.name),
                views=meta.camera_views.get(c.name),
                time_offset_s=meta.time_offset_s.get(c.name),
                time_offset_sd_s=meta.time_offset_sd_s.get(c.name),
            )
        )
    return RigInfo(
        path=path,
        cameras=tuple(cams),
        units=meta.units,
        world_frame=str(meta.world_frame),
        up_axis=str(meta.up_axis),
        method=meta.method,
        rms_px=meta.rms_px,
        wand_length_error_mean_mm=meta.wand_length_error_mean_mm,
        wand_length_error_sd_mm=meta.wand_length_error_sd_mm,
        extra=dict(meta.extra),
        frame_rate_hz=meta.frame_rate_hz,
    )


# ---------------------------------------------------------------------------------------
# captures


@dataclass(frozen=True)
class StreamInfo:
    """One camera of a capture.

    Attributes
    ----------
    name : str
        The camera's folder or video stem (as the rig must name it).
    source : str
        ``"images"`` or ``"video"``.
    path : Path
    n_frames : int
    size : (int, int) or None
        Width, height of the first frame, px (None when it cannot be read).
    rate_hz : float or None
        The video's frame rate (None for images, which carry none).
    frame_interval_s : float or None
        The median time between consecutive frames of the camera, from its frame times, s
        (None without times).
    times_source : Path or None
        The file the camera's times come from (the video for its container's times).
    clock : str or None
        ``"common"`` or ``"own"`` (see :class:`recon.timestamps.Clock`); None without times.
    """

    name: str
    source: str
    path: Path
    n_frames: int
    size: tuple[int, int] | None
    rate_hz: float | None
    frame_interval_s: float | None = None
    times_source: Path | None = None
    clock: str | None = None


@dataclass(frozen=True)
class CaptureInfo:
    """What a capture folder holds.

    Attributes
    ----------
    path : Path
    cameras : tuple of StreamInfo
    n_frames : int
        Frames of the capture's timeline: the frame numbers common to every camera's range
        (what a reconstruction uses); a camera may lack some of them (its gaps).
    first_number : int
        The number of the timeline's first frame.
    times : str or None
        Where the frame times come from: ``"timestamps table"``, ``"camera file"``,
        ``"video container"`` (several joined by ``" and "``); None without times.
    clock : str or None
        ``"common"`` (one clock shared by the cameras) or ``"own"`` (some camera's times on its
        own clock); None without times.
    time_spread_median_ms, time_spread_max_ms : float or None
        Over the frames of the timeline, the latest minus the earliest camera's time of one
        frame (cameras on the common clock, frames two or more of them have), ms.
    time_spread_max_number : int or None
        The frame number where that spread is largest.
    """

    path: Path
    cameras: tuple[StreamInfo, ...]
    n_frames: int
    first_number: int = 0
    times: str | None = None
    clock: str | None = None
    time_spread_median_ms: float | None = None
    time_spread_max_ms: float | None = None
    time_spread_max_number: int | None = None
    kind: str = field(default="capture", init=False)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["path"] = str(self.path)
        for c in d["cameras"]:
            c["path"] = str(c["path"])
            c["times_source"] = None if c["times_source"] is None else str(c["times_source"])
        return d

    def _times_line(self) -> str:
        """Where the frame times come from and which clock they are on."""
        files = list(dict.fromkeys(str(c.times_source) for c in self.cameras))
        if self.times == "video container":
            where = "the videos' container times"
        elif len(files) == 1:
            where = f"{self.times} {files[0]}"
        else:
            where = f"{self.times} ({_shown_names([Path(f).name for f in files])})"
        own = [c.name for c in self.cameras if c.clock == "own"]
        if not own:
            clock = "one clock shared by the cameras"
        elif len(own) == len(self.cameras):
            clock = (
                "each camera on its own clock (they give the spacing of its frames, not the "
                "offsets between cameras)"
            )
        else:
            clock = (
                f"{', '.join(own)} on their own clock (the spacing of their frames, not their "
                "offsets), the others on one shared clock"
            )
        return f"frame times: {where}; {clock}"

    def format(self) -> str:
        """The text ``jcor info`` prints."""
        kinds = sorted({c.source for c in self.cameras})
        whole = all(c.n_frames == self.n_frames for c in self.cameras)
        last = self.first_number + self.n_frames - 1
        held = (
            "in every camera"
            if whole
            else "common to the cameras' ranges (the cameras hold different numbers of frames)"
        )
        lines = [
            f"{self.path}: capture, {len(self.cameras)} camera"
            f"{'s' if len(self.cameras) != 1 else ''} ({' and '.join(kinds)}), "
            f"{self.n_frames} frames (numbers {self.first_number}-{last}) {held}"
        ]
        if self.times is not None:
            lines.append(self._times_line())
        width = max(6, *(len(c.name) for c in self.cameras))
        head = f"{'camera':<{width}} {'source':>6} {'frames':>7} {'size':>10} {'rate Hz':>8}"
        if self.times is not None:
            head += f" {'interval ms':>11}"
        lines.append(head)
        for c in self.cameras:
            size = "-" if c.size is None else f"{c.size[0]}×{c.size[1]}"
            row = (
                f"{c.name:<{width}} {c.source:>6} {c.n_frames:7d} {size:>10} "
                f"{_fmt(c.rate_hz, '.3f'):>8}"
            )
            if self.times is not None:
                ms = None if c.frame_interval_s is None else 1000 * c.frame_interval_s
                row += f" {_fmt(ms, '.2f'):>11}"
            lines.append(row)
        if self.time_spread_median_ms is not None:
            lines.append(
                f"spread of one frame's times across cameras: median "
                f"{self.time_spread_median_ms:.1f} ms, max {self.time_spread_max_ms:.1f} ms "
                f"(frame {self.time_spread_max_number})"
            )
        if not any(c.rate_hz for c in self.cameras):
            lines.append("image frames carry no rate: give it to jcor reconstruct with --rate")
        if len(self.cameras) < 2:
            lines.append("one camera only: 3D positions need two or more")
        return "\n".join(lines)


def _shown_names(names: list[str], most: int = 4) -> str:
    more = f", … ({len(names)} files)" if len(names) > most else ""
    return ", ".join(names[:most]) + more


def _not_a_capture(base: Path, entries: list[Path]) -> InputFileError:
    """The refusal for a folder without camera folders or videos, saying what it holds."""
    from recon.frames import IMAGE_SUFFIXES

    images = [p for p in entries if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES]
    if images:
        groups: dict[str, int] = {}
        for p in images:
            stem = p.stem.rstrip("0123456789_-. ") or p.stem
            groups[stem] = groups.get(stem, 0) + 1
        shown = ", ".join(f"{k}*: {n}" for k, n in sorted(groups.items())[:6])
        more = "" if len(groups) <= 6 else f", … ({len(groups)} name groups)"
        what = f"it holds {len(images)} images directly ({shown}{more})"
        fix = "move each camera's images into a folder named after the camera, as in the rig file"
    else:
        what = "it holds no camera folder of images and no video" + (
            "" if entries else " (it is empty)"
        )
        fix = "give the folder that holds one image folder or one video per camera"
    return InputFileError(
        f"{base}: not a capture folder: {what}; a capture holds one folder of images or one "
        f"video (<camera>.mp4, ...) per camera; {fix}"
    )


def describe_capture(
    path: str | os.PathLike, *, timestamps: str | os.PathLike | None = None
) -> CaptureInfo:
    """What the capture folder ``path`` holds: its cameras are its image folders and videos.

    ``timestamps`` names a timestamps table for all cameras (see
    :func:`recon.frames.open_capture`, which also finds the capture's own times files).

    Raises
    ------
    InputFileError
        When the folder holds neither (the message says what it does hold), a camera folder
        holds no images, a video cannot be opened, or the frame times cannot be used.
    """
    from recon.frames import (
        IMAGE_SUFFIXES,
        VIDEO_SUFFIXES,
        SourceKind,
        open_capture,
        video_properties,
    )

    base = Path(path)
    if not base.is_dir():
        raise InputFileError(f"capture folder {base} does not exist or is not a folder")
    entries = sorted(base.iterdir(), key=lambda p: p.name)
    names = []
    for p in entries:
        if p.is_dir() and any(
            q.is_file() and q.suffix.lower() in IMAGE_SUFFIXES for q in p.iterdir()
        ):
            names.append(p.name)
        elif p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES and p.stem not in names:
            names.append(p.stem)
    if not names:
        raise _not_a_capture(base, entries)
    from recon.timestamps import median_interval_s

    cap = open_capture(base, names, timestamps=timestamps)
    numbers = cap.frame_numbers
    streams = []
    for s in cap.streams:
        held = cap.frame_counts[s.name]  # the frames the camera holds, in the common range or not
        dt = None if s.times is None else median_interval_s(numbers, s.times)
        timed = {"frame_interval_s": dt if dt is None or np.isfinite(dt) else None}
        timed["times_source"] = s.times_source
        timed["clock"] = None if s.clock is None else str(s.clock)
        if s.kind is SourceKind.VIDEO:
            size, rate = video_properties(s.path)
            streams.append(StreamInfo(s.name, "video", s.path, held, size, rate, **timed))
        else:
            size = None
            for k in range(cap.n_frames):  # the first image there is (frame 0 may be a gap)
                _k, img, _skip = next(s.iter_frames(k, k + 1))
                if img is not None:
                    size = (int(img.shape[1]), int(img.shape[0]))
                    break
                if _skip is not None and not _skip.is_gap:
                    break
            streams.append(StreamInfo(s.name, "images", s.path, held, size, None, **timed))
    spread = cap.time_spread_s
    ok = np.isfinite(spread)
    kinds = [] if cap.times is None else list(dict.fromkeys(str(s.times_kind) for s in cap.streams))
    return CaptureInfo(
        path=base,
        cameras=tuple(streams),
        n_frames=cap.n_frames,
        first_number=cap.first_number,
        times=" and ".join(kinds) if kinds else None,
        clock=None if cap.clock is None else str(cap.clock),
        time_spread_median_ms=float(1000 * np.median(spread[ok])) if ok.any() else None,
        time_spread_max_ms=float(1000 * spread[ok].max()) if ok.any() else None,
        time_spread_max_number=int(numbers[ok][np.argmax(spread[ok])]) if ok.any() else None,
    )


# ---------------------------------------------------------------------------------------
# any path


def describe(
    path: str | os.PathLike,
    *,
    keep_prefix: bool = False,
    timestamps: str | os.PathLike | None = None,
) -> TrajectoryInfo | RigInfo | CaptureInfo:
    """What ``path`` holds: a folder is a capture, a file a trajectory or a rig by its suffix.

    ``timestamps`` (a timestamps table) applies to a capture folder only.

    Raises
    ------
    InputFileError
        A path that does not exist, a suffix that is neither a trajectory's nor a rig's, a
        file or folder that cannot be read as what its suffix says, or ``timestamps`` given
        for a file.
    """
    from calib.rigfile import FILESTORAGE_SUFFIXES, TOML_SUFFIXES
    from recon.formats import SUFFIXES
    from recon.frames import IMAGE_SUFFIXES, VIDEO_SUFFIXES

    p = Path(path)
    if p.is_dir():
        return describe_capture(p, timestamps=timestamps)
    if not p.exists():
        raise InputFileError(f"{p}: no such file or folder; check the path")
    if timestamps is not None:
        raise InputFileError(
            f"{p}: --timestamps gives the frame times of a capture folder; {p} is a file"
        )
    suffix = p.suffix.lower()
    if suffix in SUFFIXES:
        return describe_trajectory(p, keep_prefix=keep_prefix)
    if suffix in TOML_SUFFIXES + FILESTORAGE_SUFFIXES:
        return describe_rig(p)
    if suffix in VIDEO_SUFFIXES + IMAGE_SUFFIXES:
        what = "a video" if suffix in VIDEO_SUFFIXES else "an image"
        raise InputFileError(
            f"{p}: {what} is one camera's footage; jcor info describes the capture folder "
            f"that holds one video or image folder per camera: jcor info {p.parent}"
        )
    raise InputFileError(
        f"{p}: unknown suffix {p.suffix or '(none)'!r}; jcor info reads trajectories "
        f"({', '.join(SUFFIXES)}), rig files ({', '.join(TOML_SUFFIXES + FILESTORAGE_SUFFIXES)})"
        " and capture folders"
    )
