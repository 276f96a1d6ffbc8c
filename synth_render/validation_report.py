"""Writing a validation up: ``report.md``, ``validation.json`` and figures, all atomically.

Every figure compares a stage with its truth; the tables say, per stage, whether the target
was met, and where one was missed, which stage lost the accuracy.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from estimate.link_models import LinkModel
from jcor.fileio import atomic_path, json_ready, write_json, write_text_atomic
from synth_render.validate import MODELS, Validation

JOINTS = ("DIP", "PIP", "MCP")


def _f(v, nd=3) -> str:
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{nd}f}"


def _max_abs(values) -> float:
    vals = [abs(v) for v in values if v is not None and math.isfinite(v)]
    return max(vals) if vals else float("nan")


def joint_errors(trials, model: LinkModel = LinkModel.CONSISTENT) -> dict[str, float]:
    """Over ``trials``: the max |d| and |L| errors and the worst joint's centre RMS (the
    mean over trials of the RMS over frames), mm."""
    centres = np.nanmean([tr.models[model].centre_rms_mm for tr in trials], axis=0)
    return {
        "d_mm": _max_abs(e for tr in trials for e in tr.models[model].d_error_mm),
        "L_mm": _max_abs(e for tr in trials for e in tr.models[model].L_error_mm),
        "centre_rms_mm": float(np.nanmax(centres)),
    }


#: The columns of the table that sets the chains of unsynchronised cameras side by side.
CHAIN_COLUMNS = (
    "chain",
    "calibration rotation (°)",
    "calibration position (mm)",
    "3D markers RMS (mm)",
    "max |d| error (mm)",
    "max |L| error (mm)",
    "centre RMS (mm)",
)
_CHAIN_KEYS = ("rotation_deg", "position_mm", "marker_rms_mm", "d_mm", "L_mm", "centre_rms_mm")

#: The columns of the table of each camera's time offset.
OFFSET_COLUMNS = ("camera", "true (frames)", "measured (frames)", "error (frames)")


def offset_rows(t) -> list[list[str]]:
    """The rows of :data:`OFFSET_COLUMNS` for the timing ``t``: each camera's true offset,
    the measured one ± its standard uncertainty, and measured − true, in frames."""
    return [
        [n, f"{tr:+.3f}", f"{o:+.4f} ± {s:.4f}", f"{o - tr:+.4f}"]
        for n, tr, o, s in zip(
            t.names, t.true_offset_frames, t.offset_frames, t.sd_frames, strict=True
        )
    ]


def chain_rows(v: Validation, number) -> list[list]:
    """The rows of :data:`CHAIN_COLUMNS` (:func:`timing_rows`), with the numbers formatted by
    ``number``."""
    return [[r["label"], *(number(r[k]) for k in _CHAIN_KEYS)] for r in timing_rows(v)]


def timing_rows(v: Validation) -> list[dict]:
    """Cameras not synchronised: the corrected chain and each uncorrected one side by side.

    One dict per row: ``label``, ``key`` (a short name), ``position_mm`` / ``rotation_deg``
    (the wand calibration's worst camera against the truth rig), ``marker_rms_mm`` (the
    worst trial), ``d_mm``, ``L_mm``, ``centre_rms_mm`` (:func:`joint_errors`). Empty for
    cameras in sync.
    """
    t = v.timing
    if t is None:
        return []

    def row(label, key, cameras, trials):
        nan = float("nan")
        return {
            "label": label,
            "key": key,
            "rotation_deg": max(c.rotation_deg for c in cameras),
            "position_mm": max(c.position_mm for c in cameras),
            "marker_rms_mm": max((tr.marker_rms_mm for tr in trials), default=nan),
            **(
                joint_errors(trials)
                if trials
                else dict.fromkeys(("d_mm", "L_mm", "centre_rms_mm"), nan)
            ),
        }

    rows = [row("offsets measured and applied", "corrected", v.cameras, v.trials)]
    for k, run in enumerate(t.uncorrected):
        cams = t.uncorrected_cameras if k == 0 else v.cameras
        rows.append(row(run.label, run.key, cams, run.trials))
    return rows


def targets_text(targets) -> str:
    """What the targets are for: the scene's own reason (``[targets] why``), or the default
    scene's."""
    if targets.why:
        return f"Targets for this scene: {targets.why}."
    return (
        "Targets: the validation targets of the 1280×1024 default scene "
        "(`synth_render/scenes/default.toml`)."
    )


def stage_summary(v: Validation) -> list[dict]:
    """One row per stage: the figure, the target, met or missed."""
    t = v.options.targets
    rot = max(c.rotation_deg for c in v.cameras)
    pos = max(c.position_mm for c in v.cameras)
    rms3d = max(tr.marker_rms_mm for tr in v.trials)
    rows = [
        {"stage": "calibration: rotation", "value": rot, "unit": "°", "target": t.rotation_deg},
        {"stage": "calibration: position", "value": pos, "unit": "mm", "target": t.position_mm},
        {"stage": "3D markers: RMS", "value": rms3d, "unit": "mm", "target": t.marker_rms_mm},
    ]
    for model in MODELS:
        d = _max_abs(e for tr in v.trials for e in tr.models[model].d_error_mm)
        L = _max_abs(e for tr in v.trials for e in tr.models[model].L_error_mm)
        target = model is LinkModel.CONSISTENT
        rows.append(
            {
                "stage": f"joint centres ({model}): max |d| error",
                "value": d,
                "unit": "mm",
                "target": t.d_mm if target else None,
            }
        )
        rows.append(
            {
                "stage": f"joint centres ({model}): max |L| error",
                "value": L,
                "unit": "mm",
                "target": t.L_mm if target else None,
            }
        )
    for key in sorted({k for tr in v.trials for k in tr.digits}):
        outs = [tr.digits[key] for tr in v.trials if key in tr.digits]
        planes = [o.planes["finger"] for o in outs]
        title = f"digit {key} ({outs[0].name}, own plane)"
        rows.append(
            {
                "stage": f"{title}: max |d| error",
                "value": _max_abs(e for p in planes for e in p.d_error_mm),
                "unit": "mm",
                "target": t.d_mm,
            }
        )
        rows.append(
            {
                "stage": f"{title}: max |L| error",
                "value": _max_abs(e for p in planes for e in p.L_error_mm),
                "unit": "mm",
                "target": t.L_mm,
            }
        )
    if v.timing is not None:
        rows.insert(
            0,
            {
                "stage": "time offsets: max error",
                "value": _max_abs(v.timing.offset_error_frames),
                "unit": "frames",
                "target": t.offset_frames,
            },
        )
        for r in timing_rows(v)[1:]:
            rows += [
                {
                    "stage": f"{r['key']}: calibration position",
                    "value": r["position_mm"],
                    "unit": "mm",
                    "target": None,
                },
                {
                    "stage": f"{r['key']}: 3D markers RMS",
                    "value": r["marker_rms_mm"],
                    "unit": "mm",
                    "target": None,
                },
                {
                    "stage": f"{r['key']}: max |d| error",
                    "value": r["d_mm"],
                    "unit": "mm",
                    "target": None,
                },
            ]
    for row in rows:
        row["met"] = None if row["target"] is None else bool(row["value"] <= row["target"])
    return rows


def diagnosis(v: Validation) -> str:
    """Which stage lost the accuracy, in one paragraph."""
    rows = stage_summary(v)
    missed = [r["stage"] for r in rows if r["met"] is False]
    if not missed:
        return "Every target is met."
    if any(s.startswith("time offsets") for s in missed):
        return (
            f"Missed: {', '.join(missed)}. The time offsets are the first stage to miss: "
            "the wand calibration, the trials and the joint centres inherit their error."
        )
    est_only = _max_abs(
        e for tr in v.trials for e in tr.models[LinkModel.CONSISTENT].d_error_from_true_markers_mm
    )
    parts = [f"Missed: {', '.join(missed)}."]
    if any(s.startswith("calibration") for s in missed):
        parts.append(
            "The calibration is the first stage to miss its target, so the 3D markers "
            "and the joint centres inherit its error."
        )
    elif any(s.startswith("3D markers") for s in missed):
        parts.append(
            "The calibration meets its target, but the reconstruction does not: the "
            "loss is in detection, matching or triangulation."
        )
    parts.append(
        f"From the true marker tracks the consistent model's |d| error is "
        f"{est_only:.4f} mm, so the estimator itself is not what loses the accuracy."
        if est_only < v.options.targets.d_mm
        else f"Even from the true marker tracks the |d| error is {est_only:.3f} mm: the "
        "estimator itself misses (check the flexion range and the bounds)."
    )
    return " ".join(parts)


def _cell(value) -> str:
    """A table cell, with ``|`` (as in |d|) escaped so that it does not split the cell."""
    return str(value).replace("|", "\\|")


def _table(header, rows) -> str:
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def comparison_table(v: Validation, model: LinkModel = LinkModel.CONSISTENT) -> str:
    """The paper's Table 1 for one model, with the truth and the error, as plain text."""
    head = f"{'':<12}" + "".join(
        f"{c:>9}" for c in ("|d1|", "|d2|", "|d3|", "|L1|", "|L2|", "|L3|")
    )
    lines = [f"{model} model (mm)", head]
    ests = []
    for tr in v.trials:
        m = tr.models[model]
        vals = [np.nan if x is None else x for x in m.d_mm] + list(m.L_mm)
        ests.append(vals)
        lines.append(f"{tr.name:<12}" + "".join(f"{x:>9.3f}" for x in vals))
    ests = np.array(ests)
    truth = np.array(v.trials[0].true_d_mm + v.trials[0].true_L_mm)
    mean = np.nanmean(ests, axis=0)
    sd = np.nanstd(ests, axis=0, ddof=1) if len(ests) > 1 else np.full(6, np.nan)
    for label, row in (
        ("mean", mean),
        ("sd", sd),
        ("truth", truth),
        ("mean − truth", mean - truth),
    ):
        lines.append(f"{label:<12}" + "".join(f"{x:>9.3f}" for x in row))
    return "\n".join(lines)


def _signed(values, nd: int) -> str:
    """``+0.051 / -0.044 / —``: signed, rounded (no ``-0.000``), None as a dash."""
    return " / ".join("—" if e is None else f"{round(e, nd) + 0.0:+.{nd}f}" for e in values)


def digit_rows(trials) -> list[list]:
    """Per digit, trial and plane mode: |d| and |L| errors (estimate − truth), mm, from the
    reconstruction and from the true markers, as rows of the report's table."""
    rows = []
    for key in sorted({k for tr in trials for k in tr.digits}):
        for tr in trials:
            o = tr.digits.get(key)
            if o is None:
                continue
            for mode in ("finger", "wrist"):
                p = o.planes[mode]
                rows.append(
                    [
                        f"{key} {o.name}",
                        tr.name,
                        f"{o.abduction_deg:+.1f}" if o.abduction_deg else "0.0",
                        mode,
                        f"{p.tilt_deg:.2f}",
                        _signed(p.d_error_mm, 3),
                        _signed(p.L_error_mm, 3),
                        _signed(p.d_error_from_true_markers_mm, 4),
                        _signed(p.L_error_from_true_markers_mm, 4),
                    ]
                )
    return rows


def digits_section(trials) -> str:
    """The report's section on every finger of a several-finger hand ('' for one finger)."""
    rows = digit_rows(trials)
    if not rows:
        return ""
    fixed = sorted(
        {f"{o.markers[3]} ({o.name})" for tr in trials for o in tr.digits.values() if o.mcp_fixed}
    )
    note = (
        f"\nThe MCP marker {', '.join(fixed)} is a hand marker, fixed in the wrist frame:\nits "
        "MCP centre is fitted as a point fixed in {w}, |d3| its distance from the marker."
        if fixed
        else ""
    )
    table = _table(
        [
            "digit",
            "trial",
            "abduction (°)",
            "plane",
            "fitted tilt (°)",
            "|d1..3| error (mm)",
            "|L1..3| error (mm)",
            "|d| error, true markers",
            "|L| error, true markers",
        ],
        rows,
    )
    return f"""
## 4. Every finger

Each finger estimated on its own (`jcor estimate` on the reconstruction, consistent model),
in its own flexion plane (`--plane finger`, the default) and in the wrist's x-y plane
(`--plane wrist`, the paper's projection), against the truth (estimate − truth, DIP / PIP /
MCP).{note}
The targets of the verdict apply to the own-plane rows.

{table}
"""


def _figure():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def pipeline_figure(v: Validation, path: Path) -> Path:
    """Error along the pipeline: calibration, 3D markers, joint centres (per model)."""
    plt = _figure()
    fig = pipeline_axes(
        [c.name for c in v.cameras],
        [c.rotation_deg for c in v.cameras],
        [c.position_mm for c in v.cameras],
        [m.name for m in v.trials[0].markers],
        np.array([[m.rms_mm for m in tr.markers] for tr in v.trials]),
        {str(m): np.array([tr.models[m].centre_rms_mm for tr in v.trials]) for m in MODELS},
        v.options.targets,
    )
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path


def pipeline_axes(cameras, rotation_deg, position_mm, markers, marker_rms, centre_rms, targets):
    """The pipeline-error figure from its numbers: four panels, one quantity and one unit
    each, every line in a legend.

    Parameters
    ----------
    cameras : (C,) str
    rotation_deg, position_mm : (C,) float
        Each camera's pose error against the true rig.
    markers : (M,) str
    marker_rms : (N, M) float
        Each trial's RMS 3D error per marker, mm; the bar is the mean over trials, the
        whisker the range over trials (never below zero, which an sd whisker can reach).
    centre_rms : dict model -> (N, 3) float
        Each trial's joint-centre RMS error (DIP, PIP, MCP), mm; each bar is labelled with
        its value, since the models differ by a factor of up to a hundred.
    targets : Targets
    """
    plt = _figure()
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.9), dpi=110, width_ratios=(1, 1, 1.6, 1.3))
    x = np.arange(len(cameras))
    for ax, values, target, what, unit, colour in (
        (axes[0], rotation_deg, targets.rotation_deg, "rotation", "°", "C0"),
        (axes[1], position_mm, targets.position_mm, "position", "mm", "C1"),
    ):
        ax.bar(x, values, 0.6, color=colour, label=f"{what} error")
        ax.axhline(target, color="k", ls=":", lw=1, label=f"target {target:g} {unit}")
        ax.set_xticks(x, cameras, fontsize=8)
        ax.set_ylabel(f"camera {what} error ({unit})")
        ax.set_ylim(0, 1.25 * max(target, max(values, default=0.0)))
        ax.set_title(f"1{'ab'[what == 'position']}. calibration: {what}", fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
    ax = axes[2]
    rms = np.asarray(marker_rms, float)
    mean = np.nanmean(rms, axis=0)
    lo, hi = np.nanmin(rms, axis=0), np.nanmax(rms, axis=0)
    m = np.arange(len(markers))
    ax.bar(m, mean, 0.7, color="C2", label="RMS error, mean over trials")
    if rms.shape[0] > 1:
        ax.errorbar(
            m,
            mean,
            yerr=[mean - lo, hi - mean],
            fmt="none",
            ecolor="k",
            capsize=3,
            lw=1,
            label="range over trials",
        )
    ax.axhline(
        targets.marker_rms_mm, color="k", ls=":", lw=1, label=f"target {targets.marker_rms_mm:g} mm"
    )
    ax.set_xticks(m, markers, rotation=45, fontsize=7)
    ax.set_ylabel("3D marker RMS error (mm)")
    ax.set_ylim(0, 1.25 * max(targets.marker_rms_mm, float(np.nanmax(hi, initial=0.0))))
    ax.set_title("2. 3D markers vs truth, in the world frame", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    ax = axes[3]
    width = 0.38
    top = 0.0
    for j, (model, c) in enumerate(centre_rms.items()):
        mean_c = np.nanmean(np.asarray(c, float), axis=0)
        pos = np.arange(3) + (j - 0.5) * width
        bars = ax.bar(pos, mean_c, width, color=f"C{3 + j}", label=f"{model} model")
        ax.bar_label(bars, [f"{v:.3f}" for v in mean_c], fontsize=6, padding=1)
        top = max(top, float(np.nanmax(mean_c, initial=0.0)))
    ax.set_xticks(np.arange(3), JOINTS)
    ax.set_ylabel("joint-centre RMS error (mm)")
    ax.set_ylim(0, 1.2 * top if top > 0 else 1.0)
    ax.set_title("3. joint centres vs truth, in the wrist frame {w}", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig


def _timing_dict(v: Validation) -> dict | None:
    t = v.timing
    if t is None:
        return None
    return {
        "rate_hz": t.rate_hz,
        "cameras": [
            {
                "name": n,
                "true_offset_frames": tr,
                "offset_frames": o,
                "sd_frames": s,
                "error_frames": o - tr,
            }
            for n, tr, o, s in zip(
                t.names, t.true_offset_frames, t.offset_frames, t.sd_frames, strict=True
            )
        ],
        "uncorrected_calibration": {
            "rms_px": t.uncorrected_rms_px,
            "cameras": [asdict(c) for c in t.uncorrected_cameras],
        },
        "uncorrected_trials": [
            {
                "label": run.label,
                "failures": run.failures,
                "trials": [
                    {
                        "name": tr.name,
                        "marker_rms_mm": tr.marker_rms_mm,
                        "marker_max_mm": tr.marker_max_mm,
                        "missing_samples": tr.missing_samples,
                        "models": {k: asdict(m) for k, m in tr.models.items()},
                    }
                    for tr in run.trials
                ],
            }
            for run in t.uncorrected
        ],
        "comparison": timing_rows(v),
    }


def timing_section(v: Validation) -> str:
    """report.md's section on the time offsets (empty for cameras in sync)."""
    t = v.timing
    if t is None:
        return ""
    offsets = _table(list(OFFSET_COLUMNS), offset_rows(t))
    side = _table(list(CHAIN_COLUMNS), chain_rows(v, _f))
    failed = "".join(
        f"\n\n{run.label}: {len(run.failures)} of {v.options.n_trials} trials could not be "
        f"reconstructed or estimated (left out above): {'; '.join(run.failures)}"
        for run in t.uncorrected
        if run.failures
    )
    return f"""## Time offsets

The cameras are not synchronised. Intrinsics come from each camera's own board views, the
rig from the wand with the time offsets measured as a step (as `jcor calibrate --sync`
does), the world frame from the static board; the trials are reconstructed with the offsets
applied. Offsets in frames at {t.rate_hz:g} Hz, relative to {t.names[0]}:

{offsets}

The same captures with the offsets left out, beside the corrected chain (worst camera, worst
trial; `consistent` model; centre RMS: the worst joint). "No sync step": the wand calibrated
as if the cameras were in sync (reprojection RMS {t.uncorrected_rms_px:.3f} px, against
{v.calibration_rms_px:.3f} px corrected), the trials' frames paired by number.

{side}{failed}

![residual against each camera's offset](figures/sync_curves.png)

"""


def to_dict(v: Validation) -> dict:
    """validation.json, as plain JSON data (non-finite numbers as None)."""
    return json_ready(
        {
            "scene": v.scene_source,
            "n_trials": v.options.n_trials,
            "calibration": {
                "method": v.calibration_method,
                "rms_px": v.calibration_rms_px,
                "wand_length_error_mm": list(v.wand_length_error_mm)
                if v.wand_length_error_mm
                else None,
                "scale_error_pct": 100 * (v.alignment.scale - 1),
                "cameras": [asdict(c) for c in v.cameras],
            },
            "trials": [
                {
                    "name": tr.name,
                    "n_frames": tr.n_frames,
                    "marker_rms_mm": tr.marker_rms_mm,
                    "marker_max_mm": tr.marker_max_mm,
                    "missing_samples": tr.missing_samples,
                    "markers": [asdict(m) for m in tr.markers],
                    "true_d_mm": tr.true_d_mm,
                    "true_L_mm": tr.true_L_mm,
                    "models": {k: asdict(m) for k, m in tr.models.items()},
                    "hidden": None if tr.hidden is None else asdict(tr.hidden),
                    "digits": {k: asdict(o) for k, o in tr.digits.items()},
                }
                for tr in v.trials
            ],
            "timing": _timing_dict(v),
            "stages": stage_summary(v),
            "diagnosis": diagnosis(v),
            "timings_s": v.timings_s,
        }
    )


#: The columns of the table of samples the scene hid from every camera.
HIDDEN_COLUMNS = (
    "trial",
    "hidden samples",
    "given a position",
    "taken as measured",
    "RMS there (mm)",
    "max there (mm)",
    "RMS elsewhere (mm)",
)


def hidden_rows(trials, number) -> list[list]:
    """The rows of :data:`HIDDEN_COLUMNS` for the trials of a scene that hid samples, with
    the millimetres formatted by ``number``."""
    return [
        [
            tr.name,
            tr.hidden.samples,
            tr.hidden.filled,
            tr.hidden.measured,
            number(tr.hidden.rms_mm),
            number(tr.hidden.max_mm),
            number(tr.hidden.rest_rms_mm),
        ]
        for tr in trials
        if tr.hidden is not None
    ]


def hidden_section(trials) -> str:
    """The report's table of the samples the scene hid from every camera ('' if none)."""
    rows = hidden_rows(trials, _f)
    if not rows:
        return ""
    table = _table(list(HIDDEN_COLUMNS), rows)
    return f"""
The scene hides markers from every camera for spans of frames (`[occlusion]`; `truth.json`
`trial.hidden`). No camera measured them there: a position is a gap fill, and a sample taken
as measured is another blob labelled as the marker. The tables above count them with the
rest; here they are apart:

{table}
"""


def write_report(v: Validation) -> list[Path]:
    """Write report.md, validation.json and the figures into ``v.out_dir``."""
    from estimate.plots import plot_wrist_frame_trial

    out = v.out_dir
    figs = out / "figures"
    written = [pipeline_figure(v, figs / "pipeline_errors.png")]
    if v.timing is not None and v.timing.sync is not None:
        from calib.sync import plot_sync_curves

        written.append(plot_sync_curves(v.timing.sync, figs / "sync_curves.png"))
    n_overview = len(written)
    for k, true_c in enumerate(v.true_centres):
        for model in MODELS:
            r = v.results[model][k]
            written.append(
                plot_wrist_frame_trial(
                    r, figs / f"{r.name}_{model}_fig3.png", true_centres_wrist=true_c
                )
            )
    stages = stage_summary(v)
    cams = _table(
        ["camera", "rotation (°)", "position (mm)", "focal (%)"],
        [[c.name, _f(c.rotation_deg), _f(c.position_mm, 2), _f(c.focal_pct)] for c in v.cameras],
    )
    where = (
        "Compared with the truth in the calibrated rig's own world (the static board's, as "
        "`--origin board` gives it), with no alignment: the error a user gets."
        if v.markers_in_world
        else "Compared with the truth after the rigid alignment of section 1."
    )
    markers = _table(
        ["trial", "RMS (mm)", "max (mm)", "empty samples"],
        [
            [tr.name, _f(tr.marker_rms_mm), _f(tr.marker_max_mm), tr.missing_samples]
            for tr in v.trials
        ],
    )
    per_marker = _table(
        ["marker", "RMS (mm), mean over trials", "coverage", "measured"],
        [
            [
                m.name,
                _f(np.nanmean([tr.markers[i].rms_mm for tr in v.trials])),
                f"{np.mean([tr.markers[i].coverage for tr in v.trials]):.1%}",
                f"{np.mean([tr.markers[i].measured for tr in v.trials]):.1%}",
            ]
            for i, m in enumerate(v.trials[0].markers)
        ],
    )
    hidden = hidden_section(v.trials)
    centres = _table(
        ["model", "DIP (mm)", "PIP (mm)", "MCP (mm)"],
        [
            [model]
            + [
                _f(x)
                for x in np.nanmean([tr.models[model].centre_rms_mm for tr in v.trials], axis=0)
            ]
            for model in MODELS
        ],
    )
    stage_rows = [
        [
            r["stage"],
            f"{_f(r['value'])} {r['unit']}",
            "—" if r["target"] is None else f"≤ {r['target']:g} {r['unit']}",
            {True: "met", False: "**missed**", None: "reported"}[r["met"]],
        ]
        for r in stages
    ]
    wand = ""
    if v.wand_length_error_mm:
        wand = (
            f" Wand length error {v.wand_length_error_mm[0]:+.3f} ± "
            f"{v.wand_length_error_mm[1]:.3f} mm."
        )
    text = f"""# Validation: {v.scene_source}

{v.options.n_trials} trials; calibration from the rendered images ({v.calibration_method}),
never from the true rig.

## Verdict

{targets_text(v.options.targets)}

{_table(["stage", "result", "validation target", ""], stage_rows)}

{diagnosis(v)}

![errors along the pipeline](figures/pipeline_errors.png)

{timing_section(v)}## 1. Calibration

Reprojection RMS {v.calibration_rms_px:.3f} px.{wand} Scale error after aligning the gauge
{100 * (v.alignment.scale - 1):+.3f} %. Per camera, after a rigid alignment of the calibrated
world frame onto the true one:

{cams}

## 2. 3D markers

{where}

{markers}

{per_marker}
{hidden}
## 3. Joint centres

The paper's Table 1 for each model, with the truth. The `paper` model's error is its bias
(jcor's docs/method.md explains it), shown here, not hidden.

```
{comparison_table(v, LinkModel.CONSISTENT)}

{comparison_table(v, LinkModel.PAPER)}
```

Joint-centre position error over time (RMS over frames, mean over trials, in the wrist frame):

{centres}

Fig. 3 of the paper for each trial, with the true (dashed) and the estimated centres:
{chr(10).join(f"![{p.stem}](figures/{p.name})" for p in written[n_overview:])}
{digits_section(v.trials)}
## Timings

{_table(["stage", "s"], [[k, f"{s:.1f}"] for k, s in v.timings_s.items()])}
"""
    written.append(write_text_atomic(out / "report.md", text))
    written.append(write_json(out / "validation.json", to_dict(v)))
    return written
