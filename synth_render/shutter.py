"""When each camera's shutter is open: per-camera time offsets and the exposure window.

Cameras that are not synchronised expose their frames at different instants. Camera c's frame
n shows the scene at ``(n + offset_c) / rate`` on the first camera's clock, the convention of
``calib.rig.RigMetadata.time_offset_s`` (``offset_c / rate`` seconds; positive: later). With
an exposure of ``e`` frames the frame is the mean of S renders at the instants
``n + offset_c + e · ((k + ½) / S − ½)``, k = 0 … S − 1: the middles of S equal shares of an
exposure centred on the frame's instant.

The instants are fractional frame numbers of the first camera's clock, which every moving
target is a function of (``synth_render.trial.TrialMotion.truth_at`` takes seconds:
frames / rate; ``synth_render.targets.WandPath.poses_at`` and ``interpolated_poses`` take
frames). The truth of a capture stays at the first camera's whole frames.

Shapes: ``(C,)`` offsets in frames; ``(C, T, S)`` instants, fractional frames, of camera c's
frame t and exposure sample s.
"""

from __future__ import annotations

import numpy as np

from jcor.shapes import check_shape


def exposure_frames(
    n_frames: int, offsets_frames, *, exposure_frames: float = 0.0, samples: int = 1
) -> np.ndarray:
    """The instants ``(C, T, S)`` (fractional frames) that each camera's frames show.

    Parameters
    ----------
    n_frames : int
        T, the frames of the capture.
    offsets_frames : (C,) float
        Each camera's time offset, frames.
    exposure_frames : float
        How long the shutter is open, frames (0: an instant, and ``samples`` is then 1).
    samples : int
        S, renders spread over the exposure.

    Returns
    -------
    (C, T, S) float
        With no offsets and no exposure, ``frames[c, t, 0] == t`` exactly.
    """
    off = check_shape("offsets_frames", offsets_frames, (None,))
    if not np.all(np.isfinite(off)):
        raise ValueError(f"offsets_frames: must be finite, got {off.tolist()}")
    if int(n_frames) != n_frames or n_frames < 0:
        raise ValueError(f"n_frames: must be a whole number ≥ 0, got {n_frames}")
    if int(samples) != samples or samples < 1:
        raise ValueError(f"samples: must be a whole number ≥ 1, got {samples}")
    e = float(exposure_frames)
    if not (np.isfinite(e) and e >= 0):
        raise ValueError(f"exposure_frames: must be finite and ≥ 0, got {exposure_frames}")
    S = int(samples) if e > 0 else 1
    within = e * ((np.arange(S) + 0.5) / S - 0.5)  # (S,), 0 for one sample
    t = np.arange(int(n_frames), dtype=float)
    return t[None, :, None] + off[:, None, None] + within[None, None, :]


def in_step(frames) -> bool:
    """Whether ``frames`` ``(C, T, S)`` are the whole frames 0 … T − 1 for every camera, with
    one sample: every camera sees what the truth holds, frame by frame."""
    f = check_shape("frames", frames, (None, None, None))
    whole = np.arange(f.shape[1], dtype=float)[None, :, None]
    return f.shape[2] == 1 and bool(np.all(f == whole))
