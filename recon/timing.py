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
    "blob_tracks",
    "camera_times",
    "capture_times",
    "reference_instants",
    "synchronise_blobs",
    "time_rate_hz",
]

Blobs = tuple[np.ndarray, np.ndarray, np.ndarray]  # centroids (n, 2), radius (n,), merged (n,)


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


def capture_times(capture: Capture, rate_hz: float) -> np.ndarray:
    """(C, T) when each camera exposed each frame by the capture's own account, s: its
    timestamps when it has them, else frame number / ``rate_hz``."""
    C, T = len(capture.streams), capture.n_frames
    base = getattr(capture, "times", None)
    if base is None:
        base = np.broadcast_to(frame_times(capture.frame_numbers, rate_hz), (C, T))
    return np.asarray(base, dtype=np.float64)


def camera_times(capture: Capture, rig: Rig, rate_hz: float) -> np.ndarray | None:
    """(C, T) exposure instants, s, of every camera's frames on the first camera's clock
    (:func:`capture_times` plus the rig's time offsets), or None when every camera exposes at
    the same instants (nothing to resample)."""
    offsets = np.array([rig.time_offset_s(n) for n in capture.names])
    times = capture_times(capture, rate_hz) + offsets[:, None]
    same = np.abs(times - times[:1]) <= SAME_INSTANT_S
    if np.all(same | ~np.isfinite(times)):
        return None
    return times


def reference_instants(times: np.ndarray) -> np.ndarray:
    """(T,) the first camera's instants; where it has no time (a gap in its timestamps), the
    instant interpolated from its neighbours'."""
    ref = np.array(times[0], dtype=np.float64)
    ok = np.isfinite(ref)
    if ok.all() or ok.sum() < 2:
        return ref
    k = np.arange(len(ref))
    ref[~ok] = np.interp(k[~ok], k[ok], ref[ok])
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
    blobs : per camera, per frame: (centroids (n, 2), radius (n,), merged (n,)) or None
    times : (C, T) float
        When each camera exposed each frame, s.
    at : (T,) float
    max_step_px : float
        Largest move of a blob between consecutive frames (:func:`calib.timing.link_points`).

    Returns
    -------
    blobs : per camera, per frame: (centroids, radius, merged), empty where no track passes
    dropped : camera index -> blobs that no track could carry to a common instant (seen in one
        frame only, or at a track's end)
    """
    out: list[list[Blobs]] = []
    dropped: dict[int, int] = {}
    empty: Blobs = (np.zeros((0, 2)), np.zeros(0), np.zeros(0, bool))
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
        carried = 0
        for track in cols:
            ks = np.array([k for k, _ in track])
            vals = np.array([[*frames[k][0][m], frames[k][1][m]] for k, m in track])
            merged = np.array([frames[k][2][m] for k, m in track], bool)
            t_track = tc[ks]
            lo, hi = t_track[0], t_track[-1]
            want = np.flatnonzero((at >= lo - SAME_INSTANT_S) & (at <= hi + SAME_INSTANT_S))
            if want.size == 0:
                continue
            got = resample(vals[:, None, :], t_track, at[want])[:, 0, :]
            ok = np.isfinite(got).all(axis=1)
            nearest = np.clip(np.searchsorted(t_track, at[want]), 0, len(ks) - 1)
            for w, g, o, nb in zip(want, got, ok, nearest, strict=True):
                if o:
                    new_xy[w].append(g[:2])
                    new_r[w].append(g[2])
                    new_m[w].append(bool(merged[nb]))
                    carried += 1
        n_before = sum(len(b[0]) for b in frames)
        dropped[c] = max(0, n_before - carried)
        out.append(
            [
                (
                    np.array(xy, dtype=np.float64).reshape(-1, 2),
                    np.array(r, dtype=np.float64),
                    np.array(m, dtype=bool),
                )
                for xy, r, m in zip(new_xy, new_r, new_m, strict=True)
            ]
        )
    return out, dropped


def blob_tracks(
    blobs: Sequence[Sequence[Blobs | None]], *, max_step_px: float, min_frames: int = 5
) -> list[np.ndarray]:
    """Per camera, its blobs linked into 2D tracks (:func:`calib.timing.link_points`) as a
    (T, K, 2) array of pixels, NaN where track k has no blob; tracks shorter than
    ``min_frames`` (noise, reflections) are left out."""
    out = []
    for per in blobs:
        xy = [np.zeros((0, 2)) if b is None else np.asarray(b[0]).reshape(-1, 2) for b in per]
        ids, n = link_points(xy, max_step_px)
        lengths = np.bincount(np.concatenate(ids), minlength=n) if n else np.zeros(0, int)
        keep = np.flatnonzero(lengths >= min_frames)
        column = np.full(n, -1)
        column[keep] = np.arange(len(keep))
        arr = np.full((len(per), len(keep), 2), np.nan)
        for k, (row, pts) in enumerate(zip(ids, xy, strict=True)):
            cols = column[row]
            ok = cols >= 0
            arr[k, cols[ok]] = pts[ok]
        out.append(arr)
    return out
