"""Several trials of one subject as the paper's Table 1: a row per trial, then mean and sd.

The sd is the sample sd (ddof = 1), as the paper's. A |d_i| that a trial could not identify
is left out of that column's mean and sd, and the table says how many trials it used.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from estimate.trial import TrialResult

COLUMNS = ("|d1| DIP", "|d2| PIP", "|d3| MCP", "|L1|", "|L2|", "|L3|")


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
    """

    names: tuple[str, ...]
    values: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    counts: np.ndarray

    def format(self, decimals: int = 2) -> str:
        """The table as fixed-width text, laid out like the paper's Table 1."""
        width = max(8, *(len(n) for n in self.names)) if self.names else 8
        head = f"{'trial':<{width}}  " + "  ".join(f"{c:>9}" for c in COLUMNS)
        lines = [head, "-" * len(head)]

        def row(label: str, vals: np.ndarray) -> str:
            cells = ("—" if not np.isfinite(v) else f"{v:.{decimals}f}" for v in vals)
            return f"{label:<{width}}  " + "  ".join(f"{c:>9}" for c in cells)

        for name, vals in zip(self.names, self.values, strict=True):
            lines.append(row(name, vals))
        lines.append("-" * len(head))
        lines.append(row("mean", self.mean))
        lines.append(row("sd", self.sd))
        if np.any(self.counts < len(self.names)):
            lines.append(
                f"{'n':<{width}}  "
                + "  ".join(f"{int(c):>9}" for c in self.counts)
                + "   (— : not identifiable in that trial)"
            )
        return "\n".join(lines)


def trial_table(results: Sequence[TrialResult]) -> TrialTable:
    """Collect per-trial |d_i| and |L_i| into Table 1 with mean and sample sd."""
    if not results:
        raise ValueError("results: need at least one trial")
    values = np.array(
        [[np.nan if v is None else v for v in r.d_mm] + list(r.L_mm) for r in results],
        dtype=float,
    )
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
    return TrialTable(tuple(r.name for r in results), values, mean, sd, counts)
