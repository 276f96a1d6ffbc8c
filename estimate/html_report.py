"""The estimate's HTML report: Table 1, the fit of each trial, its figures and a 3D view.

``jcor estimate --report DIR`` writes ``DIR/report.html``, one self-contained page
(:mod:`jcor.html_report`): the paper's Table 1 per finger with each value's standard error,
the fit of each trial (frames, flexion ranges, convergence, link-length spread before and
after, the plane it was measured in), the 95 % intervals, and per trial an interactive 3D
view of the markers and the estimated joint centres of every finger with a time slider, then
per finger Fig. 3 of the paper and the link lengths over time.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path

import numpy as np

from estimate.fingers import digit_of
from estimate.plots import link_lengths_figure, wrist_frame_figure
from estimate.table import COLUMNS, mcp_notes, trial_table
from estimate.trial import FINGER_MARKERS, HAND_MARKERS, TrialResult
from jcor.html_report import (
    MAX_VIEW_FRAMES,
    Cell,
    Page,
    PointGroup,
    number,
    report_path,
    trajectory_view,
    write_page,
)
from recon.trajectory import Trajectory

#: Table 1's column titles with their unit.
TABLE_HEADER = ("trial", *(f"{c} (mm)" for c in COLUMNS))

CENTRE_LABELS = ("C0 tip", "C1 DIP centre", "C2 PIP centre", "C3 MCP centre")

HOW_TO_READ_TABLE = (
    "each trial's cell is the value ± its standard error within the trial (mm; the frames' "
    "correlation in time allowed for); mean and sd are over the trials; weighted is the "
    "inverse-variance weighted mean ± its standard error, which counts only the noise within "
    "each trial (when the trials differ by more than their errors, the sd is the better "
    "measure of the spread); — marks a |d_i| the trial could not identify."
)

HOW_TO_READ_VIEW_LAB = (
    "drag to turn the view, scroll to zoom, move the slider (or press play) to step through "
    "the trial. Grey: each finger's markers, TIP → MCP; blue: the hand markers MCP3, RWRA, "
    "RWRB; red: the estimated joint centres C0 (tip) to C3 (MCP), with their paths over the "
    "trial drawn faintly. Axes in mm, in the lab frame of the trajectory file."
)

HOW_TO_READ_VIEW_WRIST = (
    "drag to turn the view, scroll to zoom, move the slider (or press play) to step through "
    "the trial. Grey: the finger markers, TIP → MCP, in the wrist frame {w}; red: the "
    "estimated joint centres C0 (tip) to C3 (MCP); black, dashed: the true centres. Axes in "
    "mm: x dorsal, y distal, z along the flexion axes."
)

HOW_TO_READ_FIG3 = (
    "the finger markers (dots) and the estimated joint centres (red lines) in the x-y plane "
    "of the wrist frame {w}, mm: x dorsal, y distal. A centre that stays on a short arc while "
    "its markers sweep wide arcs is where the bones rotate; grey polylines are postures "
    "through the trial."
)

HOW_TO_READ_LINKS = (
    "each link's length over time, mm: grey between the markers (it changes as the skin "
    "and the markers' offset from the bone move), red between the estimated centres (constant "
    "when the centres are right; its sd is in the legend); the dotted line is the estimate "
    "|L_i|."
)


def _cell(value: float, se: float, decimals: int = 2) -> str:
    if not np.isfinite(value):
        return "—"
    if not np.isfinite(se):
        return number(value, decimals)
    return f"{value:.{decimals}f} ± {se:.{decimals}f}"


def table1_rows(results: Sequence[TrialResult], decimals: int = 2) -> tuple[list[list], int]:
    """Table 1's rows as text cells: one per trial (``value ± se``), then mean, sd, the
    weighted mean (and, when a column left a trial out, the count). Returns the rows and how
    many of them summarise the trials."""
    table = trial_table(results)
    se = table.se if table.se is not None else np.full_like(table.values, np.nan)
    rows = [
        [name, *(_cell(v, e, decimals) for v, e in zip(vals, errs, strict=True))]
        for name, vals, errs in zip(table.names, table.values, se, strict=True)
    ]
    summary = [
        ["mean", *(number(v, decimals) for v in table.mean)],
        ["sd", *(number(v, decimals) for v in table.sd)],
    ]
    if table.weighted_mean is not None:
        summary.append(
            [
                "weighted mean",
                *(
                    _cell(v, e, decimals)
                    for v, e in zip(table.weighted_mean, table.weighted_se, strict=True)
                ),
            ]
        )
    if np.any(table.counts < len(table.names)):
        summary.append(["trials used", *(int(c) for c in table.counts)])
    return rows + summary, len(summary)


def fit_rows(results: Sequence[TrialResult]) -> list[list]:
    """Per trial: frames used, flexion ranges (°), convergence, cost (mm²), the link-length
    sd between markers and between centres (mm)."""
    rows = []
    for r in results:
        used = int(r.used.sum())
        conv = Cell("yes") if r.converged else Cell(f"no ({r.message})", "missed text")
        rows.append(
            [
                r.name,
                f"{used} of {r.used.size}",
                r.used_filled,
                int(r.rejected.sum()),
                " / ".join(number(v, 0) for v in r.flexion_range_deg),
                conv,
                r.iterations,
                number(r.cost, 3),
                " / ".join(number(v, 2) for v in r.link_sd_before_mm),
                " / ".join(number(v, 3) for v in r.link_sd_after_mm),
                _plane_text(r),
            ]
        )
    return rows


FIT_HEADER = (
    "trial",
    "frames used",
    "of them gap-filled",
    "left out as outliers",
    "flexion range DIP / PIP / MCP (°)",
    "converged",
    "cost evaluations",
    "cost (mm²)",
    "sd of |l1| / |l2| / |l3| between markers (mm)",
    "sd of |L1| / |L2| / |L3| between centres (mm)",
    "flexion plane",
)


def interval_rows(results: Sequence[TrialResult], decimals: int = 2) -> list[list]:
    """Per trial: the 95 % interval (low – high, mm) of each of the six unknowns."""

    def cell(ci) -> str:
        lo, hi = float(ci[0]), float(ci[1])
        if not (np.isfinite(lo) and np.isfinite(hi)):
            return "—"
        return f"{lo:.{decimals}f} – {hi:.{decimals}f}"

    return [[r.name, *(cell(c) for c in (*r.ci95_d_mm, *r.ci95_L_mm))] for r in results]


def finger_title(markers: Sequence[str]) -> str:
    """``index finger (digit 2): TIP2 DIP2 PIP2 MCP2`` for a digit's markers, else the
    markers' names."""
    d = digit_of(markers)
    return d.title if d is not None else "finger " + " ".join(markers)


def _finger_name(markers: Sequence[str]) -> str:
    """``index finger``, or the finger's markers."""
    d = digit_of(markers)
    return d.name if d is not None else "finger " + " ".join(markers)


def _as_list(results) -> list[TrialResult]:
    return [results] if isinstance(results, TrialResult) else list(results)


def trial_view(
    results: TrialResult | Sequence[TrialResult],
    trajectory: Trajectory | None = None,
    *,
    true_centres_wrist=None,
    hand_markers: Sequence[str] = HAND_MARKERS,
    max_frames: int = MAX_VIEW_FRAMES,
):
    """The 3D view of one trial through time (a plotly figure as a dict).

    Parameters
    ----------
    results : TrialResult or sequence of them
        The trial's fingers (each ``TrialResult`` one finger of the same trial).
    trajectory : Trajectory, optional
        The trial as fitted (its markers in the lab, gaps filled as in the fit): each finger's
        markers, the hand markers and the estimated centres (``centres_world``) are then drawn
        in the lab frame. Without it: each finger's markers and centres in the wrist frame {w}.
    true_centres_wrist : (T, 4, 3) float, optional
        The true centres of a single finger, drawn in {w} (synthetic data).
    hand_markers : (3,) str
    max_frames : int
    """
    rs = _as_list(results)
    if not rs:
        raise ValueError("results: need at least one finger")
    first_result = rs[0]
    several = len(rs) > 1

    def label(r: TrialResult, what: str) -> str:
        return f"{_finger_name(r.finger_markers)}: {what}" if several else what

    first = 1
    markers, centres = [], []
    for r in rs:
        if trajectory is not None:
            if trajectory.n_frames != r.used.size:
                raise ValueError(
                    f"trajectory: {trajectory.n_frames} frames, the result {r.used.size}"
                )
            pos = trajectory.select(list(r.finger_markers)).positions
            c = r.centres_world
        else:
            pos, c = r.markers_wrist, r.centres_wrist
        markers.append(
            PointGroup(label(r, "finger markers"), pos, tuple(r.finger_markers), "#7a828c", size=5)
        )
        centres.append(
            PointGroup(
                label(r, f"estimated centres ({r.model})"),
                c,
                CENTRE_LABELS,
                "#d62728",
                symbol="diamond",
                size=4,
                paths=True,
            )
        )
    groups = markers
    if trajectory is not None:
        first = trajectory.first_frame
        held = [m for m in hand_markers if m in trajectory.markers]
        if held:
            groups.append(
                PointGroup(
                    "hand markers",
                    trajectory.select(held).positions,
                    tuple(held),
                    "#2b6cb0",
                    closed=len(held) > 2,
                    size=5,
                )
            )
        axes = ("x lab (mm)", "y lab (mm)", "z lab (mm)")
        where = "lab frame"
    else:
        axes = ("x of {w}, dorsal (mm)", "y of {w}, distal (mm)", "z of {w} (mm)")
        where = "wrist frame {w}"
    groups += centres
    if true_centres_wrist is not None and trajectory is None and not several:
        groups.append(
            PointGroup(
                "true centres",
                true_centres_wrist,
                CENTRE_LABELS,
                "#111111",
                symbol="cross",
                size=3,
                dash="dash",
            )
        )
    return trajectory_view(
        groups,
        rate_hz=first_result.rate_hz,
        title=f"{first_result.name}: markers and joint centres, {where}",
        axis_titles=axes,
        first_frame=first,
        max_frames=max_frames,
    )


def _plane_text(r: TrialResult) -> str:
    """The plane a finger was measured in, in a few words."""
    p = r.plane
    if p.n_frames == 0:
        return "{w}'s x-y plane"
    return f"its own: tilt {p.tilt_deg:.1f}°, {p.out_of_plane_rms_mm:.2f} mm RMS off"


def add_trial(
    page: Page,
    results: TrialResult | Sequence[TrialResult],
    trajectory: Trajectory | None = None,
    *,
    true_centres_wrist=None,
    heading: str | None = None,
    max_frames: int = MAX_VIEW_FRAMES,
) -> None:
    """One trial's section: its 3D view, then per finger Fig. 3 and the link lengths."""
    rs = _as_list(results)
    name = rs[0].name
    page.heading(heading or f"Trial {name}")
    for r in rs:
        page.paragraph(
            f"{finger_title(r.finger_markers)}: {r.used_text} (of {r.used.size} at "
            f"{r.rate_hz:g} Hz); flexion range DIP/PIP/MCP "
            + ", ".join(f"{v:.0f}°" for v in r.flexion_range_deg)
            + f"; flexion plane {_plane_text(r)}; {r.model} model, MCP reference "
            f"{r.mcp_reference}, {r.hand} hand."
        )
    view = trial_view(rs, trajectory, true_centres_wrist=true_centres_wrist, max_frames=max_frames)
    page.plotly(
        view,
        caption=f"{name}: markers and estimated joint centres through the trial (3D)",
        how_to_read=HOW_TO_READ_VIEW_LAB if trajectory is not None else HOW_TO_READ_VIEW_WRIST,
    )
    truth = true_centres_wrist if len(rs) == 1 else None
    for r in rs:
        which = f", {_finger_name(r.finger_markers)}" if len(rs) > 1 else ""
        _embed(
            page,
            wrist_frame_figure(r, true_centres_wrist=truth),
            caption=f"{name}{which}: the finger in the wrist frame (the paper's Fig. 3)",
            how_to_read=HOW_TO_READ_FIG3
            + (" Black dashed lines: the true centres." if truth is not None else ""),
        )
        _embed(
            page,
            link_lengths_figure(r),
            caption=f"{name}{which}: link lengths before and after the estimate",
            how_to_read=HOW_TO_READ_LINKS,
        )


def _embed(page: Page, fig, *, caption: str, how_to_read: str) -> None:
    """A matplotlib figure into the page, then closed."""
    import matplotlib.pyplot as plt

    try:
        page.matplotlib(fig, caption=caption, how_to_read=how_to_read)
    finally:
        plt.close(fig)


def table1_id(markers: Sequence[str]) -> str:
    """The element id of a finger's Table 1: ``table1`` for the index finger (TIP2..MCP2),
    ``table1-TIPn`` for another."""
    return "table1" if tuple(markers) == FINGER_MARKERS else f"table1-{markers[0]}"


def add_table1(page: Page, results: Sequence[TrialResult], title: str | None = None) -> str:
    """One finger's Table 1 (the paper's layout, with standard errors); returns its element
    id (:func:`table1_id`)."""
    markers = results[0].finger_markers
    rows, n_summary = table1_rows(results)
    notes = mcp_notes(results)
    return page.table(
        TABLE_HEADER,
        rows,
        caption=f"Table 1{f', {title}' if title else ''}: joint-centre offsets |d_i| and "
        "internal link lengths |L_i| (mm)",
        note="How to read it: " + HOW_TO_READ_TABLE + "".join(f" {n}." for n in notes),
        summary_rows=n_summary,
        table_id=table1_id(markers),
    )


def by_finger(results: Sequence[TrialResult]) -> dict[tuple[str, ...], list[TrialResult]]:
    """The results grouped by finger (its markers), in the order the fingers first come."""
    out: dict[tuple[str, ...], list[TrialResult]] = {}
    for r in results:
        out.setdefault(tuple(r.finger_markers), []).append(r)
    return out


def estimate_page(
    results: Sequence[TrialResult],
    *,
    command: str,
    inputs: Sequence[str],
    trajectories: Sequence[Trajectory | None] | None = None,
    failed: Sequence[tuple[str, str]] = (),
    created: datetime | None = None,
    max_frames: int = MAX_VIEW_FRAMES,
) -> Page:
    """The estimate's report as a :class:`~jcor.html_report.Page`.

    Parameters
    ----------
    results : sequence of TrialResult
        At least one; a trial with several fingers has one result per finger (the same
        ``name``): each finger gets its own Table 1, each trial one section.
    command : str
        The command line, as typed.
    inputs : sequence of str
        The trial files (and the rename map) read.
    trajectories : sequence of (Trajectory or None), optional
        Per result, the trial as fitted (its markers in the lab, gaps filled as in the fit):
        its 3D view is then in the lab frame, otherwise in the wrist frame.
    failed : sequence of (str, str)
        Trials (or fingers) that could not be used: (file, why).
    created : datetime, optional
    max_frames : int
        Frames of each 3D view's animation at most.
    """
    if not results:
        raise ValueError("results: need at least one trial")
    if trajectories is not None and len(trajectories) != len(results):
        raise ValueError(
            f"trajectories: {len(trajectories)} for {len(results)} results; give one per result"
        )
    first = results[0]
    trials: dict[str, list[int]] = {}
    for k, r in enumerate(results):
        trials.setdefault(r.name, []).append(k)
    fingers = by_finger(results)
    n = len(trials)
    what = ", ".join(_finger_name(m) for m in fingers)
    page = Page(
        title=f"jcor estimate: joint centres of {n} trial{'s' if n != 1 else ''}"
        + (f" ({what})" if len(fingers) > 1 else ""),
        command=command,
        inputs=list(inputs),
        details=[
            ("model", str(first.model)),
            ("hand", str(first.hand)),
            ("MCP reference", str(first.mcp_reference)),
            ("fingers", "; ".join(finger_title(m) for m in fingers)),
            ("units", "mm, degrees, seconds"),
        ],
        created=created,
    )
    page.paragraph(
        "The joint centres of rotation of each finger (DIP, PIP, MCP) estimated from the "
        "markers on the skin, by the method of the paper (Grujic Supuk, Harwin & Zanchi 2004): "
        "|d_i| is the distance from a joint's marker to its centre, |L_i| the length of the "
        "link between two centres."
    )
    if failed:
        page.table(
            ("trial file", "why it is not in the report"),
            [[str(f), Cell(why, "text")] for f, why in failed],
            caption="Trials that could not be used",
            table_id="failed",
        )
    page.heading("Table 1")
    for markers, rs in fingers.items():
        add_table1(page, rs, finger_title(markers) if len(fingers) > 1 else None)
    ordered = [r for rs in fingers.values() for r in rs]
    several = len(fingers) > 1

    def with_finger(header, rows):
        if not several:
            return header, rows
        names = [_finger_name(r.finger_markers) for r in ordered]
        return (header[0], "finger", *header[1:]), [
            [row[0], name, *row[1:]] for row, name in zip(rows, names, strict=True)
        ]

    page.table(
        *with_finger(FIT_HEADER, fit_rows(ordered)),
        caption="The fit of each trial",
        note="How to read it: a joint that flexes less than the minimum range cannot be "
        "identified (its |d_i| is —); the link-length sd between the centres should be far "
        "below that between the markers; cost is eq 14 at the solution; the plane is the one "
        "the finger was measured in (its own flexion plane, or {w}'s x-y plane).",
        table_id="fit",
    )
    page.table(
        *with_finger(TABLE_HEADER, interval_rows(ordered)),
        caption="95 % intervals of each trial's estimates (mm)",
        note="How to read it: the range that holds the true value with 95 % probability, "
        "from the frames' scatter within the trial (Student t); it says nothing about a "
        "marker placed differently in another trial.",
        table_id="intervals",
    )
    for ks in trials.values():
        traj = None if trajectories is None else trajectories[ks[0]]
        add_trial(page, [results[k] for k in ks], traj, max_frames=max_frames)
    return page


def write_estimate_report(folder: str | os.PathLike, results, **kwargs) -> Path:
    """Write :func:`estimate_page` to ``FOLDER/report.html`` atomically; returns its path."""
    return write_page(report_path(folder), estimate_page(results, **kwargs))
