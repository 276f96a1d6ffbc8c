"""The rig: the calibrated cameras plus the definition of the world frame they share.

A :class:`Rig` is what calibration produces and what reconstruction consumes. Its
:class:`RigMetadata` records the units (always mm), how the world frame was fixed, which axis
points up, and the quality figures of the calibration that made it.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from types import MappingProxyType

from calib.camera import Camera
from jcor.errors import JcorError


class UnknownCameraError(JcorError, KeyError):
    """A camera name that is not in the rig; the message lists the rig's names."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class WorldFrame(StrEnum):
    """How the world frame of a rig was fixed."""

    FIRST_CAMERA = "first-camera"  # the first camera's frame is the world frame
    BOARD = "board"  # a board lying on the floor: origin at its first corner
    WAND = "wand"  # a static wand or L-frame
    UNKNOWN = "unknown"  # e.g. an imported anipose file


class UpAxis(StrEnum):
    """Which world axis points up (NONE when the world frame is a camera's frame)."""

    Y = "y"
    Z = "z"
    NONE = "none"


def _frozen_map(value: Mapping | None, what: str) -> Mapping:
    if value is None:
        return MappingProxyType({})
    if not isinstance(value, Mapping):
        raise ValueError(f"metadata {what}: expected a table (mapping), got {type(value).__name__}")
    return MappingProxyType(dict(value))


@dataclass(frozen=True, kw_only=True)
class RigMetadata:
    """Units, world-frame definition and calibration quality of a rig.

    Attributes
    ----------
    units : str
        Length unit of translations; jcor always writes ``"mm"``.
    world_frame : WorldFrame
    up_axis : UpAxis
    method : str
        What made the rig: ``"board"``, ``"wand"``, ``"imported"``, ...
    rms_px : float or None
        Overall reprojection RMS of the calibration, px.
    camera_rms_px : mapping str -> float
        Per-camera reprojection RMS, px.
    camera_views : mapping str -> int
        Per-camera number of views (frames) used.
    wand_length_error_mean_mm, wand_length_error_sd_mm : float or None
        For a wand calibration: mean and sd of (measured − true) inter-marker distance, mm.
    extra : mapping str -> TOML value
        Any other metadata key (e.g. anipose's ``adjusted`` and ``error``), kept for the round
        trip.
    """

    units: str = "mm"
    world_frame: WorldFrame = WorldFrame.FIRST_CAMERA
    up_axis: UpAxis = UpAxis.NONE
    method: str = ""
    rms_px: float | None = None
    camera_rms_px: Mapping[str, float] = field(default_factory=dict)
    camera_views: Mapping[str, int] = field(default_factory=dict)
    wand_length_error_mean_mm: float | None = None
    wand_length_error_sd_mm: float | None = None
    extra: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.units, str) or not self.units:
            raise ValueError("metadata units: must be a non-empty string such as 'mm'")
        try:
            object.__setattr__(self, "world_frame", WorldFrame(self.world_frame))
        except ValueError:
            raise ValueError(
                f"metadata world_frame: {self.world_frame!r} is not one of "
                f"{[w.value for w in WorldFrame]}"
            ) from None
        try:
            object.__setattr__(self, "up_axis", UpAxis(self.up_axis))
        except ValueError:
            raise ValueError(
                f"metadata up_axis: {self.up_axis!r} is not one of {[u.value for u in UpAxis]}"
            ) from None
        for key in ("rms_px", "wand_length_error_mean_mm", "wand_length_error_sd_mm"):
            v = getattr(self, key)
            if v is not None:
                object.__setattr__(self, key, float(v))
        rms = _frozen_map(self.camera_rms_px, "camera_rms_px")
        views = _frozen_map(self.camera_views, "camera_views")
        object.__setattr__(self, "camera_rms_px", {k: float(v) for k, v in rms.items()})
        object.__setattr__(self, "camera_views", {k: int(v) for k, v in views.items()})
        object.__setattr__(self, "extra", dict(_frozen_map(self.extra, "extra")))


@dataclass(frozen=True, kw_only=True)
class Rig:
    """A set of cameras with distinct names in one world frame (mm).

    Attributes
    ----------
    cameras : tuple of Camera
        In rig-file order.
    metadata : RigMetadata
    """

    cameras: tuple[Camera, ...]
    metadata: RigMetadata = field(default_factory=RigMetadata)

    def __post_init__(self) -> None:
        cams = tuple(self.cameras)
        if not cams:
            raise ValueError("rig: needs at least one camera")
        for c in cams:
            if not isinstance(c, Camera):
                raise ValueError(f"rig: cameras must be Camera objects, got {type(c).__name__}")
        names = [c.name for c in cams]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"rig: camera names must be unique, repeated: {', '.join(dup)}")
        if not isinstance(self.metadata, RigMetadata):
            raise ValueError("rig: metadata must be a RigMetadata")
        object.__setattr__(self, "cameras", cams)

    @property
    def names(self) -> tuple[str, ...]:
        """Camera names, in order."""
        return tuple(c.name for c in self.cameras)

    def camera(self, name: str) -> Camera:
        """The camera called ``name``.

        Raises
        ------
        UnknownCameraError
            (a KeyError) listing the rig's camera names, when there is no such camera.
        """
        for c in self.cameras:
            if c.name == name:
                return c
        raise UnknownCameraError(
            f"rig has no camera {name!r}; its cameras are: {', '.join(self.names)}"
        )

    def index(self, name: str) -> int:
        """Position of camera ``name`` in :attr:`cameras`."""
        return self.names.index(self.camera(name).name)

    def __len__(self) -> int:
        return len(self.cameras)

    def __iter__(self) -> Iterator[Camera]:
        return iter(self.cameras)
