"""Calibration wands: rigid sets of 3-5 reflective markers of known geometry.

A wand file is TOML::

    name = "linear-3 (80/160 mm)"
    marker_diameter_mm = 14.0
    [markers]                    # in order; positions in the wand's own frame, mm
    A = [0.0, 0.0, 0.0]
    B = [80.0, 0.0, 0.0]
    C = [240.0, 0.0, 0.0]

Identification (which blob is which marker) works per camera and frame:

- collinear wands: the markers are found as the most collinear set of blobs, ordered along
  the line (projection keeps the order); the direction is fixed by the unequal spacing (which
  end the interior markers sit nearer), and with 4 or more markers the cross-ratio checks
  that the blobs are the wand;
- other wands (T-wand, L-frame, 4-5 markers): every assignment of blobs to markers is tested
  by a PnP fit with the camera's intrinsics, and the one that reprojects within tolerance wins.

A wand whose geometry cannot be told apart from a relabelling of itself (equal spacing, a
symmetric T) is rejected, because two cameras could then label it differently.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from jcor.errors import InputFileError
from jcor.fileio import read_toml
from jcor.names import builtin_file, is_file_spec
from jcor.shapes import check_shape

_COLLINEAR_TOL = 1e-3  # relative to the wand's length
_SYMMETRY_TOL = 0.02  # relative distance difference below which two labellings look alike
_MIN_RATIO_GAP = 0.08  # a 3-marker wand's middle must be at least this far from halfway


@dataclass(frozen=True, kw_only=True)
class Wand:
    """A rigid marker wand.

    Attributes
    ----------
    name : str
    marker_names : tuple of str
        M names, 3 ≤ M ≤ 5.
    points : (M, 3) float
        Marker centres in the wand frame, mm.
    marker_diameter_mm : float
    """

    name: str
    marker_names: tuple[str, ...]
    points: np.ndarray
    marker_diameter_mm: float = 14.0

    def __post_init__(self) -> None:
        pts = check_shape(f"wand {self.name}: points", self.points, (None, 3)).copy()
        m = pts.shape[0]
        if not 3 <= m <= 5:
            raise ValueError(f"wand {self.name}: needs 3 to 5 markers, got {m}")
        names = tuple(self.marker_names)
        if len(names) != m or len(set(names)) != m:
            raise ValueError(f"wand {self.name}: needs {m} distinct marker names, got {names}")
        if not np.all(np.isfinite(pts)):
            raise ValueError(f"wand {self.name}: marker positions must be finite")
        dia = self.marker_diameter_mm
        try:
            ok = not isinstance(dia, bool) and math.isfinite(float(dia)) and float(dia) > 0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(
                f"wand {self.name}: marker_diameter_mm must be a finite number > 0 (mm), "
                f"got {dia!r}"
            )
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
        iu = np.triu_indices(m, 1)
        if d[iu].min() < max(1e-6, 0.5 * float(self.marker_diameter_mm)):
            i, j = (int(v[np.argmin(d[iu])]) for v in iu)
            raise ValueError(
                f"wand {self.name}: markers {names[i]} and {names[j]} are "
                f"{d[i, j]:.3g} mm apart, closer than a marker diameter; degenerate geometry"
            )
        pts.setflags(write=False)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "marker_names", names)
        if not self.collinear and m == 3:
            raise ValueError(
                f"wand {self.name}: a 3-marker wand must be collinear (a triangle seen by one "
                "camera cannot be labelled reliably); use 4-5 markers for a planar wand"
            )
        self._check_asymmetric(d)
        if self.collinear and m == 3:
            r = self._line_coords
            ratio = (r[1] - r[0]) / (r[2] - r[0])
            if abs(ratio - 0.5) < _MIN_RATIO_GAP:
                raise ValueError(
                    f"wand {self.name}: the middle marker sits at {ratio:.0%} of the length; "
                    "its ends cannot be told apart (use unequal spacing, e.g. 1:2)"
                )

    def _check_asymmetric(self, d: np.ndarray) -> None:
        m = len(self.marker_names)
        scale = d.max()
        for perm in itertools.permutations(range(m)):
            if perm == tuple(range(m)):
                continue
            p = list(perm)
            if np.abs(d[np.ix_(p, p)] - d).max() < _SYMMETRY_TOL * scale:
                swapped = [self.marker_names[i] for i in range(m) if p[i] != i]
                raise ValueError(
                    f"wand {self.name}: degenerate (symmetric) geometry; markers "
                    f"{', '.join(swapped)} can swap places without changing any distance, so "
                    "cameras could label them differently (make the spacing unequal)"
                )

    @property
    def n_markers(self) -> int:
        return len(self.marker_names)

    @cached_property
    def distances_mm(self) -> np.ndarray:
        """All inter-marker distances, ``(M, M)`` mm."""
        return np.linalg.norm(self.points[:, None] - self.points[None], axis=-1)

    @property
    def length_mm(self) -> float:
        """The largest inter-marker distance, mm."""
        return float(self.distances_mm.max())

    @cached_property
    def collinear(self) -> bool:
        c = self.points - self.points.mean(axis=0)
        s = np.linalg.svd(c, compute_uv=False)
        return bool(s[1] < _COLLINEAR_TOL * s[0])

    @cached_property
    def _line_coords(self) -> np.ndarray:
        c = self.points - self.points[0]
        axis = np.linalg.svd(c - c.mean(axis=0))[2][0]
        s = c @ axis
        if s[-1] < s[0]:
            s = -s
        return s

    @cached_property
    def _order_on_line(self) -> np.ndarray:
        return np.argsort(self._line_coords)


def read_wand(path: str | os.PathLike) -> Wand:
    """Read a wand TOML file (see the module docstring)."""
    p = Path(path)
    doc = read_toml(p, "wand file")
    markers = doc.get("markers")
    if not isinstance(markers, Mapping) or not markers:
        raise InputFileError(f"{p}: needs a [markers] table, NAME = [x, y, z] in mm")
    pts = []
    for name, value in markers.items():
        try:
            xyz = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputFileError(f"{p}: markers.{name}: expected [x, y, z] in mm") from None
        if xyz.shape != (3,):
            raise InputFileError(f"{p}: markers.{name}: expected [x, y, z] in mm, got {value!r}")
        if not np.all(np.isfinite(xyz)):
            raise InputFileError(
                f"{p}: markers.{name}: coordinates must be finite numbers (mm), got {value!r}"
            )
        pts.append(xyz)
    dia = doc.get("marker_diameter_mm", 14.0)
    if isinstance(dia, bool) or not isinstance(dia, int | float):
        raise InputFileError(f"{p}: marker_diameter_mm: must be a number (mm), got {dia!r}")
    if not (math.isfinite(dia) and dia > 0):
        raise InputFileError(
            f"{p}: marker_diameter_mm: must be a finite number > 0 (mm), got {dia!r}"
        )
    try:
        return Wand(
            name=str(doc.get("name", p.stem)),
            marker_names=tuple(markers),
            points=np.array(pts),
            marker_diameter_mm=float(dia),
        )
    except ValueError as exc:
        raise InputFileError(f"{p}: {exc}") from None


_WANDS = Path(__file__).with_name("wands")


def builtin_wands() -> tuple[str, ...]:
    """The names of the wands shipped with jcor (``calib/wands/<name>.toml``), sorted."""
    return tuple(sorted(q.stem for q in _WANDS.glob("*.toml")))


def builtin_wand_path(name: str) -> Path:
    """Path of a wand shipped with jcor (``calib/wands/<name>.toml``).

    Raises
    ------
    InputFileError
        When there is no such built-in wand; the message lists the built-in wands.
    """
    return builtin_file(_WANDS, name, builtin_wands(), "wand", "wands")


def load_wand(spec: str | os.PathLike) -> Wand:
    """A wand from ``spec``: the path of a wand file, or the name of a built-in wand
    (see :func:`jcor.names.is_file_spec`)."""
    if is_file_spec(spec):
        return read_wand(spec)
    return read_wand(builtin_wand_path(os.fspath(spec)))


def identify_wand(points, wand: Wand, camera=None, *, tol_px: float = 2.0) -> np.ndarray:
    """Label the blobs of one image as the wand's markers.

    Parameters
    ----------
    points : (K, 2) float
        Blob centroids in px (NaN rows are ignored).
    wand : Wand
    camera : calib.camera.Camera, optional
        Needed for non-collinear wands (the PnP check uses its intrinsics).
    tol_px : float
        Largest distance of a blob from the fitted line (collinear) or its reprojection
        (non-collinear), px.

    Returns
    -------
    (M, 2) float
        Pixel position of each marker in wand order; all NaN when the wand is not found
        unambiguously.
    """
    pts = check_shape("points", points, (None, 2))
    pts = pts[np.isfinite(pts).all(axis=1)]
    m = wand.n_markers
    out = np.full((m, 2), np.nan)
    if pts.shape[0] < m:
        return out
    if wand.collinear:
        found = _identify_collinear(pts, wand, tol_px)
    else:
        if camera is None:
            raise ValueError(f"identify_wand: the non-collinear wand {wand.name} needs a camera")
        found = _identify_rigid(pts, wand, camera, tol_px)
    return out if found is None else found


_MAX_BLOBS = 24  # more blobs than this in one image: too much clutter to search


def _identify_collinear(pts: np.ndarray, wand: Wand, tol_px: float) -> np.ndarray | None:
    m = wand.n_markers
    if pts.shape[0] > _MAX_BLOBS:
        return None
    combos = np.array(list(itertools.combinations(range(pts.shape[0]), m)))
    Q = pts[combos]  # (n, m, 2)
    centred = Q - Q.mean(axis=1, keepdims=True)
    _, _, vt = np.linalg.svd(centred)
    off = np.abs(np.einsum("nmk,nk->nm", centred, vt[:, 1])).max(axis=1)
    cands = np.flatnonzero(off <= tol_px)
    if cands.size == 0:
        return None
    s = wand._line_coords[wand._order_on_line]
    want = (s[1:-1] - s[0]) / (s[-1] - s[0])
    scored = []
    for i in cands:
        got = _order_candidate(Q[i], vt[i, 0], s, want, m)
        if got is not None:
            scored.append(got)
    if not scored:
        return None
    scored.sort(key=lambda r: r[0])
    if len(scored) > 1 and scored[1][0] - scored[0][0] < 0.02:
        return None  # two sets of blobs fit the wand about as well: ambiguous
    q = scored[0][1]
    out = np.empty((m, 2))
    out[wand._order_on_line] = q
    return out


def _order_candidate(q, axis, s, want, m):
    """(spacing error, blobs in line order) for one collinear candidate, or None."""
    t = (q - q.mean(axis=0)) @ axis
    order = np.argsort(t)
    q, t = q[order], t[order]
    # direction: the interior markers' relative positions (an affine approximation; the
    # cross-ratio, which reversal leaves unchanged, only checks that this is the wand)
    rel = (t[1:-1] - t[0]) / (t[-1] - t[0])
    err_f = np.abs(rel - want).max()
    err_r = np.abs(rel - (1.0 - want[::-1])).max()
    if abs(err_f - err_r) < 0.04 or min(err_f, err_r) > 0.25:
        return None
    if m >= 4:
        cr, want_cr = _cross_ratio(t[:4]), _cross_ratio(s[:4])
        if abs(cr - want_cr) > 0.05 * abs(want_cr):
            return None
    if err_f > err_r:
        q = q[::-1]
    return float(min(err_f, err_r)), q


def _cross_ratio(t: np.ndarray) -> float:
    a, b, c, d = t
    return float(((c - a) * (d - b)) / ((c - b) * (d - a)))


def _identify_rigid(pts: np.ndarray, wand: Wand, camera, tol_px: float) -> np.ndarray | None:
    import cv2

    m = wand.n_markers
    if pts.shape[0] > m + 3:
        return None  # too much clutter to test every assignment
    obj = wand.points.reshape(-1, 1, 3)
    # PnP on undistorted normalised coordinates (any distortion model), errors back in px
    norm = camera.undistort(pts)
    if not np.isfinite(norm).all():
        return None
    f_px = float(np.sqrt(camera.K[0, 0] * camera.K[1, 1]))
    eye = np.eye(3)
    results = []
    for perm in itertools.permutations(range(pts.shape[0]), m):
        q = norm[list(perm)]
        ok, rvec, tvec = cv2.solvePnP(obj, q.reshape(-1, 1, 2), eye, None, flags=cv2.SOLVEPNP_SQPNP)
        if not ok or tvec[2, 0] <= 0:
            continue
        proj, _ = cv2.projectPoints(obj, rvec, tvec, eye, None)
        err = float(np.linalg.norm(proj.reshape(-1, 2) - q, axis=1).max()) * f_px
        if err <= tol_px:
            results.append((err, pts[list(perm)]))
    if not results:
        return None
    results.sort(key=lambda r: r[0])
    if len(results) > 1 and results[1][0] < 2 * results[0][0] + 0.25:
        return None  # two labellings fit about as well: ambiguous
    return results[0][1].copy()


def label_wand_points(blobs, wand: Wand, cameras=None, *, tol_px: float = 2.0) -> np.ndarray:
    """Identify the wand in every camera and frame.

    Parameters
    ----------
    blobs : sequence (C) of sequences (F) of (K, 2) arrays
        Blob centroids per camera and frame, px.
    wand : Wand
    cameras : sequence (C) of Camera, optional
        Intrinsics, needed for non-collinear wands.

    Returns
    -------
    (C, F, M, 2) float
        Labelled marker pixels, NaN where the wand was not identified.
    """
    n_cams = len(blobs)
    n_frames = {len(b) for b in blobs}
    if len(n_frames) != 1:
        raise ValueError(f"blobs: every camera needs the same number of frames, got {n_frames}")
    f = n_frames.pop()
    out = np.full((n_cams, f, wand.n_markers, 2), np.nan)
    for c in range(n_cams):
        cam = None if cameras is None else cameras[c]
        for i in range(f):
            out[c, i] = identify_wand(blobs[c][i], wand, cam, tol_px=tol_px)
    return out
