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


MAX_FRAME_RATE_HZ = 1e6
MAX_TIME_OFFSET_S = 3600.0
TIME_BASES = ("frame-numbers", "timestamps")  # what time offsets are measured against


def _number(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        try:
            import numpy as np

            if isinstance(value, np.integer | np.floating):
                return float(value)
        except ImportError:  # pragma: no cover
            pass
        raise ValueError(f"metadata {what}: expected a number, got {value!r}")
    return float(value)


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
    frame_rate_hz : float or None
        The cameras' nominal frame rate, Hz (the unit of the time offsets in frames).
    time_offset_s : mapping str -> float
        Per camera, when it exposes its frames relative to the first camera, s: camera c's
        frame number n is exposed at ``n / frame_rate_hz + time_offset_s[c]`` on the first
        camera's clock (positive: later). A camera not listed has offset 0 (in sync).
    time_offset_sd_s : mapping str -> float
        The standard uncertainty of each measured offset, s.
    time_base : str or None
        What the offsets were measured against: ``"frame-numbers"`` (frame number / rate) or
        ``"timestamps"`` (the capture's frame times on one clock); None when not recorded.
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
    frame_rate_hz: float | None = None
    time_offset_s: Mapping[str, float] = field(default_factory=dict)
    time_offset_sd_s: Mapping[str, float] = field(default_factory=dict)
    time_base: str | None = None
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
        if self.frame_rate_hz is not None:
            rate = _number(self.frame_rate_hz, "frame_rate_hz")
            if not 0.0 < rate <= MAX_FRAME_RATE_HZ:
                raise ValueError(
                    f"metadata frame_rate_hz: {rate!r} is not a frame rate; give the cameras' "
                    f"rate in Hz (above 0, at most {MAX_FRAME_RATE_HZ:g})"
                )
            object.__setattr__(self, "frame_rate_hz", rate)
        for key in ("time_offset_s", "time_offset_sd_s"):
            given = _frozen_map(getattr(self, key), key)
            table = {k: _number(v, f"{key}.{k}") for k, v in given.items()}
            bad = {k: v for k, v in table.items() if not abs(v) <= MAX_TIME_OFFSET_S}
            if bad or (key == "time_offset_sd_s" and any(v < 0 for v in table.values())):
                k, v = next(iter(bad.items())) if bad else min(table.items(), key=lambda kv: kv[1])
                raise ValueError(
                    f"metadata {key}.{k}: {v!r} s is not a time offset (a finite number of "
                    f"seconds within ±{MAX_TIME_OFFSET_S:g}"
                    + (", not negative" if key == "time_offset_sd_s" else "")
                    + "); measure it again with `jcor sync`"
                )
            object.__setattr__(self, key, table)
        if self.time_base is not None and self.time_base not in TIME_BASES:
            raise ValueError(
                f"metadata time_base: {self.time_base!r} is not one of {', '.join(TIME_BASES)}"
            )
        if self.time_offset_s and any(self.time_offset_s.values()) and self.frame_rate_hz is None:
            raise ValueError(
                "metadata time_offset_s: time offsets need the frame rate they were measured at "
                "(frame_rate_hz)"
            )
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
        meta = self.metadata
        for key in ("time_offset_s", "time_offset_sd_s"):
            unknown = sorted(set(getattr(meta, key)) - set(names))
            if unknown:
                raise ValueError(
                    f"metadata {key}: no camera named {', '.join(map(repr, unknown))} in the rig "
                    f"(its cameras are {', '.join(names)})"
                )

    def time_offset_s(self, name: str) -> float:
        """When camera ``name`` exposes its frames relative to the first camera, s (0: in
        sync; see :attr:`RigMetadata.time_offset_s`)."""
        return float(self.metadata.time_offset_s.get(self.camera(name).name, 0.0))

    @property
    def synchronised(self) -> bool:
        """Whether every camera exposes at the same instants (all time offsets 0)."""
        return not any(self.metadata.time_offset_s.values())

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


def check_rig_geometry(
    rig: Rig,
    names: tuple[str, ...] | list[str],
    *,
    marker_diameter_mm: float,
    min_spacing_diameters: float,
    max_distance_mm: float,
) -> None:
    """Refuse a rig that cannot triangulate markers of this size, naming the cause.

    In this order: fewer than two cameras (in the rig, or among ``names``, the cameras of the
    capture); a camera farther than ``max_distance_mm`` from the world origin (a translation
    that no lab holds, e.g. 1e308); cameras whose widest spacing is below
    ``min_spacing_diameters`` × the largest marker diameter (a rig in metres labelled mm puts
    its cameras a few "mm" apart). Non-finite values never get here: :class:`Camera` refuses
    them.

    Parameters
    ----------
    rig : Rig
    names : sequence of str
        The cameras that will be used, all in the rig.
    marker_diameter_mm : float
        The largest marker's diameter.
    min_spacing_diameters, max_distance_mm : float
        The rules (``recon.options.ReconOptions`` holds their defaults).

    Raises
    ------
    JcorError
    """
    import numpy as np

    if len(rig) < 2:
        raise JcorError(
            f"the rig has only one camera ({rig.names[0]}); 3D positions need at least two "
            "calibrated cameras that see the markers: calibrate the others with it"
        )
    if len(names) < 2:
        raise JcorError(
            f"the capture has only one camera of the rig ({', '.join(names) or 'none'}); 3D "
            "positions need at least two cameras that see the markers: add the footage of "
            f"another (the rig has {', '.join(rig.names)})"
        )
    cams = [rig.camera(n) for n in names]
    for c in cams:
        t = np.asarray(c.cam_from_world.translation, dtype=float)
        # |centre| = |t|; the norm cannot overflow once every component is within the limit
        if np.abs(t).max() > max_distance_mm or np.linalg.norm(t) > max_distance_mm:
            raise JcorError(
                f"camera {c.name}: its translation ({', '.join(f'{v:.4g}' for v in t)}) mm puts "
                f"it more than {max_distance_mm:g} mm from the world origin, farther than any lab; "
                "the rig file's value is wrong: recalibrate, or fix the camera's translation"
            )
    centres = np.array([c.center_world for c in cams])
    d = np.linalg.norm(centres[:, None] - centres[None], axis=-1)
    i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    need = min_spacing_diameters * marker_diameter_mm
    if d[i, j] < need:
        raise JcorError(
            f"the cameras are at most {d[i, j]:.3g} mm apart ({cams[i].name}–{cams[j].name}), "
            f"less than {min_spacing_diameters:g} × the largest marker ({marker_diameter_mm:g} "
            f"mm); the rig's translations look like metres (or another unit) labelled mm: "
            "convert them to mm (× 1000 from metres) or recalibrate"
        )
