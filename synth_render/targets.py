"""Calibration targets for synthetic captures: a ChArUco board, a marker wand, the static frame.

Board frame: calib.board's (OpenCV's): origin at the board's outer top-left corner, x along
its columns of squares, y along its rows, z into the board. The texture is cv2.aruco's own
board image (``calib.board.Board.image``) with a white border. A board lying face up in the
static frame has ``world_from_board = diag(1, −1, −1)`` with its origin at the world origin:
the world frame of the true rig.

Wand frame: the frame of the wand TOML (``calib.wand``), markers along its x axis.

Shapes: ``(T, 4, 4)`` poses ``world_from_board`` / ``world_from_wand``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jcor.shapes import check_shape
from synth_render.render import Body, sphere_mesh

#: A face-up board in the world (z up): board x = world x, board y = −world y, z = −world z.
WORLD_FROM_BOARD_FACE_UP = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True, kw_only=True)
class BoardSpec:
    """A ChArUco board and how it moves through the volume.

    Attributes
    ----------
    cols, rows : int
        Squares along x and y.
    square_mm, marker_mm : float
    dictionary : str
        cv2.aruco dictionary name.
    px_per_square : int
        Texture resolution.
    border_mm : float
        White border around the squares.
    white_level, black_level : float
        Grey levels of the print in [0, 1].
    max_tilt_deg : float
        Largest tilt of the board's normal away from vertical (towards the cameras).
    volume_mm : (3,) float
        Half extents of the box (about the rig's look-at point) the board's centre visits.
    floor_below_mm : float
        The static board, which defines the world, lies this far below the centre of the
        capture volume (the rig's look-at point, about which the hand, the moving board and
        the wand move). The default, 180 mm, keeps everything that moves above the floor and
        the whole static board in view. The moving board's lowest point reaches
        ``volume_mm[2]`` plus its tilt extent below the centre: 80 + sin 25° · 200 = 165 mm
        at most for the default board (200 mm is the half diagonal of its 280 × 200 mm of
        squares with the 20 mm border), so it stays at least 15 mm above the floor. The
        wand's lowest marker surface reaches 80 + sin 30° · 120 + 7 = 147 mm below the centre,
        the default hand's lowest marker 86 mm (the fingertip in full flexion, palm down):
        the hand stays 94 mm or more above the board. Lower floors push the static board
        towards the bottom of the images: at 180 mm it lies wholly (white border included)
        inside every camera of the default rig (1 m from the centre, 40° up), with its
        ChArUco corners 144 px (1280 × 1024) and 72 px (640 × 512) from the image edge.
    """

    cols: int = 7
    rows: int = 5
    square_mm: float = 40.0
    marker_mm: float = 30.0
    dictionary: str = "DICT_5X5_100"
    px_per_square: int = 80
    border_mm: float = 20.0
    white_level: float = 0.85
    black_level: float = 0.05
    max_tilt_deg: float = 25.0
    volume_mm: tuple[float, float, float] = (120.0, 120.0, 80.0)
    floor_below_mm: float = 180.0

    def __post_init__(self) -> None:
        board = self.board  # validates the geometry and the dictionary
        del board
        if int(self.px_per_square) != self.px_per_square or self.px_per_square < 8:
            raise ValueError(f"px_per_square: must be a whole number ≥ 8, got {self.px_per_square}")
        if self.border_mm < 0:
            raise ValueError(f"border_mm: must be ≥ 0, got {self.border_mm}")
        for key in ("white_level", "black_level"):
            if not 0 <= getattr(self, key) <= 1:
                raise ValueError(f"{key}: must be in [0, 1], got {getattr(self, key)}")
        if not 0 <= self.max_tilt_deg < 80:
            raise ValueError(f"max_tilt_deg: must be in [0, 80), got {self.max_tilt_deg}")
        v = check_shape("volume_mm", self.volume_mm, (3,))
        if np.any(v < 0):
            raise ValueError(f"volume_mm: must be ≥ 0, got {list(self.volume_mm)}")
        object.__setattr__(self, "volume_mm", tuple(float(x) for x in v))
        if not (np.isfinite(self.floor_below_mm) and self.floor_below_mm >= 0):
            raise ValueError(f"floor_below_mm: must be ≥ 0, got {self.floor_below_mm}")
        object.__setattr__(self, "floor_below_mm", float(self.floor_below_mm))

    @property
    def board(self):
        """The :class:`calib.board.Board` (ChArUco) this spec prints."""
        from calib.board import Board, BoardKind

        try:
            return Board(
                kind=BoardKind.CHARUCO,
                cols=self.cols,
                rows=self.rows,
                square_mm=self.square_mm,
                marker_mm=self.marker_mm,
                dictionary=self.dictionary,
            )
        except ValueError as exc:
            raise ValueError(f"cols/rows/square_mm/marker_mm/dictionary: {exc}") from None

    @property
    def centre_mm(self) -> np.ndarray:
        """Centre of the squares in the board's own frame, mm ``(3,)``."""
        return np.array([self.cols * self.square_mm / 2, self.rows * self.square_mm / 2, 0.0])

    @property
    def static_centre_world_mm(self) -> np.ndarray:
        """Centre of the squares of the static (face-up, origin-defining) board, world mm."""
        mid = np.array([self.cols * self.square_mm / 2, self.rows * self.square_mm / 2, 0.0])
        return WORLD_FROM_BOARD_FACE_UP @ mid

    @property
    def volume_centre_world_mm(self) -> np.ndarray:
        """Centre of the capture volume, world mm: ``floor_below_mm`` above the static
        board's centre."""
        return self.static_centre_world_mm + np.array([0.0, 0.0, self.floor_below_mm])

    @property
    def corners_world_mm(self) -> np.ndarray:
        """The static board's outer corners (its white border's), world mm ``(4, 3)``."""
        b = self.border_mm
        w, h = self.cols * self.square_mm, self.rows * self.square_mm
        corners = np.array([[-b, -b, 0], [w + b, -b, 0], [w + b, h + b, 0], [-b, h + b, 0]], float)
        return corners @ WORLD_FROM_BOARD_FACE_UP.T

    def body(self, poses) -> Body:
        """The textured board as a :class:`Body` at ``poses`` ``(T, 4, 4)``."""
        board = self.board
        pps = int(self.px_per_square)
        img = board.image((self.cols * pps, self.rows * pps), margin_px=0)
        px_per_mm = pps / self.square_mm
        border_px = round(self.border_mm * px_per_mm)
        img = np.pad(img, border_px, constant_values=255)
        b = border_px / px_per_mm
        w, h = self.cols * self.square_mm, self.rows * self.square_mm
        level = self.black_level + (self.white_level - self.black_level) * (img / 255.0)
        tex = np.clip(np.rint(level * 255), 0, 255).astype(np.uint8)
        verts = np.array([[-b, -b, 0], [w + b, -b, 0], [w + b, h + b, 0], [-b, h + b, 0]], float)
        # pyrender flips textures vertically: v = 0 is the image's last row.
        uv = np.column_stack([(verts[:, 0] + b) / (w + 2 * b), 1 - (verts[:, 1] + b) / (h + 2 * b)])
        faces = np.array([[0, 1, 2], [0, 2, 3]])
        return Body(
            name="board",
            vertices=verts,
            faces=faces,
            level=1.0,
            poses=check_shape("poses", poses, (None, 4, 4)),
            uv=uv,
            texture=tex,
        )

    def random_poses(self, n: int, centre_mm, rng: np.random.Generator) -> np.ndarray:
        """``n`` poses ``world_from_board`` ``(n, 4, 4)``: face up, tilted up to
        ``max_tilt_deg`` in a random direction, turned about the vertical at random, centred
        at a random point of the volume around ``centre_mm``."""
        import cv2

        out = np.tile(np.eye(4), (n, 1, 1))
        mid = np.array([self.cols * self.square_mm / 2, self.rows * self.square_mm / 2, 0.0])
        for k in range(n):
            yaw = rng.uniform(-np.pi, np.pi)
            tilt = np.deg2rad(self.max_tilt_deg) * np.sqrt(rng.uniform())
            axis_az = rng.uniform(-np.pi, np.pi)
            Rz, _ = cv2.Rodrigues(np.array([0.0, 0.0, yaw]))
            Rt, _ = cv2.Rodrigues(tilt * np.array([np.cos(axis_az), np.sin(axis_az), 0.0]))
            R = Rt @ Rz @ WORLD_FROM_BOARD_FACE_UP
            c = np.asarray(centre_mm) + rng.uniform(-1, 1, 3) * np.array(self.volume_mm)
            out[k, :3, :3] = R
            out[k, :3, 3] = c - R @ mid
        return out


@dataclass(frozen=True, kw_only=True)
class WandSpec:
    """A linear three-marker wand with unequal spacing, waved through the volume.

    Attributes
    ----------
    positions_mm : (M,) float
        Marker positions along the wand's x axis, mm (default 0, 80, 240: the middle marker
        at a third of the length, so the ends can be told apart).
    marker_diameter_mm : float
    volume_mm : (3,) float
        Half extents of the box the wand's middle sweeps.
    max_pitch_deg : float
        Largest angle of the wand out of the horizontal plane.
    """

    positions_mm: tuple[float, ...] = (0.0, 80.0, 240.0)
    marker_diameter_mm: float = 14.0
    volume_mm: tuple[float, float, float] = (150.0, 150.0, 80.0)
    max_pitch_deg: float = 30.0

    def __post_init__(self) -> None:
        p = np.asarray(self.positions_mm, dtype=float).ravel()
        if not 3 <= p.size <= 5 or not np.all(np.isfinite(p)):
            raise ValueError(f"positions_mm: expected 3 to 5 numbers, got {self.positions_mm}")
        object.__setattr__(self, "positions_mm", tuple(float(v) for v in p))
        if not self.marker_diameter_mm > 0:
            raise ValueError(f"marker_diameter_mm: must be > 0, got {self.marker_diameter_mm}")
        v = check_shape("volume_mm", self.volume_mm, (3,))
        object.__setattr__(self, "volume_mm", tuple(float(x) for x in v))
        if not 0 <= self.max_pitch_deg <= 90:
            raise ValueError(f"max_pitch_deg: must be in [0, 90], got {self.max_pitch_deg}")
        self.wand()  # calib's checks: unequal spacing, markers apart

    @property
    def marker_names(self) -> tuple[str, ...]:
        return tuple("ABCDE"[: len(self.positions_mm)])

    @property
    def points_mm(self) -> np.ndarray:
        """Marker centres in the wand frame, ``(M, 3)`` mm."""
        p = np.zeros((len(self.positions_mm), 3))
        p[:, 0] = self.positions_mm
        return p

    def wand(self):
        """The :class:`calib.wand.Wand` of this geometry."""
        from calib.wand import Wand

        try:
            return Wand(
                name=self.name,
                marker_names=self.marker_names,
                points=self.points_mm,
                marker_diameter_mm=self.marker_diameter_mm,
            )
        except ValueError as exc:
            raise ValueError(f"positions_mm: {exc}") from None

    @property
    def name(self) -> str:
        return "linear-" + "/".join(f"{v:g}" for v in self.positions_mm) + " mm (synthetic)"

    def toml(self) -> str:
        """The wand file in calib.wand's TOML format."""
        lines = [
            f'name = "{self.name}"',
            f"marker_diameter_mm = {self.marker_diameter_mm!r}",
            "[markers]",
        ]
        for n, p in zip(self.marker_names, self.points_mm, strict=True):
            lines.append(f"{n} = [{float(p[0])!r}, {float(p[1])!r}, {float(p[2])!r}]")
        return "\n".join(lines) + "\n"

    def poses(self, n: int, centre_mm, rng: np.random.Generator) -> np.ndarray:
        """A smooth wave ``world_from_wand`` ``(n, 4, 4)``: the middle follows a Lissajous path
        through the volume while the wand turns about the vertical and pitches (the path of
        :meth:`path` at frames 0 to n − 1)."""
        return self.path(n, centre_mm, rng).poses_at(np.arange(n))

    def path(self, n: int, centre_mm, rng: np.random.Generator) -> WandPath:
        """The wave of an ``n``-frame wand capture with its frequencies and phases drawn from
        ``rng``, as a function of the (fractional) frame number."""
        f = rng.uniform(1.0, 2.0, size=3)
        ph = rng.uniform(0, 2 * np.pi, size=5)
        return WandPath(
            spec=self, n_frames=int(n), centre_mm=np.asarray(centre_mm, float), freq=f, phase=ph
        )

    def bodies(self, poses, subdivisions: int, level: float) -> list[Body]:
        """One sphere :class:`Body` per marker at the wand's ``poses`` ``(T, 4, 4)``."""
        return marker_bodies(
            "wand",
            self.marker_names,
            self.points_mm,
            poses,
            self.marker_diameter_mm / 2,
            subdivisions,
            level,
        )

    def marker_tracks(self, poses) -> np.ndarray:
        """Marker centres in the world, ``(T, M, 3)`` mm."""
        P = np.asarray(poses)
        return np.einsum("tij,mj->tmi", P[:, :3, :3], self.points_mm) + P[:, None, :3, 3]


@dataclass(frozen=True, eq=False)
class WandPath:
    """The wand's wave through the volume at any instant, in frames of its capture.

    ``s = frame / (n_frames − 1)`` runs from 0 at the first frame to 1 at the last; the middle
    of the wand is at ``centre + volume · sin(2π f s + φ)`` (three frequencies ``freq`` of
    1 to 2 waves per capture), its heading turns 1.25 times about the vertical and it pitches
    up to ``max_pitch_deg``. Sinusoids: smooth at every instant, before the first frame and
    after the last too.

    Attributes
    ----------
    spec : WandSpec
    n_frames : int
        Frames of the capture the wave spans.
    centre_mm : (3,) float
        Centre of the volume, world mm.
    freq : (3,) float
        Waves of the middle along x, y, z per capture.
    phase : (5,) float
        Phases (rad) of x, y, z, the heading and the pitch.
    """

    spec: WandSpec
    n_frames: int
    centre_mm: np.ndarray
    freq: np.ndarray
    phase: np.ndarray

    def poses_at(self, frames) -> np.ndarray:
        """``world_from_wand`` ``(N, 4, 4)`` at the (fractional) frame numbers ``frames``
        ``(N,)``; frame k of the capture is ``frames = k``."""
        frames = check_shape("frames", np.asarray(frames, dtype=float), (None,))
        if not np.all(np.isfinite(frames)):
            raise ValueError("frames: must be finite")
        spec, n = self.spec, self.n_frames
        step = 1.0 / (n - 1) if n > 1 else 0.0
        # frame n − 1 is exactly the end of the wave (as numpy.linspace puts it)
        s = np.where(frames == n - 1, 1.0, frames * step) if n > 1 else frames * step
        f, ph = self.freq, self.phase
        mid = self.centre_mm + np.array(spec.volume_mm) * np.sin(
            2 * np.pi * f * s[:, None] + ph[:3]
        )
        yaw = ph[3] + 2 * np.pi * 1.25 * s
        pitch = np.deg2rad(spec.max_pitch_deg) * np.sin(2 * np.pi * 1.7 * s + ph[4])
        x = np.column_stack(
            [np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)]
        )
        z = np.array([0.0, 0.0, 1.0])
        y = np.cross(z, x)
        y /= np.linalg.norm(y, axis=1, keepdims=True)
        zz = np.cross(x, y)
        out = np.tile(np.eye(4), (frames.size, 1, 1))
        out[:, :3, 0], out[:, :3, 1], out[:, :3, 2] = x, y, zz
        half = (spec.positions_mm[0] + spec.positions_mm[-1]) / 2
        out[:, :3, 3] = mid - half * x
        return out


def interpolated_poses(poses, frames, pivot_mm=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A target's pose between the poses of its frames, at fractional frame numbers.

    Frame k is at ``poses[k]``; between frames k and k + 1 the target turns at a steady rate
    about the shortest axis from one rotation to the next, about the point ``pivot_mm`` of
    its own frame, which moves in a straight line. Before frame 0 it rests at ``poses[0]``,
    after the last frame at the last pose: continuous at every instant.

    Parameters
    ----------
    poses : (F, 4, 4) float
        ``world_from_target`` at frames 0 to F − 1.
    frames : (N,) float
        Fractional frame numbers; whole numbers give ``poses[k]`` exactly.
    pivot_mm : (3,) float
        The point of the target (its frame, mm) that moves in straight lines.

    Returns
    -------
    (N, 4, 4) float
    """
    import cv2

    P = check_shape("poses", poses, (None, 4, 4))
    f = check_shape("frames", np.asarray(frames, dtype=float), (None,))
    if P.shape[0] == 0:
        raise ValueError("poses: need at least one pose to interpolate")
    if not np.all(np.isfinite(f)):
        raise ValueError("frames: must be finite")
    pivot = check_shape("pivot_mm", pivot_mm, (3,))
    f = np.clip(f, 0.0, P.shape[0] - 1)
    k = np.floor(f).astype(int)
    u = f - k
    out = P[k].copy()
    for i in np.flatnonzero(u > 0):
        a, b = P[k[i]], P[k[i] + 1]
        turn, _ = cv2.Rodrigues(a[:3, :3].T @ b[:3, :3])
        step, _ = cv2.Rodrigues(u[i] * turn)
        R = a[:3, :3] @ step
        start, end = a[:3, :3] @ pivot + a[:3, 3], b[:3, :3] @ pivot + b[:3, 3]
        out[i, :3, :3] = R
        out[i, :3, 3] = start + u[i] * (end - start) - R @ pivot
    return out


def marker_bodies(prefix, names, points_mm, poses, radius_mm, subdivisions, level) -> list[Body]:
    """Sphere bodies for markers at ``points_mm`` ``(M, 3)`` of a rigid target at ``poses``
    ``(T, 4, 4)`` (``world_from_target``)."""
    v, f = sphere_mesh(radius_mm, subdivisions)
    out = []
    for name, p in zip(names, np.asarray(points_mm, dtype=float), strict=True):
        P = np.array(poses, dtype=float).copy()
        P[:, :3, 3] = P[:, :3, 3] + np.einsum("tij,j->ti", P[:, :3, :3], p)
        P[:, :3, :3] = np.eye(3)
        out.append(Body(name=f"{prefix}_{name}", vertices=v, faces=f, level=level, poses=P))
    return out


#: The static L-frame on the floor at the world origin: origin marker at the origin, the long
#: arm along +x, the short arm along −y (so that it lies over the static board), in mm. Its
#: file frame is the world frame (calib.world 'wand' origin, up z).
LFRAME_MARKERS_MM = {
    "origin": (0.0, 0.0, 0.0),
    "x_near": (80.0, 0.0, 0.0),
    "x_far": (200.0, 0.0, 0.0),
    "y_far": (0.0, -120.0, 0.0),
}
LFRAME_DIAMETER_MM = 14.0


def lframe_toml() -> str:
    """The static L-frame in calib.wand's TOML format (``--origin-target``)."""
    lines = [
        "# jcor synth_render: the static L-frame at the world origin (file frame = world frame).",
        'name = "lframe-synthetic"',
        f"marker_diameter_mm = {LFRAME_DIAMETER_MM!r}",
        "[markers]",
    ]
    for n, p in LFRAME_MARKERS_MM.items():
        lines.append(f"{n} = [{p[0]!r}, {p[1]!r}, {p[2]!r}]")
    return "\n".join(lines) + "\n"
