"""Offscreen rendering of bodies seen by a rig, with pyrender on EGL (or OSMesa).

A :class:`Body` is a mesh with a grey level and a pose per frame (``world_from_body``,
``(T, 4, 4)``, mm). :class:`RigRenderer` builds one pyrender scene holding every body and
one camera node per rig camera, then renders frame t for every camera: the pinhole render
(:mod:`synth_render.distortion` plans its size and margin) is resampled through the lens
model. Images come out as ``(H, W)`` float32 in [0, 1].

pyrender is imported lazily, after ``PYOPENGL_PLATFORM`` defaults to ``egl``.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from calib.rig import Rig
from jcor.errors import JcorError
from synth_render.distortion import PinholeView, pinhole_view
from synth_render.glcamera import opengl_camera_pose, pyrender_intrinsics

log = logging.getLogger(__name__)

NO_CONTEXT_HELP = (
    "no OpenGL context for offscreen rendering could be made "
    "(PYOPENGL_PLATFORM={platform}): {error}. Install EGL and Mesa "
    "(`apt-get install libegl1 libgl1-mesa-dri`), or use OSMesa "
    "(`apt-get install libosmesa6` and set PYOPENGL_PLATFORM=osmesa)"
)


class Shading(StrEnum):
    """How markers look: ``flat`` gives uniform discs (retro-reflectors under ring lights);
    ``lit`` shades them with a directional light from each camera."""

    FLAT = "flat"
    LIT = "lit"


@dataclass(frozen=True, kw_only=True)
class RenderOptions:
    """Attributes
    ----------
    supersample : int
        Fine samples per output pixel along each axis, on top of pyrender's 4× MSAA.
    shading : Shading
    sphere_subdivisions : int
        Icosphere subdivisions of the marker meshes (3 = 1280 faces).
    marker_level, skin_level, background_level : float
        Grey levels in [0, 1] (before the sensor's exposure).
    light_intensity : float
        Directional light per camera for ``lit`` shading.
    znear_mm, zfar_mm : float
        Clipping planes.
    margin_px : int
        Border of the pinhole render beyond what the distorted image sees.
    """

    supersample: int = 2
    shading: Shading = Shading.FLAT
    sphere_subdivisions: int = 3
    marker_level: float = 1.0
    skin_level: float = 0.12
    background_level: float = 0.0
    light_intensity: float = 4.0
    znear_mm: float = 10.0
    zfar_mm: float = 20000.0
    margin_px: int = 4

    def __post_init__(self) -> None:
        if int(self.supersample) != self.supersample or not 1 <= self.supersample <= 8:
            raise ValueError(f"supersample: must be a whole number in 1..8, got {self.supersample}")
        object.__setattr__(self, "supersample", int(self.supersample))
        try:
            object.__setattr__(self, "shading", Shading(self.shading))
        except ValueError:
            raise ValueError(
                f"shading: must be one of {[s.value for s in Shading]}, got {self.shading!r}"
            ) from None
        if int(self.sphere_subdivisions) != self.sphere_subdivisions or not (
            1 <= self.sphere_subdivisions <= 6
        ):
            raise ValueError(
                "sphere_subdivisions: must be a whole number in 1..6, got "
                f"{self.sphere_subdivisions}"
            )
        for key in ("marker_level", "skin_level", "background_level"):
            v = float(getattr(self, key))
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{key}: must be in [0, 1], got {getattr(self, key)}")
            object.__setattr__(self, key, v)
        if not (0 < self.znear_mm < self.zfar_mm):
            raise ValueError(
                f"znear_mm, zfar_mm: need 0 < znear_mm < zfar_mm, got "
                f"{self.znear_mm}, {self.zfar_mm}"
            )
        if self.light_intensity <= 0:
            raise ValueError(f"light_intensity: must be > 0, got {self.light_intensity}")
        if int(self.margin_px) != self.margin_px or self.margin_px < 0:
            raise ValueError(f"margin_px: must be a whole number ≥ 0, got {self.margin_px}")


@dataclass(frozen=True, eq=False)
class Body:
    """A rigid mesh with a pose per frame.

    Attributes
    ----------
    name : str
    vertices : (V, 3) float
        In the body frame, mm.
    faces : (F, 3) int
    level : float
        Grey level in [0, 1] (ignored when ``texture`` is given).
    poses : (T, 4, 4) float
        ``world_from_body`` per frame.
    uv : (V, 2) float or None
        Texture coordinates for ``texture``.
    texture : (h, w) uint8 or None
        Grey texture image.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    level: float
    poses: np.ndarray
    uv: np.ndarray | None = None
    texture: np.ndarray | None = None

    @property
    def n_frames(self) -> int:
        return self.poses.shape[0]


def sphere_mesh(radius_mm: float, subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(V, 3)`` and faces ``(F, 3)`` of an icosphere with its vertices on the
    sphere of ``radius_mm``."""
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius_mm)
    return np.asarray(m.vertices), np.asarray(m.faces)


def capsule_mesh(length_mm: float, radius_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """A capsule along +z from 0 to ``length_mm`` (cap centres), ``(V, 3)`` and faces."""
    import trimesh

    m = trimesh.creation.capsule(height=length_mm, radius=radius_mm, count=[24, 24])
    v = np.asarray(m.vertices) + np.array([0.0, 0.0, length_mm / 2])
    return v, np.asarray(m.faces)


def box_mesh(half_extents) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    m = trimesh.creation.box(extents=2 * np.asarray(half_extents, dtype=float))
    return np.asarray(m.vertices), np.asarray(m.faces)


def import_pyrender():
    """pyrender, imported with ``PYOPENGL_PLATFORM`` defaulting to ``egl``."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    try:
        import pyrender
    except Exception as exc:  # ImportError, or OpenGL failing to load its platform library
        raise JcorError(
            NO_CONTEXT_HELP.format(platform=os.environ["PYOPENGL_PLATFORM"], error=exc)
        ) from exc
    return pyrender


def offscreen_renderer(width: int, height: int):
    """A pyrender OffscreenRenderer, or a :class:`JcorError` saying what to install."""
    pyrender = import_pyrender()
    try:
        return pyrender.OffscreenRenderer(width, height)
    except Exception as exc:
        raise JcorError(
            NO_CONTEXT_HELP.format(platform=os.environ.get("PYOPENGL_PLATFORM"), error=exc)
        ) from exc


def _read_grey_framebuffer(renderer, scene, flags):
    """Read only the red channel of pyrender's resolved framebuffer, ``(h, w)`` uint8.

    Replaces ``pyrender.Renderer._read_main_framebuffer`` on the renderer this module owns:
    pyrender's version also reads and linearises the depth buffer in numpy, which costs more
    than the rendering itself at 1280×1024 and more; the images here are grey.
    """
    from OpenGL import GL

    width, height = renderer._main_fb_dims[0], renderer._main_fb_dims[1]
    GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, renderer._main_fb_ms)
    GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, renderer._main_fb)
    GL.glBlitFramebuffer(
        0, 0, width, height, 0, 0, width, height, GL.GL_COLOR_BUFFER_BIT, GL.GL_LINEAR
    )
    GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, renderer._main_fb)
    GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
    buf = GL.glReadPixels(0, 0, width, height, GL.GL_RED, GL.GL_UNSIGNED_BYTE)
    grey = np.frombuffer(buf, dtype=np.uint8).reshape(height, width)
    return grey[::-1], None


def context_available() -> tuple[bool, str]:
    """Whether an offscreen context can be made, and why not (for test skips)."""
    try:
        r = offscreen_renderer(8, 8)
    except JcorError as exc:
        return False, str(exc)
    r.delete()
    return True, ""


class RigRenderer:
    """Renders a fixed set of bodies through every camera of a rig, frame by frame.

    Use as a context manager, or call :meth:`close`. One OpenGL context serves all cameras.
    """

    def __init__(self, rig: Rig, bodies: list[Body], options: RenderOptions) -> None:
        frames = {b.n_frames for b in bodies}
        if len(frames) > 1:
            raise ValueError(f"bodies: all need the same number of frames, got {sorted(frames)}")
        self.rig = rig
        self.bodies = bodies
        self.options = options
        self.n_frames = frames.pop() if frames else 0
        self.views: list[PinholeView] = [
            pinhole_view(c, supersample=options.supersample, margin_px=options.margin_px)
            for c in rig.cameras
        ]
        pyrender = import_pyrender()
        self._pyrender = pyrender
        s = options.supersample
        w0, h0 = self.views[0].size
        self._renderer = offscreen_renderer(w0 * s, h0 * s)
        inner = getattr(self._renderer, "_renderer", None)
        self._grey_readback = hasattr(inner, "_read_main_framebuffer")
        if self._grey_readback:
            inner._read_main_framebuffer = lambda scene, flags: _read_grey_framebuffer(
                inner, scene, flags
            )
        bg = options.background_level
        self._scene = pyrender.Scene(bg_color=[bg, bg, bg, 1.0], ambient_light=[0.0, 0.0, 0.0])
        self._nodes = []
        for body in bodies:
            mesh = self._mesh(body)
            self._nodes.append(self._scene.add(mesh, pose=body.poses[0] if self.n_frames else None))
        self._cam_nodes = []
        for cam, view in zip(rig.cameras, self.views, strict=True):
            fx, fy, cx, cy = pyrender_intrinsics(view.K, scale=s)
            pc = pyrender.IntrinsicsCamera(
                fx, fy, cx, cy, znear=options.znear_mm, zfar=options.zfar_mm
            )
            pose = opengl_camera_pose(cam.cam_from_world)
            self._cam_nodes.append(self._scene.add(pc, pose=pose, name=cam.name))
            if options.shading is Shading.LIT:
                light = pyrender.DirectionalLight(
                    color=np.ones(3), intensity=options.light_intensity
                )
                self._scene.add(light, pose=pose)
        self._flags = pyrender.RenderFlags.SKIP_CULL_FACES
        if options.shading is Shading.FLAT:
            self._flags |= pyrender.RenderFlags.FLAT

    def _mesh(self, body: Body):
        pyrender = self._pyrender
        if body.texture is not None:
            tex = np.ascontiguousarray(np.repeat(body.texture[..., None], 3, axis=2))
            sampler = pyrender.Sampler(magFilter=0x2601, minFilter=0x2703)  # LINEAR, LIN_MIP_LIN
            texture = pyrender.Texture(source=tex, source_channels="RGB", sampler=sampler)
            mat = pyrender.MetallicRoughnessMaterial(
                baseColorTexture=texture,
                baseColorFactor=[1.0, 1.0, 1.0, 1.0],
                metallicFactor=0.0,
                roughnessFactor=1.0,
            )
            prim = pyrender.Primitive(
                positions=body.vertices.astype(np.float32),
                texcoord_0=body.uv.astype(np.float32),
                indices=body.faces.astype(np.uint32),
                material=mat,
            )
            return pyrender.Mesh(primitives=[prim], name=body.name)
        g = float(body.level)
        mat = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=[g, g, g, 1.0], metallicFactor=0.0, roughnessFactor=0.6
        )
        import trimesh

        tm = trimesh.Trimesh(body.vertices, body.faces, process=False)
        return pyrender.Mesh.from_trimesh(tm, material=mat, smooth=True)

    def render_frame(self, t: int) -> list[np.ndarray]:
        """Frame ``t`` seen by every camera: a list of ``(H, W)`` float32 images in [0, 1]."""
        for body, node in zip(self.bodies, self._nodes, strict=True):
            self._scene.set_pose(node, body.poses[t])
        out = []
        s = self.options.supersample
        for view, node in zip(self.views, self._cam_nodes, strict=True):
            w, h = view.size
            if self._renderer.viewport_width != w * s or self._renderer.viewport_height != h * s:
                self._renderer.viewport_width, self._renderer.viewport_height = w * s, h * s
            self._scene.main_camera_node = node
            color, _ = self._renderer.render(self._scene, flags=self._flags)
            grey = color if color.ndim == 2 else color[..., 0]
            grey = grey.astype(np.float32) * np.float32(1.0 / 255.0)
            out.append(view.resample(grey))
        return out

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.delete()
            self._renderer = None

    def __enter__(self) -> RigRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
