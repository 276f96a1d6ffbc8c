"""The reconstruction pipeline: capture + rig + marker set → labelled, gap-filled 3D tracks.

Stages: frames (:mod:`recon.frames`) → 2D blobs (:mod:`recon.detect`, in parallel across
cameras and chunks of frames) → undistorted centroids (``Camera.undistort``) → multi-view
matching and triangulation (:mod:`recon.match`) → tracks (:mod:`recon.track`) → labels
(:mod:`recon.label`) → rigid-body fill of hand markers (:mod:`recon.rigidfill`) and cubic-spline
fill of short gaps (:mod:`recon.gapfill`) → :class:`ReconResult` with a :class:`ReconSummary`.

Public entry point: :func:`reconstruct`; :func:`write_result` writes C3D/TRC/CSV atomically
plus a JSON summary.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from jcor.errors import JcorError
from recon.detect import DetectOptions
from recon.frames import Capture, SkippedFrame, SourceKind, check_image_size, open_capture
from recon.label import Labelling, LabelOptions, label_tracks
from recon.markerset import MarkerSet, default_markerset, read_markerset
from recon.match import FramePoints, MatchOptions, match_frames
from recon.track import TrackOptions, Tracks, link_tracks
from recon.trajectory import Trajectory

log = logging.getLogger(__name__)

_MATCH_CHUNK = 64  # frame sets matched and triangulated in one vectorised call

__all__ = [
    "MarkerSummary",
    "ReconOptions",
    "ReconResult",
    "ReconSummary",
    "detect_capture",
    "reconstruct",
    "write_result",
]


@dataclass(frozen=True, kw_only=True)
class ReconOptions:
    """Options of :func:`reconstruct`.

    Attributes
    ----------
    detect, match, label : stage options
    track : TrackOptions or None
        None: the gate is 40 % of the smallest marker spacing of the marker set (≥ 3 mm).
    max_gap_frames : int
        Longest gap the cubic spline fills.
    rigid_fill : bool
        Fill hand markers from the other hand markers first.
    rate_hz : float or None
        Frame rate; None takes a video's rate, or 120 Hz for image folders.
    strict : bool
        Cameras with different frame counts are an error (otherwise the common range is used).
    workers : int
        Parallel detection workers; ≤ 1 runs everything in this thread.
    parallel : {"threads", "processes"}
        Threads (default: image decoding and OpenCV release the GIL; safe from any script) or
        processes (a ``forkserver`` pool, for file captures; the calling script needs an
        ``if __name__ == "__main__":`` guard). In-memory frames always use threads.
    chunk_frames : int
        Frames per detection task.
    progress : bool
        Show progress bars (tqdm) on the frame loops.
    allow_missing_markers : bool
        Markers of the set that are never found are an error unless this is True.
    initial_labels : Mapping[str, (3,) float] or None
        A user-labelled frame (marker -> position mm) at ``initial_frame``; overrides the
        automatic first-frame fit.
    initial_frame : int
    """

    detect: DetectOptions = field(default_factory=DetectOptions)
    match: MatchOptions = field(default_factory=MatchOptions)
    track: TrackOptions | None = None
    label: LabelOptions = field(default_factory=LabelOptions)
    max_gap_frames: int = 10
    rigid_fill: bool = True
    rate_hz: float | None = None
    strict: bool = False
    workers: int = 2
    parallel: str = "threads"
    chunk_frames: int = 64
    progress: bool = True
    allow_missing_markers: bool = False
    initial_labels: Mapping[str, Sequence[float]] | None = None
    initial_frame: int = 0

    def __post_init__(self) -> None:
        if self.max_gap_frames < 0:
            raise ValueError(f"max_gap_frames: must be ≥ 0, got {self.max_gap_frames}")
        if self.rate_hz is not None and not self.rate_hz > 0:
            raise ValueError(f"rate_hz: must be > 0, got {self.rate_hz}")
        if self.parallel not in ("threads", "processes"):
            raise ValueError(f"parallel: 'threads' or 'processes', got {self.parallel!r}")
        if self.chunk_frames < 1:
            raise ValueError(f"chunk_frames: must be ≥ 1, got {self.chunk_frames}")


@dataclass(frozen=True)
class MarkerSummary:
    """Per-marker figures of a reconstruction (fractions of all frames)."""

    name: str
    measured: float
    filled_rigid: int
    filled_spline: int
    missing: int
    residual_mean_px: float
    residual_max_px: float
    views_mean: float


@dataclass(frozen=True)
class ReconSummary:
    """What happened to every frame, camera and marker."""

    n_frames: int
    cameras: tuple[str, ...]
    frame_counts: Mapping[str, int]
    blobs_per_camera: Mapping[str, int]
    points_per_frame_mean: float
    markers: tuple[MarkerSummary, ...]
    unlabelled_points: int
    never_found: tuple[str, ...]
    key_frame: int
    skipped: tuple[SkippedFrame, ...]
    partial_points: int = 0  # samples left out as partly hidden markers (see recon.label)
    refuted_points: int = 0  # finger samples whose distances broke the learned finger geometry

    def to_dict(self) -> dict:
        d = asdict(self)
        d["skipped"] = [
            {
                "camera": s.camera,
                "frame": s.frame,
                "path": str(s.path) if s.path else None,
                "reason": s.reason,
            }
            for s in self.skipped
        ]
        return d

    def format(self) -> str:
        """A plain-text table for the terminal."""
        lines = [
            f"{self.n_frames} frames, cameras {', '.join(self.cameras)}; "
            f"{self.points_per_frame_mean:.1f} 3D points per frame; "
            f"{self.unlabelled_points} unlabelled points; {self.partial_points} partly hidden "
            f"and {self.refuted_points} implausible samples left as gaps; "
            f"{len(self.skipped)} skipped images",
            f"{'marker':<8} {'measured':>8} {'rigid':>6} {'spline':>6} {'missing':>7} "
            f"{'res mean':>8} {'res max':>8} {'views':>5}",
        ]
        for m in self.markers:
            lines.append(
                f"{m.name:<8} {100 * m.measured:7.1f}% {m.filled_rigid:6d} {m.filled_spline:6d} "
                f"{m.missing:7d} {m.residual_mean_px:8.3f} {m.residual_max_px:8.3f} "
                f"{m.views_mean:5.2f}"
            )
        if self.never_found:
            lines.append(f"never found: {', '.join(self.never_found)}")
        for s in self.skipped[:20]:
            lines.append(f"skipped: {s}")
        if len(self.skipped) > 20:
            lines.append(f"... and {len(self.skipped) - 20} more skipped images")
        return "\n".join(lines)


@dataclass(frozen=True)
class ReconResult:
    """Attributes
    ----------
    trajectory : Trajectory
        Labelled and gap-filled, mm; ``filled`` marks filled samples, ``residuals`` holds
        the RMS reprojection error (px) of measured samples.
    measured : Trajectory
        The same before gap filling.
    n_views : (T, M) int
        Cameras that contributed to each measured sample (0 in gaps and filled samples).
    summary : ReconSummary
    frame_points : tuple of FramePoints
        Every frame's triangulated points (labelled or not).
    tracks : Tracks
    labelling : Labelling
    """

    trajectory: Trajectory
    measured: Trajectory
    n_views: np.ndarray
    summary: ReconSummary
    frame_points: tuple[FramePoints, ...]
    tracks: Tracks
    labelling: Labelling


# ---------------------------------------------------------------- detection (parallel)


def _worker_init() -> None:
    import cv2

    cv2.setNumThreads(1)  # one process per core already


def _detect_task(stream, start, stop, size_wh, options: DetectOptions):
    """Detect blobs in frames [start, stop) of one camera; runs in a worker."""
    from recon.detect import detect_blobs

    out = []
    for k, img, skip in stream.iter_frames(start, stop):
        if img is None:
            out.append((k, None, skip))
            continue
        check_image_size(
            img, size_wh, stream.name, stream.files[k] if stream.files else f"frame {k}"
        )
        b = detect_blobs(img, options)
        out.append((k, (b.centroids, b.radius_px, b.merged), None))
    return stream.name, out


def detect_capture(capture: Capture, rig, options: ReconOptions | None = None, *, on_frames=None):
    """2D blobs of every camera and frame.

    Tasks run chunk by chunk (all cameras of frames [0, 64), then the next 64, ...), and
    ``on_frames(blobs, start, stop)``, when given, is called in this thread as soon as every
    camera's frames [start, stop) are in (in frame order), so the caller can match and
    triangulate them while the workers detect the next chunks.

    Returns
    -------
    blobs : list (per camera) of lists (per frame) of (centroids (n, 2), radius (n,),
        merged (n,)) or None for a skipped frame
    skipped : list of SkippedFrame
    """
    from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

    from tqdm import tqdm

    opt = options or ReconOptions()
    names = capture.names
    T = capture.n_frames
    blobs: list[list] = [[None] * T for _ in names]
    skipped: list[SkippedFrame] = []
    tasks = []
    for c, s in enumerate(capture.streams):
        size = rig.camera(s.name).size
        step = T if s.kind is SourceKind.VIDEO else opt.chunk_frames
        for a in range(0, T, max(step, 1)):
            tasks.append((c, s, a, min(a + step, T), size))
    tasks.sort(key=lambda task: (task[2], task[0]))  # chunk-major: early frames complete first
    bar = tqdm(total=T, desc="detect", unit="frame", disable=not opt.progress, leave=False)
    have = np.zeros(T, np.int64)  # cameras whose blobs of each frame are in
    ready = 0  # frames [0, ready) have been handed to on_frames

    def consume(c, name, out):
        nonlocal ready
        for k, b, skip in out:
            blobs[c][k] = b
            have[k] += 1
            if skip is not None:
                skipped.append(skip)
                log.warning("skipped %s", skip)
        bar.update(len(out) / len(names))
        if on_frames is not None:
            stop = ready
            while stop < T and have[stop] == len(names):
                stop += 1
            if stop > ready:
                on_frames(blobs, ready, stop)
                ready = stop

    try:
        if opt.workers <= 1 or len(tasks) <= 1:
            for c, s, a, b, size in tasks:
                consume(c, *_detect_task(s, a, b, size, opt.detect))
        else:
            in_memory = any(s.kind is SourceKind.ARRAYS for s in capture.streams)
            if in_memory or opt.parallel == "threads":
                pool = ThreadPoolExecutor(max_workers=opt.workers)
            else:
                # Not "fork": a child forked after OpenCV started its thread pool can hang.
                # (forkserver re-imports the caller's script: it needs a __main__ guard.)
                import multiprocessing

                ctx = multiprocessing.get_context("forkserver")
                pool = ProcessPoolExecutor(
                    max_workers=opt.workers, mp_context=ctx, initializer=_worker_init
                )
            with pool:
                futs = [
                    (c, pool.submit(_detect_task, s, a, b, size, opt.detect))
                    for c, s, a, b, size in tasks
                ]
                for c, f in futs:
                    consume(c, *f.result())
    finally:
        bar.close()
    skipped.sort(key=lambda s: (s.frame, s.camera))
    return blobs, skipped


# ---------------------------------------------------------------- the pipeline


def _gate_from_markerset(ms: MarkerSet) -> float:
    P = ms.positions_mm
    d = np.linalg.norm(P[:, None] - P[None], axis=-1)
    d[np.eye(len(P), dtype=bool)] = np.inf
    return max(0.4 * float(d.min()), 3.0)


def _load_rig(rig):
    from calib.rig import Rig

    if isinstance(rig, Rig):
        return rig
    from calib.rigfile import read_rig

    return read_rig(rig)


def reconstruct(
    capture: str | os.PathLike | Capture,
    rig,
    markerset: MarkerSet | str | os.PathLike | None = None,
    options: ReconOptions | None = None,
) -> ReconResult:
    """Reconstruct labelled 3D marker trajectories from a multi-camera capture.

    Parameters
    ----------
    capture : path or Capture
        A capture folder (one image folder or video per camera, named as in the rig), or a
        :class:`recon.frames.Capture` (e.g. ``Capture.from_arrays`` for in-memory frames).
    rig : calib.rig.Rig or path
        The calibrated rig (or a rig file).
    markerset : MarkerSet, path or None
        None: the default 7-marker right-hand set.
    options : ReconOptions, optional

    Returns
    -------
    ReconResult

    Raises
    ------
    recon.frames / InputFileError
        Missing camera folder or video, empty folder, unreadable video, image size that does
        not match the rig.
    JcorError
        Frame-count mismatch with ``strict``; markers never found (unless allowed);
        a marker set that cannot be fitted at all.
    """
    from tqdm import tqdm

    from calib.triangulate import ViewGeometry
    from recon.gapfill import fill_gaps_spline
    from recon.rigidfill import fill_gaps_rigid

    opt = options or ReconOptions()
    rig = _load_rig(rig)
    if markerset is None:
        ms = default_markerset()
    elif isinstance(markerset, MarkerSet):
        ms = markerset
    else:
        ms = read_markerset(markerset)
    if isinstance(capture, Capture):
        cap = capture
        unknown = [n for n in cap.names if n not in rig.names]
        if unknown:
            raise JcorError(
                f"capture cameras {', '.join(unknown)} are not in the rig "
                f"(rig cameras: {', '.join(rig.names)})"
            )
    else:
        cap = open_capture(capture, rig.names, strict=opt.strict)
    if cap.n_frames == 0:
        raise JcorError("the capture holds no frames")
    cams = [rig.camera(n) for n in cap.names]
    geo = ViewGeometry.from_cameras(cams)
    log.info("reconstructing %d frames from cameras %s", cap.n_frames, ", ".join(cap.names))
    T, C = cap.n_frames, len(cams)
    frames: list[FramePoints] = []
    n_blobs = dict.fromkeys(cap.names, 0)
    empty = (np.zeros((0, 2)), np.zeros(0), np.zeros(0, bool))
    bar = tqdm(
        total=T, desc="triangulate", unit="frame", disable=not opt.progress, leave=False, position=1
    )

    def match_chunk(blobs, start: int, stop: int) -> None:
        """Undistort and match frames [start, stop) (called while later frames are detected)."""
        for a in range(start, stop, _MATCH_CHUNK):
            ks = range(a, min(a + _MATCH_CHUNK, stop))
            per = [[empty if blobs[c][k] is None else blobs[c][k] for k in ks] for c in range(C)]
            xy = []
            for c, cam in enumerate(cams):
                lens = [len(p[0]) for p in per[c]]
                n_blobs[cam.name] += int(sum(lens))
                allc = [p[0] for p in per[c] if len(p[0])]
                und = cam.undistort(np.concatenate(allc)) if allc else np.zeros((0, 2))
                xy.append(np.split(und, np.cumsum(lens)[:-1]))
            frames.extend(
                match_frames(
                    geo,
                    [[xy[c][i] for c in range(C)] for i in range(len(ks))],
                    radius_px=[[per[c][i][1] for c in range(C)] for i in range(len(ks))],
                    merged=[[per[c][i][2] for c in range(C)] for i in range(len(ks))],
                    options=opt.match,
                )
            )
            bar.update(len(ks))

    with bar:
        _, skipped = detect_capture(cap, rig, opt, on_frames=match_chunk)
    if len(frames) != T:
        raise RuntimeError(f"matched {len(frames)} of {T} frames")  # a bug, not bad input
    track_opt = opt.track or TrackOptions(gate_mm=_gate_from_markerset(ms))
    tracks = link_tracks(frames, track_opt)
    lab = label_tracks(
        tracks,
        frames,
        ms,
        initial=opt.initial_labels,
        initial_frame=opt.initial_frame,
        options=opt.label,
    )
    if lab.never_found and not opt.allow_missing_markers:
        raise JcorError(
            f"marker set {ms.name}: markers never found in {T} frames: "
            f"{', '.join(lab.never_found)}; check the marker set, or allow missing markers"
        )
    rate = opt.rate_hz or _capture_rate(cap) or 120.0
    measured = Trajectory(
        markers=ms.markers,
        positions=lab.positions,
        rate_hz=rate,
        residuals=lab.residual_px,
        filled=np.zeros(lab.positions.shape[:2], bool),
        n_cameras=lab.n_views,
        source=cap.root,
    )
    traj = measured
    rigid_filled = np.zeros(measured.valid.shape, bool)
    if opt.rigid_fill:
        rf = fill_gaps_rigid(traj, ms)
        rigid_filled = rf.trajectory.filled & ~measured.filled
        traj = rf.trajectory
    sf = fill_gaps_spline(traj, max_gap_frames=opt.max_gap_frames)
    traj = sf.trajectory
    spline_filled = traj.filled & ~rigid_filled
    summary = _summary(
        cap, ms, measured, traj, lab, frames, n_blobs, skipped, rigid_filled, spline_filled
    )
    log.debug("reconstruction summary:\n%s", summary.format())
    return ReconResult(traj, measured, lab.n_views, summary, tuple(frames), tracks, lab)


def _capture_rate(cap: Capture) -> float | None:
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


def _summary(cap, ms, measured, traj, lab, frames, n_blobs, skipped, rigid, spline):
    T = cap.n_frames
    rows = []
    for m, name in enumerate(ms.markers):
        ok = measured.valid[:, m]
        res = measured.residuals[ok, m]
        rows.append(
            MarkerSummary(
                name=name,
                measured=float(ok.mean()),
                filled_rigid=int(rigid[:, m].sum()),
                filled_spline=int(spline[:, m].sum()),
                missing=int((~traj.valid[:, m]).sum()),
                residual_mean_px=float(res.mean()) if res.size else float("nan"),
                residual_max_px=float(res.max()) if res.size else float("nan"),
                views_mean=float(lab.n_views[ok, m].mean()) if ok.any() else 0.0,
            )
        )
    return ReconSummary(
        n_frames=T,
        cameras=cap.names,
        frame_counts=dict(cap.frame_counts),
        blobs_per_camera=n_blobs,
        points_per_frame_mean=float(np.mean([len(f) for f in frames])) if frames else 0.0,
        markers=tuple(rows),
        unlabelled_points=lab.unlabelled_points,
        never_found=lab.never_found,
        key_frame=lab.key_frame,
        skipped=tuple(skipped),
        partial_points=lab.partial_points,
        refuted_points=lab.refuted_points,
    )


def write_result(result: ReconResult, outputs: Sequence[str | os.PathLike]) -> list[Path]:
    """Write the trajectory to each output (format from the suffix: .c3d, .trc, .csv) and the
    summary as JSON beside the first (``<stem>.summary.json``), all atomically."""
    from jcor.fileio import write_json
    from recon.formats import write_trajectory

    written = []
    for p in outputs:
        written.append(Path(write_trajectory(p, result.trajectory)))
    if outputs:
        first = Path(outputs[0])
        js = first.with_name(first.stem + ".summary.json")
        written.append(write_json(js, result.summary.to_dict()))
    return written
