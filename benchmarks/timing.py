"""Repeated timing: the median of several runs, with the spread, as the benchmarks report it."""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Timing:
    """Wall-clock seconds of repeated runs.

    Attributes
    ----------
    runs_s : tuple of float
    """

    runs_s: tuple[float, ...]

    @property
    def median_s(self) -> float:
        return float(np.median(self.runs_s))

    @property
    def half_range_s(self) -> float:
        return 0.5 * (max(self.runs_s) - min(self.runs_s))

    def rate(self, items: float) -> tuple[float, float]:
        """Items per second: the median run's rate and half the range of the per-run rates."""
        rates = [items / t for t in self.runs_s]
        return float(np.median(rates)), 0.5 * (max(rates) - min(rates))

    def rate_text(self, items: float, digits: int = 0) -> str:
        med, spread = self.rate(items)
        return f"{med:,.{digits}f} ± {spread:,.{digits}f}"

    def ms_text(self, per: float = 1.0, digits: int = 1) -> str:
        med, spread = 1e3 * self.median_s / per, 1e3 * self.half_range_s / per
        return f"{med:.{digits}f} ± {spread:.{digits}f}"


def timed(fn, *args, repeats: int, warmup: int = 1, **kwargs):
    """Run ``fn`` ``warmup`` times untimed, then ``repeats`` times timed.

    Returns
    -------
    Timing, and the last call's result.
    """
    out = None
    for _ in range(warmup):
        out = fn(*args, **kwargs)
    runs = []
    for _ in range(max(int(repeats), 1)):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        runs.append(time.perf_counter() - t0)
    return Timing(tuple(runs)), out


def fmt_ratio(r: float) -> str:
    if not np.isfinite(r):
        return "–"
    return f"{r:.1f}×" if r >= 0.95 else f"{r:.2f}×"


@contextmanager
def one_cv2_thread():
    """Run OpenCV on one thread inside the block (per-core figures), then restore."""
    import cv2

    before = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(before)
