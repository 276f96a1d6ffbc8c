"""The state the passes over a trial hand on to each other.

:class:`Trial` is what no pass changes (the tracks, the frames, the marker set, the options).
:class:`LabelState` is what a pass may change: each pass takes one and returns a new one
(its arrays are read-only, so a pass cannot change the state it was given).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from recon.label.diameters import LearnedDiameters
from recon.label.options import LabelOptions
from recon.markerset import MarkerSet
from recon.match import FramePoints
from recon.track import Tracks

__all__ = ["LabelState", "Trial"]


def _frozen(a, dtype) -> np.ndarray:
    out = np.array(a, dtype=dtype)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class Trial:
    """The inputs of the passes over one trial.

    Attributes
    ----------
    tracks : Tracks
    frames : tuple of FramePoints, length T
    markerset : MarkerSet
    options : LabelOptions
    small : tuple of (N_t,) bool
        Per frame, the points too small to take a label (partly hidden markers).
    diameters : LearnedDiameters or None
        The diameters learned from the trial's points; ``markerset`` then carries their
        prior (:mod:`recon.label.diameters`) in place of the declared diameters. None: the
        marker set's diameters as declared.
    """

    tracks: Tracks
    frames: tuple[FramePoints, ...]
    markerset: MarkerSet
    options: LabelOptions
    small: tuple[np.ndarray, ...]
    diameters: LearnedDiameters | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "frames", tuple(self.frames))
        object.__setattr__(self, "small", tuple(_frozen(s, bool) for s in self.small))
        if len(self.frames) != self.tracks.n_frames or len(self.small) != len(self.frames):
            raise ValueError(
                f"trial: {len(self.frames)} frames and {len(self.small)} masks for "
                f"{self.tracks.n_frames} tracked frames"
            )

    @property
    def n_markers(self) -> int:
        return len(self.markerset)

    @property
    def hand(self) -> frozenset[int]:
        """The hand markers' indices."""
        return frozenset(int(m) for m in self.markerset.hand_indices)


@dataclass(frozen=True)
class LabelState:
    """What the passes know so far.

    Attributes
    ----------
    track_label : (K,) int
        Marker of each track, -1 while unlabelled (read-only).
    banned : frozenset of (int, int)
        (track, marker) pairs refuted by a check: that track never takes that marker again.
    key_frame : int
        The frame the labelling started from (-1 before it is chosen).
    fit_set : MarkerSet or None
        The marker set to fit frames to (None: the trial's own marker set). Once the key
        frame is labelled it holds the key frame's measured geometry.
    fit_options : LabelOptions or None
        The options for those fits (None: the trial's).
    pair_ranges : Mapping[(int, int), (float, float)]
        Learned distance ranges of marker pairs of one finger, mm (empty until learned).
    """

    track_label: np.ndarray
    banned: frozenset[tuple[int, int]] = frozenset()
    key_frame: int = -1
    fit_set: MarkerSet | None = None
    fit_options: LabelOptions | None = None
    pair_ranges: Mapping[tuple[int, int], tuple[float, float]] = field(
        default_factory=lambda: MappingProxyType({})
    )

    def __post_init__(self) -> None:
        object.__setattr__(self, "track_label", _frozen(self.track_label, np.int64))
        object.__setattr__(self, "banned", frozenset(self.banned))
        object.__setattr__(self, "pair_ranges", MappingProxyType(dict(self.pair_ranges)))

    @classmethod
    def unlabelled(cls, n_tracks: int) -> LabelState:
        """No track labelled yet."""
        return cls(np.full(n_tracks, -1, dtype=np.int64))

    def replace(self, **changes) -> LabelState:
        """A new state with ``changes`` (field name -> value)."""
        return dataclasses.replace(self, **changes)

    def with_labels(self, labels: Mapping[int, int]) -> LabelState:
        """Tracks ``k`` take markers ``labels[k]`` (-1: no label)."""
        if not labels:
            return self
        new = self.track_label.copy()
        for k, m in labels.items():
            new[k] = m
        return self.replace(track_label=new)

    def without_labels(self, tracks: Iterable[int]) -> LabelState:
        """Tracks lose their labels."""
        return self.with_labels({int(k): -1 for k in tracks})

    def with_banned(self, pairs: Iterable[tuple[int, int]]) -> LabelState:
        """(track, marker) ``pairs`` are refuted for good."""
        pairs = frozenset((int(k), int(m)) for k, m in pairs)
        return self.replace(banned=self.banned | pairs) if pairs - self.banned else self

    def fitting(self, trial: Trial) -> tuple[MarkerSet, LabelOptions]:
        """The marker set and options to fit frames with."""
        fit_set = trial.markerset if self.fit_set is None else self.fit_set
        return fit_set, trial.options if self.fit_options is None else self.fit_options

    def present(self, tracks: Sequence[int]) -> set[int]:
        """Markers held by ``tracks``."""
        lab = self.track_label[np.asarray(tracks, dtype=np.int64)]
        return set(lab[lab >= 0].tolist())
