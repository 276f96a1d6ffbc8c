"""Joint centres as virtual markers beside a trial's markers (``jcor estimate --centres``).

Vicon's Plug-in Gait writes the joint centres it computes back into the trial as virtual
markers (``RKJC``, ``RAJC``, ...), one trajectory each in the lab frame, beside the measured
markers. jcor does the same for the finger: the estimated centres C_1 (DIP), C_2 (PIP) and
C_3 (MCP) of a trial become three markers named after their joint's marker with ``_JC``
appended, ``DIP2_JC``, ``PIP2_JC`` and ``MCP2_JC`` for the index finger (the fingertip's C_0
is the TIP2 marker itself and is not repeated).

Each frame's centres are the estimate's (``TrialResult.centres_wrist``: x and y from the fit,
z that of the joint's marker in {w}) carried into the lab frame with that frame's wrist
frame. The MCP centre is fixed in {w}; the DIP and PIP centres move with the finger, and the
distances between neighbouring centres are the bone lengths |L_i|. A frame that did not
enter the fit (a marker missing after gap filling, {w} undefined, or left out as an outlier)
is a gap in all three. A centre whose offset the trial does not identify (``d_i`` reported as
None: too little flexion at that joint) is a gap throughout, with a warning, so that no
position is written that the estimate itself does not stand behind. Frames computed from
gap-filled markers are marked filled (QTM's TSV says so, and a C3D by residual 0; TRC and
CSV have no flag).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from estimate.trial import FINGER_MARKERS, TrialResult
from recon.trajectory import Trajectory

log = logging.getLogger(__name__)

#: Appended to a joint's marker name to name its centre (``DIP2`` → ``DIP2_JC``).
JC_SUFFIX = "_JC"


def centre_names(finger_markers: Sequence[str] = FINGER_MARKERS) -> tuple[str, str, str]:
    """The names of the DIP, PIP and MCP centres for the finger markers TIP, DIP, PIP, MCP."""
    if len(finger_markers) != 4:
        raise ValueError(f"finger_markers: need 4 names (TIP, DIP, PIP, MCP), got {finger_markers}")
    dip, pip, mcp = (f"{m}{JC_SUFFIX}" for m in finger_markers[1:])
    return dip, pip, mcp


def with_empty_centres(traj: Trajectory, names: Sequence[str] | None = None) -> Trajectory:
    """``traj`` with the centre markers appended as gaps (replacing markers of those names):
    what a centres file holds before the centres are known, so that
    :func:`recon.formats.check_writable` can refuse its format before the estimate.

    The input markers keep their residuals, filled flags and cameras; the centres have none
    (NaN residuals, not filled, 0 cameras).
    """
    names = tuple(centre_names() if names is None else names)
    keep = [i for i, m in enumerate(traj.markers) if m not in names]
    T, k = traj.n_frames, len(names)

    def extend(values: np.ndarray | None, fill) -> np.ndarray | None:
        if values is None:
            return None
        return np.concatenate([values[:, keep], np.full((T, k), fill, dtype=values.dtype)], axis=1)

    return Trajectory(
        markers=tuple(traj.markers[i] for i in keep) + names,
        positions=np.concatenate([traj.positions[:, keep], np.full((T, k, 3), np.nan)], axis=1),
        rate_hz=traj.rate_hz,
        residuals=extend(traj.residuals, np.nan),
        filled=extend(traj.filled, False),
        n_cameras=extend(traj.n_cameras, 0),
        camera_mask=extend(traj.camera_mask, 0),
        source=traj.source,
        first_frame=traj.first_frame,
    )


def centres_trajectory(
    traj: Trajectory,
    result: TrialResult,
    names: Sequence[str] | None = None,
    filled_frames: np.ndarray | None = None,
) -> Trajectory:
    """``traj`` with the trial's DIP, PIP and MCP centres appended as three markers.

    Parameters
    ----------
    traj : Trajectory
        The trial as read (its markers keep their names, rate, first frame and residuals).
    result : TrialResult
        The estimate of that trial; ``result.centres_world`` is ``(T, 4, 3)`` with the
        trial's T frames.
    names : (3,) str, optional
        Names of the centres (default :func:`centre_names`). A marker of ``traj`` with one of
        these names (an earlier run's centres) is replaced, with a warning.
    filled_frames : (T,) bool, optional
        Frames in which a marker that the estimate used was gap-filled; the centres of those
        frames are marked filled.

    Returns
    -------
    Trajectory
        The markers of ``traj`` followed by the three centres, mm, NaN in the frames that
        did not enter the fit and throughout for a centre that is not identifiable; the
        centres have no residual (NaN) and 0 cameras.
    """
    names = tuple(centre_names() if names is None else names)
    if len(names) != 3:
        raise ValueError(f"names: need 3 names (DIP, PIP, MCP), got {names}")
    centres = np.asarray(result.centres_world, dtype=np.float64)
    if centres.shape != (traj.n_frames, 4, 3):
        raise ValueError(
            f"result.centres_world: expected shape ({traj.n_frames}, 4, 3) for the trial's "
            f"{traj.n_frames} frames, got {centres.shape}"
        )
    centres = centres.copy()
    for joint, (name, d) in enumerate(zip(names, result.d_mm, strict=True)):
        if d is None:
            log.warning(
                "%s: %s left empty: its offset is not identifiable in this trial (too little "
                "flexion at that joint)",
                result.name,
                name,
            )
            centres[:, joint + 1] = np.nan
    T = traj.n_frames
    if filled_frames is None:
        filled_frames = np.zeros(T, dtype=bool)
    filled_frames = np.asarray(filled_frames, dtype=bool)
    if filled_frames.shape != (T,):
        raise ValueError(f"filled_frames: expected shape ({T},), got {filled_frames.shape}")
    replaced = [n for n in names if n in traj.markers]
    if replaced:
        where = traj.source if traj.source is not None else "the trial"
        log.warning(
            "%s: already holds %s; replaced by this estimate's centres", where, ", ".join(replaced)
        )
    out = with_empty_centres(traj, names)
    positions = np.array(out.positions)
    positions[:, -3:] = centres[:, 1:]
    filled = np.zeros(positions.shape[:2], bool) if out.filled is None else np.array(out.filled)
    filled[:, -3:] = filled_frames[:, None] & np.isfinite(centres[:, 1:]).all(axis=-1)
    return out.replace(positions=positions, filled=filled)
