"""When each camera of a capture exposed its frames, and its blobs brought to common instants.

Camera c's frame k (0-based, of the capture's timeline) is exposed at

    time[c, k] = base[c, k] + rig.time_offset_s(c)

where ``base`` is the capture's own account of its frames' times (its timestamps, when it has
them) or else frame number / frame rate. The instants of the reconstruction are those of the
first camera. Every other camera's blobs are linked into 2D tracks
(:func:`calib.timing.link_points`) and each track is resampled at those instants
(:func:`calib.timing.resample`), so that matching and triangulation see every camera at the
same instant. A synchronised rig without timestamps passes through untouched.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from calib.rig import Rig
from calib.timing import SAME_INSTANT_S, frame_times, link_points, resample
from recon.frames import Capture

log = logging.getLogger(__name__)

__all__ = [
    "at_other_instants",
    "blob_tracks",
    "camera_times",
    "capture_times",
    "check_time_base",
    "frame_rate_hz",
    "reference_instants",
    "synchronise_blobs",
    "time_base",
    "time_rate_hz",
]

# centroids (n, 2), radius (n,), merged (n,), covered (n,): see recon.detect.Blobs
Blobs = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def frame_rate_hz(capture: Capture) -> float | None:
    """The capture's frame rate as it says: its first video's container rate, else one over
    the median interval of its frame times, else None."""
    from recon.frames import capture_rate_hz

    rate = capture_rate_hz(capture)
    if rate is not None or capture.times is None:
        return rate
    steps = []
    for row, numbers in zip(
        capture.times, [capture.frame_numbers] * len(capture.streams), strict=True
    ):
        ok = np.isfinite(row)
        if ok.sum() >= 2:
            steps.append(np.diff(row[ok]) / np.diff(numbers[ok]))
    if not steps:
        return None
    step = float(np.median(np.concatenate(steps)))
    return 1.0 / step if step > 0 else None


def time_rate_hz(rig: Rig, capture_rate_hz: float | None, default_hz: float) -> float:
    """The frame rate that turns frame numbers into times: the rig's when it has offsets
    (they were measured at it), else the capture's, else ``default_hz``."""
    rig_rate = rig.metadata.frame_rate_hz
    if rig_rate is not None and not rig.synchronised:
        if capture_rate_hz is not None and abs(capture_rate_hz - rig_rate) > 1e-3 * rig_rate:
            log.warning(
                "the capture runs at %.6g Hz but the rig's time offsets were measured at %.6g "
                "Hz; frame times use the rig's rate (measure the offsets again with `jcor sync` "
                "if the cameras' rate changed)",
                capture_rate_hz,
                rig_rate,
            )
        return float(rig_rate)
    return float(capture_rate_hz or default_hz)


_UNIFORM_FRAMES = 0.05  # own-clock times this close to frame number / rate say nothing more


def capture_times(capture: Capture, rate_hz: float) -> np.ndarray:
    """(C, T) when each camera exposed each frame by the capture's own account, s.

    Times on one clock shared by the cameras (:attr:`recon.frames.Capture.clock` ``common``,
    e.g. caliscope's timestamps) are taken as they are. Times on each camera's own clock (video
    containers, per-camera files marked ``# clock: own``) only say how the camera's frames are
    spaced: they are moved to start at the camera's first frame number / ``rate_hz``, and a
    camera whose frames are evenly spaced (within 0.05 frame) takes frame number /
    ``rate_hz`` itself, so that container rounding never makes a synchronised rig look
    unsynchronised. Without times: frame number / ``rate_hz``.
    """
    C, T = len(capture.streams), capture.n_frames
    numbered = np.broadcast_to(frame_times(capture.frame_numbers, rate_hz), (C, T))
    times = capture.times
    if times is None:
        return np.array(numbered)
    times = np.array(times, dtype=np.float64)
    if capture.clock == "common":
        return times
    out = np.array(numbered)
    for c in range(C):
        ok = np.flatnonzero(np.isfinite(times[c]))
        if ok.size == 0:
            continue
        k0 = ok[0]
        moved = times[c] - times[c, k0] + numbered[c, k0]
        spread = np.nanmax(np.abs(moved - numbered[c])) * rate_hz
        if spread > _UNIFORM_FRAMES:
            out[c] = moved
    return out


def time_base(capture: Capture) -> str:
    """What :func:`capture_times` times this capture's frames by: ``"timestamps"`` (frame
    times on one clock) or ``"frame-numbers"``."""
    return (
        "timestamps"
        if capture.times is not None and capture.clock == "common"
        else ("frame-numbers")
    )


def check_time_base(capture: Capture, rig: Rig) -> None:
    """Warn when the rig's time offsets were measured against another time base than the one
    this capture's frames are timed by (the offsets then mean something else here)."""
    measured = rig.metadata.time_base
    here = time_base(capture)
    if rig.synchronised or measured is None or measured == here:
        return
    log.warning(
        "the rig's time offsets were measured against %s, but this capture's frames are timed "
        "by %s: the offsets may not hold here; measure them on this capture (jcor sync "
        "CAPTURE --rig RIG -o OUT.toml)",
        measured.replace("-", " "),
        here.replace("-", " "),
    )


def camera_times(capture: Capture, rig: Rig, rate_hz: float) -> np.ndarray | None:
    """(C, T) exposure instants, s, of every camera's frames on the first camera's clock
    (:func:`capture_times` plus the rig's time offsets), or None when every camera exposes at
    the same instants (nothing to resample)."""
    check_time_base(capture, rig)
    offsets = np.array([rig.time_offset_s(n) for n in capture.names])
    times = capture_times(capture, rate_hz) + offsets[:, None]
    return times if at_other_instants(times) else None


def at_other_instants(times: np.ndarray) -> bool:
    """Whether the cameras' exposure instants (C, T) differ anywhere (frames without a time
    aside): the one test of whether observations need resampling."""
    same = np.abs(times - times[:1]) <= SAME_INSTANT_S
    return not bool(np.all(same | ~np.isfinite(times)))


def reference_instants(times: np.ndarray) -> np.ndarray:
    """(T,) the first camera's instants; where it has no time (a gap in its timestamps), the
    instant interpolated from its neighbours', or extrapolated at its median frame interval
    before its first and after its last time."""
    ref = np.array(times[0], dtype=np.float64)
    ok = np.isfinite(ref)
    if ok.all() or ok.sum() < 2:
        return ref
    k = np.arange(len(ref))
    known = np.flatnonzero(ok)
    step = float(np.median(np.diff(ref[known]) / np.diff(known)))
    inside = ~ok & (k > known[0]) & (k < known[-1])
    ref[inside] = np.interp(k[inside], known, ref[known])
    before, after = k < known[0], k > known[-1]
    ref[before] = ref[known[0]] - step * (known[0] - k[before])
    ref[after] = ref[known[-1]] + step * (k[after] - known[-1])
    return ref


def synchronise_blobs(
    blobs: Sequence[Sequence[Blobs | None]],
    times: np.ndarray,
    at: np.ndarray,
    *,
    max_step_px: float,
) -> tuple[list[list[Blobs]], dict[int, int]]:
    """Every camera's blobs at the instants ``at`` (T,).

    Parameters
    ----------
    blobs : per camera, per frame: (centroids (n, 2), radius (n,), merged (n,), covered (n,))
        or None
    times : (C, T) float
        When each camera exposed each frame, s.
    at : (T,) float
    max_step_px : float
        Largest move of a blob between consecutive frames (:func:`calib.timing.link_points`).

    Returns
    -------
    blobs : per camera, per frame: (centroids, radius, merged, covered), empty where no track
        passes; the flags are those of the blob nearest in time
    dropped : camera index -> blobs of tracks that reach no common instant (a blob seen in
        one frame only, a track too short to span one)
    """
    out: list[list[Blobs]] = []
    dropped: dict[int, int] = {}
    empty: Blobs = (np.zeros((0, 2)), np.zeros(0), np.zeros(0, bool), np.zeros(0, bool))
    for c, per in enumerate(blobs):
        tc = times[c]
        if np.all(np.abs(tc - at) <= SAME_INSTANT_S):
            out.append([empty if b is None else b for b in per])
            continue
        frames = [empty if b is None else b for b in per]
        ids, n_tracks = link_points([b[0] for b in frames], max_step_px)
        cols = [[] for _ in range(n_tracks)]  # per track: (frame, index within frame)
        for k, row in enumerate(ids):
            for m, tid in enumerate(row):
                cols[tid].append((k, m))
        new_xy: list[list] = [[] for _ in per]
        new_r: list[list] = [[] for _ in per]
        new_m: list[list] = [[] for _ in per]
        new_c: list[list] = [[] for _ in per]
        carried = 0
        for track in cols:
            ks = np.array([k for k, _ in track])
            vals = np.array([[*frames[k][0][m], frames[k][1][m]] for k, m in track])
            merged = np.array([frames[k][2][m] for k, m in track], bool)
            covered = np.array([frames[k][3][m] for k, m in track], bool)
            t_track = tc[ks]
            lo, hi = t_track[0], t_track[-1]
            want = np.flatnonzero((at >= lo - SAME_INSTANT_S) & (at <= hi + SAME_INSTANT_S))
            if want.size == 0:
                continue
            got = resample(vals[:, None, :], t_track, at[want])[:, 0, :]
            ok = np.isfinite(got).all(axis=1)
            if not ok.any():
                continue
            carried += len(track)
            after = np.clip(np.searchsorted(t_track, at[want]), 1, max(len(ks) - 1, 1))
            before = after - 1
            closer = np.abs(t_track[np.minimum(after, len(ks) - 1)] - at[want]) < np.abs(
                t_track[before] - at[want]
            )
            nearest = np.where(closer, np.minimum(after, len(ks) - 1), before)
            for w, g, o, nb in zip(want, got, ok, nearest, strict=True):
                if o:
                    new_xy[w].append(g[:2])
                    new_r[w].append(g[2])
                    new_m[w].append(bool(merged[nb]))
                    new_c[w].append(bool(covered[nb]))
        n_before = sum(len(b[0]) for b in frames)
        dropped[c] = max(0, n_before - carried)
        out.append(
            [
                (
                    np.array(xy, dtype=np.float64).reshape(-1, 2),
                    np.array(r, dtype=np.float64),
                    np.array(m, dtype=bool),
                    np.array(cv, dtype=bool),
                )
                for xy, r, m, cv in zip(new_xy, new_r, new_m, new_c, strict=True)
            ]
        )
    return out, dropped


def blob_tracks(
    blobs: Sequence[Sequence[Blobs | None]], *, max_step_px: float, min_frames: int = 5
) -> list[np.ndarray]:
    """Per camera, its blobs linked into 2D tracks (:func:`calib.timing.link_points`) as a
    (T, K, 2) array of pixels, NaN where a column has no blob; tracks shorter than
    ``min_frames`` (noise, reflections) are left out.

    Tracks that do not overlap in time share a column, with at least two empty frames
    between them (so resampling never joins them), so K is about the number of tracks alive
    at once, not the number of tracks in the capture.
    """
    out = []
    for per in blobs:
        xy = [np.zeros((0, 2)) if b is None else np.asarray(b[0]).reshape(-1, 2) for b in per]
        ids, n = link_points(xy, max_step_px)
        flat = np.concatenate(ids) if n else np.zeros(0, np.int64)
        frame_of = np.concatenate([np.full(len(r), k) for k, r in enumerate(ids)]) if n else flat
        lengths = np.bincount(flat, minlength=n)
        first = np.full(n, np.iinfo(np.int64).max)
        last = np.full(n, -1)
        np.minimum.at(first, flat, frame_of)
        np.maximum.at(last, flat, frame_of)
        column = np.full(n, -1)
        free_after: list[int] = []  # per column: the last frame it is taken
        for tid in sorted(np.flatnonzero(lengths >= min_frames), key=lambda t: first[t]):
            free = [c for c, end in enumerate(free_after) if end + 2 < first[tid]]
            if free:
                col = free[0]
            else:
                col = len(free_after)
                free_after.append(-10)
            column[tid] = col
            free_after[col] = int(last[tid])
        arr = np.full((len(per), len(free_after), 2), np.nan)
        for k, (row, pts) in enumerate(zip(ids, xy, strict=True)):
            cols = column[row]
            ok = cols >= 0
            arr[k, cols[ok]] = pts[ok]
        out.append(arr)
    return out
