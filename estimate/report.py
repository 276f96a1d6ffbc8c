"""The estimate's JSON (the schema below, with per-trial diagnostics), written atomically.

Schema::

    {"model", "hand", "mcp_reference",
     "trials": [{"name", "d_mm": [d1, d2, d3] (null: not identifiable), "L_mm": [..],
                 "cost", "converged", "iterations", "flexion_range_deg": [..],
                 "message", "identifiable": [..], "not_identifiable_because": [..],
                 "se_d_mm", "se_L_mm", "d_fit_mm", "link_sd_before_mm", "link_sd_after_mm",
                 "frames_used", "frames_rejected", "frames_total", "hand_check"}],
     "mean": {"d_mm", "L_mm"}, "sd": {"d_mm", "L_mm"}, "n": {"d_mm", "L_mm"}}
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from estimate.table import trial_table
from estimate.trial import TrialResult
from jcor.fileio import write_json


def _num(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _list(values) -> list[float | None]:
    return [_num(v) for v in values]


def trial_dict(r: TrialResult) -> dict:
    """One trial as a JSON-ready dict."""
    ident = r.identifiability
    return {
        "name": r.name,
        "d_mm": [None if v is None else float(v) for v in r.d_mm],
        "L_mm": _list(r.L_mm),
        "cost": _num(r.cost),
        "converged": bool(r.converged),
        "iterations": int(r.iterations),
        "flexion_range_deg": _list(ident.flexion_range_deg),
        "message": r.message,
        "identifiable": [bool(v) for v in ident.identifiable],
        "not_identifiable_because": [s or None for s in ident.reasons],
        "se_d_mm": _list(ident.se_d_mm),
        "se_L_mm": _list(ident.se_L_mm),
        "d_fit_mm": _list(r.d_fit_mm),
        "link_sd_before_mm": _list(r.link_sd_before_mm),
        "link_sd_after_mm": _list(r.link_sd_after_mm),
        "frames_used": int(r.used.sum()),
        "frames_rejected": int(r.rejected.sum()),
        "frames_total": int(r.used.size),
        "hand_check": r.hand_check.message,
    }


def results_dict(results: Sequence[TrialResult]) -> dict:
    """All trials and their Table 1 statistics as a JSON-ready dict."""
    table = trial_table(results)
    first = results[0]
    return {
        "model": str(first.model),
        "hand": str(first.hand),
        "mcp_reference": str(first.mcp_reference),
        "trials": [trial_dict(r) for r in results],
        "mean": {"d_mm": _list(table.mean[:3]), "L_mm": _list(table.mean[3:])},
        "sd": {"d_mm": _list(table.sd[:3]), "L_mm": _list(table.sd[3:])},
        "n": {
            "d_mm": [int(n) for n in table.counts[:3]],
            "L_mm": [int(n) for n in table.counts[3:]],
        },
    }


def write_results_json(path: str | Path, results: Sequence[TrialResult]) -> Path:
    """Write :func:`results_dict` to ``path`` atomically."""
    return write_json(path, results_dict(results))
