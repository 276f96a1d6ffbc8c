"""Several trials of one subject as the paper's Table 1: a row per trial, then mean and sd.

Each trial's cell is ``value ± standard error`` (the error of that trial's estimate, allowing
for the frames' correlation in time, :mod:`estimate.uncertainty`). Across trials the table
gives the mean and the sample sd (ddof = 1, as the paper's), and the inverse-variance
weighted mean ``Σ w_k x_k / Σ w_k`` (``w_k = 1 / se_k²``) with its standard error
``1 / √Σ w_k``. That standard error counts only the noise within each trial: when the trials
differ by more than their errors (a marker placed again, a different movement), the sd says
so and is the better measure of the spread. A |d_i| that a trial could not identify is left
out of that column, and the table says how many trials it used.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from estimate.trial import TrialResult

COLUMNS = ("|d1| DIP", "|d2| PIP", "|d3| MCP", "|L1|", "|L2|", "|L3|")

#: Width of a cell such as ``14.33 ± 0.01``.
CELL_WIDTH = 14


def weighted_mean(values, se) -> tuple[float, float]:
    """Inverse-variance weighted mean of ``values`` (n,) with standard errors ``se`` (n,).

    Entries with a non-finite value or SE are left out. Returns ``(mean, its standard error)``
    (NaN, NaN with none left); entries with a zero SE, if any, are exact and alone decide it.
    """
    x = np.asarray(values, dtype=float)
    s = np.asarray(se, dtype=float)
    ok = np.isfinite(x) & np.isfinite(s) & (s >= 0)
    x, s = x[ok], s[ok]
    if x.size == 0:
        return float("nan"), float("nan")
    if np.any(s == 0):
        return float(x[s == 0].mean()), 0.0
    w = 1.0 / s**2
    return float(np.sum(w * x) / np.sum(w)), float(1.0 / np.sqrt(np.sum(w)))


def se_decimals(se: float, decimals: int = 2) -> int:
    """Decimals that show a standard error to one significant digit, ``decimals`` to
    ``decimals + 2`` (``0.04`` at 2; ``0.004``; ``0.0004``; smaller ones as ``0.0000``)."""
    if not np.isfinite(se) or se <= 0:
        return decimals
    d = int(-np.floor(np.log10(se)))
    if round(se, d) >= 10.0 ** (1 - d):  # 0.0099 rounds to 0.01: one decimal fewer
        d -= 1
    return int(np.clip(d, decimals, decimals + 2))


@dataclass(frozen=True)
class TrialTable:
    """Table 1 over trials.

    Attributes
    ----------
    names : tuple of str
    values : (N, 6) float
        [|d_1..3|, |L_1..3|] per trial, mm; NaN where a |d_i| is not identifiable.
    mean, sd : (6,) float
        Over the finite entries of each column (sd NaN with fewer than two).
    counts : (6,) int
        Trials that entered each column.
    se : (N, 6) float
        Each value's standard error, mm (NaN where the value is NaN).
    weighted_mean, weighted_se : (6,) float
        Inverse-variance weighted mean of each column and its standard error, mm.
    """

    names: tuple[str, ...]
    values: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    counts: np.ndarray
    se: np.ndarray | None = None
    weighted_mean: np.ndarray | None = None
    weighted_se: np.ndarray | None = None

    def format(self, decimals: int = 2) -> str:
        """The table as fixed-width text, laid out like the paper's Table 1.

        A cell reads ``4.85 ± 0.04``: the value and its standard error (the error with one
        significant digit, up to two decimals more than the value: ``14.32 ± 0.004``).
        """
        width = max(8, *(len(n) for n in self.names)) if self.names else 8
        head = f"{'trial':<{width}}  " + "  ".join(f"{c + ' (mm)':>{CELL_WIDTH}}" for c in COLUMNS)
        lines = [head, "-" * len(head)]

        def cell(v: float, e: float | None) -> str:
            if not np.isfinite(v):
                return "—"
            if e is None or np.isnan(e):
                return f"{v:.{decimals}f}"
            return f"{v:.{decimals}f} ± {e:.{se_decimals(e, decimals)}f}"

        def row(label: str, vals: np.ndarray, errs: np.ndarray | None = None) -> str:
            errs_ = [None] * len(vals) if errs is None else errs
            cells = (cell(v, e) for v, e in zip(vals, errs_, strict=True))
            return f"{label:<{width}}  " + "  ".join(f"{c:>{CELL_WIDTH}}" for c in cells)

        se = self.se if self.se is not None else [None] * len(self.names)
        for name, vals, errs in zip(self.names, self.values, se, strict=True):
            lines.append(row(name, vals, errs))
        lines.append("-" * len(head))
        lines.append(row("mean", self.mean))
        lines.append(row("sd", self.sd))
        if self.weighted_mean is not None:
            lines.append(row("weighted", self.weighted_mean, self.weighted_se))
        if np.any(self.counts < len(self.names)):
            lines.append(
                f"{'n':<{width}}  "
                + "  ".join(f"{int(c):>{CELL_WIDTH}}" for c in self.counts)
                + "   (— : not identifiable in that trial)"
            )
        if self.se is not None:
            lines.append(
                "± : standard error within the trial (the frames' correlation in time "
                "allowed for); weighted: inverse-variance weighted mean ± its standard error"
            )
        return "\n".join(lines)


def column_stats(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column of ``values`` (n, k), NaN for a missing value: the mean, the sample sd
    (ddof 1) and the count of values (NaN mean without any, NaN sd without two)."""
    counts = np.isfinite(values).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.array(
            [np.nanmean(c) if n else np.nan for c, n in zip(values.T, counts, strict=True)]
        )
        sd = np.array(
            [
                np.nanstd(c, ddof=1) if n > 1 else np.nan
                for c, n in zip(values.T, counts, strict=True)
            ]
        )
    return mean, sd, counts


def trial_table(results: Sequence[TrialResult]) -> TrialTable:
    """Collect per-trial |d_i| and |L_i| into Table 1 with mean, sample sd and weighted mean."""
    if not results:
        raise ValueError("results: need at least one trial")
    values = np.array(
        [[np.nan if v is None else v for v in r.d_mm] + list(r.L_mm) for r in results],
        dtype=float,
    )
    se = np.array([list(r.se_d_mm) + list(r.se_L_mm) for r in results], dtype=float)
    se[~np.isfinite(values)] = np.nan
    mean, sd, counts = column_stats(values)
    weighted = np.array([weighted_mean(values[:, j], se[:, j]) for j in range(6)])
    return TrialTable(
        tuple(r.name for r in results),
        values,
        mean,
        sd,
        counts,
        se=se,
        weighted_mean=weighted[:, 0],
        weighted_se=weighted[:, 1],
    )


def plane_text(r: TrialResult) -> str:
    """Where a trial's finger was measured: ``flexion plane fitted (--plane finger): tilted
    5.00° against {w}'s x-y plane (abduction 5.00°), markers 0.02 mm RMS off it``."""
    p = r.plane
    if p.n_frames == 0:
        fell_back = " (its own plane is not defined: the finger did not flex)"
        why = fell_back if str(r.plane_mode) == "finger" else ""
        return f"measured in {{w}}'s x-y plane (--plane {r.plane_mode}){why}"
    tilt, abduction = (round(v, 2) + 0.0 for v in (p.tilt_deg, p.rotation_x_deg))
    return (
        f"flexion plane fitted (--plane {r.plane_mode}): tilted {tilt:.2f}° against "
        f"{{w}}'s x-y plane (abduction {abduction:.2f}°), markers "
        f"{p.out_of_plane_rms_mm:.2f} mm RMS off it"
    )


def mcp_text(r: TrialResult) -> str | None:
    """For a finger whose MCP centre was fixed in {w}, what that means; else None."""
    if not r.mcp_fixed:
        return None
    return (
        f"{r.finger_markers[3]} is a hand marker, fixed in {{w}}: the MCP centre is fitted as a "
        "point fixed in {w} and |d3| is its distance from that marker"
    )


def mcp_notes(results: Sequence[TrialResult]) -> list[str]:
    """The distinct :func:`mcp_text` notes of ``results``, sorted."""
    return sorted({mcp_text(r) for r in results} - {None})


def finger_block(title: str, results: Sequence[TrialResult]) -> str:
    """One finger's Table 1 under its title, with each trial's plane (:func:`plane_text`)."""
    lines = [title, "=" * len(title), trial_table(results).format()]
    for r in results:
        lines.append(f"{r.name}: {plane_text(r)}")
    lines.extend(mcp_notes(results))
    return "\n".join(lines)
