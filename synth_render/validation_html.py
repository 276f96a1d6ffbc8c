"""The validation's HTML report: the verdict, every stage against its truth, the figures and
each trial's joint centres in 3D beside the true ones.

``jcor validate --report DIR`` writes ``DIR/report.html``, one self-contained page
(:mod:`jcor.html_report`) with the tables of ``report.md`` (the verdict per stage, the time
offsets, the calibration per camera, the 3D markers, the paper's Table 1 per model with the
truth, the joint-centre error, the timings), its figures embedded, and per trial an
interactive 3D view of the finger markers, the estimated and the true joint centres in the
wrist frame {w} with a time slider.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path

import numpy as np

from estimate.html_report import add_trial
from estimate.link_models import LinkModel
from jcor.html_report import MAX_VIEW_FRAMES, Cell, Page, report_path, write_page
from synth_render.validate import MODELS, Validation
from synth_render.validation_report import (
    CHAIN_COLUMNS,
    HIDDEN_COLUMNS,
    OFFSET_COLUMNS,
    chain_rows,
    diagnosis,
    hidden_rows,
    offset_rows,
    stage_summary,
    targets_text,
)

JOINTS = ("DIP", "PIP", "MCP")
TABLE1_HEADER = ("trial", *(f"|{q}{i}| (mm)" for q in "dL" for i in (1, 2, 3)))

HOW_TO_READ_PIPELINE = (
    "one panel per stage, each against its truth: the calibrated cameras' rotation (°) and "
    "position (mm) errors, each marker's 3D RMS error (mm; whiskers: the range over trials) and "
    "each joint centre's RMS error in the wrist frame (mm) for both models; dotted lines are "
    "the targets. The first stage above its target is where the accuracy was lost."
)

HOW_TO_READ_SYNC = (
    "per camera, the epipolar residual (px) against the time offset tried (frames): whole "
    "frames above, the fine grid below; the red line is the offset measured, the band ± 2 sd."
)

HOW_TO_READ_FIG3 = (
    "the finger markers (dots) and the estimated joint centres (red) in the x-y plane of the "
    "wrist frame {w}, mm, with the true centres dashed: where the red lines leave the dashed "
    "ones, the estimate is off (the paper model's bias shows here)."
)


def verdict_rows(v: Validation) -> list[list]:
    """The verdict per stage: figure with its unit, target, met / missed / reported."""
    rows = []
    for r in stage_summary(v):
        verdict = {
            True: Cell("met", "met text"),
            False: Cell("missed", "missed text"),
            None: Cell("reported", "text"),
        }[r["met"]]
        target = "—" if r["target"] is None else f"≤ {r['target']:g} {r['unit']}"
        rows.append([r["stage"], _value(r["value"], r["unit"]), target, verdict])
    return rows


def _value(value, unit: str, decimals: int = 3) -> str:
    if value is None or not np.isfinite(value):
        return "—"
    return f"{value:.{decimals}f} {unit}"


def _n(value):
    """A number for a table cell (None, shown as —, where it is missing)."""
    return None if value is None or not np.isfinite(value) else float(value)


def table1_rows(v: Validation, model: LinkModel) -> list[list]:
    """The paper's Table 1 for one model: a row per trial, then mean, sd, truth and
    mean − truth (mm)."""
    ests = np.array(
        [
            [np.nan if x is None else x for x in tr.models[model].d_mm]
            + list(tr.models[model].L_mm)
            for tr in v.trials
        ],
        dtype=float,
    )
    truth = np.array(list(v.trials[0].true_d_mm) + list(v.trials[0].true_L_mm), dtype=float)
    n = np.isfinite(ests).sum(axis=0)
    mean = np.array([np.nanmean(c) if k else np.nan for c, k in zip(ests.T, n, strict=True)])
    sd = np.array(
        [np.nanstd(c, ddof=1) if k > 1 else np.nan for c, k in zip(ests.T, n, strict=True)]
    )
    rows = [[tr.name, *(_n(x) for x in row)] for tr, row in zip(v.trials, ests, strict=True)]
    for label, row in (
        ("mean", mean),
        ("sd", sd),
        ("truth", truth),
        ("mean − truth", mean - truth),
    ):
        rows.append([label, *(_n(x) for x in row)])
    return rows


def validation_page(
    v: Validation,
    figures: Sequence[str | os.PathLike] = (),
    *,
    command: str,
    inputs: Sequence[str] = (),
    created: datetime | None = None,
    max_frames: int = MAX_VIEW_FRAMES,
) -> Page:
    """The validation's report as a :class:`~jcor.html_report.Page`.

    Parameters
    ----------
    v : Validation
    figures : sequence of paths
        The PNG figures :func:`synth_render.validation_report.write_report` wrote
        (``pipeline_errors.png``, ``sync_curves.png``, ``<trial>_<model>_fig3.png``); other
        paths among them are ignored.
    command : str
        The command line, as typed.
    inputs : sequence of str
    created : datetime, optional
    max_frames : int
        Frames of each 3D view's animation at most.
    """
    pngs = {Path(p).name: Path(p) for p in figures if str(p).lower().endswith(".png")}
    page = Page(
        title=f"jcor validate: {v.scene_source}",
        command=command,
        inputs=list(inputs),
        details=[
            ("trials", str(v.options.n_trials)),
            ("calibration", f"from the rendered images ({v.calibration_method})"),
            ("units", "mm, degrees, pixels, frames, seconds"),
        ],
        created=created,
    )
    page.paragraph(
        f"{v.options.n_trials} trials rendered from the scene, calibrated from the rendered "
        "images (never from the true rig), reconstructed and estimated as jcor calibrate, "
        "reconstruct and estimate do, and every stage compared with the known truth."
    )
    page.heading("Verdict")
    page.paragraph(targets_text(v.options.targets).replace("`", ""))
    page.table(
        ("stage", "result", "validation target", "verdict"),
        verdict_rows(v),
        caption="Each stage against its target",
        note="How to read it: a stage meets its target when its figure is at most the target; "
        "'reported' stages have no target (the paper model's bias, the uncorrected chains).",
        table_id="verdict",
    )
    page.paragraph(diagnosis(v))
    if "pipeline_errors.png" in pngs:
        page.png_file(
            pngs["pipeline_errors.png"],
            caption="Errors along the pipeline",
            how_to_read=HOW_TO_READ_PIPELINE,
        )
    _timing(page, v, pngs)
    page.heading("1. Calibration")
    wand = ""
    if v.wand_length_error_mm:
        wand = (
            f" Wand length error {v.wand_length_error_mm[0]:+.3f} ± "
            f"{v.wand_length_error_mm[1]:.3f} mm."
        )
    page.paragraph(
        f"Reprojection RMS {v.calibration_rms_px:.3f} px.{wand} Scale error after aligning the "
        f"gauge {100 * (v.alignment.scale - 1):+.3f} %."
    )
    page.table(
        ("camera", "rotation error (°)", "position error (mm)", "focal length error (%)"),
        [[c.name, _n(c.rotation_deg), _n(c.position_mm), _n(c.focal_pct)] for c in v.cameras],
        caption="Each camera against the true rig",
        note="How to read it: after a rigid alignment of the calibrated world frame onto the "
        "true one; the pose errors are of the camera's centre (mm) and orientation (°).",
        table_id="cameras",
        decimals=3,
    )
    page.heading("2. 3D markers")
    page.paragraph(
        "Compared with the truth in the calibrated rig's own world (the static board's), with no "
        "alignment: the error a user gets."
        if v.markers_in_world
        else "Compared with the truth after the rigid alignment of section 1."
    )
    page.table(
        ("trial", "RMS error (mm)", "max error (mm)", "empty samples"),
        [
            [tr.name, _n(tr.marker_rms_mm), _n(tr.marker_max_mm), tr.missing_samples]
            for tr in v.trials
        ],
        caption="Reconstructed markers against the true ones, per trial",
        note="How to read it: the 3D distance between each reconstructed marker sample and its "
        "true position, over every marker and frame (mm); empty samples are left after gap "
        "filling.",
        table_id="markers",
        decimals=3,
    )
    page.table(
        ("marker", "RMS error (mm), mean over trials", "coverage (%)", "measured (%)"),
        [
            [
                m.name,
                _n(np.nanmean([tr.markers[i].rms_mm for tr in v.trials])),
                f"{100 * np.mean([tr.markers[i].coverage for tr in v.trials]):.1f}",
                f"{100 * np.mean([tr.markers[i].measured for tr in v.trials]):.1f}",
            ]
            for i, m in enumerate(v.trials[0].markers)
        ],
        caption="Per marker",
        note="How to read it: coverage is the share of frames with a position, measured the "
        "share that the cameras saw (not gap-filled).",
        table_id="per-marker",
        decimals=3,
    )
    hidden = hidden_rows(v.trials, _n)
    if hidden:
        page.table(
            HIDDEN_COLUMNS,
            hidden,
            caption="Samples the scene hid from every camera",
            note="How to read it: no camera measured these; a position there is a gap fill, and "
            "a sample taken as measured is another blob labelled as the marker.",
            table_id="hidden",
            decimals=3,
        )
    page.heading("3. Joint centres")
    for model in MODELS:
        page.table(
            TABLE1_HEADER,
            table1_rows(v, model),
            caption=f"Table 1, {model} model (mm)",
            note="How to read it: |d_i| is the distance from a joint's marker to its centre, "
            "|L_i| the link between two centres, mm; mean − truth is the error of the mean"
            + (
                "; the paper model's error is its bias, shown here, not hidden."
                if model is LinkModel.PAPER
                else "."
            ),
            summary_rows=4,
            table_id=f"table1-{model}",
            decimals=3,
        )
    centre_rms = {
        model: np.nanmean([tr.models[model].centre_rms_mm for tr in v.trials], axis=0)
        for model in MODELS
    }
    page.table(
        ("model", *(f"{j} centre RMS error (mm)" for j in JOINTS)),
        [[str(model), *(_n(x) for x in centre_rms[model])] for model in MODELS],
        caption="Joint-centre position error over time",
        note="How to read it: the RMS over frames of the distance between the estimated and "
        "the true centre, in the wrist frame, mean over trials (mm).",
        table_id="centres",
        decimals=3,
    )
    consistent = v.results.get(LinkModel.CONSISTENT, [])
    for k, r in enumerate(consistent):
        true_c = v.true_centres[k] if k < len(v.true_centres) else None
        add_trial(
            page,
            r,
            true_centres_wrist=true_c,
            heading=f"Trial {r.name}",
            max_frames=max_frames,
        )
        for model in MODELS[1:]:  # the consistent model's Fig. 3 is in the trial's section
            name = f"{r.name}_{model}_fig3.png"
            if name in pngs:
                page.png_file(
                    pngs[name],
                    caption=f"{r.name}: the paper's Fig. 3, {model} model",
                    how_to_read=HOW_TO_READ_FIG3,
                )
    page.heading("Timings")
    page.table(
        ("stage", "time (s)"),
        [[k, f"{s:.1f}"] for k, s in v.timings_s.items()],
        caption="Time per stage",
        table_id="timings",
    )
    return page


def _timing(page: Page, v: Validation, pngs: dict[str, Path]) -> None:
    t = v.timing
    if t is None:
        return
    page.heading("Time offsets")
    page.paragraph(
        "The cameras are not synchronised. Intrinsics come from each camera's own board views, "
        "the rig from the wand with the time offsets measured as a step (as jcor calibrate "
        "--sync does), the world frame from the static board; the trials are reconstructed "
        f"with the offsets applied. Offsets in frames at {t.rate_hz:g} Hz, relative to "
        f"{t.names[0]}."
    )
    page.table(
        OFFSET_COLUMNS,
        offset_rows(t),
        caption="Time offset of each camera",
        note="How to read it: measured ± its standard uncertainty; the error is measured − true.",
        table_id="offsets",
    )
    page.table(
        CHAIN_COLUMNS,
        chain_rows(v, _n),
        caption="The chain with and without the offsets",
        note=f"How to read it: worst camera, worst trial, consistent model, worst joint; the "
        f"chain without a sync step calibrates the wand as if the cameras were in sync "
        f"(reprojection RMS {t.uncorrected_rms_px:.3f} px, against "
        f"{v.calibration_rms_px:.3f} px corrected) and pairs the trials' frames by number.",
        table_id="sync-chains",
        decimals=3,
    )
    if "sync_curves.png" in pngs:
        page.png_file(
            pngs["sync_curves.png"],
            caption="Residual against each camera's time offset",
            how_to_read=HOW_TO_READ_SYNC,
        )


def write_validation_report(folder: str | os.PathLike, v: Validation, figures=(), **kwargs) -> Path:
    """Write :func:`validation_page` to ``FOLDER/report.html`` atomically; returns its path."""
    return write_page(report_path(folder), validation_page(v, figures, **kwargs))
