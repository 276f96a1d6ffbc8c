"""Gap filling: cubic splines across short interior gaps, as the paper did.

Each gap of a marker (a run of frames without a position) that has measured frames on both
sides and is at most ``max_gap_frames`` long is bridged by a cubic spline (scipy
``CubicSpline``, not-a-knot ends) through up to ``context_frames`` measured frames on each
side, fitted per marker to all three axes. Longer gaps, and gaps at the start or end of the
trial (which would need extrapolation), stay NaN and are reported. The frames that were
filled are recorded in ``Trajectory.filled``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from recon.trajectory import Trajectory

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Gap:
    """A run of frames in which one marker has no position.

    ``start`` and ``stop`` are 0-based frame indices into the trajectory, ``stop`` exclusive.
    """

    marker: str
    start: int
    stop: int

    def __post_init__(self) -> None:
        if not 0 <= self.start < self.stop:
            raise ValueError(
                f"Gap: need 0 <= start < stop, got start={self.start}, stop={self.stop}"
            )

    @property
    def length(self) -> int:
        """Number of frames in the gap."""
        return self.stop - self.start


@dataclass(frozen=True)
class GapFillResult:
    """Outcome of gap filling.

    Attributes
    ----------
    trajectory : Trajectory
        The trajectory with filled gaps; its ``filled`` mask is True at filled samples (merged
        with any mask it had before).
    filled : list of Gap
        Gaps that were bridged.
    unfilled : list of Gap
        Gaps left NaN: longer than ``max_gap_frames``, or at the start or end of the trial.
    """

    trajectory: Trajectory
    filled: list[Gap]
    unfilled: list[Gap]


def find_gaps(traj: Trajectory) -> list[Gap]:
    """All gaps of all markers, ordered by marker then frame."""
    missing = ~traj.valid  # (T, M)
    padded = np.zeros((traj.n_frames + 2, traj.n_markers), dtype=np.int8)
    padded[1:-1] = missing
    edges = np.diff(padded, axis=0)  # +1 at a gap's first frame, -1 after its last
    gaps = []
    for m, name in enumerate(traj.markers):
        starts = np.flatnonzero(edges[:, m] == 1)
        stops = np.flatnonzero(edges[:, m] == -1)
        gaps += [Gap(name, int(a), int(b)) for a, b in zip(starts, stops, strict=True)]
    return gaps


def fill_gaps_spline(
    traj: Trajectory, *, max_gap_frames: int = 10, context_frames: int = 10
) -> GapFillResult:
    """Fill interior gaps of up to ``max_gap_frames`` frames with cubic splines.

    Parameters
    ----------
    traj : Trajectory
        Positions (T, M, 3) with NaN in gaps.
    max_gap_frames : int
        Longest gap (in frames) that is filled; 0 fills nothing.
    context_frames : int
        Measured frames used on each side of a gap (fewer where the trial or another gap
        comes first), at least 1.

    Returns
    -------
    GapFillResult
        The filled trajectory (residuals stay NaN at filled samples) and the gaps that were
        and were not filled.
    """
    from scipy.interpolate import CubicSpline

    if isinstance(max_gap_frames, bool) or not isinstance(max_gap_frames, int | np.integer):
        raise ValueError(f"max_gap_frames: expected an int, got {max_gap_frames!r}")
    if max_gap_frames < 0:
        raise ValueError(f"max_gap_frames: must be >= 0, got {max_gap_frames}")
    if context_frames < 1:
        raise ValueError(f"context_frames: must be >= 1, got {context_frames}")

    positions = np.array(traj.positions)  # writable copy
    valid = traj.valid
    filled_mask = np.zeros((traj.n_frames, traj.n_markers), dtype=bool)
    filled: list[Gap] = []
    unfilled: list[Gap] = []
    frames = np.arange(traj.n_frames)
    for gap in find_gaps(traj):
        interior = gap.start > 0 and gap.stop < traj.n_frames
        if not interior or gap.length > max_gap_frames:
            unfilled.append(gap)
            continue
        m = traj.markers.index(gap.marker)
        before = frames[: gap.start][valid[: gap.start, m]][-context_frames:]
        after = frames[gap.stop :][valid[gap.stop :, m]][:context_frames]
        knots = np.concatenate([before, after])
        spline = CubicSpline(knots, positions[knots, m])
        positions[gap.start : gap.stop, m] = spline(frames[gap.start : gap.stop])
        filled_mask[gap.start : gap.stop, m] = True
        filled.append(gap)
    if traj.filled is not None:
        filled_mask |= traj.filled
    if unfilled:
        logger.info(
            "%d gap(s) left unfilled (longer than %d frames or at the trial's ends)",
            len(unfilled),
            max_gap_frames,
        )
    return GapFillResult(
        trajectory=traj.replace(positions=positions, filled=filled_mask),
        filled=filled,
        unfilled=unfilled,
    )
