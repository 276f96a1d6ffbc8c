"""Camera time: each camera's 2D observations brought to common instants.

Cameras that are not synchronised expose their frames at different instants. When camera c's
frame k is exposed at ``times[c][k]`` (seconds on one clock), its observations of a moving
point are resampled to the instants of the reference camera before they are matched,
triangulated or bundle-adjusted, so that every camera sees the scene as it was at one instant.

A point's track ``(F, 2)`` over a camera's frames is interpolated at each wanted instant with
the cubic through the four frames around it (Lagrange, any frame spacing), or with the line
through the two around it where one of the four is missing (NaN) or the instant lies in the
first or last interval; an instant outside the track, or between two frames one of which is
missing, gets NaN. An instant within :data:`SAME_INSTANT_S` of a frame's time takes that
frame's value unchanged, so a synchronised camera's observations pass through exactly.

:func:`link_points` joins the unlabelled points of consecutive frames (marker blobs) into such
tracks; board corners and wand markers already carry their identity.

An observation that cannot be interpolated (the first or last frame of a camera's track, an
instant next to a frame where the point is missing) is left out, not held at its own frame's
instant: held, it would keep the very time difference the resampling removes, and those are
the frames where a hand-held target enters or leaves the view, partly seen and fast.
:func:`time_alignment` says how far apart in time the cameras' observations of each frame
were and how many the resampling carried to the common instants.

Shapes: ``(F, N, D)`` values over F frames of N tracks (NaN where missing); ``(F,)`` times in s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from jcor.shapes import check_shape

__all__ = [
    "SAME_INSTANT_S",
    "TimeAlignment",
    "frame_times",
    "link_points",
    "resample",
    "resampled_points",
    "time_alignment",
]

SAME_INSTANT_S = 1e-7  # well below any frame interval (10 MHz), above float round-off of times


def frame_times(numbers, rate_hz: float, offset_s: float = 0.0) -> np.ndarray:
    """(F,) exposure instants, s, of frame numbers ``numbers`` at ``rate_hz`` exposed
    ``offset_s`` after the reference camera's."""
    return np.asarray(numbers, dtype=np.float64) / float(rate_hz) + float(offset_s)


def _cubic_weights(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(n, 4) Lagrange weights of nodes ``t`` (n, 4) at ``x`` (n,)."""
    w = np.ones(t.shape)
    for j in range(4):
        for m in range(4):
            if m != j:
                w[:, j] *= (x - t[:, m]) / (t[:, j] - t[:, m])
    return w


def resample(values, times, at) -> np.ndarray:
    """``values`` (F, N, D) sampled at ``times`` (F,) interpolated at instants ``at`` (A,).

    ``times`` must increase strictly where finite (frames without a time, NaN, hold no
    value). Returns (A, N, D), NaN where a track cannot be interpolated (see the module).

    Raises
    ------
    ValueError
        When the shapes disagree or ``times`` does not increase.
    """
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 3:
        raise ValueError(f"values: expected (F, N, D), got shape {v.shape}")
    t = check_shape("times", times, (v.shape[0],))
    x = np.asarray(at, dtype=np.float64).reshape(-1)
    known = np.isfinite(t)
    if np.any(np.diff(t[known]) <= 0):
        raise ValueError("times: the frames' times must increase strictly")
    v = np.where(known[:, None, None], v, np.nan)
    t_idx = np.flatnonzero(known)
    tk, vk = t[t_idx], v[t_idx]
    F, N, D = vk.shape
    out = np.full((x.size, N, D), np.nan)
    if F == 0 or x.size == 0:
        return out
    ok_x = np.isfinite(x)
    i = np.clip(np.searchsorted(tk, x, side="right") - 1, 0, max(F - 2, 0))
    # exact frames first
    near = np.zeros(x.size, bool)
    for cand in (i, np.minimum(i + 1, F - 1)):
        hit = ok_x & ~near & (np.abs(tk[cand] - x) <= SAME_INSTANT_S)
        out[hit] = vk[cand[hit]]
        near |= hit
    if F < 2:
        return out
    inside = ok_x & ~near & (x > tk[0]) & (x < tk[-1])
    a, b = vk[i], vk[i + 1]  # (A, N, D)
    ta, tb = tk[i], tk[i + 1]
    s = ((x - ta) / (tb - ta))[:, None, None]
    linear = a + (b - a) * s
    res = np.where(inside[:, None, None], linear, np.nan)
    if F >= 4:
        lo = np.clip(i - 1, 0, F - 4)
        cubic_ok = inside & (i - 1 >= 0) & (i + 2 <= F - 1)
        nodes = lo[:, None] + np.arange(4)  # (A, 4) == i-1 .. i+2 where cubic_ok
        w = _cubic_weights(tk[nodes], x)
        vals = vk[nodes]  # (A, 4, N, D)
        cubic = np.einsum("aj,ajnd->and", w, vals)
        use = cubic_ok[:, None, None] & np.isfinite(cubic)
        res = np.where(use, cubic, res)
    out[inside] = res[inside]
    return out


def resampled_points(points, times, at) -> np.ndarray:
    """Per camera: ``points`` (C, F, N, D) exposed at ``times`` (C, F) resampled at ``at``
    (F',): (C, F', N, D). A camera whose times are ``at`` passes through unchanged."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 4:
        raise ValueError(f"points: expected (C, F, N, D), got shape {p.shape}")
    tt = check_shape("times", times, (p.shape[0], p.shape[1]))
    x = np.asarray(at, dtype=np.float64)
    out = np.empty((p.shape[0], x.size, *p.shape[2:]))
    for c in range(p.shape[0]):
        if x.shape == tt[c].shape and np.all(np.abs(tt[c] - x) <= SAME_INSTANT_S):
            out[c] = p[c]
        else:
            out[c] = resample(p[c], tt[c], x)
    return out


@dataclass(frozen=True)
class TimeAlignment:
    """How far apart in time the cameras observed each frame, and what resampling carried.

    Attributes
    ----------
    frame_spread_s : (F,) float
        Per frame, the latest minus the earliest instant at which a camera observed it (only
        cameras with an observation in that frame count), s; NaN where fewer than two did.
        This is what pairing the frames by their number leaves.
    observation_lag_s : (K,) float
        For every observation of a camera other than the first in a frame seen by two or
        more cameras, how far from the first camera's instant of that frame it was taken, s
        (absolute).
    observed, carried : int
        Observations (a camera's point in a frame) before and after resampling.
    """

    frame_spread_s: np.ndarray
    observation_lag_s: np.ndarray
    observed: int
    carried: int

    @property
    def n_frames(self) -> int:
        """Frames observed by two or more cameras."""
        return int(np.isfinite(self.frame_spread_s).sum())

    @property
    def median_spread_s(self) -> float:
        s = self.frame_spread_s[np.isfinite(self.frame_spread_s)]
        return float(np.median(s)) if s.size else float("nan")

    @property
    def max_spread_s(self) -> float:
        s = self.frame_spread_s[np.isfinite(self.frame_spread_s)]
        return float(s.max()) if s.size else float("nan")

    def to_text(self, reference: str) -> str:
        """One line: the spread that pairing by frame number leaves, and how many
        observations resampling carried to ``reference``'s instants (where, on this clock,
        they have no spread left)."""
        left = self.observed - self.carried
        return (
            f"paired by frame number, the observations of one frame were taken up to "
            f"{1000 * self.max_spread_s:.1f} ms apart ({1000 * self.median_spread_s:.1f} ms at "
            f"the median, over {self.n_frames} frames seen by two or more cameras); resampled to "
            f"{reference}'s instants: {self.carried} of {self.observed} observations, {left} "
            "left out where a camera has no frame on both sides of the instant"
        )


def time_alignment(points, times, resampled) -> TimeAlignment:
    """The time spread of labelled observations as filmed, and what resampling kept.

    Parameters
    ----------
    points : (C, F, N, D) float
        Observations as filmed, NaN where missing.
    times : (C, F) float
        When each camera exposed each frame, s, on one clock (the first camera's instants
        are the reference); NaN where a frame has no time.
    resampled : (C, F, N, D) float
        The same observations at the first camera's instants (:func:`resampled_points`).
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 4:
        raise ValueError(f"points: expected (C, F, N, D), got shape {p.shape}")
    t = check_shape("times", times, p.shape[:2])
    r = check_shape("resampled", resampled, p.shape)
    seen = np.isfinite(p).all(axis=-1)  # (C, F, N)
    frame_seen = seen.any(axis=-1) & np.isfinite(t)  # (C, F)
    hi = np.where(frame_seen, t, -np.inf).max(axis=0)
    lo = np.where(frame_seen, t, np.inf).min(axis=0)
    paired = frame_seen.sum(axis=0) >= 2  # (F,)
    spread = np.where(paired, hi - lo, np.nan)
    lag = np.abs(t - t[:1])[1:, :, None]  # (C-1, F, 1)
    lags = np.broadcast_to(lag, seen[1:].shape)[seen[1:] & paired[None, :, None]]
    return TimeAlignment(
        frame_spread_s=spread,
        observation_lag_s=lags[np.isfinite(lags)],
        observed=int(seen.sum()),
        carried=int(np.isfinite(r).all(axis=-1).sum()),
    )


def link_points(frames: Sequence[np.ndarray], max_step_px: float, *, ambiguity: float = 2.0):
    """Track ids of unlabelled 2D points over consecutive frames.

    Each point is linked to the one of the next frame nearest to where it is predicted (its
    position plus its last step), when that is within ``max_step_px`` and no other candidate
    is nearly as near (the second nearest farther than ``ambiguity`` × the nearest, both
    ways): a track ends rather than jump to a neighbouring marker.

    Parameters
    ----------
    frames : sequence (F) of (n_k, 2) arrays
    max_step_px : float

    Returns
    -------
    ids : list (F) of (n_k,) int arrays
        Track id of each point, 0, 1, ... in order of first appearance.
    n_tracks : int
    """
    from scipy.spatial import cKDTree

    ids: list[np.ndarray] = []
    next_id = 0
    prev_xy = np.zeros((0, 2))
    prev_v = np.zeros((0, 2))
    prev_ids = np.zeros(0, np.int64)
    for pts in frames:
        xy = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        cur = np.full(len(xy), -1, np.int64)
        v = np.zeros((len(xy), 2))
        if len(prev_xy) and len(xy):
            pred = prev_xy + prev_v
            k = min(2, len(xy))
            d, j = cKDTree(xy).query(pred, k=k)
            d, j = d.reshape(len(pred), k), j.reshape(len(pred), k)
            second = d[:, 1] if k > 1 else np.full(len(pred), np.inf)
            fwd = (d[:, 0] <= max_step_px) & (second > ambiguity * d[:, 0])
            # the chosen point must be unambiguous from its side too
            k2 = min(2, len(pred))
            db, ib = cKDTree(pred).query(xy, k=k2)
            db, ib = db.reshape(len(xy), k2), ib.reshape(len(xy), k2)
            second_b = db[:, 1] if k2 > 1 else np.full(len(xy), np.inf)
            for p in np.flatnonzero(fwd):
                q = j[p, 0]
                if ib[q, 0] == p and second_b[q] > ambiguity * db[q, 0] and cur[q] < 0:
                    cur[q] = prev_ids[p]
                    v[q] = xy[q] - prev_xy[p]
        new = cur < 0
        cur[new] = np.arange(next_id, next_id + int(new.sum()))
        next_id += int(new.sum())
        ids.append(cur)
        prev_xy, prev_v, prev_ids = xy, v, cur
    return ids, next_id
