"""Offscreen rendering of bodies seen by a rig, with pyrender on EGL (or OSMesa).

A :class:`Body` is a mesh with a grey level and a pose per frame (``world_from_body``,
``(T, 4, 4)``, mm), or per camera and frame ``(C, T, 4, 4)`` when the cameras are not
synchronised, or per camera, frame and exposure sample ``(C, T, S, 4, 4)`` when a frame
averages S instants of its exposure. :class:`RigRenderer` builds one pyrender scene holding
every body and one camera node per rig camera, then renders frame t for every camera: the
pinhole render (:mod:`synth_render.distortion` plans its size and margin) is resampled through
the lens model, and the S samples of a frame are averaged. Images come out as ``(H, W)``
float32 in [0, 1].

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

#: Fine-pixel granularity of the rendered window (framebuffers are reused between sizes).
ROI_QUANTUM = 64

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
    crop : bool
        Rasterise only the window of each view that can hold a body (the projected bounding
        boxes); the rest is background. Same pixels, several times faster for a hand.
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
    crop: bool = True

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
        if not isinstance(self.crop, bool):
            raise ValueError(f"crop: must be true or false, got {self.crop!r}")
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
    poses : (T, 4, 4), (C, T, 4, 4) or (C, T, S, 4, 4) float
        ``world_from_body`` per frame: the same for every camera, or per camera (cameras that
        are not synchronised each see the body at their own instants), or per camera and
        exposure sample (the frame is the mean of the S renders).
    uv : (V, 2) float or None
        Texture coordinates for ``texture``.
    texture : (h, w) uint8 or None
        Grey texture image.
    hidden : (T,) bool or None
        Frames in which the body is not drawn, in any camera (None: drawn in every frame).
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    level: float
    poses: np.ndarray
    uv: np.ndarray | None = None
    texture: np.ndarray | None = None
    hidden: np.ndarray | None = None

    def __post_init__(self) -> None:
        P = np.asarray(self.poses)
        if P.ndim not in (3, 4, 5) or P.shape[-2:] != (4, 4):
            raise ValueError(
                f"poses of {self.name!r}: expected shape (T, 4, 4), (C, T, 4, 4) or "
                f"(C, T, S, 4, 4), got {P.shape}"
            )
        if self.hidden is not None:
            h = np.asarray(self.hidden)
            if h.dtype != bool or h.shape != (self.n_frames,):
                raise ValueError(
                    f"hidden of {self.name!r}: expected a bool array of shape "
                    f"({self.n_frames},), got {h.dtype} {h.shape}"
                )

    def drawn(self, frame: int) -> bool:
        """Whether the body is drawn in ``frame``."""
        return self.hidden is None or not bool(self.hidden[frame])

    @property
    def n_frames(self) -> int:
        return self.poses.shape[0 if self.poses.ndim == 3 else 1]

    @property
    def n_cameras(self) -> int | None:
        """Cameras the poses are given for (None: the same poses for every camera)."""
        return None if self.poses.ndim == 3 else self.poses.shape[0]

    @property
    def n_samples(self) -> int:
        """Exposure samples per frame (1 for an instantaneous exposure)."""
        return self.poses.shape[2] if self.poses.ndim == 5 else 1

    def pose(self, camera: int, frame: int, sample: int = 0) -> np.ndarray:
        """``world_from_body`` ``(4, 4)`` that camera ``camera`` sees in ``frame``."""
        P = self.poses
        if P.ndim == 3:
            return P[frame]
        if P.ndim == 4:
            return P[camera, frame]
        return P[camera, frame, sample]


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


def delete_offscreen(renderer) -> None:
    """Free a pyrender OffscreenRenderer without ending other renderers' contexts.

    pyrender's EGL ``delete`` calls ``eglTerminate`` on the display, which every context in
    the process shares: any other live renderer stops working. Here the context is destroyed
    and the display left initialised.
    """
    platform = getattr(renderer, "_platform", None)
    if platform is None or not hasattr(platform, "_egl_display"):
        renderer.delete()
        return
    from OpenGL import EGL

    platform.make_current()
    renderer._renderer.delete()
    display, context = platform._egl_display, platform._egl_context
    EGL.eglMakeCurrent(display, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE, EGL.EGL_NO_CONTEXT)
    if context is not None:
        EGL.eglDestroyContext(display, context)
    platform._egl_context = None
    platform._egl_display = None
    renderer._renderer = None
    renderer._platform = None


def context_available() -> tuple[bool, str]:
    """Whether an offscreen context can be made, and why not (for test skips)."""
    try:
        r = offscreen_renderer(8, 8)
    except JcorError as exc:
        return False, str(exc)
    delete_offscreen(r)
    return True, ""


class RigRenderer:
    """Renders a fixed set of bodies through every camera of a rig, frame by frame.

    Use as a context manager, or call :meth:`close`. One OpenGL context serves all cameras.
    """

    def __init__(self, rig: Rig, bodies: list[Body], options: RenderOptions) -> None:
        frames = {b.n_frames for b in bodies}
        if len(frames) > 1:
            raise ValueError(f"bodies: all need the same number of frames, got {sorted(frames)}")
        for b in bodies:
            if b.n_cameras not in (None, len(rig)):
                raise ValueError(
                    f"bodies: {b.name!r} has poses for {b.n_cameras} cameras, the rig has "
                    f"{len(rig)}"
                )
        samples = {b.n_samples for b in bodies}
        if len(samples) > 1:
            raise ValueError(
                f"bodies: all need the same number of exposure samples, got {sorted(samples)}"
            )
        self.n_samples = samples.pop() if samples else 1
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
            pose = body.pose(0, 0) if self.n_frames else None
            self._nodes.append(self._scene.add(mesh, pose=pose))
        self._cam_nodes = []
        self._full_cxcy: dict[int, tuple[float, float]] = {}
        # background as the framebuffer stores it (8-bit)
        self._background = np.float32(round(options.background_level * 255) / 255)
        lo = [np.min(b.vertices, axis=0) for b in bodies]
        hi = [np.max(b.vertices, axis=0) for b in bodies]
        bits = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], bool)
        self._corners = np.array(
            [np.where(bits, b_hi, b_lo) for b_lo, b_hi in zip(lo, hi, strict=True)]
        ).reshape(len(bodies), 8, 3)
        for cam, view in zip(rig.cameras, self.views, strict=True):
            fx, fy, cx, cy = pyrender_intrinsics(view.K, scale=s)
            pc = pyrender.IntrinsicsCamera(
                fx, fy, cx, cy, znear=options.znear_mm, zfar=options.zfar_mm
            )
            pose = opengl_camera_pose(cam.cam_from_world)
            self._cam_nodes.append(self._scene.add(pc, pose=pose, name=cam.name))
            self._full_cxcy[id(self._cam_nodes[-1])] = (cx, cy)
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
        """Frame ``t`` seen by every camera: a list of ``(H, W)`` float32 images in [0, 1].

        Each camera sees the bodies at its own poses; a frame with S exposure samples is the
        mean of its S renders."""
        out = []
        for c in range(len(self.views)):
            image = self._render_view(c, t, 0)
            for k in range(1, self.n_samples):
                image = image + self._render_view(c, t, k)
            if self.n_samples > 1:
                image = image * np.float32(1.0 / self.n_samples)
            out.append(image)
        return out

    def _render_view(self, c: int, t: int, sample: int) -> np.ndarray:
        """Camera c's ``(H, W)`` float32 image of the bodies at their poses of frame t."""
        for body, node in zip(self.bodies, self._nodes, strict=True):
            self._scene.set_pose(node, body.pose(c, t, sample))
            node.mesh.is_visible = body.drawn(t)
        corners = self._world_corners(t, c, sample)
        view, node = self.views[c], self._cam_nodes[c]
        roi = self._roi(c, corners) if self.options.crop else None
        image = self._render_pinhole(view, node, roi)
        return view.resample(image, roi, float(self._background))

    def _world_corners(self, t: int, c: int = 0, sample: int = 0) -> np.ndarray:
        """The corners of every body's bounding box that camera c sees in frame t, world mm,
        ``(8·B, 3)``."""
        drawn = [k for k, b in enumerate(self.bodies) if b.drawn(t)]
        if not drawn:
            return np.zeros((0, 3))
        P = np.stack([self.bodies[k].pose(c, t, sample) for k in drawn])  # (B, 4, 4)
        pts = np.einsum("bij,bkj->bki", P[:, :3, :3], self._corners[drawn]) + P[:, None, :3, 3]
        return pts.reshape(-1, 3)

    def _roi(self, c: int, corners: np.ndarray) -> tuple[int, int, int, int] | None:
        """Fine-pixel window ``(x0, y0, w, h)`` of camera c's pinhole render that holds every
        body (None: render everything). Perspective maps a box's convex hull into the convex
        hull of its projected corners, so the window is conservative."""
        s = self.options.supersample
        view = self.views[c]
        W, H = view.size[0] * s, view.size[1] * s
        if corners.shape[0] == 0:
            return (0, 0, 0, 0)
        pc = self.rig.cameras[c].cam_from_world.apply(corners)
        if np.any(pc[:, 2] <= self.options.znear_mm):
            return None
        K = view.K
        u = (K[0, 0] * pc[:, 0] + K[0, 1] * pc[:, 1]) / pc[:, 2] + K[0, 2]
        v = K[1, 1] * pc[:, 1] / pc[:, 2] + K[1, 2]
        pad = 2.0  # output px
        x0 = max(0, int(np.floor((u.min() - pad + 0.5) * s)))
        y0 = max(0, int(np.floor((v.min() - pad + 0.5) * s)))
        x1 = min(W, int(np.ceil((u.max() + pad + 0.5) * s)))
        y1 = min(H, int(np.ceil((v.max() + pad + 0.5) * s)))
        if x1 <= x0 or y1 <= y0:
            return (0, 0, 0, 0)
        # round sizes up to a multiple of ROI_QUANTUM so framebuffers are reused
        w = min(W, -(-(x1 - x0) // ROI_QUANTUM) * ROI_QUANTUM)
        h = min(H, -(-(y1 - y0) // ROI_QUANTUM) * ROI_QUANTUM)
        x0, y0 = min(x0, W - w), min(y0, H - h)
        return (x0, y0, w, h)

    def _render_pinhole(self, view: PinholeView, node, roi) -> np.ndarray:
        """The fine pinhole image float32: all of it, ``(s·h_p, s·w_p)``, or, with ``roi``
        ``(x0, y0, w, h)``, only that window ``(h, w)``."""
        s = self.options.supersample
        x0, y0, w, h = roi if roi is not None else (0, 0, view.size[0] * s, view.size[1] * s)
        if w == 0 or h == 0:
            return np.zeros((0, 0), np.float32)
        cam = node.camera
        cx, cy = self._full_cxcy[id(node)]
        cam.cx, cam.cy = cx - x0, cy - y0
        if self._renderer.viewport_width != w or self._renderer.viewport_height != h:
            self._renderer.viewport_width, self._renderer.viewport_height = w, h
        self._scene.main_camera_node = node
        color, _ = self._renderer.render(self._scene, flags=self._flags)
        grey = color if color.ndim == 2 else color[..., 0]
        return grey.astype(np.float32) * np.float32(1.0 / 255.0)

    def close(self) -> None:
        if self._renderer is not None:
            delete_offscreen(self._renderer)
            self._renderer = None

    def __enter__(self) -> RigRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
