"""Closing the loop: render → calibrate → reconstruct → estimate, each stage against truth.

:func:`run_validation` renders a scene's calibration captures and calibrates the rig from the
images alone (never from the true rig). It then renders several flexion trials, reconstructs
them with the calibrated rig, estimates the joint centres with both models, and compares every
stage with the known truth. :mod:`synth_render.validation_report` writes the result up.

Output folder::

    OUT/calibration/...        rendered board, wand and static captures, true rig.toml
    OUT/calibration/calibrated_rig.toml
    OUT/trials/trial_K/...     each rendered trial with its truth
    OUT/trials/trial_K.c3d     the reconstruction
    OUT/report.md, OUT/validation.json, OUT/figures/*.png

Cameras that are not synchronised (a scene with ``[rig] time_offset_frames``) are calibrated
the way their user calibrates them: intrinsics from each camera's own board views; the rig
from the wand with the time offsets measured as a step
(:func:`calib.sync.calibrate_synchronised`, as ``jcor calibrate --sync`` runs it), then every
intrinsic refined from the wand; the world frame from the static board; the trials
reconstructed with the offsets applied. Beside that, the same captures without the
correction (the wand calibrated as if in sync, the trials' frames paired by number) show what
the offsets cost (:class:`TimingOutcome`); that rig is
``OUT/calibration/uncorrected_rig.toml``, and ``OUT/figures/sync_curves.png`` draws the
residual curves of the wand step.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import time
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

import numpy as np

from calib.compare import CameraError, RigAlignment, align_rigs, calibration_errors
from calib.rig import Rig, UpAxis, WorldFrame
from calib.transform import RigidTransform
from estimate.link_models import LinkModel
from jcor.errors import JcorError
from jcor.options import at_least, check_ranges
from recon.detect import CentroidFit
from synth_render.scene import CaptureSpec, Scene, Targets
from synth_render.truth_compare import MarkerError, centre_errors, marker_errors

log = logging.getLogger(__name__)

MODELS = (LinkModel.CONSISTENT, LinkModel.PAPER)  # the one that has targets first
TRIAL_SEED_STRIDE = 1000  # trial k renders with seed scene.seed + k * stride


class TimeSync(StrEnum):
    """Whether the validation measures the cameras' time offsets."""

    AUTO = "auto"  # when the scene's cameras are not synchronised
    MEASURE = "measure"  # always: the unsynchronised cameras' chain, even for a scene in sync
    OFF = "off"  # never: frames paired by number, the rig as for cameras in sync


class CalibrationTarget(StrEnum):
    """What the validation calibrates the rig from."""

    WAND = "wand"  # board intrinsics, then the rig from the wand (its lengths fix the scale)
    BOARD = "board"  # the board capture alone


@dataclass(frozen=True, kw_only=True)
class ValidationOptions:
    """How :func:`run_validation` runs.

    Attributes
    ----------
    n_trials : int
        Flexion trials of the one subject.
    calibration : CalibrationTarget
        ``wand``: intrinsics from the board capture, then the rig from the wand (its
        inter-marker distances fix the scale). ``board``: the board capture alone.
    fix_k3 : bool
        Hold k3 = 0 in the board intrinsics (the rendered lenses have none; with a few dozen
        views a free k3 trades off against k2 and the principal point).
    refine_intrinsics : bool
        Let the wand bundle adjustment refine focal length and distortion. Off by default:
        with a wand waved through a small volume, focal length and depth trade off.
    centroid_fit : CentroidFit
        The trials' blob centroid: ``auto`` (the weighted centroid, or a circle through the
        rim of a marker that skin or another marker partly covers), ``weighted`` (every blob,
        best for whole markers) or ``circle`` / ``ellipse`` (every blob).
    unsynced_refine_all : bool
        In the chain of unsynchronised cameras, the wand bundle adjustment refines every
        intrinsic: focal length, principal point and distortion. Their board intrinsics come
        from each camera's own views (no board view is shared at one instant), which fix the
        principal point only to tens of pixels on a small sensor; the wand, which every camera
        sees at the same instants once the offsets are known, fixes it to under a pixel.
    pose_free_rounds : int
        With ``unsynced_refine_all``, the pose-free measurement of the offsets (each pair's
        relative pose fitted at every trial offset, :func:`calib.sync.estimate_offsets` with
        ``fit_geometry``) is repeated up to this many times, each from the intrinsics refined
        in a wand calibration at the offsets last measured, until they change by less than
        :data:`calib.sync.STOP_FRAMES` (``pose_free_rounds`` of
        :func:`calib.sync.calibrate_synchronised`). The first measurement starts from the board
        intrinsics, whose errors bias it (0.035 frame on one seed of the unsynced scene,
        0.004 after two repeats).
    sync_rounds : int
        With ``unsynced_refine_all``, the most rounds of measuring the offsets with the rig
        and calibrating again (:func:`calib.sync.calibrate_synchronised`; it stops once the
        offsets change by less than 0.005 frame). Each round takes only part of the
        remaining error away (from a half to a twentieth of it, by the wand's path): the rig,
        calibrated at the current offsets, bends to absorb most of their error.
    sync : TimeSync
        ``auto``: when the scene's cameras are not synchronised, intrinsics from each
        camera's own board views, the wand calibration with the time offsets measured as a
        step, the world from the static board, the trials reconstructed with the offsets,
        and beside them the uncorrected chain; a scene in sync as without it. ``measure``:
        that chain whatever the scene. ``off``: the chain of cameras in sync.
    progress : bool
    targets : Targets or None
        None (default): the scene's own (``[targets]``, by default those of the default
        scene); the validation's options then hold the scene's.
    """

    n_trials: int = field(default=5, metadata={"range": at_least(1)})
    calibration: CalibrationTarget = CalibrationTarget.WAND
    fix_k3: bool = True
    refine_intrinsics: bool = False
    centroid_fit: CentroidFit = CentroidFit.AUTO
    unsynced_refine_all: bool = True
    pose_free_rounds: int = field(default=3, metadata={"range": at_least(0)})
    sync_rounds: int = field(default=8, metadata={"range": at_least(1)})
    sync: TimeSync = TimeSync.AUTO
    progress: bool = False
    targets: Targets | None = None

    def __post_init__(self) -> None:
        check_ranges(self)
        object.__setattr__(self, "calibration", CalibrationTarget(self.calibration))
        object.__setattr__(self, "centroid_fit", CentroidFit(self.centroid_fit))
        object.__setattr__(self, "sync", TimeSync(self.sync))


@dataclass(frozen=True)
class ModelOutcome:
    """One model on one trial: estimates, truth and errors (index 0..2 = joint 1..3)."""

    model: str
    d_mm: list[float | None]
    L_mm: list[float]
    d_error_mm: list[float | None]
    L_error_mm: list[float]
    centre_rms_mm: list[float]
    d_error_from_true_markers_mm: list[float | None]
    L_error_from_true_markers_mm: list[float]
    converged: bool


@dataclass(frozen=True)
class HiddenOutcome:
    """The samples a scene hides from every camera (``[occlusion]``, ``truth.json``
    ``trial.hidden``) and what the reconstruction put there.

    Attributes
    ----------
    samples : int
        Marker samples hidden (of the reconstructed markers).
    filled : int
        Of those, the ones given a position (by gap filling, or taken as measured).
    measured : int
        Of those, the ones the reconstruction says it measured: no camera saw the marker, so
        another blob was taken for it.
    rms_mm, max_mm : float
        3D error of the positions given in hidden samples (NaN when none was given).
    rest_rms_mm : float
        3D RMS over every other sample that has a position.
    """

    samples: int
    filled: int
    measured: int
    rms_mm: float
    max_mm: float
    rest_rms_mm: float


@dataclass(frozen=True)
class PlaneOutcome:
    """One digit estimated in one plane mode (the consistent model), against its truth.

    ``*_error_mm`` are estimate − truth per joint (index 0..2 = joint 1..3; None where a
    |d_i| is not identifiable); ``*_from_true_markers_mm`` the same from the true markers.
    """

    plane: str
    d_mm: list[float | None]
    L_mm: list[float]
    d_error_mm: list[float | None]
    L_error_mm: list[float]
    d_error_from_true_markers_mm: list[float | None]
    L_error_from_true_markers_mm: list[float]
    tilt_deg: float
    rotation_x_deg: float
    converged: bool


@dataclass(frozen=True)
class DigitOutcome:
    """One finger of a several-finger trial: its truth and its estimate in both plane modes.

    Attributes
    ----------
    digit : int
    name : str
        ``index finger`` ...
    markers : list of str
        TIP, DIP, PIP, MCP.
    abduction_deg : float
        The truth's abduction of its flexion plane (radial positive).
    mcp_fixed : bool
        Its MCP marker is a hand marker (the middle finger's MCP3): the MCP centre is fitted
        as a point fixed in {w}.
    true_d_mm, true_L_mm : list of float
    planes : dict
        ``finger`` and ``wrist`` → :class:`PlaneOutcome`.
    """

    digit: int
    name: str
    markers: list[str]
    abduction_deg: float
    mcp_fixed: bool
    true_d_mm: list[float]
    true_L_mm: list[float]
    planes: dict[str, PlaneOutcome]


@dataclass(frozen=True)
class TrialOutcome:
    name: str
    n_frames: int
    markers: list[MarkerError]
    marker_rms_mm: float
    marker_max_mm: float
    missing_samples: int  # marker samples left empty after gap filling
    models: dict[str, ModelOutcome]
    true_d_mm: list[float]
    true_L_mm: list[float]
    hidden: HiddenOutcome | None = None  # a scene with [occlusion] spans
    digits: dict[str, DigitOutcome] = field(default_factory=dict)  # a several-finger hand


@dataclass(frozen=True)
class UncorrectedRun:
    """The trials reconstructed without one correction, against the same truth."""

    label: str  # what was left uncorrected
    key: str  # a short name for the verdict's rows
    trials: list[TrialOutcome]  # those that could be reconstructed and estimated
    failures: list[str] = field(default_factory=list)  # "trial_K: why" for the others


@dataclass(frozen=True)
class TimingOutcome:
    """Cameras that are not synchronised: their offsets, and what leaving them out costs.

    Attributes
    ----------
    names : tuple of str
    rate_hz : float
    true_offset_frames, offset_frames, sd_frames : list of float
        Per camera, frames at ``rate_hz`` on the first camera's clock: the truth, the wand
        calibration's measurement and its standard uncertainty.
    uncorrected_cameras : list of CameraError
        The wand calibration without the sync step (the cameras taken to be in sync), in the
        same world (the static board), against the truth.
    uncorrected_rms_px : float
    uncorrected : list of UncorrectedRun
        The trials with frames paired by number: with the uncorrected rig, and with the
        corrected rig (the offsets measured but not applied to the trials).
    sync : calib.sync.SyncResult
        The wand step's last measurement (its residual curves, for the figure).
    """

    names: tuple[str, ...]
    rate_hz: float
    true_offset_frames: list[float]
    offset_frames: list[float]
    sd_frames: list[float]
    uncorrected_cameras: list[CameraError]
    uncorrected_rms_px: float
    uncorrected: list[UncorrectedRun]
    sync: object = None

    @property
    def offset_error_frames(self) -> list[float]:
        return [m - t for m, t in zip(self.offset_frames, self.true_offset_frames, strict=True)]


@dataclass(frozen=True)
class Validation:
    """Everything the report needs."""

    scene_source: str
    options: ValidationOptions
    calibration_method: str
    calibration_rms_px: float
    wand_length_error_mm: tuple[float, float] | None
    alignment: RigAlignment
    cameras: list[CameraError]
    markers_in_world: bool  # 3D markers compared in the calibrated world, not after alignment
    trials: list[TrialOutcome]
    timings_s: dict[str, float]
    out_dir: Path
    results: dict = field(default_factory=dict)  # model -> list of TrialResult (for figures)
    true_centres: list = field(default_factory=list)  # per trial: (T, 4, 3) in {w}, for figures
    timing: TimingOutcome | None = None  # cameras not synchronised (the sync step ran)


def calibrate_from_images(cal_dir: Path, true_names, scene: Scene, opts: ValidationOptions):
    """Calibrate the rig from the rendered calibration captures in ``cal_dir``.

    Only the images and the target definitions are used (the board spec and the wand file
    the render wrote), never the true rig. The detection is ``jcor calibrate``'s own.
    """
    from calib.calibrate import CalibrationOptions, calibrate_board, calibrate_wand, wand_options
    from calib.wand import read_wand
    from recon.frames import open_capture
    from recon.observations import board_observations, wand_observations

    board = scene.board.board
    names = list(true_names)
    capture = open_capture(cal_dir / "board", names)
    obs, sizes = board_observations(capture, board, 1, opts.progress)
    board_result = calibrate_board(
        board,
        obs,
        sizes,
        names,
        # frame 0 of the rendered board capture is the static board, the truth's world
        options=CalibrationOptions(origin="board", origin_frame=0, fix_k3=opts.fix_k3),
    )
    if opts.calibration is CalibrationTarget.BOARD:
        return board_result
    wand = read_wand(cal_dir / "wand.toml")
    capture = open_capture(cal_dir / "wand", names)
    wobs, _ = wand_observations(capture, wand, board_result.rig.cameras, 1, opts.progress)
    options = wand_options(refine_intrinsics=opts.refine_intrinsics)
    return calibrate_wand(wand, wobs, board_result.rig, options=options)


def board_intrinsics(cal_dir: Path, true_names, scene: Scene, opts: ValidationOptions):
    """Each camera's intrinsics from its own views of the moving board (list of Camera).

    Cameras that are not synchronised see the moving board at different instants, so its
    views are shared by no two cameras: each camera is calibrated alone (OpenCV, outliers
    dropped, then a bundle adjustment over its own views), and its pose is left at the origin.
    """
    from calib.calibrate import CalibrationOptions, calibrate_board
    from recon.frames import open_capture
    from recon.observations import board_observations

    board = scene.board.board
    names = list(true_names)
    capture = open_capture(cal_dir / "board", names)
    obs, sizes = board_observations(capture, board, 1, opts.progress)
    options = CalibrationOptions(fix_k3=opts.fix_k3)
    return [
        calibrate_board(board, obs[c : c + 1], [sizes[c]], [name], options=options).rig.cameras[0]
        for c, name in enumerate(names)
    ]


def world_from_static_board(cal_dir: Path, rig: Rig, scene: Scene) -> Rig:
    """``rig`` moved into the world of the static board (``cal_dir/static``, its first
    frame): the board's corners triangulated by the rig, the board fitted to them, its first
    corner the origin and its normal, towards the cameras, z up (as ``--origin board``)."""
    from calib.transform import fit_similarity
    from calib.triangulate import triangulate_pixels
    from calib.world import reframe
    from recon.frames import open_capture
    from recon.observations import board_observations

    board = scene.board.board
    capture = open_capture(cal_dir / "static", list(rig.names))
    obs, _ = board_observations(capture, board, max(1, capture.n_frames), False)
    X = triangulate_pixels(rig.cameras, obs[:, 0], refine=True)
    ok = np.isfinite(X).all(axis=1)
    if ok.sum() < 4:
        raise JcorError(
            f"validate: the static board ({cal_dir / 'static'}) is seen by two cameras at "
            f"only {int(ok.sum())} corners; at least 4 are needed for the world frame"
        )
    _, world_from_board = fit_similarity(board.object_points[ok], X[ok], with_scale=False)
    return reframe(rig, world_from_board, WorldFrame.BOARD, UpAxis.Z)


@dataclass(frozen=True)
class _Calibrations:
    corrected: object  # CalibrationResult, its rig with the offsets, in the static board's world
    sync: object  # SyncResult of the wand step
    uncorrected: object  # CalibrationResult of the wand taken as in sync, in the same world


def calibrate_unsynchronised(
    cal_dir: Path, true_names, scene: Scene, opts: ValidationOptions
) -> _Calibrations:
    """The calibration of cameras that are not synchronised, as their user runs it.

    Intrinsics from each camera's board views (:func:`board_intrinsics`); the rig from the
    wand with the offsets measured as a step (:func:`calib.sync.calibrate_synchronised`, the
    step of ``jcor calibrate --sync``); the world from the static board
    (:func:`world_from_static_board`). With ``opts.unsynced_refine_all`` the offsets are
    measured first without the poses, then in rounds with the rig, every intrinsic refined
    in the wand bundle adjustment. The same wand calibrated as if the
    cameras were in sync (the board intrinsics held, as ``jcor calibrate --wand`` without
    ``--sync`` does) is returned beside it, in the same world.
    """
    from dataclasses import replace

    from calib.bundle import BundleOptions
    from calib.calibrate import CalibrationOptions, calibrate_wand, wand_options
    from calib.sync import calibrate_synchronised
    from calib.wand import read_wand
    from recon.frames import open_capture
    from recon.observations import wand_observations
    from recon.timing import capture_times

    cams = board_intrinsics(cal_dir, true_names, scene, opts)
    wand = read_wand(cal_dir / "wand.toml")
    capture = open_capture(cal_dir / "wand", list(true_names))
    wobs, _ = wand_observations(capture, wand, cams, 1, opts.progress)
    # the board intrinsics held, as jcor calibrate --wand holds them
    held = wand_options(refine_intrinsics=opts.refine_intrinsics)
    rate = scene.motion.rate_hz
    base = capture_times(capture, rate)
    # uncorrected: the wand calibrated as if the cameras were in sync
    plain = calibrate_wand(wand, wobs, cams, options=held)
    if not opts.unsynced_refine_all:  # exactly jcor calibrate --sync
        result, sync = calibrate_synchronised(
            lambda o: calibrate_wand(wand, o, cams, options=held), wobs, base, rate
        )
    else:
        # The pose-free measurement from the uncorrected rig's intrinsics, repeated from the
        # intrinsics refined at its offsets (pose_free_rounds); then rounds with the rig,
        # every intrinsic refined. With the board intrinsics held, rounds with the rig would
        # drift from the first measurement instead: the rig bends to their errors, and the
        # offsets measured with it follow.
        full = CalibrationOptions(bundle=BundleOptions(), refine_intrinsics=True)
        result, sync = calibrate_synchronised(
            lambda o: calibrate_wand(wand, o, cams, options=full),
            wobs,
            base,
            rate,
            rounds=opts.sync_rounds,
            pose_free_rounds=opts.pose_free_rounds,
            cameras=plain.rig.cameras,
        )
    moved = world_from_static_board(cal_dir, result.rig, scene)
    corrected = replace(result, rig=moved)
    uncorrected = replace(plain, rig=world_from_static_board(cal_dir, plain.rig, scene))
    return _Calibrations(corrected, sync, uncorrected)


def markerset_name(scene: Scene) -> str:
    """The built-in marker set that reconstructs ``scene``'s hand.

    Raises
    ------
    JcorError
        A hand no built-in marker set describes (a left four-finger hand).
    """
    side = str(scene.hand.side)
    if len(scene.hand.body().digits) == 1:
        return "right_hand_7" if side == "right" else "left_hand_7"
    if side != "right":
        raise JcorError(
            "validate: there is no built-in marker set for a left four-finger hand; validate "
            'a right hand ([hand] side = "right")'
        )
    return "right_hand_four_finger"


def _trial_scene(scene: Scene, k: int) -> Scene:
    captures = CaptureSpec(trial=True, board_frames=0, wand_frames=0, static_frames=0)
    return dataclasses.replace(scene, seed=scene.seed + TRIAL_SEED_STRIDE * k, captures=captures)


def _errors(est, true) -> list[float | None]:
    return [None if e is None else float(e - t) for e, t in zip(est, true, strict=True)]


def measures_offsets(scene: Scene, opts: ValidationOptions) -> bool:
    """Whether the validation of ``scene`` runs the chain of unsynchronised cameras."""
    if opts.sync is TimeSync.OFF:
        return False
    return opts.sync is TimeSync.MEASURE or any(scene.rig.time_offset_frames)


def _against_truth(traj, true_traj, eopts, truth: dict, *, name: str, what: str):
    """Estimate ``traj`` and the true markers ``true_traj`` with ``eopts``, against the true
    ``truth["d_mm"]`` and ``truth["L_mm"]``.

    Returns ``(TrialResult of traj, dict)``: the dict holds the fields that
    :class:`ModelOutcome` and :class:`PlaneOutcome` share (estimates, estimate − truth from
    ``traj`` and from ``true_traj``, converged). Raises JcorError naming ``what`` when
    ``traj`` cannot be estimated.
    """
    from estimate.trial import estimate_trial

    try:
        r = estimate_trial(traj, eopts, name=name)
    except JcorError as exc:
        raise JcorError(f"validate: estimate of {what} failed: {exc}") from exc
    ref = estimate_trial(true_traj, eopts, name=f"{name} (true markers)")
    true_L = np.asarray(truth["L_mm"])
    return r, {
        "d_mm": list(r.d_mm),
        "L_mm": r.L_mm.tolist(),
        "d_error_mm": _errors(r.d_mm, truth["d_mm"]),
        "L_error_mm": (r.L_mm - true_L).tolist(),
        "d_error_from_true_markers_mm": _errors(ref.d_mm, truth["d_mm"]),
        "L_error_from_true_markers_mm": (ref.L_mm - true_L).tolist(),
        "converged": bool(r.converged),
    }


def _trial_outcome(name, rec, true_traj, truth, marker_alignment, side):
    """(TrialOutcome, model -> TrialResult) of one reconstruction against its truth."""
    from estimate.optimize import SolverOptions
    from estimate.trial import EstimateOptions

    names = [m for m in true_traj.markers if m in rec.trajectory.markers]
    est_pos = rec.trajectory.select(names).positions
    filled = rec.trajectory.select(names).filled
    measured = ~np.isnan(rec.measured.select(names).positions[..., 0])
    merr = marker_errors(
        names,
        est_pos,
        true_traj.select(names).positions,
        marker_alignment,
        measured if filled is not None else None,
    )
    mapped = marker_alignment.true_from_est.apply(est_pos)
    err = np.linalg.norm(mapped - true_traj.select(names).positions, axis=2)
    all_err = err[np.isfinite(err)]
    hidden = hidden_outcome(truth, names, err, measured)

    true_centres = np.asarray(truth["centres_wrist_mm"]["2"])
    outcomes, results = {}, {}
    for model in MODELS:
        eopts = EstimateOptions(hand=side, solver=SolverOptions(model=model))
        r, errors = _against_truth(
            rec.trajectory, true_traj, eopts, truth, name=name, what=f"{name} ({model})"
        )
        results[model] = r
        outcomes[model] = ModelOutcome(
            model=model,
            centre_rms_mm=centre_errors(r.centres_wrist, true_centres).tolist(),
            **errors,
        )
    outcome = TrialOutcome(
        name=name,
        n_frames=rec.trajectory.n_frames,
        markers=merr,
        marker_rms_mm=float(np.sqrt(np.mean(all_err**2))),
        marker_max_mm=float(all_err.max()),
        missing_samples=sum(m.missing for m in rec.summary.markers),
        models=outcomes,
        true_d_mm=list(truth["d_mm"]),
        true_L_mm=list(truth["L_mm"]),
        hidden=hidden,
        digits=digit_outcomes(rec.trajectory, true_traj, truth, side),
    )
    return outcome, results


def digit_outcomes(traj, true_traj, truth: dict, side) -> dict[str, DigitOutcome]:
    """Every digit of a several-finger trial in both plane modes, against its truth.

    Parameters
    ----------
    traj : Trajectory
        The markers to estimate from (the reconstruction; or the truth's own, for the
        estimator alone).
    true_traj : Trajectory
        The true marker tracks.
    truth : dict
        ``truth.json``'s ``trial`` entry (its ``digit_geometry``).
    side : Hand

    Returns
    -------
    dict
        Digit (``"2"`` .. ``"5"``) → :class:`DigitOutcome`; empty for a one-finger hand.

    Raises
    ------
    JcorError
        A digit that cannot be estimated (the message names it and why).
    """
    from estimate.fingers import digit as digit_of
    from estimate.planes import PlaneMode
    from estimate.trial import EstimateOptions

    geometry = truth.get("digit_geometry") or {}
    if len(geometry) < 2:
        return {}
    out = {}
    for key in sorted(geometry):
        g = geometry[key]
        d = digit_of(int(key))
        planes = {}
        for mode in (PlaneMode.FINGER, PlaneMode.WRIST):
            eopts = EstimateOptions(hand=side, finger_markers=d.markers, plane=mode)
            r, errors = _against_truth(
                traj, true_traj, eopts, g, name=d.name, what=f"the {d.title}"
            )
            planes[str(mode)] = PlaneOutcome(
                plane=str(mode),
                tilt_deg=float(r.plane.tilt_deg),
                rotation_x_deg=float(r.plane.rotation_x_deg),
                **errors,
            )
        out[key] = DigitOutcome(
            digit=d.number,
            name=d.name,
            markers=list(d.markers),
            abduction_deg=float(g["abduction_deg"]),
            mcp_fixed=not g.get("mcp_marker_on_bisector", True),
            true_d_mm=list(g["d_mm"]),
            true_L_mm=list(g["L_mm"]),
            planes=planes,
        )
    return out


def exact_trial(scene: Scene, k: int = 1):
    """Trial ``k`` of ``scene`` from its exact truth, without rendering: the marker tracks in
    the lab and its truth entry as ``truth.json`` holds it (``d_mm``, ``L_mm``,
    ``digit_geometry``, ``centres_wrist_mm``).

    The flexion and the hand's motion are drawn from the trial's seed as
    :func:`synth_render.capture.render_capture` draws them, so that the estimator alone is
    judged on the markers the renderer draws.

    Returns
    -------
    (Trajectory, dict)
    """
    from recon.trajectory import Trajectory
    from synth_render.capture import _streams, placed_in_world
    from synth_render.trial import simulate_trial

    sc = _trial_scene(scene, k)
    body = sc.hand.body()
    streams = _streams(np.random.default_rng(sc.seed))  # as render_capture draws them
    _, rigid = placed_in_world(sc)
    tt = simulate_trial(body, sc.motion, rigid, streams["flexion"], streams["rigid"])
    traj = Trajectory(markers=tt.marker_names, positions=tt.markers_world, rate_hz=tt.rate_hz)
    geometry = body.digit_truth()
    truth = {
        "markers": list(tt.marker_names),
        "d_mm": geometry["2"]["d_mm"],
        "L_mm": geometry["2"]["L_mm"],
        "digit_geometry": geometry,
        "centres_wrist_mm": {str(d): c.tolist() for d, c in tt.centres_wrist.items()},
    }
    return traj, truth


def hidden_outcome(truth: dict, names, err: np.ndarray, measured: np.ndarray):
    """:class:`HiddenOutcome` of one trial, or None when its truth hides no sample.

    Parameters
    ----------
    truth : dict
        ``truth.json``'s ``trial`` entry (``hidden.values`` ``(T, M)`` in ``markers`` order).
    names : list of str
        The reconstructed markers, the columns of ``err`` and ``measured``.
    err : (T, M) float
        3D error of each reconstructed sample, mm (NaN where it has no position).
    measured : (T, M) bool
        Samples the reconstruction measured (not filled).
    """
    entry = truth.get("hidden")
    if not entry or not entry.get("n_samples"):
        return None
    values = np.asarray(entry["values"], dtype=bool)
    cols = [truth["markers"].index(n) for n in names]
    h = values[:, cols]
    if h.shape != err.shape:
        raise JcorError(
            f"validate: truth.json hidden samples {values.shape} do not match the "
            f"reconstruction {err.shape}"
        )
    have = np.isfinite(err)
    given = err[h & have]
    rest = err[~h & have]
    return HiddenOutcome(
        samples=int(h.sum()),
        filled=int((h & have).sum()),
        measured=int((h & measured).sum()),
        rms_mm=float(np.sqrt(np.mean(given**2))) if given.size else float("nan"),
        max_mm=float(given.max()) if given.size else float("nan"),
        rest_rms_mm=float(np.sqrt(np.mean(rest**2))) if rest.size else float("nan"),
    )


def run_validation(
    scene: Scene,
    out_dir: str | os.PathLike,
    options: ValidationOptions | None = None,
    *,
    scene_source: str = "<scene>",
) -> Validation:
    """Run the whole chain on ``scene`` and compare every stage with the truth.

    Raises
    ------
    JcorError
        When a stage fails; the message names the stage. What was written before that stays
        in ``out_dir`` (each file complete: every write is atomic).
    """
    from calib.rigfile import read_rig, write_rig
    from recon.detect import DetectOptions
    from recon.formats import read_trajectory, write_trajectory
    from recon.markerset import builtin_markerset
    from recon.options import ReconOptions
    from recon.pipeline import reconstruct
    from synth_render.capture import render_capture

    opts = options or ValidationOptions()
    if opts.targets is None:
        opts = dataclasses.replace(opts, targets=scene.targets)
    out = Path(out_dir)
    timings: dict[str, float] = {}
    unsynced = measures_offsets(scene, opts)
    if scene.captures.board_frames < 3:
        raise JcorError("validate: the scene needs [captures] board_frames ≥ 3 for intrinsics")
    if opts.calibration is CalibrationTarget.WAND and scene.captures.wand_frames < 10:
        raise JcorError("validate: a wand calibration needs [captures] wand_frames ≥ 10")
    if unsynced and opts.calibration is not CalibrationTarget.WAND:
        raise JcorError(
            "validate: cameras that are not synchronised are calibrated from the wand (the "
            "moving board's views are at different instants in each camera); use "
            "--calibration wand, or --sync off to treat them as in sync"
        )
    if unsynced and scene.captures.static_frames < 1:
        raise JcorError(
            "validate: cameras that are not synchronised take the world frame from the static "
            "board; the scene needs [captures] static_frames ≥ 1"
        )

    t0 = time.perf_counter()
    cal_scene = dataclasses.replace(
        scene, captures=dataclasses.replace(scene.captures, trial=False)
    )
    cal = render_capture(cal_scene, out / "calibration", progress=opts.progress)
    true_rig: Rig = read_rig(cal.rig)
    timings["render calibration"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    cals = None
    try:
        if unsynced:
            cals = calibrate_unsynchronised(out / "calibration", true_rig.names, scene, opts)
            calib = cals.corrected
        else:
            calib = calibrate_from_images(out / "calibration", true_rig.names, scene, opts)
    except JcorError as exc:
        raise JcorError(f"validate: calibration stage failed: {exc}") from exc
    write_rig(out / "calibration" / "calibrated_rig.toml", calib.rig)
    if cals is not None:
        write_rig(out / "calibration" / "uncorrected_rig.toml", cals.uncorrected.rig)
    timings["calibrate"] = time.perf_counter() - t0
    alignment = align_rigs(calib.rig, true_rig)
    cameras = calibration_errors(calib.rig, true_rig, alignment)
    # The calibrated rig's world is the static board's, as the truth's is, so the markers are
    # compared where a user gets them, with no alignment; a rig in its first camera's frame
    # is compared after the camera alignment (whose own error then adds to theirs).
    in_world = calib.rig.metadata.world_frame is WorldFrame.BOARD
    marker_alignment = (
        RigAlignment(RigidTransform.identity(), alignment.scale) if in_world else alignment
    )
    log.info(
        "calibration: RMS %.3f px; pose error ≤ %.3f° / %.3f mm",
        calib.report.rms_px,
        max(c.rotation_deg for c in cameras),
        max(c.position_mm for c in cameras),
    )
    variants: list[tuple[str, Rig, bool]] = []  # (label, rig, synchronise) left uncorrected
    keys: tuple[str, ...] = ()
    un_alignment = None
    if cals is not None:
        variants = [
            ("no sync step, frames paired by number", cals.uncorrected.rig, False),
            ("offsets measured, not applied to the trials", calib.rig, False),
        ]
        keys = ("uncorrected: no sync step", "uncorrected: offsets not applied")
        un_alignment = RigAlignment(
            RigidTransform.identity(), align_rigs(cals.uncorrected.rig, true_rig).scale
        )

    side = scene.hand.side
    markerset = builtin_markerset(markerset_name(scene))
    trials: list[TrialOutcome] = []
    uncorrected: list[list[TrialOutcome]] = [[] for _ in variants]
    failures: list[list[str]] = [[] for _ in variants]
    results: dict[str, list] = {m: [] for m in MODELS}
    truths = []
    timings.update({"render trials": 0.0, "reconstruct": 0.0, "estimate": 0.0})
    for k in range(1, opts.n_trials + 1):
        name = f"trial_{k}"
        t0 = time.perf_counter()
        cap = render_capture(_trial_scene(scene, k), out / "trials" / name, progress=opts.progress)
        timings["render trials"] += time.perf_counter() - t0
        truth = json.loads(Path(cap.truth).read_text())["trial"]
        true_traj = read_trajectory(cap.markers_c3d)

        t0 = time.perf_counter()
        detect = DetectOptions(fit=opts.centroid_fit)
        try:
            rec = reconstruct(
                cap.trial,
                calib.rig,
                markerset,
                ReconOptions(detect=detect, progress=opts.progress, rate_hz=scene.motion.rate_hz),
            )
        except JcorError as exc:
            raise JcorError(f"validate: reconstruction of {name} failed: {exc}") from exc
        write_trajectory(out / "trials" / f"{name}.c3d", rec.trajectory)
        timings["reconstruct"] += time.perf_counter() - t0

        t0 = time.perf_counter()
        outcome, per_model = _trial_outcome(name, rec, true_traj, truth, marker_alignment, side)
        for model in MODELS:
            results[model].append(per_model[model])
        truths.append(np.asarray(truth["centres_wrist_mm"]["2"]))
        trials.append(outcome)
        timings["estimate"] += time.perf_counter() - t0
        log.info(
            "%s: 3D markers %.3f mm RMS; consistent |d| error %s mm",
            name,
            outcome.marker_rms_mm,
            " / ".join(
                "–" if e is None else f"{e:+.3f}"
                for e in outcome.models[LinkModel.CONSISTENT].d_error_mm
            ),
        )
        for v, (label, rig, synchronise) in enumerate(variants):
            t0 = time.perf_counter()
            ropts = ReconOptions(
                detect=detect,
                rate_hz=scene.motion.rate_hz,
                progress=opts.progress,
                synchronise=synchronise,
                allow_missing_markers=True,
            )
            ali = un_alignment if rig is not calib.rig else marker_alignment
            try:  # uncorrected, a chain may lose a marker or the estimate: reported, not fatal
                rec_u = reconstruct(cap.trial, rig, markerset, ropts)
                timings["reconstruct"] += time.perf_counter() - t0
                t0 = time.perf_counter()
                uncorrected[v].append(_trial_outcome(name, rec_u, true_traj, truth, ali, side)[0])
                timings["estimate"] += time.perf_counter() - t0
            except JcorError as exc:
                failures[v].append(f"{name}: {exc}")
                log.warning("%s (%s) failed: %s", name, label, exc)
                continue
            rms = uncorrected[v][-1].marker_rms_mm
            log.info("%s (%s): 3D marker RMS %.3f mm", name, label, rms)
    wand_err = None
    if calib.report.wand_length_error_mean_mm is not None:
        wand_err = (calib.report.wand_length_error_mean_mm, calib.report.wand_length_error_sd_mm)
    timing = None
    if cals is not None:
        rate = cals.sync.rate_hz
        timing = TimingOutcome(
            names=tuple(true_rig.names),
            rate_hz=rate,
            true_offset_frames=[true_rig.time_offset_s(n) * rate for n in true_rig.names],
            offset_frames=[float(x) for x in cals.sync.offset_frames],
            sd_frames=[float(x) for x in cals.sync.sd_frames],
            uncorrected_cameras=calibration_errors(
                cals.uncorrected.rig, true_rig, align_rigs(cals.uncorrected.rig, true_rig)
            ),
            uncorrected_rms_px=float(cals.uncorrected.report.rms_px),
            uncorrected=[
                UncorrectedRun(label, key, runs, failed)
                for (label, _, _), key, runs, failed in zip(
                    variants, keys, uncorrected, failures, strict=True
                )
            ],
            sync=cals.sync,
        )
        log.info(
            "time offsets: %s frames (truth %s)",
            " ".join(f"{x:+.3f}" for x in timing.offset_frames),
            " ".join(f"{x:+.3f}" for x in timing.true_offset_frames),
        )
    return Validation(
        scene_source=scene_source,
        options=opts,
        calibration_method=opts.calibration
        if cals is None
        else f"{opts.calibration}, synchronised",
        calibration_rms_px=float(calib.report.rms_px),
        wand_length_error_mm=wand_err,
        alignment=alignment,
        markers_in_world=in_world,
        cameras=cameras,
        trials=trials,
        timings_s=timings,
        out_dir=out,
        results=results,
        true_centres=truths,
        timing=timing,
    )
