"""The options of a reconstruction: one frozen dataclass holding every stage's options.

:class:`ReconOptions` is the single source of the defaults that ``jcor reconstruct`` shows and
that :func:`recon.pipeline.reconstruct` uses.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum

from jcor.options import POSITIVE, at_least, check_ranges
from recon.detect import DetectOptions
from recon.label import LabelOptions
from recon.match import MatchOptions
from recon.track import TrackOptions

__all__ = ["Parallelism", "ReconOptions"]


class Parallelism(StrEnum):
    """How the blob detection runs in parallel."""

    THREADS = "threads"  # OpenCV and image decoding release the GIL; safe from any script
    PROCESSES = "processes"  # a forkserver pool; the calling script needs a __main__ guard


@dataclass(frozen=True, kw_only=True)
class ReconOptions:
    """Options of :func:`recon.pipeline.reconstruct`.

    Attributes
    ----------
    detect, match, label : stage options
    track : TrackOptions or None
        None: the gate is 40 % of the smallest marker spacing of the marker set (≥ 3 mm).
    max_gap_frames : int
        Longest gap the cubic spline fills.
    rigid_fill : bool
        Fill hand markers from the other hand markers first.
    rate_hz : float or None
        Frame rate; None takes a video's rate, or 120 Hz for image folders.
    strict : bool
        Cameras with different frame counts are an error (otherwise the common range is used).
    workers : int
        Parallel detection workers (≥ 1); 1 runs everything in this thread.
    parallel : Parallelism
        Threads (default: image decoding and OpenCV release the GIL; safe from any script) or
        processes (a ``forkserver`` pool, for file captures; the calling script needs an
        ``if __name__ == "__main__":`` guard). In-memory frames always use threads.
    chunk_frames : int
        Frames per detection task.
    progress : bool
        Show progress bars (tqdm) on the frame loops.
    allow_missing_markers : bool
        Markers of the set that are never found are an error unless this is True.
    initial_labels : Mapping[str, (3,) float] or None
        A user-labelled frame (marker -> position mm) at ``initial_frame``; overrides the
        automatic first-frame fit.
    initial_frame : int
    """

    detect: DetectOptions = field(default_factory=DetectOptions)
    match: MatchOptions = field(default_factory=MatchOptions)
    track: TrackOptions | None = None
    label: LabelOptions = field(default_factory=LabelOptions)
    max_gap_frames: int = field(default=10, metadata={"range": at_least(0)})
    rigid_fill: bool = True
    rate_hz: float | None = field(default=None, metadata={"range": POSITIVE})
    strict: bool = False
    workers: int = field(default=2, metadata={"range": at_least(1)})
    parallel: Parallelism = Parallelism.THREADS
    chunk_frames: int = field(default=64, metadata={"range": at_least(1)})
    progress: bool = True
    allow_missing_markers: bool = False
    initial_labels: Mapping[str, Sequence[float]] | None = None
    initial_frame: int = field(default=0, metadata={"range": at_least(0)})

    def __post_init__(self) -> None:
        check_ranges(self)
        object.__setattr__(self, "parallel", Parallelism(self.parallel))
