"""One trial: from a Trajectory to the finger in {w}, to the joint centres, with checks.

:func:`prepare_finger` checks the input and puts the finger markers in the wrist frame;
:func:`estimate_trial` runs the optimiser and assembles a :class:`TrialResult`.
Bad input raises :class:`TrialInputError` with a message that names the trial (its file),
the marker and the frame; a fit that did not converge is a result that says so.
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass, field
from enum import StrEnum
from functools import cached_property

import numpy as np

from estimate.identifiability import Identifiability, assess, chain_flexion_deg
from estimate.link_models import LinkModel, McpReference
from estimate.optimize import FitResult, SolverOptions, fit_fixed_mcp, fit_link_model
from estimate.planes import FlexionPlane, PlaneMode, finger_plane, wrist_plane
from estimate.uncertainty import FitUncertainty, fit_uncertainty
from estimate.wrist_frame import Hand, HandCheck, WristFrame, check_hand, wrist_frame
from jcor.errors import JcorError
from jcor.options import NON_NEGATIVE, POSITIVE, at_least, check_ranges
from jcor.shapes import check_shape
from recon.trajectory import Trajectory, missing_marker_text

log = logging.getLogger(__name__)

FINGER_MARKERS = ("TIP2", "DIP2", "PIP2", "MCP2")
HAND_MARKERS = ("MCP3", "RWRA", "RWRB")
# Plausible distance between the styloid markers, mm: outside it the units are wrong.
WRIST_WIDTH_RANGE_MM = (20.0, 200.0)


class TrialInputError(JcorError, ValueError):
    """A trial that cannot be used as given; the message says why and what to do."""


class HandCheckMode(StrEnum):
    """What a disagreement between ``--hand`` and the data does."""

    ERROR = "error"
    WARN = "warn"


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
    hand_check : HandCheckMode
        ``error`` (default): stop when the fingertip flexes dorsal in {w}, i.e. the data look
        like the other hand, or RWRA and RWRB are swapped (see
        :func:`estimate.wrist_frame.check_hand`); ``warn``: log it and fit anyway.
    check_marker_order : bool
        Stop when the finger markers do not run MCP → PIP → DIP → TIP from the hand (a label
        swapped for the whole trial); see :func:`finger_order`.
    order_frames_fraction : float
        The share of frames, the straightest ones, in which the order is judged: in a
        straight finger the markers' order along it is unambiguous, in a fist it is not.
    use_filled : bool
        Use gap-filled samples (``Trajectory.filled``) like measured ones (the default; the
        result counts the frames used that hold one). False leaves them out: a frame with a
        filled sample among the seven markers is not used.
    plane : PlaneMode
        Where the planar fit measures the finger: ``finger`` (default), the finger's own
        flexion plane fitted in {w} to its markers over the frames used
        (:func:`estimate.planes.finger_plane`); ``wrist``, the x-y plane of {w} (the paper's
        projection). A finger whose plane cannot be fitted (its markers on a line: it did
        not flex) falls back to ``wrist`` with a warning.

    A finger whose MCP marker is one of ``hand_markers`` (the middle finger's MCP3, which
    defines {w}) has its MCP marker fixed in {w}: it does not ride on the joint. Its MCP
    centre is then a constant point of the finger's plane (the metacarpal is rigid with the
    hand), fitted as two unknowns in place of |d_3| (:func:`estimate.optimize.fit_fixed_mcp`);
    |d_3| is reported as that point's distance from the marker.
    """

    hand: Hand = Hand.RIGHT
    solver: SolverOptions = field(default_factory=SolverOptions)
    finger_markers: tuple[str, str, str, str] = FINGER_MARKERS
    hand_markers: tuple[str, str, str] = HAND_MARKERS
    min_frames: int = field(default=10, metadata={"range": at_least(2)})
    min_flexion_range_deg: float = field(default=15.0, metadata={"range": NON_NEGATIVE})
    max_se_mm: float = field(default=2.0, metadata={"range": POSITIVE})
    reject_outliers: bool = True
    outlier_k: float = field(default=5.0, metadata={"range": POSITIVE})
    outlier_floor_mm: float = field(default=1.0, metadata={"range": NON_NEGATIVE})
    max_rejection_rounds: int = field(default=3, metadata={"range": at_least(0)})
    hand_check: HandCheckMode = HandCheckMode.ERROR
    check_marker_order: bool = True
    order_frames_fraction: float = 0.25
    use_filled: bool = True
    plane: PlaneMode = PlaneMode.FINGER

    def __post_init__(self) -> None:
        object.__setattr__(self, "hand", Hand(self.hand))
        object.__setattr__(self, "plane", PlaneMode(self.plane))
        object.__setattr__(self, "hand_check", HandCheckMode(self.hand_check))
        if not 0.0 < self.order_frames_fraction <= 1.0:
            raise ValueError(
                f"order_frames_fraction: must be in (0, 1], got {self.order_frames_fraction}"
            )
        if len(self.finger_markers) != 4 or len(self.hand_markers) != 3:
            raise ValueError("finger_markers needs 4 names and hand_markers 3")
        check_ranges(self)

    @property
    def mcp_fixed(self) -> bool:
        """The finger's MCP marker is a hand marker, fixed in {w} (see the class docstring)."""
        return self.finger_markers[3] in self.hand_markers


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
    filled : (T,) bool
        Frames where one of the seven markers holds a gap-filled sample.
    plane : FlexionPlane
        The plane the planar fit measures the finger in (``EstimateOptions.plane``).
    """

    frame: WristFrame
    markers_wrist: np.ndarray
    used: np.ndarray
    hand_check: HandCheck
    filled: np.ndarray
    plane: FlexionPlane = field(default_factory=wrist_plane)

    @cached_property
    def markers_plane(self) -> np.ndarray:
        """(T, 4, 2) the markers' 2D coordinates in :attr:`plane` (the fit's input; computed
        once)."""
        return self.plane.to_plane(self.markers_wrist)


def trial_label(traj: Trajectory, name: str | None) -> str:
    """A trial's label for tables and messages: ``name``, else its source file."""
    if name:
        return name
    return str(traj.source) if traj.source is not None else "trial"


# Every order of the four finger markers (indices into MCP, PIP, DIP, TIP).
_ORDERS = np.array(list(itertools.permutations(range(4))))


def finger_order(chain_wrist, *, frames_fraction: float = 0.25) -> tuple[tuple[int, ...], float]:
    """The order in which four finger markers run from the hand to the tip, from the data.

    In each frame the order is the shortest path through the four points, started at its end
    nearer the origin of {w} (the wrist). The frames judged are the straightest
    ``frames_fraction`` of them (the path's end-to-end distance over its length): in an extended
    finger the markers lie nearly on a line, so the shortest path is the finger, whatever the
    labels; in a fist the tip can come back near the knuckle and the order is not clear.

    Parameters
    ----------
    chain_wrist : (T, 4, 3) float
        The markers labelled MCP, PIP, DIP, TIP (in this order) in {w}, mm; frames with NaN
        are skipped.
    frames_fraction : float

    Returns
    -------
    order : (4,) int
        The most common order over the frames judged: ``order[k]`` is the index (into the
        labelled MCP, PIP, DIP, TIP) of the k-th marker from the hand; ``(0, 1, 2, 3)`` when
        the labels are in order.
    share : float
        The share of the judged frames that show that order.
    """
    P = check_shape("chain_wrist", chain_wrist, (None, 4, 3))
    P = P[np.isfinite(P).all(axis=(1, 2))]
    if len(P) == 0:
        return (0, 1, 2, 3), 0.0
    Q = P[:, _ORDERS]  # (T, 24, 4, 3)
    length = np.linalg.norm(np.diff(Q, axis=2), axis=-1).sum(axis=-1)  # (T, 24)
    best = np.argmin(length, axis=1)
    path = Q[np.arange(len(P)), best]  # (T, 4, 3)
    chord = np.linalg.norm(path[:, -1] - path[:, 0], axis=-1)
    straight = chord / np.maximum(length[np.arange(len(P)), best], 1e-12)
    orders = _ORDERS[best]
    reverse = np.linalg.norm(path[:, 0], axis=-1) > np.linalg.norm(path[:, -1], axis=-1)
    orders[reverse] = orders[reverse, ::-1]
    n = max(1, int(np.ceil(frames_fraction * len(P))))
    judged = orders[np.argsort(-straight, kind="stable")[:n]]
    found, counts = np.unique(judged, axis=0, return_counts=True)
    k = int(np.argmax(counts))
    return tuple(int(i) for i in found[k]), float(counts[k] / n)


def _order_message(label: str, names: tuple[str, ...], order: tuple[int, ...], share: float):
    """The error for finger markers out of order; ``names`` are MCP, PIP, DIP, TIP."""
    wrong = [k for k in range(4) if order[k] != k]
    seen = " → ".join(names[i] for i in order)
    if len(wrong) == 2:
        a, b = (names[k] for k in sorted(wrong, reverse=True))
        what = (
            f"{a} and {b} look swapped for the whole trial: in {share:.0%} of the straightest "
            f"frames the markers run {seen} from the hand. Relabel {a} and {b} in the file "
            f"(swap their names) and run again"
        )
    else:
        what = (
            f"the finger markers are out of order for the whole trial: in {share:.0%} of the "
            f"straightest frames they run {seen} from the hand, not "
            f"{' → '.join(names)}. Fix their labels in the file and run again"
        )
    return f"{label}: {what}"


def prepare_finger(traj: Trajectory, options: EstimateOptions, name: str | None = None):
    """Check a trial and put its finger markers into {w}.

    Raises
    ------
    TrialInputError
        For a missing marker, a marker with no samples, implausible units (e.g. metres),
        fewer than ``options.min_frames`` usable frames, finger markers out of order (a swap
        of labels), or data that look like the other hand (unless ``options.hand_check`` is
        ``warn``). (Non-finite values never reach here:
        :class:`recon.trajectory.Trajectory` refuses them, naming the frame and marker.)
    """
    label = trial_label(traj, name)
    # unique: the middle finger's MCP marker is the hand's MCP3
    names = tuple(dict.fromkeys((*options.finger_markers, *options.hand_markers)))
    missing = [m for m in names if m not in traj.markers]
    if missing:
        raise TrialInputError(
            f"{label}: {missing_marker_text(missing, traj.markers)}; the estimate "
            f"needs {', '.join(names)}"
        )
    chosen = traj.select(names)
    sub = np.array(chosen.positions)  # finite or NaN: Trajectory refuses infinities
    present = np.isfinite(sub).all(axis=2)
    filled_samples = (
        np.zeros(present.shape, bool) if chosen.filled is None else chosen.filled & present
    )
    if not options.use_filled and filled_samples.any():
        log.info(
            "%s: %d gap-filled samples left out (%s)",
            label,
            int(filled_samples.sum()),
            ", ".join(
                f"{m} {int(n)}" for m, n in zip(names, filled_samples.sum(axis=0), strict=True) if n
            ),
        )
        present &= ~filled_samples
        sub[filled_samples] = np.nan
    for m, marker in enumerate(names):
        if not present[:, m].any():
            if not options.use_filled and filled_samples[:, m].any():
                raise TrialInputError(
                    f"{label}: marker {marker} has only gap-filled samples, which --no-filled "
                    "leaves out; estimate with them, or fill less (--fill-tolerance)"
                )
            raise TrialInputError(f"{label}: marker {marker} has no valid samples")
    finger = sub[:, [names.index(m) for m in options.finger_markers]]
    mcp3, rwra, rwrb = sub[:, [names.index(m) for m in options.hand_markers]].transpose(1, 0, 2)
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
    if options.check_marker_order:
        chain = markers_wrist[used][:, ::-1]  # MCP, PIP, DIP, TIP
        order, share = finger_order(chain, frames_fraction=options.order_frames_fraction)
        if order != (0, 1, 2, 3):
            names_up = tuple(reversed(options.finger_markers))
            raise TrialInputError(_order_message(label, names_up, order, share))
    hand_check = check_hand(markers_wrist[:, 0], options.hand)
    if hand_check.agrees is False:
        if options.hand_check is HandCheckMode.ERROR:
            raise TrialInputError(
                f"{label}: {hand_check.message} (or pass --hand-check warn to fit anyway)"
            )
        log.warning("%s: %s", label, hand_check.message)
    plane = wrist_plane()
    if options.plane is PlaneMode.FINGER:
        fitted = np.where(used[:, None, None], markers_wrist, np.nan)
        try:
            plane = finger_plane(fitted, PlaneMode.FINGER)
        except ValueError as exc:
            log.warning(
                "%s: %s: the finger's flexion plane is not defined (%s); measuring it in "
                "the wrist's x-y plane instead",
                label,
                " ".join(options.finger_markers),
                str(exc).removeprefix("markers_wrist: "),
            )
    return FingerInWrist(frame, markers_wrist, used, hand_check, filled_samples.any(axis=1), plane)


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
    filled : (T,) bool or None
        Frames whose markers include a gap-filled sample (see ``used_filled``).
    se_d_mm, se_L_mm : (3,) float
        Standard errors of |d_i| and |L_i| allowing for the frames' correlation in time
        (:mod:`estimate.uncertainty`); NaN for a |d_i| that is not identifiable.
    ci95_d_mm, ci95_L_mm : (3, 2) float
        Their 95 % intervals (low, high), mm; NaN for a |d_i| that is not identifiable.
    uncertainty : FitUncertainty or None
        The full figures (naive SE, correlation time, blocks) for all six unknowns.
    finger_markers : (4,) str
        The finger's TIP, DIP, PIP and MCP markers (``markers_wrist``'s rows).
    plane_mode : PlaneMode
        The mode the fit was asked for (``EstimateOptions.plane``).
    plane : FlexionPlane
        The plane the finger was measured in: its ``normal`` in {w}, ``tilt_deg`` against
        {w}'s x-y plane, ``rotation_x_deg`` (abduction about {w}'s x) and
        ``out_of_plane_rms_mm`` (the markers' RMS distance from it; 0 for the wrist plane).
    mcp_fixed : bool
        The MCP marker is a hand marker, fixed in {w}, and the MCP centre was fitted as a
        constant point of the plane (``EstimateOptions``); |d_3| is its distance from the
        marker.
    mcp_centre_wrist : (3,) float or None
        That constant MCP centre in {w}, mm (at the marker's mean height above the plane);
        None unless ``mcp_fixed``.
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
    filled: np.ndarray | None = None
    se_d_mm: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    se_L_mm: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    ci95_d_mm: np.ndarray = field(default_factory=lambda: np.full((3, 2), np.nan))
    ci95_L_mm: np.ndarray = field(default_factory=lambda: np.full((3, 2), np.nan))
    uncertainty: FitUncertainty | None = None
    finger_markers: tuple[str, str, str, str] = FINGER_MARKERS
    plane_mode: PlaneMode = PlaneMode.WRIST
    plane: FlexionPlane = field(default_factory=wrist_plane)
    mcp_fixed: bool = False
    mcp_centre_wrist: np.ndarray | None = None

    @property
    def flexion_range_deg(self) -> np.ndarray:
        return self.identifiability.flexion_range_deg

    @property
    def used_filled(self) -> int:
        """Frames used in the fit whose markers include a gap-filled sample."""
        return 0 if self.filled is None else int((self.used & self.filled).sum())

    @property
    def used_text(self) -> str:
        """``used 712 frames, 30 of them with gap-filled markers``."""
        n = int(self.used.sum())
        text = f"used {n} frame{'s' if n != 1 else ''}"
        return text + f", {self.used_filled} of them with gap-filled markers"


def _fit(markers_plane: np.ndarray, opts: EstimateOptions) -> FitResult:
    """Eq 14 on the used frames' 2D markers (T, 4, 2): the MCP centre fixed in the plane for
    a finger whose MCP marker is a hand marker."""
    if opts.mcp_fixed:
        return fit_fixed_mcp(markers_plane, opts.solver)
    return fit_link_model(markers_plane, opts.solver)


def _fit_rejecting_outliers(finger: FingerInWrist, opts: EstimateOptions, label: str):
    """Fit eq 14, then refit without frames whose link lengths break (see EstimateOptions)."""
    used = finger.used.copy()
    rejected = np.zeros_like(used)
    markers_plane = finger.markers_plane
    fit = _fit(markers_plane[used], opts)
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
        fit = _fit(markers_plane[used], opts)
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
    label = trial_label(traj, name)
    finger = prepare_finger(traj, opts, label)
    used, rejected, fit = _fit_rejecting_outliers(finger, opts, label)
    if not fit.converged:
        log.warning("%s: the optimiser did not converge (%s)", label, fit.message)
    T = traj.n_frames
    flex = np.full((T, 3), np.nan)
    flex[used] = chain_flexion_deg(fit.links.centres, opts.solver.mcp_reference)
    unc = fit_uncertainty(fit.links, np.r_[fit.d_mm, fit.L_mm], frames=np.flatnonzero(used))
    ident = assess(
        flex[used],
        unc,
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
    plane = finger.plane
    centres = np.full((T, 4, 3), np.nan)
    # back into {w}, each centre at its marker's height above the plane (its z in mode wrist)
    centres[used] = plane.to_wrist(fit.links.centres, plane.height(finger.markers_wrist[used]))
    before = np.full((T, 3), np.nan)
    markers_plane = finger.markers_plane
    links = markers_plane[:, 1:] - markers_plane[:, :-1]
    before[used] = np.linalg.norm(links[used], axis=2)
    mcp_centre = None
    if fit.mcp_centre_mm is not None:
        height = float(np.mean(plane.height(finger.markers_wrist[used, 3])))
        mcp_centre = plane.to_wrist(fit.mcp_centre_mm, height)
    after = np.full((T, 3), np.nan)
    after[used] = fit.links.lengths
    d_report = tuple(
        float(v) if ok else None for v, ok in zip(fit.d_mm, ident.identifiable, strict=True)
    )
    result = TrialResult(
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
        filled=finger.filled,
        se_d_mm=np.where(ident.identifiable, unc.se_d_mm, np.nan),
        se_L_mm=unc.se_L_mm.copy(),
        ci95_d_mm=np.where(ident.identifiable[:, None], unc.ci_d_mm, np.nan),
        ci95_L_mm=unc.ci_L_mm.copy(),
        uncertainty=unc,
        finger_markers=tuple(opts.finger_markers),
        plane_mode=opts.plane,
        plane=plane,
        mcp_fixed=opts.mcp_fixed,
        mcp_centre_wrist=mcp_centre,
    )
    # The caller reports it (jcor estimate prints it per trial): a debug line here.
    log.debug("%s: %s", label, result.used_text)
    return result
