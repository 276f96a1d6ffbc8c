"""Assembly: the labelled samples per frame and marker, from the tracks' labels.

A sample is left out when its point looks like a partly hidden marker (its diameter below
``min_diameter_ratio`` × the marker's reference diameter, ``min_diameter_ratio_two_views``
for a point seen by two cameras), and where one marker has two tracks in a frame (which
point is right is unknown).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from recon.label.state import Trial

__all__ = ["Assembled", "assemble", "reference_diameters"]


def _frozen(a) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Assembled:
    """The labelled samples of a trial (arrays read-only).

    Attributes
    ----------
    positions : (T, M, 3) float
        mm, NaN in gaps.
    residual : (T, M) float
        RMS reprojection error, px, NaN in gaps.
    views : (T, M) int
        Cameras that saw the sample, 0 in gaps.
    diameter : (T, M) float
        Estimated marker diameter, mm (NaN unknown or in gaps).
    owner : (T, M) int
        The track of each sample, -1 in gaps.
    unlabelled : int
        Points on unlabelled tracks.
    partial : int
        Labelled samples left out as partly hidden markers.
    residual_mm : (T, M) float or None
        RMS distance of the point from its cameras' rays, mm, NaN in gaps; None (not known)
        becomes NaN.
    camera_mask : (T, M) int or None
        Which cameras saw the sample: bit c for the capture's camera c, 0 in gaps; None (not
        known) becomes 0.
    """

    positions: np.ndarray
    residual: np.ndarray
    views: np.ndarray
    diameter: np.ndarray
    owner: np.ndarray
    unlabelled: int
    partial: int
    residual_mm: np.ndarray | None = None
    camera_mask: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.residual_mm is None:
            object.__setattr__(self, "residual_mm", np.full(np.shape(self.residual), np.nan))
        if self.camera_mask is None:
            object.__setattr__(self, "camera_mask", np.zeros(np.shape(self.views), np.int64))
        names = ("positions", "residual", "views", "diameter", "owner", "residual_mm")
        for name in (*names, "camera_mask"):
            _frozen(getattr(self, name))

    def without(self, drop: np.ndarray) -> Assembled:
        """The same with the (T, M) samples ``drop`` made gaps."""
        positions = self.positions.copy()
        residual = self.residual.copy()
        residual_mm = self.residual_mm.copy()
        camera_mask = self.camera_mask.copy()
        views = self.views.copy()
        diameter = self.diameter.copy()
        owner = self.owner.copy()
        positions[drop] = np.nan
        residual[drop] = np.nan
        residual_mm[drop] = np.nan
        camera_mask[drop] = 0
        views[drop] = 0
        diameter[drop] = np.nan
        owner[drop] = -1
        return Assembled(
            positions,
            residual,
            views,
            diameter,
            owner,
            self.unlabelled,
            self.partial,
            residual_mm,
            camera_mask,
        )


def assemble(
    trial: Trial, track_label: np.ndarray, ref_diameter: np.ndarray | None = None
) -> Assembled:
    """The labelled samples per frame and marker under ``track_label`` (K,), without partly
    hidden markers (diameter below the ratio × ``ref_diameter`` (M,), default the trial
    marker set's) and without frames where one marker has two tracks."""
    tracks, frames, opt = trial.tracks, trial.frames, trial.options
    ref = trial.markerset.diameters_mm if ref_diameter is None else ref_diameter
    T, K, M = tracks.n_frames, tracks.n_tracks, trial.n_markers
    positions = np.full((T, M, 3), np.nan)
    residual = np.full((T, M), np.nan)
    residual_mm = np.full((T, M), np.nan)
    diameter = np.full((T, M), np.nan)
    views = np.zeros((T, M), dtype=np.int64)
    camera_mask = np.zeros((T, M), dtype=np.int64)
    owner = np.full((T, M), -1, dtype=np.int64)
    unlabelled = partial = 0
    for k in range(K):
        rows = np.nonzero(tracks.point_index[:, k] >= 0)[0]
        if track_label[k] < 0:
            unlabelled += len(rows)
            continue
        m = track_label[k]
        for t in rows:
            i = tracks.point_index[t, k]
            d = frames[t].diameter_mm[i]
            n_views = int((frames[t].blob_index[i] >= 0).sum())
            ratio = opt.min_diameter_ratio if n_views > 2 else opt.min_diameter_ratio_two_views
            if np.isfinite(d) and d < ratio * ref[m]:
                partial += 1
                continue
            positions[t, m] = frames[t].points[i]
            residual[t, m] = frames[t].residual_px[i]
            residual_mm[t, m] = frames[t].residual_mm[i]
            diameter[t, m] = d
            views[t, m] = n_views
            camera_mask[t, m] = frames[t].camera_mask[i]
            owner[t, m] = k
    # Frames where two tracks of one marker overlap: which point is right is unknown.
    double = np.zeros((T, M), bool)
    for m in range(M):
        ks = np.nonzero(track_label == m)[0]
        if len(ks) > 1:
            double[:, m] = (tracks.point_index[:, ks] >= 0).sum(axis=1) > 1
    return Assembled(
        positions, residual, views, diameter, owner, unlabelled, partial, residual_mm, camera_mask
    ).without(double)


def reference_diameters(trial: Trial, track_label: np.ndarray) -> np.ndarray:
    """(M,) mm: each marker's diameter in this capture, the ``reference_diameter_percentile``
    of the estimated diameters of its tracks' points (under ``track_label`` (K,)) that at
    least ``reliable_min_views`` cameras see (a partly hidden blob only looks smaller, so the
    marker's diameter lies in the upper part), clipped to ``reference_diameter_range`` × the
    trial marker set's diameter (the size class's learned diameter in
    :func:`recon.label.label_tracks`); that diameter itself where there are fewer than
    ``min_reference_samples`` such points."""
    tracks, frames, opt = trial.tracks, trial.frames, trial.options
    lo, hi = opt.reference_diameter_range
    prior = trial.markerset.diameters_mm
    out_d = prior.astype(float).copy()
    per_marker: dict[int, list[float]] = {}
    for k in np.nonzero(np.asarray(track_label) >= 0)[0]:
        m = int(track_label[k])
        for t in np.nonzero(tracks.point_index[:, k] >= 0)[0]:
            i = tracks.point_index[t, k]
            if (frames[t].blob_index[i] >= 0).sum() >= opt.reliable_min_views:
                per_marker.setdefault(m, []).append(float(frames[t].diameter_mm[i]))
    for m, values in per_marker.items():
        d = np.asarray(values)
        d = d[np.isfinite(d) & (d > 0)]
        if len(d) >= opt.min_reference_samples:
            p = np.percentile(d, opt.reference_diameter_percentile)
            out_d[m] = np.clip(p, lo * prior[m], hi * prior[m])
    return out_d
