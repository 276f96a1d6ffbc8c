"""Writing a reconstruction: its trajectory in every asked-for format plus the JSON summary."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from jcor.fileio import write_json
from recon.formats import write_trajectory
from recon.pipeline import ReconResult

__all__ = ["write_result"]


def write_result(result: ReconResult, outputs: Sequence[str | os.PathLike]) -> list[Path]:
    """Write the trajectory to each output (format from the suffix: .c3d, .trc, .csv) and the
    summary as JSON beside the first (``<stem>.summary.json``), all atomically."""
    written = []
    for p in outputs:
        written.append(Path(write_trajectory(p, result.trajectory)))
    if outputs:
        first = Path(outputs[0])
        js = first.with_name(first.stem + ".summary.json")
        written.append(write_json(js, result.summary.to_dict()))
    return written
