"""Rigid-body gap filling of hand markers from the other hand markers.

The hand markers of a marker set (segment ``"hand"``: MCP2, MCP3, RWRA, RWRB in the default
set) move together. Their shape is learnt from the trial itself: the frames where all of them
are measured are aligned (a rigid fit, ``calib.transform.fit_similarity`` without scale)
and averaged. In a frame where one of them is missing:

- with three or more of the others measured, the shape is fitted to them (rotation and
  translation) and the missing marker is placed by the fit;
- with only two measured, the missing marker lies on the circle of points at its known
  distances from those two; it is placed on that circle at the point nearest to the linear
  interpolation of its own track across the gap, which settles the rotation about the line
  through the two markers.

Filled samples are flagged in ``Trajectory.filled``; their residuals stay NaN.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from calib.transform import fit_similarities, fit_similarity
from recon.gapfill import Gap
from recon.markerset import MarkerSet
from recon.trajectory import Trajectory

log = logging.getLogger(__name__)

__all__ = ["RigidFillResult", "fill_gaps_rigid"]


@dataclass(frozen=True)
class RigidFillResult:
    """Attributes
    ----------
    trajectory : Trajectory
    filled : list of Gap
        Runs of frames filled, per marker.
    """

    trajectory: Trajectory
    filled: list[Gap]


def _rigid_fit(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Proper rotation R and translation t with ``dst ≈ src @ R.T + t``; (n, 3) inputs."""
    _, T = fit_similarity(src, dst, with_scale=False)
    return T.rotation, T.translation


def _reference_shape(P: np.ndarray, ok: np.ndarray) -> np.ndarray | None:
    """Mean shape (h, 3) over frames where all h markers are measured, or None."""
    full = np.nonzero(ok.all(axis=1))[0]
    if len(full) == 0:
        return None
    ref = P[full[0]].copy()
    src = P[full]
    for _ in range(2):
        _, R, tr = fit_similarities(src, np.broadcast_to(ref, src.shape), with_scale=False)
        ref = (np.einsum("bij,bnj->bni", R, src) + tr[:, None, :]).mean(axis=0)
    return ref


def _interp_guess(track: np.ndarray, ok: np.ndarray, t: int) -> np.ndarray | None:
    idx = np.nonzero(ok)[0]
    if len(idx) == 0:
        return None
    before, after = idx[idx < t], idx[idx > t]
    if len(before) and len(after):
        a, b = before[-1], after[0]
        w = (t - a) / (b - a)
        return (1 - w) * track[a] + w * track[b]
    return track[before[-1]] if len(before) else track[after[0]]


def _on_circle(a, b, da, db, guess) -> np.ndarray | None:
    """Point at distances da from a and db from b nearest to ``guess``."""
    ab = b - a
    L = np.linalg.norm(ab)
    if L < 1e-9:
        return None
    u = ab / L
    x = (da**2 - db**2 + L**2) / (2 * L)  # along u from a
    r2 = da**2 - x**2
    r = np.sqrt(max(r2, 0.0))
    centre = a + x * u
    v = guess - centre
    v -= (v @ u) * u
    n = np.linalg.norm(v)
    if n < 1e-9:
        return None
    return centre + r * v / n


def fill_gaps_rigid(
    traj: Trajectory, markerset: MarkerSet, *, min_markers: int = 2
) -> RigidFillResult:
    """Fill gaps of hand markers from the other hand markers (see the module docstring).

    Parameters
    ----------
    traj : Trajectory
        (T, M, 3) positions with NaN gaps; markers are matched by name.
    markerset : MarkerSet
        Its ``segment = "hand"`` markers are the rigid group.
    min_markers : int
        Fewest measured hand markers needed to fill (2 or more).
    """
    names = [
        markerset.markers[i] for i in markerset.hand_indices if markerset.markers[i] in traj.markers
    ]
    if len(names) < 3:
        return RigidFillResult(traj, [])
    cols = [traj.markers.index(n) for n in names]
    P = np.array(traj.positions)
    measured = traj.valid.copy()
    if traj.filled is not None:
        measured &= ~traj.filled
    H = P[:, cols]
    ok = measured[:, cols]
    ref = _reference_shape(H, ok)
    if ref is None:
        log.info("rigid fill: no frame with all hand markers %s; nothing filled", names)
        return RigidFillResult(traj, [])
    new_filled = np.zeros(traj.valid.shape, dtype=bool)
    for t in np.nonzero(~ok.all(axis=1) & (ok.sum(axis=1) >= max(min_markers, 2)))[0]:
        vis = np.nonzero(ok[t])[0]
        miss = np.nonzero(~ok[t] & ~traj.valid[t, cols])[0]
        if len(miss) == 0:
            continue
        if len(vis) >= 3:
            R, tr = _rigid_fit(ref[vis], H[t, vis])
            for j in miss:
                P[t, cols[j]] = R @ ref[j] + tr
                new_filled[t, cols[j]] = True
        else:
            a, b = vis
            for j in miss:
                guess = _interp_guess(H[:, j], ok[:, j], t)
                if guess is None:
                    continue
                p = _on_circle(
                    H[t, a],
                    H[t, b],
                    np.linalg.norm(ref[j] - ref[a]),
                    np.linalg.norm(ref[j] - ref[b]),
                    guess,
                )
                if p is not None:
                    P[t, cols[j]] = p
                    new_filled[t, cols[j]] = True
    gaps: list[Gap] = []
    for m, name in enumerate(traj.markers):
        f = np.r_[0, new_filled[:, m].astype(np.int8), 0]
        d = np.diff(f)
        gaps += [
            Gap(name, int(s), int(e))
            for s, e in zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0], strict=True)
        ]
    filled = new_filled if traj.filled is None else (traj.filled | new_filled)
    return RigidFillResult(traj.replace(positions=P, filled=filled), gaps)
