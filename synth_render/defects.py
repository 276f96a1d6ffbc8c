"""What a real capture has that a clean scene lacks: markers hidden from every camera, and
stray reflections.

- :class:`OcclusionSpec` (``[occlusion]``): spans of frames in which a marker is not rendered
  in any camera, as when a hand turns a marker away from the whole rig. The gaps are the
  same in every camera, so the reconstruction has no view to measure the marker from and
  must fill them.
- :class:`StraySpec` (``[stray]``): static reflective spheres in the volume, seen by every
  camera that looks at them (a shiny screw head, a reflective patch on clothing), and glints:
  bright spots at fixed pixels of one camera's images (a specular highlight that camera
  alone sees). Both appear in the hand trial only; the calibration captures are rendered
  without them, as from a rig whose static reflections were masked while it was calibrated.

Shapes: ``(T, M)`` bool hidden samples for T frames and M markers; ``(K, 3)`` stray sphere
centres, mm.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from jcor.shapes import check_shape


def _whole(key: str, value, *, minimum: int) -> int:
    if isinstance(value, bool) or int(value) != value or value < minimum:
        raise ValueError(f"{key}: must be a whole number ≥ {minimum}, got {value!r}")
    return int(value)


@dataclass(frozen=True, kw_only=True)
class HiddenSpan:
    """Marker ``marker`` is not rendered in frames ``start .. start + frames - 1`` of the
    trial, in any camera."""

    marker: str = field(default="", metadata={"required": True})
    start: int = field(default=0, metadata={"required": True})
    frames: int = field(default=1, metadata={"required": True})

    def __post_init__(self) -> None:
        if not isinstance(self.marker, str) or not self.marker:
            raise ValueError(f"marker: must be a marker name, got {self.marker!r}")
        object.__setattr__(self, "start", _whole("start", self.start, minimum=0))
        object.__setattr__(self, "frames", _whole("frames", self.frames, minimum=1))

    @property
    def stop(self) -> int:
        """The first frame after the span."""
        return self.start + self.frames


@dataclass(frozen=True, kw_only=True)
class OcclusionSpec:
    """Markers hidden from every camera.

    Attributes
    ----------
    hide : tuple of HiddenSpan
        In TOML, ``hide = [{marker = "RWRA", start = 200, frames = 30}, ...]``. Spans of one
        marker may not overlap.
    """

    hide: tuple[HiddenSpan, ...] = field(default=(), metadata={"items": HiddenSpan})

    def __post_init__(self) -> None:
        spans = tuple(self.hide)
        for k, s in enumerate(spans):
            if not isinstance(s, HiddenSpan):
                raise ValueError(f"hide[{k}]: expected a table {{marker, start, frames}}")
        for k, a in enumerate(spans):
            for j in range(k):
                b = spans[j]
                if a.marker == b.marker and a.start < b.stop and b.start < a.stop:
                    raise ValueError(
                        f"hide[{k}]: {a.marker} frames {a.start}-{a.stop - 1} overlap hide[{j}] "
                        f"(frames {b.start}-{b.stop - 1}); give one span for them"
                    )
        object.__setattr__(self, "hide", spans)

    def check(self, marker_names, n_frames: int) -> None:
        """Raise ValueError (naming the span) for a marker the hand does not have or a span
        past the trial's ``n_frames``."""
        for k, s in enumerate(self.hide):
            if s.marker not in marker_names:
                raise ValueError(
                    f"[occlusion] hide[{k}]: the hand has no marker {s.marker!r}; its markers: "
                    f"{', '.join(marker_names)}"
                )
            if s.stop > n_frames:
                raise ValueError(
                    f"[occlusion] hide[{k}]: frames {s.start}-{s.stop - 1} run past the trial's "
                    f"{n_frames} frames (0-{n_frames - 1})"
                )

    def mask(self, marker_names, n_frames: int) -> np.ndarray:
        """``(T, M)`` bool: True where marker m is hidden in frame t."""
        names = list(marker_names)
        out = np.zeros((n_frames, len(names)), bool)
        for s in self.hide:
            out[s.start : min(s.stop, n_frames), names.index(s.marker)] = True
        return out


@dataclass(frozen=True, kw_only=True)
class Glint:
    """A bright disc at a fixed place of one camera's trial images.

    Attributes
    ----------
    camera : int
        The camera's index in the rig (0-based).
    x_px, y_px : float
        Centre, OpenCV pixel coordinates of the (distorted) image.
    radius_px : float
    level : float
        Grey level in (0, 1] of the disc (before the sensor's exposure).
    """

    camera: int = field(default=0, metadata={"required": True})
    x_px: float = field(default=0.0, metadata={"required": True})
    y_px: float = field(default=0.0, metadata={"required": True})
    radius_px: float = 3.0
    level: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "camera", _whole("camera", self.camera, minimum=0))
        for key in ("x_px", "y_px"):
            object.__setattr__(self, key, float(getattr(self, key)))
        if not 0.5 <= float(self.radius_px) <= 100:
            raise ValueError(f"radius_px: must be in [0.5, 100], got {self.radius_px!r}")
        object.__setattr__(self, "radius_px", float(self.radius_px))
        if not 0 < float(self.level) <= 1:
            raise ValueError(f"level: must be in (0, 1], got {self.level!r}")
        object.__setattr__(self, "level", float(self.level))


@dataclass(frozen=True, kw_only=True)
class StraySpec:
    """Stray reflections in the trial.

    Attributes
    ----------
    positions_mm : (K, 3) float
        Centres of static reflective spheres, mm from the centre of the capture volume (as
        ``[rig] look_at_mm``); rendered like markers, at ``[render] marker_level``.
    diameter_mm : float
        Their diameter.
    glints : tuple of Glint
        In TOML, ``glints = [{camera = 2, x_px = 700.0, y_px = 420.0, radius_px = 3.0}]``.
    """

    positions_mm: tuple[tuple[float, float, float], ...] = field(default=(), metadata={"rows": 3})
    diameter_mm: float = 8.0
    glints: tuple[Glint, ...] = field(default=(), metadata={"items": Glint})

    def __post_init__(self) -> None:
        p = np.asarray(self.positions_mm, dtype=float).reshape(-1, 3) if self.positions_mm else None
        if p is not None:
            check_shape("positions_mm", p, (None, 3))
            if not np.all(np.isfinite(p)):
                raise ValueError("positions_mm: every coordinate must be finite")
        object.__setattr__(
            self, "positions_mm", () if p is None else tuple(tuple(r) for r in p.tolist())
        )
        if not (np.isfinite(self.diameter_mm) and 0 < self.diameter_mm <= 100):
            raise ValueError(f"diameter_mm: must be in (0, 100] mm, got {self.diameter_mm!r}")
        object.__setattr__(self, "diameter_mm", float(self.diameter_mm))
        glints = tuple(self.glints)
        for k, g in enumerate(glints):
            if not isinstance(g, Glint):
                raise ValueError(f"glints[{k}]: expected a table {{camera, x_px, y_px, ...}}")
        object.__setattr__(self, "glints", glints)

    def check(self, n_cameras: int, width_px: int, height_px: int) -> None:
        """Raise ValueError (naming the glint) for a camera the rig does not have or a
        centre outside its image."""
        for k, g in enumerate(self.glints):
            if g.camera >= n_cameras:
                raise ValueError(
                    f"[stray] glints[{k}]: camera {g.camera}, but the rig has {n_cameras} "
                    f"cameras (0-{n_cameras - 1})"
                )
            if not (0 <= g.x_px <= width_px - 1 and 0 <= g.y_px <= height_px - 1):
                raise ValueError(
                    f"[stray] glints[{k}]: centre ({g.x_px:g}, {g.y_px:g}) px is outside the "
                    f"{width_px}×{height_px} image"
                )

    def world_positions(self, volume_centre_mm) -> np.ndarray:
        """``(K, 3)`` the spheres' centres in world mm."""
        p = np.asarray(self.positions_mm, dtype=float).reshape(-1, 3)
        return p + np.asarray(volume_centre_mm, dtype=float)

    def bodies(self, volume_centre_mm, n_frames: int, subdivisions: int, level: float):
        """The spheres as :class:`synth_render.render.Body` objects, still for ``n_frames``."""
        from synth_render.render import Body, sphere_mesh

        v, f = sphere_mesh(self.diameter_mm / 2, subdivisions)
        out = []
        for k, x in enumerate(self.world_positions(volume_centre_mm)):
            P = np.tile(np.eye(4), (n_frames, 1, 1))
            P[:, :3, 3] = x
            out.append(Body(name=f"stray{k}", vertices=v, faces=f, level=level, poses=P))
        return out


#: Sub-pixel samples per axis with which a glint's disc is anti-aliased.
GLINT_SAMPLES = 8


def glint_image(shape, glint: Glint) -> np.ndarray:
    """``(H, W)`` float32: the glint's disc, anti-aliased by its pixel coverage.

    The coverage of each pixel is the fraction of its GLINT_SAMPLES² sub-pixel samples
    within ``radius_px`` of the centre (pixel centres at whole coordinates, as OpenCV's)."""
    H, W = shape
    out = np.zeros((H, W), np.float32)
    r = glint.radius_px
    x0, x1 = max(0, int(np.floor(glint.x_px - r)) - 1), min(W, int(np.ceil(glint.x_px + r)) + 2)
    y0, y1 = max(0, int(np.floor(glint.y_px - r)) - 1), min(H, int(np.ceil(glint.y_px + r)) + 2)
    if x1 <= x0 or y1 <= y0:
        return out
    n = GLINT_SAMPLES
    sub = (np.arange(n) + 0.5) / n - 0.5
    xs = (np.arange(x0, x1)[:, None] + sub[None]).ravel()
    ys = (np.arange(y0, y1)[:, None] + sub[None]).ravel()
    inside = (xs[None, :] - glint.x_px) ** 2 + (ys[:, None] - glint.y_px) ** 2 <= r * r
    cover = inside.reshape(y1 - y0, n, x1 - x0, n).mean(axis=(1, 3))
    out[y0:y1, x0:x1] = glint.level * cover
    return out


def add_glints(images, glints) -> list[np.ndarray]:
    """The cameras' ``(H, W)`` float images with their glints added (brightest wins)."""
    out = list(images)
    for g in glints:
        out[g.camera] = np.maximum(out[g.camera], glint_image(out[g.camera].shape, g))
    return out


def hide_bodies(bodies, marker_names, hidden: np.ndarray) -> list:
    """``bodies`` with the marker bodies named in ``marker_names`` hidden where ``hidden``
    ``(T, M)`` says (other bodies, and markers never hidden, as they were)."""
    names = list(marker_names)
    h = np.asarray(hidden, dtype=bool)
    if h.ndim != 2 or h.shape[1] != len(names):
        raise ValueError(f"hidden: expected shape (T, {len(names)}), got {h.shape}")
    out = []
    for b in bodies:
        if b.name in names and h[:, names.index(b.name)].any():
            b = dataclasses.replace(b, hidden=h[:, names.index(b.name)].copy())
        out.append(b)
    return out
