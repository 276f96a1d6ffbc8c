"""Marker sets: the names, diameters and approximate rest positions the labeller fits to.

A marker set is a TOML file::

    [markerset]
    name = "right-hand-7"
    hand = "right"            # or "left"
    units = "mm"

    [[markers]]
    name = "RWRA"
    diameter_mm = 10.0
    position = [0.0, 0.0, 27.0]   # mm, in a hand frame (only relative positions matter)
    segment = "hand"              # "hand" markers are fitted as one body by the labeller;
                                  # others belong to a finger
    rigid = false                 # optional, hand markers only: a knuckle marker that moves
                                  # with its finger's flexion is not used by the rigid-body
                                  # gap fill (default: true for hand markers)

    [chains]
    finger2 = ["MCP2", "PIP2", "DIP2", "TIP2"]   # knuckle (a hand marker) to tip

Built-in sets (``recon/markersets/``): ``right_hand_7`` (the default: TIP2 DIP2 PIP2 MCP2
MCP3 RWRA RWRB), ``left_hand_7`` and ``right_hand_four_finger``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from jcor.errors import InputFileError
from jcor.fileio import read_toml
from jcor.names import builtin_file, is_file_spec
from jcor.shapes import check_shape

__all__ = [
    "BUILTIN_SETS",
    "DEFAULT_SET",
    "MarkerSet",
    "builtin_markerset",
    "default_markerset",
    "load_markerset",
    "read_markerset",
]

HAND_SEGMENT = "hand"
_DIR = Path(__file__).resolve().parent / "markersets"
BUILTIN_SETS = ("right_hand_7", "left_hand_7", "right_hand_four_finger")
DEFAULT_SET = "right_hand_7"  # the paper's 7-marker right-hand set


@dataclass(frozen=True, kw_only=True)
class MarkerSet:
    """Markers on a hand.

    Attributes
    ----------
    name : str
    hand : str
        ``"right"`` or ``"left"``.
    markers : tuple of str, length M
    positions_mm : (M, 3) float
        Approximate rest positions in a hand frame.
    diameters_mm : (M,) float
    segments : tuple of str, length M
        ``"hand"`` for hand markers (the labeller fits them as one body), otherwise the
        finger's chain name.
    chains : Mapping[str, tuple[str, ...]]
        Finger chains, knuckle (a hand marker) first, tip last.
    rigid : tuple of bool, length M, or None
        Markers that stay rigid with one another (the rigid-body gap fill uses only these);
        only hand markers can be rigid. None: every hand marker.
    """

    name: str
    hand: str
    markers: tuple[str, ...]
    positions_mm: np.ndarray
    diameters_mm: np.ndarray
    segments: tuple[str, ...]
    chains: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    rigid: tuple[bool, ...] | None = None

    def __post_init__(self) -> None:
        names = tuple(self.markers)
        m = len(names)
        if m == 0:
            raise ValueError(f"marker set {self.name}: has no markers")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"marker set {self.name}: repeated marker names {', '.join(dup)}")
        if self.hand not in ("right", "left"):
            raise ValueError(f"marker set {self.name}: hand must be 'right' or 'left'")
        pos = check_shape("positions_mm", self.positions_mm, (m, 3)).copy()
        dia = check_shape("diameters_mm", self.diameters_mm, (m,)).copy()
        if not np.isfinite(pos).all() or not (np.isfinite(dia).all() and (dia > 0).all()):
            raise ValueError(f"marker set {self.name}: positions/diameters must be finite, > 0")
        segs = tuple(self.segments)
        if len(segs) != m:
            raise ValueError(f"marker set {self.name}: need one segment per marker")
        chains = {k: tuple(v) for k, v in dict(self.chains).items()}
        for cname, chain in chains.items():
            unknown = [n for n in chain if n not in names]
            if unknown:
                raise ValueError(
                    f"marker set {self.name}: chain {cname} names unknown markers "
                    f"{', '.join(unknown)}"
                )
        n_hand = sum(s == HAND_SEGMENT for s in segs)
        if n_hand < 3:
            raise ValueError(
                f"marker set {self.name}: needs at least 3 markers with segment = 'hand' "
                f"(rigid), has {n_hand}"
            )
        if self.rigid is None:
            rigid = tuple(s == HAND_SEGMENT for s in segs)
        else:
            rigid = tuple(bool(r) for r in self.rigid)
            if len(rigid) != m:
                raise ValueError(f"marker set {self.name}: need one rigid flag per marker")
            loose = [
                n for n, r, s in zip(names, rigid, segs, strict=True) if r and s != HAND_SEGMENT
            ]
            if loose:
                raise ValueError(
                    f"marker set {self.name}: only hand markers can be rigid, not "
                    f"{', '.join(loose)} (segment is not 'hand')"
                )
        for a in (pos, dia):
            a.setflags(write=False)
        object.__setattr__(self, "rigid", rigid)
        object.__setattr__(self, "markers", names)
        object.__setattr__(self, "positions_mm", pos)
        object.__setattr__(self, "diameters_mm", dia)
        object.__setattr__(self, "segments", segs)
        object.__setattr__(self, "chains", chains)

    def __len__(self) -> int:
        return len(self.markers)

    def index(self, name: str) -> int:
        return self.markers.index(name)

    def renamed(self, names: Mapping[str, str]) -> MarkerSet:
        """The same set with markers renamed (``{old: new}``; names not given are kept), in
        its chains too. The labeller fits positions, not names, so a renamed set labels a
        capture exactly as the original does.

        Raises
        ------
        ValueError
            A name that is not a marker of the set, or new names that repeat.
        """
        unknown = [n for n in names if n not in self.markers]
        if unknown:
            raise ValueError(
                f"marker set {self.name}: has no marker {', '.join(unknown)} to rename"
            )
        new = tuple(names.get(n, n) for n in self.markers)
        return MarkerSet(
            name=self.name,
            hand=self.hand,
            markers=new,
            positions_mm=self.positions_mm,
            diameters_mm=self.diameters_mm,
            segments=self.segments,
            chains={k: tuple(names.get(n, n) for n in v) for k, v in self.chains.items()},
            rigid=self.rigid,
        )

    @property
    def hand_indices(self) -> np.ndarray:
        """Indices of the hand markers (the labeller fits them as one body)."""
        return np.array([i for i, s in enumerate(self.segments) if s == HAND_SEGMENT])

    @property
    def rigid_indices(self) -> np.ndarray:
        """Indices of the markers that stay rigid with one another (the rigid-body gap fill's
        group): the hand markers not marked ``rigid = false``."""
        return np.array([i for i, r in enumerate(self.rigid) if r], dtype=int)

    @property
    def chain_indices(self) -> dict[str, list[int]]:
        return {k: [self.index(n) for n in v] for k, v in self.chains.items()}


def read_markerset(path: str | os.PathLike) -> MarkerSet:
    """Read a marker-set TOML file.

    Raises
    ------
    InputFileError
        Naming the file and the key that is missing or wrong.
    """
    p = Path(path)
    return markerset_from_dict(read_toml(p, "marker set"), source=str(p))


def markerset_from_dict(data: Mapping, *, source: str = "<dict>") -> MarkerSet:
    head = data.get("markerset", {})
    rows = data.get("markers")
    if not rows:
        raise InputFileError(f"marker set {source}: no [[markers]] tables")
    names, pos, dia, segs, rigid = [], [], [], [], []
    for k, row in enumerate(rows):
        for key in ("name", "diameter_mm", "position"):
            if key not in row:
                raise InputFileError(f"marker set {source}: markers[{k}] has no '{key}'")
        names.append(str(row["name"]))
        pos.append(row["position"])
        dia.append(row["diameter_mm"])
        segs.append(str(row.get("segment", HAND_SEGMENT)))
        flag = row.get("rigid", segs[-1] == HAND_SEGMENT)
        if not isinstance(flag, bool):
            raise InputFileError(
                f"marker set {source}: markers[{k}] ({names[-1]}): rigid must be true or false, "
                f"got {flag!r}"
            )
        rigid.append(flag)
    try:
        return MarkerSet(
            name=str(head.get("name", Path(source).stem)),
            hand=str(head.get("hand", "right")),
            markers=tuple(names),
            positions_mm=np.asarray(pos, dtype=np.float64),
            diameters_mm=np.asarray(dia, dtype=np.float64),
            segments=tuple(segs),
            chains=dict(data.get("chains", {})),
            rigid=tuple(rigid),
        )
    except ValueError as exc:
        raise InputFileError(f"marker set {source}: {exc}") from exc


def builtin_markerset(name: str) -> MarkerSet:
    """One of :data:`BUILTIN_SETS` by name."""
    return read_markerset(builtin_file(_DIR, name, BUILTIN_SETS, "marker set", "sets"))


def load_markerset(spec: str | os.PathLike | None) -> MarkerSet:
    """A marker set from ``spec``: a marker-set file, the name of a built-in set, or None for
    :data:`DEFAULT_SET` (a path is told from a name by :func:`jcor.names.is_file_spec`)."""
    if spec is None:
        return default_markerset()
    if is_file_spec(spec):
        return read_markerset(spec)
    return builtin_markerset(os.fspath(spec))


def default_markerset() -> MarkerSet:
    """The paper's 7-marker right-hand set (:data:`DEFAULT_SET`)."""
    return builtin_markerset(DEFAULT_SET)
