"""One trial: from a Trajectory to the finger in {w}, to the joint centres, with checks.

:func:`prepare_finger` checks the input and puts the finger markers in the wrist frame;
:func:`estimate_trial` runs the optimiser and assembles a :class:`TrialResult`.
Bad input raises :class:`TrialInputError` with a message that names the trial (its file),
the marker and the frame; a fit that did not converge is a result that says so.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from estimate.identifiability import Identifiability, assess, chain_flexion_deg
from estimate.link_models import LinkModel, McpReference
from estimate.optimize import SolverOptions, fit_link_model
from estimate.wrist_frame import Hand, HandCheck, WristFrame, check_hand, wrist_frame
from jcor.errors import JcorError
from recon.trajectory import Trajectory

log = logging.getLogger(__name__)

FINGER_MARKERS = ("TIP2", "DIP2", "PIP2", "MCP2")
HAND_MARKERS = ("MCP3", "RWRA", "RWRB")
# Plausible distance between the styloid markers, mm: outside it the units are wrong.
WRIST_WIDTH_RANGE_MM = (20.0, 200.0)


class TrialInputError(JcorError, ValueError):
    """A trial that cannot be used as given; the message says why and what to do."""


@dataclass(frozen=True, kw_only=True)
class EstimateOptions:
    """Everything :func:`estimate_trial` needs besides the data.

    Attributes
    ----------
    hand : Hand
    solver : SolverOptions
        Model, MCP reference, bounds and tolerances.
    finger_markers : (4,) str
        Names of the tip, DIP, PIP and MCP markers (default the index finger's).
    hand_markers : (3,) str
        Names of MCP3, RWRA and RWRB.
    min_frames : int
        Fewer usable frames than this is an error.
    min_flexion_range_deg, max_se_mm : float
        Identifiability thresholds (see :mod:`estimate.identifiability`).
    reject_outliers : bool
        Leave out frames whose worst link-length residual exceeds
        ``max(outlier_floor_mm, outlier_k × robust sd)`` of all residuals, and fit again (at
        most ``max_rejection_rounds`` times). A mislabelled or badly triangulated marker
        breaks the link lengths of that frame by millimetres; one such frame pulls a
        least-squares fit. The frames left out are reported in ``TrialResult.rejected``.
    outlier_k, outlier_floor_mm : float
    max_rejection_rounds : int
    """

    hand: Hand = Hand.RIGHT
    solver: SolverOptions = field(default_factory=SolverOptions)
    finger_markers: tuple[str, str, str, str] = FINGER_MARKERS
    hand_markers: tuple[str, str, str] = HAND_MARKERS
    min_frames: int = 10
    min_flexion_range_deg: float = 15.0
    max_se_mm: float = 2.0
    reject_outliers: bool = True
    outlier_k: float = 5.0
    outlier_floor_mm: float = 1.0
    max_rejection_rounds: int = 3

    def __post_init__(self) -> None:
        object.__setattr__(self, "hand", Hand(self.hand))
        if len(self.finger_markers) != 4 or len(self.hand_markers) != 3:
            raise ValueError("finger_markers needs 4 names and hand_markers 3")
        if self.min_frames < 2:
            raise ValueError(f"min_frames: must be ≥ 2, got {self.min_frames}")


@dataclass(frozen=True)
class FingerInWrist:
    """A trial's finger in {w}.

    Attributes
    ----------
    frame : WristFrame
        Over all T frames (NaN where a hand marker is missing).
    markers_wrist : (T, 4, 3) float
        TIP2, DIP2, PIP2, MCP2 in {w}.
    used : (T,) bool
        Frames where all seven markers are present and {w} is defined.
    hand_check : HandCheck
    """

    frame: WristFrame
    markers_wrist: np.ndarray
    used: np.ndarray
    hand_check: HandCheck


def _trial_label(traj: Trajectory, name: str | None) -> str:
    if name:
        return name
    return str(traj.source) if traj.source is not None else "trial"


def prepare_finger(traj: Trajectory, options: EstimateOptions, name: str | None = None):
    """Check a trial and put its finger markers into {w}.

    Raises
    ------
    TrialInputError
        For a missing marker, a marker with no samples, implausible units (e.g. metres), or
        fewer than ``options.min_frames`` usable frames. (Non-finite values never reach here:
        :class:`recon.trajectory.Trajectory` refuses them, naming the frame and marker.)
    """
    label = _trial_label(traj, name)
    names = (*options.finger_markers, *options.hand_markers)
    missing = [m for m in names if m not in traj.markers]
    if missing:
        raise TrialInputError(
            f"{label}: missing marker{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
            f"(the trial has {', '.join(traj.markers) or 'no markers'}); the estimate needs "
            f"{', '.join(names)}"
        )
    sub = traj.select(names).positions  # finite or NaN: Trajectory refuses infinities
    present = np.isfinite(sub).all(axis=2)
    for m, marker in enumerate(names):
        if not present[:, m].any():
            raise TrialInputError(f"{label}: marker {marker} has no valid samples")
    finger, (mcp3, rwra, rwrb) = sub[:, :4], sub[:, 4:].transpose(1, 0, 2)
    width = np.linalg.norm(rwra - rwrb, axis=1)
    median_width = float(np.nanmedian(width))
    lo, hi = WRIST_WIDTH_RANGE_MM
    if not lo <= median_width <= hi:
        unit_hint = ""
        if median_width < 1.0:
            unit_hint = (
                " The data look like metres: multiply by 1000 (or read with --convert-units)."
            )
        elif median_width < lo:
            unit_hint = " The data look like centimetres: multiply by 10."
        raise TrialInputError(
            f"{label}: the wrist markers RWRA–RWRB are {median_width:.4g} apart, implausible "
            f"for millimetres (expected {lo:g}–{hi:g} mm).{unit_hint}"
        )
    frame = wrist_frame(rwra, rwrb, mcp3, options.hand)
    markers_wrist = frame.to_wrist(finger)
    used = present.all(axis=1) & np.isfinite(markers_wrist).all(axis=(1, 2))
    n_used = int(used.sum())
    if n_used < options.min_frames:
        raise TrialInputError(
            f"{label}: only {n_used} of {traj.n_frames} frames have all of {', '.join(names)} "
            f"(at least {options.min_frames} needed); fill the gaps (--max-gap) or use a "
            "longer trial"
        )
    hand_check = check_hand(markers_wrist[:, 0], options.hand)
    if hand_check.agrees is False:
        log.warning("%s: %s", label, hand_check.message)
    return FingerInWrist(frame, markers_wrist, used, hand_check)


@dataclass(frozen=True, kw_only=True)
class TrialResult:
    """Joint centres of one trial.

    Attributes
    ----------
    name : str
    model : LinkModel
    mcp_reference : McpReference
    hand : Hand
    d_mm : tuple of (float or None)
        |d_1|, |d_2|, |d_3|; None for a joint that is not identifiable from this trial.
    d_fit_mm : (3,) float
        The solver's values, including the unidentifiable ones (do not report those).
    L_mm : (3,) float
    identifiability : Identifiability
    flexion_deg : (T, 3) float
        Signed joint flexion of DIP, PIP, MCP between the estimated centres' links (NaN at
        unused frames); positive is flexion.
    markers_wrist : (T, 4, 3) float
        TIP2, DIP2, PIP2, MCP2 in {w} (the input of the fit, and of the paper's Fig. 3).
    rate_hz : float
        The trial's frame rate.
    centres_wrist, centres_world : (T, 4, 3) float
        C_0 (TIP) .. C_3 (MCP) in {w} and in the lab, mm, NaN at unused frames. In {w} a
        centre's z is that of its marker (the method is planar).
    lengths_before, lengths_after : (T, 3) float
        Marker link lengths |l_i(t)| and internal link lengths |L_i(t)|, mm.
    link_sd_before_mm, link_sd_after_mm : (3,) float
        Their sd over the used frames.
    cost : float
        Eq 14 at the solution, mm².
    iterations : int
        Cost evaluations by the solver.
    converged : bool
    message : str
    used : (T,) bool
        Frames that entered the final fit.
    rejected : (T,) bool
        Complete frames left out as outliers (see ``EstimateOptions.reject_outliers``).
    at_upper_bound : (6,) bool
    hand_check : HandCheck
    """

    name: str
    model: LinkModel
    mcp_reference: McpReference
    hand: Hand
    d_mm: tuple[float | None, float | None, float | None]
    d_fit_mm: np.ndarray
    L_mm: np.ndarray
    identifiability: Identifiability
    flexion_deg: np.ndarray
    markers_wrist: np.ndarray
    rate_hz: float
    centres_wrist: np.ndarray
    centres_world: np.ndarray
    lengths_before: np.ndarray
    lengths_after: np.ndarray
    link_sd_before_mm: np.ndarray
    link_sd_after_mm: np.ndarray
    cost: float
    iterations: int
    converged: bool
    message: str
    used: np.ndarray
    rejected: np.ndarray
    at_upper_bound: np.ndarray
    hand_check: HandCheck

    @property
    def flexion_range_deg(self) -> np.ndarray:
        return self.identifiability.flexion_range_deg


def _fit_rejecting_outliers(finger: FingerInWrist, opts: EstimateOptions, label: str):
    """Fit eq 14, then refit without frames whose link lengths break (see EstimateOptions)."""
    used = finger.used.copy()
    rejected = np.zeros_like(used)
    fit = fit_link_model(finger.markers_wrist[used][:, :, :2], opts.solver)
    rounds = opts.max_rejection_rounds if opts.reject_outliers else 0
    for _ in range(rounds):
        residual = fit.L_mm[None, :] - fit.links.lengths  # (U, 3)
        centred = residual - np.median(residual, axis=0)
        robust_sd = 1.4826 * float(np.median(np.abs(centred)))
        limit = max(opts.outlier_floor_mm, opts.outlier_k * robust_sd)
        bad = np.abs(centred).max(axis=1) > limit
        if not bad.any() or used.sum() - bad.sum() < opts.min_frames:
            break
        frames = np.flatnonzero(used)[bad]
        used[frames] = False
        rejected[frames] = True
        fit = fit_link_model(finger.markers_wrist[used][:, :, :2], opts.solver)
    if rejected.any():
        log.warning(
            "%s: left out %d frames whose link lengths break by more than %.1f mm (first: "
            "frame index %d); check the labelling there",
            label,
            int(rejected.sum()),
            limit,
            int(np.flatnonzero(rejected)[0]),
        )
    return used, rejected, fit


def estimate_trial(
    traj: Trajectory, options: EstimateOptions | None = None, name: str | None = None
) -> TrialResult:
    """Estimate |d_i|, |L_i| and the joint-centre tracks of one flexion-extension trial.

    Parameters
    ----------
    traj : Trajectory
        Needs the four finger markers and the three hand markers, in mm. Frames where any of
        them is missing are left out (fill short gaps first with ``recon.gapfill``).
    options : EstimateOptions
    name : str, optional
        Label for tables and messages (default: the source file).

    Returns
    -------
    TrialResult
    """
    opts = options or EstimateOptions()
    label = _trial_label(traj, name)
    finger = prepare_finger(traj, opts, label)
    used, rejected, fit = _fit_rejecting_outliers(finger, opts, label)
    if not fit.converged:
        log.warning("%s: the optimiser did not converge (%s)", label, fit.message)
    T = traj.n_frames
    flex = np.full((T, 3), np.nan)
    flex[used] = chain_flexion_deg(fit.links.centres, opts.solver.mcp_reference)
    ident = assess(
        flex[used],
        fit.links,
        fit.L_mm,
        min_range_deg=opts.min_flexion_range_deg,
        max_se_mm=opts.max_se_mm,
    )
    for reason in ident.reasons:
        if reason:
            log.warning("%s: %s", label, reason)
    names = ("|d_1|", "|d_2|", "|d_3|", "|L_1|", "|L_2|", "|L_3|")
    for k in np.flatnonzero(fit.at_upper_bound):
        log.warning(
            "%s: %s ended on its upper bound; raise the bound if that is real", label, names[k]
        )
    centres = np.full((T, 4, 3), np.nan)
    centres[used, :, :2] = fit.links.centres
    centres[used, :, 2] = finger.markers_wrist[used, :, 2]
    before = np.full((T, 3), np.nan)
    links = finger.markers_wrist[:, 1:, :2] - finger.markers_wrist[:, :-1, :2]
    before[used] = np.linalg.norm(links[used], axis=2)
    after = np.full((T, 3), np.nan)
    after[used] = fit.links.lengths
    d_report = tuple(
        float(v) if ok else None for v, ok in zip(fit.d_mm, ident.identifiable, strict=True)
    )
    return TrialResult(
        name=label,
        model=opts.solver.model,
        mcp_reference=opts.solver.mcp_reference,
        hand=opts.hand,
        d_mm=d_report,
        d_fit_mm=fit.d_mm,
        L_mm=fit.L_mm,
        identifiability=ident,
        flexion_deg=flex,
        markers_wrist=finger.markers_wrist,
        rate_hz=traj.rate_hz,
        centres_wrist=centres,
        centres_world=finger.frame.to_world(centres),
        lengths_before=before,
        lengths_after=after,
        link_sd_before_mm=np.nanstd(before, axis=0, ddof=1),
        link_sd_after_mm=np.nanstd(after, axis=0, ddof=1),
        cost=fit.cost,
        iterations=fit.evaluations,
        converged=fit.converged,
        message=fit.message,
        used=used,
        rejected=rejected,
        at_upper_bound=fit.at_upper_bound,
        hand_check=finger.hand_check,
    )
