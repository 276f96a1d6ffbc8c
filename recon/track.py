"""Linking 3D points across frames into tracks (unlabelled).

Each track that was seen in the previous frame predicts its position with a constant
velocity (``2 x[t−1] − x[t−2]``, or ``x[t−1]`` for a new track). The frame's points are
assigned to the predictions optimally (Hungarian, ``scipy.optimize.linear_sum_assignment``)
within a gate set from the marker spacing. Tracks *break* rather than swap: a track that is
not seen in a frame ends, and when two tracks could take each other's points at nearly the
same cost both end, and new tracks begin. Labelling (``recon.label``) joins the pieces.

Shapes: ``(T, K, 3)`` track positions with NaN where a track has no point, ``(T, K)``
per-sample values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from recon.match import FramePoints

__all__ = ["TrackOptions", "Tracks", "link_tracks"]


@dataclass(frozen=True, kw_only=True)
class TrackOptions:
    """Attributes
    ----------
    gate_mm : float
        Largest distance between a prediction and the point it takes. A good value is about
        half the smallest marker spacing (``recon.pipeline`` derives it from the marker set).
    ambiguity_mm : float
        When swapping the points of two tracks would cost less than this extra, both break.
    """

    gate_mm: float = 10.0
    ambiguity_mm: float = 0.5

    def __post_init__(self) -> None:
        if not (np.isfinite(self.gate_mm) and self.gate_mm > 0):
            raise ValueError(f"gate_mm: must be > 0, got {self.gate_mm}")
        if not (np.isfinite(self.ambiguity_mm) and self.ambiguity_mm >= 0):
            raise ValueError(f"ambiguity_mm: must be ≥ 0, got {self.ambiguity_mm}")


@dataclass(frozen=True)
class Tracks:
    """Unlabelled tracks.

    Attributes
    ----------
    positions : (T, K, 3) float
        mm, NaN where the track has no point.
    point_index : (T, K) int
        Index into that frame's :class:`FramePoints`, -1 where absent.
    start, stop : (K,) int
        First frame and one past the last frame of each track (tracks have no inner gaps).
    """

    positions: np.ndarray
    point_index: np.ndarray
    start: np.ndarray
    stop: np.ndarray

    @property
    def n_tracks(self) -> int:
        return self.positions.shape[1]

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]


def link_tracks(frames: Sequence[FramePoints], options: TrackOptions | None = None) -> Tracks:
    """Link per-frame points into tracks.

    Parameters
    ----------
    frames : sequence of FramePoints, length T
    options : TrackOptions, optional

    Returns
    -------
    Tracks
    """
    from scipy.optimize import linear_sum_assignment

    opt = options or TrackOptions()
    T = len(frames)
    # Each track: start frame and the list of point indices per frame.
    starts: list[int] = []
    members: list[list[int]] = []
    active: list[int] = []  # tracks seen in the previous frame
    big = 1e12
    for t, fp in enumerate(frames):
        pts = fp.points
        n = len(pts)
        taken = np.full(n, -1)
        next_active: list[int] = []
        if active and n:
            pred = np.empty((len(active), 3))
            for a, k in enumerate(active):
                p1 = frames[t - 1].points[members[k][-1]]
                if len(members[k]) >= 2:
                    p2 = frames[t - 2].points[members[k][-2]]
                    pred[a] = 2.0 * p1 - p2
                else:
                    pred[a] = p1
            cost = np.linalg.norm(pred[:, None, :] - pts[None, :, :], axis=-1)
            gated = np.where(cost <= opt.gate_mm, cost, big)
            rows, cols = linear_sum_assignment(gated)
            ok = gated[rows, cols] < big
            rows, cols = rows[ok], cols[ok]
            broken = set()
            # Break rather than swap: two assignments whose exchange costs nearly the same.
            for u in range(len(rows)):
                for v in range(u + 1, len(rows)):
                    a, b = rows[u], rows[v]
                    i, j = cols[u], cols[v]
                    here = cost[a, i] + cost[b, j]
                    swap = cost[a, j] + cost[b, i]
                    if swap - here < opt.ambiguity_mm:
                        broken.update((u, v))
            for u, (a, i) in enumerate(zip(rows, cols, strict=True)):
                if u in broken:
                    continue
                k = active[a]
                members[k].append(int(i))
                taken[i] = k
                next_active.append(k)
        for i in range(n):
            if taken[i] < 0:
                starts.append(t)
                members.append([i])
                next_active.append(len(members) - 1)
        active = next_active
    K = len(members)
    positions = np.full((T, K, 3), np.nan)
    index = np.full((T, K), -1, dtype=np.int64)
    start = np.asarray(starts, dtype=np.int64)
    stop = start + np.asarray([len(m) for m in members], dtype=np.int64)
    for k, (s, m) in enumerate(zip(starts, members, strict=True)):
        for dt, i in enumerate(m):
            index[s + dt, k] = i
            positions[s + dt, k] = frames[s + dt].points[i]
    return Tracks(positions, index, start, stop)
