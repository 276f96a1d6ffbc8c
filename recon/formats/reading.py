"""What every trajectory reader does: open the file, refuse empty ones, build the result."""

from __future__ import annotations

import pathlib
from collections import Counter
from collections.abc import Sequence

import numpy as np

from jcor.errors import InputFileError
from recon.trajectory import Trajectory


def existing_file(path: str | pathlib.Path) -> pathlib.Path:
    """``path`` as a Path, after checking that it is a non-empty file."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: no such trajectory file")
    if path.stat().st_size == 0:
        raise InputFileError(f"{path}: the file is empty")
    return path


def read_lines(path: pathlib.Path) -> tuple[list[str], bool]:
    """The lines of a text file, and whether the file ends with a newline."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputFileError(f"{path}: not a text file ({exc})") from None
    if not text.strip():
        raise InputFileError(f"{path}: the file is empty")
    return text.splitlines(), text.endswith(("\n", "\r"))


def make_trajectory(
    path: pathlib.Path,
    markers_in_file: Sequence[str],
    positions: np.ndarray,
    *,
    rate_hz: float,
    first_frame: int,
    residuals: np.ndarray | None = None,
    n_cameras: np.ndarray | None = None,
    requested: Sequence[str] | None = None,
) -> Trajectory:
    """Build the trajectory read from ``path``, restricted to ``requested`` markers if given.

    Raises
    ------
    InputFileError
        For duplicate marker names or a non-positive rate in the file.
    MissingMarkerError
        When requested markers are absent; all of them are named.
    """
    duplicates = sorted(name for name, n in Counter(markers_in_file).items() if n > 1)
    if duplicates:
        raise InputFileError(
            f"{path}: duplicate marker names {', '.join(duplicates)}; rename them so that each "
            "marker has one name"
        )
    if not np.isfinite(rate_hz) or rate_hz <= 0:
        raise InputFileError(f"{path}: the frame rate must be positive, the file says {rate_hz}")
    if positions.shape[0] == 0:
        raise InputFileError(f"{path}: the file holds no frames")
    try:
        traj = Trajectory(
            markers=tuple(markers_in_file),
            positions=positions,
            rate_hz=rate_hz,
            residuals=residuals,
            n_cameras=n_cameras,
            source=path,
            first_frame=first_frame,
        )
    except ValueError as exc:  # what the file holds is not a trajectory (e.g. an empty name)
        raise InputFileError(f"{path}: {exc}") from None
    return traj if requested is None else traj.select(requested)
