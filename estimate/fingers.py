"""The fingers a trial holds, and the joint-centre estimate of each.

A digit n (2 index, 3 middle, 4 ring, 5 little) is estimated when the trial holds its four
markers ``TIPn``, ``DIPn``, ``PIPn`` and ``MCPn`` (the names come from that pattern; no
finger has code of its own). The middle finger's MCP marker is the hand's ``MCP3``, which
defines {w}: :class:`estimate.trial.EstimateOptions` fits its MCP centre as a point fixed in
{w} (``TrialResult.mcp_fixed``). Each finger is fitted on its own, in its own flexion plane
(``EstimateOptions.plane``), by :func:`estimate.trial.estimate_trial`.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from estimate.trial import (
    EstimateOptions,
    TrialInputError,
    TrialResult,
    estimate_trial,
    trial_label,
)
from recon.trajectory import Trajectory

log = logging.getLogger(__name__)

#: The digits jcor knows, with their names.
DIGIT_NAMES = {2: "index finger", 3: "middle finger", 4: "ring finger", 5: "little finger"}

#: The index finger: its results keep the single-finger names and keys.
INDEX = 2


@dataclass(frozen=True)
class Digit:
    """One finger.

    Attributes
    ----------
    number : int
        2 (index) to 5 (little).
    name : str
        ``index finger``, ``middle finger``, ...
    markers : (4,) str
        TIP, DIP, PIP and MCP marker names, ``TIPn`` .. ``MCPn``.
    """

    number: int
    name: str
    markers: tuple[str, str, str, str]

    @property
    def title(self) -> str:
        """``index finger (digit 2): TIP2 DIP2 PIP2 MCP2``."""
        return f"{self.name} (digit {self.number}): {' '.join(self.markers)}"


def digit(number: int) -> Digit:
    """The digit ``number`` (2..5).

    Raises
    ------
    ValueError
        For any other number.
    """
    n = int(number)
    if n not in DIGIT_NAMES:
        raise ValueError(f"digit: expected one of {sorted(DIGIT_NAMES)}, got {number}")
    return Digit(n, DIGIT_NAMES[n], tuple(f"{p}{n}" for p in ("TIP", "DIP", "PIP", "MCP")))


def digit_of(markers: Sequence[str]) -> Digit | None:
    """The digit whose four markers are ``markers`` (TIPn, DIPn, PIPn, MCPn), or None."""
    markers = tuple(markers)
    return next((d for d in map(digit, DIGIT_NAMES) if d.markers == markers), None)


def digits_in(names: Iterable[str], numbers: Sequence[int] | None = None) -> tuple[Digit, ...]:
    """The digits whose four markers are all among ``names``, in digit order.

    ``numbers`` limits them to those digits (each must be 2..5).
    """
    held = set(names)
    wanted = sorted(DIGIT_NAMES) if numbers is None else sorted({int(n) for n in numbers})
    return tuple(d for d in map(digit, wanted) if set(d.markers) <= held)


def parse_digits(text: str) -> tuple[int, ...]:
    """``"2,4"`` → ``(2, 4)``; raises ValueError naming what is wrong."""
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            n = int(part)
        except ValueError:
            raise ValueError(
                f"--fingers {text}: {part!r} is not a digit number; give digits 2-5 separated "
                "by commas, e.g. --fingers 2,4"
            ) from None
        if n not in DIGIT_NAMES:
            raise ValueError(
                f"--fingers {text}: digit {n} is not one of 2 (index), 3 (middle), 4 (ring), "
                "5 (little)"
            )
        out.append(n)
    if not out:
        raise ValueError(f"--fingers {text!r}: no digit given; e.g. --fingers 2,4")
    return tuple(sorted(set(out)))


def finger_options(options: EstimateOptions, d: Digit) -> EstimateOptions:
    """``options`` with the finger markers of ``d``."""
    return dataclasses.replace(options, finger_markers=d.markers)


def estimate_fingers(
    traj: Trajectory,
    options: EstimateOptions | None = None,
    digits: Sequence[Digit] | None = None,
    *,
    name: str | None = None,
    failures: dict[int, str] | None = None,
) -> dict[int, TrialResult]:
    """Estimate every finger of ``digits`` (default: all the trial holds) on its own.

    Parameters
    ----------
    traj : Trajectory
    options : EstimateOptions
        Its ``finger_markers`` are replaced by each digit's.
    digits : sequence of Digit, optional
    name : str, optional
        The trial's label.
    failures : dict, optional
        When given, a finger that cannot be estimated (:class:`TrialInputError`) is left
        out and its message stored here under its number; otherwise the error is raised.

    Returns
    -------
    dict
        Digit number → :class:`estimate.trial.TrialResult`, in digit order.

    Raises
    ------
    TrialInputError
        A trial with none of the digits' markers, or (without ``failures``) a finger that
        cannot be estimated.
    """
    opts = options or EstimateOptions()
    chosen = digits_in(traj.markers) if digits is None else tuple(digits)
    if not chosen:
        raise TrialInputError(
            f"{trial_label(traj, name)}: no finger to estimate: the trial holds none of TIPn, "
            "DIPn, PIPn, MCPn for n = 2..5 complete (map the file's names onto them with "
            "--rename)"
        )
    out = {}
    for d in chosen:
        try:
            out[d.number] = estimate_trial(traj, finger_options(opts, d), name=name)
        except TrialInputError as exc:
            if failures is None:
                raise
            failures[d.number] = str(exc)
            log.warning("%s: %s", d.title, exc)
    return out
