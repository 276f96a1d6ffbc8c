"""Tables across trials, subjects and the cohort, and the cohort figure.

- Per session and per subject: the paper's Table 1 (:func:`estimate.table.trial_table`) over
  their trials, one table per link model.
- The cohort (one row per joint, in the layout of a between-subject table such as Table 2 of
  Zhang et al. 2003): each subject's value is the mean over their trials; the table gives the
  mean ± sample sd (ddof = 1) over subjects of |d_i|, of |L_i|, and of |d_i| relative to the
  subject's finger length Σ|L| = |L_1| + |L_2| + |L_3|, in percent. A |d_i| that no trial of a
  subject could identify leaves that subject out of that row (``n`` says how many entered).

Everything is read from the per-trial result files (``results/<trial>.json``) that the trial
tasks write, so a table can be rebuilt without the trials being run again.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from estimate.table import column_stats
from jcor.fileio import atomic_path, write_json, write_text_atomic

JOINTS = ("DIP", "PIP", "MCP")


@dataclass(frozen=True)
class TrialNumbers:
    """One trial's estimate as read back from its result file (what Table 1 needs)."""

    name: str
    d_mm: tuple[float | None, float | None, float | None]
    L_mm: np.ndarray
    se_d_mm: np.ndarray
    se_L_mm: np.ndarray


def _arr(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def trial_rows(paths: Sequence[str | Path]) -> list[dict]:
    """The result documents of trials (``results/<trial>.json``), in the order given."""
    return [json.loads(Path(p).read_text(encoding="utf-8")) for p in paths]


def models_of(rows: Sequence[dict]) -> list[str]:
    """The link models the trials were estimated with, in first-seen order."""
    return list(dict.fromkeys(m for r in rows for m in r["models"]))


def numbers(rows: Sequence[dict], model: str, label=lambda r: r["trial"]) -> list[TrialNumbers]:
    """The trials of ``rows`` estimated with ``model`` as :class:`TrialNumbers`."""
    out = []
    for r in rows:
        m = r["models"].get(model)
        if m is None:
            continue
        out.append(
            TrialNumbers(
                name=label(r),
                d_mm=tuple(m["d_mm"]),
                L_mm=_arr(m["L_mm"]),
                se_d_mm=_arr(m["se_d_mm"]),
                se_L_mm=_arr(m["se_L_mm"]),
            )
        )
    return out


def _tables(rows: Sequence[dict], label) -> dict:
    from estimate.table import trial_table

    return {
        model: trial_table(nums)
        for model in models_of(rows)
        if (nums := numbers(rows, model, label))
    }


def _failed_lines(failed: dict[str, str]) -> list[str]:
    if not failed:
        return []
    return ["", f"failed ({len(failed)}), left out:", *(f"  {k}: {v}" for k, v in failed.items())]


def table_text(
    rows: Sequence[dict], title: str, failed: dict[str, str], label=lambda r: r["trial"]
) -> str:
    """Table 1 per model as text, with the failed trials named at the end."""
    lines = []
    for model, table in _tables(rows, label).items():
        lines += [f"{title}, {model} model (mm)", "", table.format(), ""]
    return "\n".join(lines + _failed_lines(failed)).rstrip() + "\n"


def _mm(values) -> list[float | None]:
    return [None if not np.isfinite(v) else round(float(v), 3) for v in values]


def table_json(
    rows: Sequence[dict], meta: dict, failed: dict[str, str], label=lambda r: r["trial"]
) -> dict:
    """Table 1 per model as a JSON-ready dict."""
    models = {}
    for model, t in _tables(rows, label).items():
        models[model] = {
            "trials": list(t.names),
            "values_mm": [_mm(v) for v in t.values],
            "columns": ["d1_mm", "d2_mm", "d3_mm", "L1_mm", "L2_mm", "L3_mm"],
            "mean": {"d_mm": _mm(t.mean[:3]), "L_mm": _mm(t.mean[3:])},
            "sd": {"d_mm": _mm(t.sd[:3]), "L_mm": _mm(t.sd[3:])},
            "n": {"d_mm": t.counts[:3].tolist(), "L_mm": t.counts[3:].tolist()},
        }
    return {**meta, "models": models, "failed": failed}


@dataclass(frozen=True)
class Cohort:
    """One model's numbers across subjects.

    Attributes
    ----------
    model : str
    subjects : tuple of str
    d_mm, d_sd_mm, L_mm, L_sd_mm : (S, 3) float
        Per subject, the mean and sd over their trials (NaN where not identifiable / one trial).
    trials : (S,) int
    """

    model: str
    subjects: tuple[str, ...]
    d_mm: np.ndarray
    d_sd_mm: np.ndarray
    L_mm: np.ndarray
    L_sd_mm: np.ndarray
    trials: np.ndarray

    @property
    def finger_length_mm(self) -> np.ndarray:
        """Σ|L| per subject, (S,)."""
        return self.L_mm.sum(axis=1)

    @property
    def d_relative_pct(self) -> np.ndarray:
        """|d_i| / Σ|L| per subject, percent, (S, 3)."""
        return 100.0 * self.d_mm / self.finger_length_mm[:, None]

    def summary(self) -> dict:
        """Mean, sd and n over subjects of |d|, |L| and |d|/Σ|L|, per joint."""
        out = {}
        for key, x in (
            ("d_mm", self.d_mm),
            ("L_mm", self.L_mm),
            ("d_relative_pct", self.d_relative_pct),
        ):
            mean, sd, n = column_stats(x)
            out[key] = {"mean": _mm(mean), "sd": _mm(sd), "n": n.tolist()}
        mean, sd, n = column_stats(self.finger_length_mm[:, None])
        out["finger_length_mm"] = {"mean": _mm(mean)[0], "sd": _mm(sd)[0], "n": int(n[0])}
        return out


def cohort(rows: Sequence[dict], model: str) -> Cohort | None:
    """The subjects' means over their trials for ``model`` (None: no trial has it)."""
    from estimate.table import trial_table

    subjects = list(dict.fromkeys(r["subject"] for r in rows))
    keep, d, dsd, L, Lsd, n = [], [], [], [], [], []
    for s in subjects:
        nums = numbers([r for r in rows if r["subject"] == s], model)
        if not nums:
            continue
        t = trial_table(nums)
        keep.append(s)
        d.append(t.mean[:3])
        dsd.append(t.sd[:3])
        L.append(t.mean[3:])
        Lsd.append(t.sd[3:])
        n.append(len(nums))
    if not keep:
        return None
    return Cohort(
        model, tuple(keep), np.array(d), np.array(dsd), np.array(L), np.array(Lsd), np.array(n)
    )


def _pm(mean, sd, decimals: int = 2) -> str:
    if mean is None or not math.isfinite(mean):
        return "—"
    if sd is None or not math.isfinite(sd):
        return f"{mean:.{decimals}f}"
    return f"{mean:.{decimals}f} ± {sd:.{decimals}f}"


def cohort_text(c: Cohort) -> str:
    """The cohort table of one model, then its per-subject rows."""
    s = c.summary()
    head = f"{'joint':<6}{'|d| mm':>16}{'|d|/Σ|L| %':>16}{'|L| mm':>16}{'n':>4}"
    lines = [
        f"Cohort, {c.model} model: {len(c.subjects)} subjects, {int(c.trials.sum())} trials "
        "(mean ± sd over subjects; each subject the mean of their trials)",
        "",
        head,
        "-" * len(head),
    ]
    for j, joint in enumerate(JOINTS):
        lines.append(
            f"{joint:<6}"
            f"{_pm(s['d_mm']['mean'][j], s['d_mm']['sd'][j]):>16}"
            f"{_pm(s['d_relative_pct']['mean'][j], s['d_relative_pct']['sd'][j]):>16}"
            f"{_pm(s['L_mm']['mean'][j], s['L_mm']['sd'][j]):>16}"
            f"{s['d_mm']['n'][j]:>4}"
        )
    fl = s["finger_length_mm"]
    lines += [
        f"Σ|L| = |L1| + |L2| + |L3| = {_pm(fl['mean'], fl['sd'])} mm",
        "",
        f"{'subject':<10}"
        + "".join(f"{h:>9}" for h in ("|d1|", "|d2|", "|d3|", "|L1|", "|L2|", "|L3|", "Σ|L|"))
        + f"{'trials':>8}",
    ]
    for i, subject in enumerate(c.subjects):
        vals = [*c.d_mm[i], *c.L_mm[i], c.finger_length_mm[i]]
        cells = "".join(f"{v:>9.2f}" if np.isfinite(v) else f"{'—':>9}" for v in vals)
        lines.append(f"{subject:<10}{cells}{int(c.trials[i]):>8}")
    return "\n".join(lines)


def cohort_dict(c: Cohort) -> dict:
    return {
        "model": c.model,
        "joints": list(JOINTS),
        "subjects": [
            {
                "subject": s,
                "trials": int(c.trials[i]),
                "d_mm": _mm(c.d_mm[i]),
                "d_sd_mm": _mm(c.d_sd_mm[i]),
                "L_mm": _mm(c.L_mm[i]),
                "L_sd_mm": _mm(c.L_sd_mm[i]),
                "finger_length_mm": _mm([c.finger_length_mm[i]])[0],
                "d_relative_pct": _mm(c.d_relative_pct[i]),
            }
            for i, s in enumerate(c.subjects)
        ],
        "cohort": c.summary(),
    }


def plot_cohort(c: Cohort, path: str | Path) -> Path:
    """|d_i| and |L_i| per joint, one marker per subject (± sd over their trials), the cohort
    mean ± sd beside them; written atomically as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 4.2), layout="constrained")
    axes = fig.subplots(1, 2)
    S = len(c.subjects)
    x = np.arange(3)
    offsets = np.linspace(-0.25, 0.15, S) if S > 1 else np.array([-0.05])
    cmap = matplotlib.colormaps["tab10" if S <= 10 else "tab20"]
    summary = c.summary()
    for ax, (key, vals, sds, what) in zip(
        axes,
        (
            ("d_mm", c.d_mm, c.d_sd_mm, "|d| (marker to joint centre)"),
            ("L_mm", c.L_mm, c.L_sd_mm, "|L| (link between joint centres)"),
        ),
        strict=True,
    ):
        for i, subject in enumerate(c.subjects):
            ax.errorbar(
                x + offsets[i],
                vals[i],
                yerr=np.nan_to_num(sds[i]),
                fmt="o",
                ms=4,
                capsize=2,
                color=cmap(i % cmap.N),
                label=f"{subject} ({int(c.trials[i])} trials)",
            )
        mean = _arr(summary[key]["mean"])
        sd = np.array([0.0 if v is None else v for v in summary[key]["sd"]])
        ax.errorbar(
            x + 0.3, mean, yerr=sd, fmt="s", ms=7, capsize=4, color="k", label="cohort mean ± sd"
        )
        ax.set_xticks(x, [f"{j}\n(i = {k + 1})" for k, j in enumerate(JOINTS)])
        ax.set_ylabel(f"{what}, mm")
        ax.set_xlim(-0.6, 2.6)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_title("|d_i| per joint across subjects")
    axes[1].set_title("|L_i| per joint across subjects")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right center", fontsize=8)
    fig.suptitle(
        f"{c.model} model: each subject's mean ± sd over their trials; cohort mean ± sd over "
        f"{S} subjects",
        fontsize=9,
    )
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return Path(path)


def write_cohort(study, paths: Sequence[str | Path], failed: dict[str, str], products) -> None:
    """Write per subject Table 1 (``results/<subject>.txt/.json``) and the cohort table and
    figures (``results/cohort.json``, ``cohort.txt``, ``cohort_<model>.png``)."""
    rows = trial_rows(paths)
    out = study.results

    def label(r):
        return f"{r['session']}/{r['trial']}"

    for subject in dict.fromkeys(r["subject"] for r in rows):
        mine = [r for r in rows if r["subject"] == subject]
        own_failed = {
            k: v for k, v in failed.items() if k.split(" ", 1)[-1].startswith(subject + "/")
        }
        write_text_atomic(
            out / f"{subject}.txt", table_text(mine, f"Table 1 of {subject}", own_failed, label)
        )
        write_json(
            out / f"{subject}.json", table_json(mine, {"subject": subject}, own_failed, label)
        )
    texts, docs = [], []
    for model in models_of(rows):
        c = cohort(rows, model)
        if c is None:
            continue
        plot_cohort(c, out / f"cohort_{model}.png")
        texts.append(cohort_text(c))
        docs.append(cohort_dict(c))
    text = "\n\n".join(texts) + "\n" + "\n".join(_failed_lines(failed)) + "\n"
    json_path, text_path = products
    write_text_atomic(text_path, text)
    write_json(json_path, {"models": docs, "failed": failed})
