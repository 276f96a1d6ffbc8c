"""What a reconstruction did to every frame, camera and marker: :class:`ReconSummary`.

:func:`summarise` builds it from the stages' outputs; :meth:`ReconSummary.format` is the table
``jcor reconstruct`` prints, and :meth:`ReconSummary.to_dict` the ``<stem>.summary.json``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field

import numpy as np

from recon.frames import SkippedFrame, number_ranges

__all__ = ["MarkerSummary", "ReconSummary", "camera_blob_problems", "summarise"]


@dataclass(frozen=True)
class MarkerSummary:
    """Per-marker figures of a reconstruction.

    ``measured`` is a fraction of all frames, the fills and ``missing`` are frame counts. The
    residuals are over the measured samples: the RMS reprojection error in px (what a
    calibration's RMS compares with) and the RMS distance from the cameras' rays in mm (the
    trajectory's ``residuals``, as C3D files store them). ``diameter_mm`` is the marker's
    diameter as the labeller learned it from the capture (NaN when not known).
    """

    name: str
    measured: float
    filled_rigid: int
    filled_spline: int
    missing: int
    residual_mean_px: float
    residual_max_px: float
    residual_mean_mm: float
    residual_max_mm: float
    views_mean: float
    diameter_mm: float = float("nan")


@dataclass(frozen=True)
class ReconSummary:
    """What happened to every frame, camera and marker.

    ``never_found`` lists, in marker set order, every marker without a measured sample (0 %
    measured), and ``never_found_reasons`` says why for each.
    """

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
    # per camera: reprojection RMS over points seen by 3+ cameras, and the calibration's
    camera_residual_px: Mapping[str, float] = field(default_factory=dict)
    camera_calibration_px: Mapping[str, float] = field(default_factory=dict)
    never_found_reasons: Mapping[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["gaps"] = {c: list(n) for c, n in self.gaps().items()}
        d["skipped"] = [
            {
                "camera": s.camera,
                "frame": s.frame,
                "number": s.number,
                "path": str(s.path) if s.path else None,
                "reason": s.reason,
            }
            for s in self.skipped
        ]
        return d

    def gaps(self) -> dict[str, tuple[int, ...]]:
        """Per camera (in rig order), the frame numbers it has no image of."""
        out: dict[str, list[int]] = {}
        for s in self.skipped:
            if s.is_gap:
                out.setdefault(s.camera, []).append(s.frame if s.number is None else s.number)
        return {c: tuple(sorted(out[c])) for c in self.cameras if c in out}

    def format(self) -> str:
        """A plain-text table for the terminal; frames a camera has no image of are listed
        as runs of frame numbers per camera, other skipped images one by one."""
        lines = [
            f"{self.n_frames} frames, cameras {', '.join(self.cameras)}; "
            f"{self.points_per_frame_mean:.1f} 3D points per frame; "
            f"{self.unlabelled_points} unlabelled points; {self.partial_points} partly hidden "
            f"and {self.refuted_points} implausible samples left as gaps; "
            f"{len(self.skipped)} skipped images",
            f"{'marker':<8} {'measured':>8} {'rigid':>6} {'spline':>6} {'missing':>7} "
            f"{'mean px':>8} {'max px':>8} {'mean mm':>8} {'max mm':>8} {'views':>5} "
            f"{'diam mm':>7}",
        ]
        for m in self.markers:
            lines.append(
                f"{m.name:<8} {100 * m.measured:7.1f}% {m.filled_rigid:6d} {m.filled_spline:6d} "
                f"{m.missing:7d} {m.residual_mean_px:8.3f} {m.residual_max_px:8.3f} "
                f"{m.residual_mean_mm:8.3f} {m.residual_max_mm:8.3f} {m.views_mean:5.2f} "
                f"{m.diameter_mm:7.2f}"
            )
        if self.never_found:
            why = self.never_found_reasons
            lines.append(
                "never found: "
                + ", ".join(f"{n} ({why[n]})" if n in why else n for n in self.never_found)
            )
        if self.camera_residual_px:
            cal = self.camera_calibration_px
            lines.append(
                "camera residuals (px, points seen by 3+ cameras; at calibration): "
                + ", ".join(
                    f"{n} {v:.3f}" + (f" ({cal[n]:.3f})" if n in cal else "")
                    for n, v in self.camera_residual_px.items()
                )
            )
        for camera, numbers in self.gaps().items():
            lines.append(
                f"camera {camera}: no image of frame{'s' if len(numbers) > 1 else ''} "
                f"{number_ranges(numbers)} ({len(numbers)} gap{'s' if len(numbers) > 1 else ''} "
                "in this camera only)"
            )
        unread = [s for s in self.skipped if not s.is_gap]
        for s in unread[:20]:
            lines.append(f"skipped: {s}")
        if len(unread) > 20:
            lines.append(f"... and {len(unread) - 20} more skipped images")
        return "\n".join(lines)


def summarise(
    cap, ms, measured, traj, lab, frames, n_blobs, skipped, rigid, spline
) -> ReconSummary:
    """The summary of one reconstruction.

    Parameters
    ----------
    cap : recon.frames.Capture
    ms : recon.markerset.MarkerSet
    measured, traj : recon.trajectory.Trajectory
        Before and after gap filling.
    lab : recon.label.Labelling
        Its ``residual_px`` gives the px residuals; ``measured.residuals`` the mm ones.
    frames : sequence of recon.match.FramePoints
    n_blobs : Mapping[str, int]
        Blobs detected per camera over the capture.
    skipped : sequence of SkippedFrame
    rigid, spline : (T, M) bool
        Samples filled by the rigid-body fill and by the spline.
    """
    T = cap.n_frames
    rows = []
    diameters = lab.diameters_mm
    for m, name in enumerate(ms.markers):
        ok = measured.valid[:, m]
        res = lab.residual_px[ok, m]
        res_mm = measured.residuals[ok, m]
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
                residual_mean_mm=float(res_mm.mean()) if res_mm.size else float("nan"),
                residual_max_mm=float(res_mm.max()) if res_mm.size else float("nan"),
                diameter_mm=float(diameters[m]) if diameters is not None else float("nan"),
            )
        )
    # A marker without a measured sample is never found, whatever left its samples out.
    never = set(lab.never_found) | {r.name for r in rows if r.measured == 0}
    reasons = dict(lab.never_found_reasons)
    never_found = tuple(n for n in ms.markers if n in never)
    for n in never_found:
        reasons.setdefault(n, "no measured sample")
    return ReconSummary(
        n_frames=T,
        cameras=cap.names,
        frame_counts=dict(cap.frame_counts),
        blobs_per_camera=n_blobs,
        points_per_frame_mean=float(np.mean([len(f) for f in frames])) if frames else 0.0,
        markers=tuple(rows),
        unlabelled_points=lab.unlabelled_points,
        never_found=never_found,
        key_frame=lab.key_frame,
        skipped=tuple(skipped),
        partial_points=lab.partial_points,
        refuted_points=lab.refuted_points,
        never_found_reasons=reasons,
    )


def camera_blob_problems(
    counts, names, n_markers: int, *, blank_frac: float, noise_blobs_per_marker: float
) -> dict[str, str]:
    """Cameras whose blob counts say they do not see markers, each with what was found.

    Parameters
    ----------
    counts : (C, T) int
        Blobs per camera and frame; -1 for a skipped (unreadable) frame, which is not counted.
    names : sequence (C) of str
    n_markers : int
        Markers in the marker set.
    blank_frac : float
        A camera with no blob in more than this share of its frames is blank.
    noise_blobs_per_marker : float
        A camera with more than this many blobs per marker in every frame sees noise.

    Returns
    -------
    dict
        Camera name -> what it found, e.g. ``"no blob in 12 of 12 frames"``; empty when every
        camera looks fine.
    """
    counts = np.asarray(counts)
    out = {}
    for name, row in zip(names, counts, strict=True):
        row = row[row >= 0]
        if row.size == 0:
            continue
        n_empty = int((row == 0).sum())
        if n_empty > blank_frac * row.size:
            out[name] = f"no blob in {n_empty} of {row.size} frames"
        elif row.min() > noise_blobs_per_marker * n_markers:
            out[name] = (
                f"{int(row.min())} or more blobs in every frame (median {int(np.median(row))}) "
                f"for {n_markers} markers"
            )
    return out
