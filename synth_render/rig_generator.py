"""A synthetic camera rig: cameras on a ring around the capture volume, like a Vicon 512 rig.

World frame: z up, millimetres; the capture volume is centred on ``look_at_mm``. Camera k sits
at azimuth ``azimuth_start_deg + k · 360°/n`` (measured from +x towards +y), at
``distance_mm`` from the look-at point and ``elevation_deg`` above its horizontal plane, and
looks at it with its image x axis horizontal.

Cameras need not be synchronised: ``time_offset_frames`` gives each camera's offset in frames,
and camera c's frame n is then exposed at ``(n + time_offset_frames[c]) / rate`` on the first
camera's clock (``calib.rig.RigMetadata.time_offset_s``, in seconds, in the rig it makes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib.camera import Camera, DistortionModel
from calib.rig import Rig, RigMetadata, UpAxis, WorldFrame
from calib.transform import look_at
from jcor.names import check_path_name

#: The largest time offset of a camera a scene may give, in frames (either way).
MAX_TIME_OFFSET_FRAMES = 1000.0


@dataclass(frozen=True, kw_only=True)
class RigSpec:
    """Parameters of :func:`make_rig`.

    Attributes
    ----------
    n_cameras : int
    width_px, height_px : int
        Image size (the Vicon MX13's 1280 × 1024 by default).
    focal_px : float
        Focal length in pixels (fx = fy).
    distance_mm : float
        Camera centre to the look-at point.
    elevation_deg : float
        Angle of the camera above the horizontal plane through the look-at point.
    azimuth_start_deg : float
        Azimuth of the first camera.
    look_at_mm : (3,) float
    distortion : (5,) float
        OpenCV k1 k2 p1 p2 k3, the same for every camera.
    name_prefix : str
        Cameras are named ``<prefix>0``, ``<prefix>1``, ...
    time_offset_frames : (n_cameras,) float or ()
        When each camera exposes its frames relative to the first camera's clock, in frames
        (positive: later; fractions allowed); the first is therefore 0. Empty: every camera in
        sync. At most :data:`MAX_TIME_OFFSET_FRAMES` either way.
    """

    n_cameras: int = 4
    width_px: int = 1280
    height_px: int = 1024
    focal_px: float = 1800.0
    distance_mm: float = 1000.0
    elevation_deg: float = 40.0
    azimuth_start_deg: float = 45.0
    look_at_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    distortion: tuple[float, ...] = (-0.08, 0.04, 0.0, 0.0, 0.0)
    name_prefix: str = "cam"
    time_offset_frames: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for key in ("n_cameras", "width_px", "height_px"):
            v = getattr(self, key)
            if int(v) != v or v < 1:
                raise ValueError(f"{key}: must be a whole number ≥ 1, got {v}")
            object.__setattr__(self, key, int(v))
        for key in ("focal_px", "distance_mm"):
            v = float(getattr(self, key))
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{key}: must be > 0, got {getattr(self, key)}")
            object.__setattr__(self, key, v)
        if not -89.0 <= float(self.elevation_deg) <= 89.0:
            raise ValueError(f"elevation_deg: must be within ±89, got {self.elevation_deg}")
        dist = np.asarray(self.distortion, dtype=float).ravel()
        if dist.size != 5 or not np.all(np.isfinite(dist)):
            raise ValueError(
                f"distortion: expected 5 numbers k1 k2 p1 p2 k3, got {self.distortion}"
            )
        object.__setattr__(self, "distortion", tuple(float(v) for v in dist))
        look = np.asarray(self.look_at_mm, dtype=float).ravel()
        if look.size != 3:
            raise ValueError(f"look_at_mm: expected 3 numbers, got {self.look_at_mm}")
        object.__setattr__(self, "look_at_mm", tuple(float(v) for v in look))
        if not isinstance(self.name_prefix, str):
            raise ValueError(f"name_prefix: must be a string, got {self.name_prefix!r}")
        # The camera names become the rendered frame folders and the rig's camera names.
        last = f"{self.name_prefix}{self.n_cameras - 1}"
        check_path_name(last, f"name_prefix {self.name_prefix!r} makes the camera name")
        off = np.asarray(self.time_offset_frames, dtype=float).ravel()
        if off.size not in (0, self.n_cameras):
            raise ValueError(
                f"time_offset_frames: expected one offset per camera ({self.n_cameras}), or an "
                f"empty list for cameras in sync, got {off.size}: {list(self.time_offset_frames)}"
            )
        if not np.all(np.abs(off) <= MAX_TIME_OFFSET_FRAMES):  # NaN fails too
            raise ValueError(
                f"time_offset_frames: each offset must be a finite number of frames within "
                f"±{MAX_TIME_OFFSET_FRAMES:g}, got {list(self.time_offset_frames)}"
            )
        if off.size and off[0] != 0:
            raise ValueError(
                f"time_offset_frames: the first camera's offset must be 0, as the offsets are "
                f"on its clock; got {off[0]:g} (subtract it from every offset)"
            )
        object.__setattr__(self, "time_offset_frames", tuple(float(v) for v in off))

    @property
    def synchronised(self) -> bool:
        """Whether every camera exposes at the first camera's instants (all offsets 0)."""
        return not any(self.time_offset_frames)

    def offsets_frames(self) -> np.ndarray:
        """``(n_cameras,)`` each camera's time offset in frames (zeros when in sync)."""
        if not self.time_offset_frames:
            return np.zeros(self.n_cameras)
        return np.array(self.time_offset_frames)


def make_rig(spec: RigSpec, frame_rate_hz: float | None = None) -> Rig:
    """The rig described by ``spec`` (no randomness: the same spec gives the same rig).

    With ``frame_rate_hz`` and ``spec.time_offset_frames`` both given, the rig's metadata
    carries ``frame_rate_hz`` and every camera's ``time_offset_s`` (its offset in frames /
    ``frame_rate_hz``); :func:`synth_render.capture.render_capture` passes the scene's
    ``[motion] rate_hz``. Otherwise the metadata holds neither (the cameras' geometry alone).
    """
    K = np.array(
        [
            [spec.focal_px, 0.0, (spec.width_px - 1) / 2],
            [0.0, spec.focal_px, (spec.height_px - 1) / 2],
            [0.0, 0.0, 1.0],
        ]
    )
    target = np.array(spec.look_at_mm)
    el = np.deg2rad(spec.elevation_deg)
    cams = []
    for k in range(spec.n_cameras):
        az = np.deg2rad(spec.azimuth_start_deg + 360.0 * k / spec.n_cameras)
        offset = spec.distance_mm * np.array(
            [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)]
        )
        cams.append(
            Camera(
                name=f"{spec.name_prefix}{k}",
                size=(spec.width_px, spec.height_px),
                K=K,
                dist=np.array(spec.distortion),
                cam_from_world=look_at(target + offset, target),
                model=DistortionModel.OPENCV,
            )
        )
    timing: dict[str, object] = {}
    if spec.time_offset_frames and frame_rate_hz is not None:
        rate = float(frame_rate_hz)
        timing = {
            "frame_rate_hz": rate,
            "time_offset_s": {
                c.name: off / rate for c, off in zip(cams, spec.time_offset_frames, strict=True)
            },
        }
    meta = RigMetadata(
        units="mm",
        world_frame=WorldFrame.BOARD,
        up_axis=UpAxis.Z,
        method="synthetic",
        extra={"generator": "jcor synth_render", "truth": True},
        **timing,
    )
    return Rig(cameras=tuple(cams), metadata=meta)
