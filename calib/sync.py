"""Time offsets between unsynchronised cameras, measured from moving markers.

Camera c exposes its frame k at ``times[c][k] + offset[c]`` on the reference (first) camera's
clock; ``times`` are what the capture says (frame number / rate, or its timestamps) and the
offsets are unknown. A point seen by two cameras at one instant lies on the epipolar line of
its image in the other camera; seen at different instants, a moving point is off that line by
its motion across it during the offset. So for every pair of cameras (i, j) and a trial
relative offset d = offset[j] − offset[i], camera j's 2D tracks are resampled
(:mod:`calib.timing`) at camera i's instants shifted by d, and the residual is the robust RMS
over every observed point of i of its symmetric epipolar distance to the nearest point of j
(px, each distance capped at ``truncate_px`` so that points without a partner, or matched to
the wrong partner, weigh no more than that). No correspondence is needed: the markers need not
be labelled.

The residual is evaluated over whole frames within ``±max_offset_frames`` (the coarse search),
then on a fine grid around the best whole frame, and its minimum is refined by Brent's method
(the sub-frame offset). The uncertainty of each pair's offset is a delete-one-block jackknife
over ``blocks`` contiguous stretches of time (the residuals of one stretch are correlated, so
it is honest where a formula over frames would not be). The pairs' offsets are combined by
weighted least squares into one offset per camera, the reference camera's 0, with its standard
uncertainty. Each camera's residual against its own offset (the others held at theirs) is kept
as a curve (:attr:`SyncResult.curves`, drawn by :func:`plot_sync_curves`).

The offsets can only be seen where markers move across the epipolar lines: a wand waved through
the volume, or a trial. A capture without motion is refused.

Shapes: per camera ``(F_c, N_c, 2)`` distorted pixels (NaN where missing) and ``(F_c,)`` s.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from calib.calibrate import CalibrationResult
from calib.camera import Camera
from calib.rig import Rig
from calib.timing import resample, resampled_points
from jcor.errors import JcorError
from jcor.options import POSITIVE, at_least, check_ranges

log = logging.getLogger(__name__)

IN_SYNC_FRAMES = 0.01  # an offset this small, and within 2 sd of 0, is written as 0
STOP_FRAMES = 0.005  # calibrate_synchronised stops when the offsets change by less

__all__ = [
    "IN_SYNC_FRAMES",
    "STOP_FRAMES",
    "PairOffset",
    "SyncCurve",
    "SyncOptions",
    "SyncResult",
    "calibrate_synchronised",
    "estimate_offsets",
    "plot_sync_curves",
    "synchronise",
]


@dataclass(frozen=True, kw_only=True)
class SyncOptions:
    """Choices of :func:`estimate_offsets`.

    Attributes
    ----------
    max_offset_frames : float
        The coarse search covers relative offsets of up to this many frames either way.
    truncate_px : float
        Epipolar distances are capped here (px) in the residual.
    fine_range_frames, fine_step_frames : float
        The fine grid around the best whole frame.
    blocks : int
        Stretches of time of the jackknife.
    min_points : int
        Observations (point and partner within ``truncate_px``) a pair needs at its best
        offset to count.
    min_depth : float
        The residual curve must rise from its minimum by this fraction of the cap within
        ±``fine_range_frames``, or the pair is taken to show no motion.
    """

    max_offset_frames: float = field(default=30.0, metadata={"range": POSITIVE})
    truncate_px: float = field(default=5.0, metadata={"range": POSITIVE})
    fine_range_frames: float = field(default=1.5, metadata={"range": POSITIVE})
    fine_step_frames: float = field(default=0.02, metadata={"range": POSITIVE})
    blocks: int = field(default=10, metadata={"range": at_least(3)})
    min_points: int = field(default=50, metadata={"range": at_least(1)})
    min_depth: float = field(default=0.05, metadata={"range": POSITIVE})

    def __post_init__(self) -> None:
        check_ranges(self)


@dataclass(frozen=True)
class PairOffset:
    """The relative offset of two cameras, frames: ``offset[j] − offset[i]``."""

    i: int
    j: int
    offset_frames: float
    sd_frames: float
    n_points: int
    residual_px: float


@dataclass(frozen=True)
class SyncCurve:
    """One camera's residual against its offset (the others held at theirs).

    ``offsets_frames``/``residual_px``: whole frames over the search range;
    ``fine_offsets_frames``/``fine_residual_px``: the fine grid around the estimate.
    """

    camera: str
    offsets_frames: np.ndarray
    residual_px: np.ndarray
    fine_offsets_frames: np.ndarray
    fine_residual_px: np.ndarray


@dataclass(frozen=True)
class SyncResult:
    """Per-camera time offsets relative to the first camera.

    Attributes
    ----------
    names : tuple of str
    rate_hz : float
        The frame rate that gives frames their duration.
    offset_frames, sd_frames : (C,) float
        Offset and its standard uncertainty, frames (the first camera's 0 ± 0).
    residual_px : (C,) float
        Each camera's robust RMS epipolar residual at the offsets.
    pairs : tuple of PairOffset
    curves : tuple of SyncCurve
        Empty (and ``residual_px`` NaN) for a measurement with ``fit_geometry``.
    """

    names: tuple[str, ...]
    rate_hz: float
    offset_frames: np.ndarray
    sd_frames: np.ndarray
    residual_px: np.ndarray
    pairs: tuple[PairOffset, ...]
    curves: tuple[SyncCurve, ...]

    @property
    def offset_s(self) -> np.ndarray:
        return self.offset_frames / self.rate_hz

    @property
    def sd_s(self) -> np.ndarray:
        return self.sd_frames / self.rate_hz

    @property
    def in_sync(self) -> np.ndarray:
        """(C,) bool: cameras whose offset cannot be told from 0 (within 2 sd, and below
        :data:`IN_SYNC_FRAMES`)."""
        o = np.abs(self.offset_frames)
        return (o <= IN_SYNC_FRAMES) & (o <= 2 * np.nan_to_num(self.sd_frames, nan=np.inf))

    def applied_to(self, rig: Rig, time_base: str | None = None) -> Rig:
        """``rig`` with these offsets (s), the rate and what they were measured against
        (``time_base``, see :attr:`calib.rig.RigMetadata.time_base`) in its metadata. An
        offset that cannot be told from 0 (:attr:`in_sync`) is written as 0, so a
        synchronised rig stays one and its frames pass through reconstruction untouched."""
        offsets = np.where(self.in_sync, 0.0, self.offset_s)
        meta = replace(
            rig.metadata,
            frame_rate_hz=self.rate_hz,
            time_offset_s={n: float(v) for n, v in zip(self.names, offsets, strict=True)},
            time_offset_sd_s={n: float(v) for n, v in zip(self.names, self.sd_s, strict=True)},
            time_base=time_base,
        )
        return replace(rig, metadata=meta)

    def format(self) -> str:
        """A table: camera, offset in frames and ms with uncertainties, residual."""
        lines = [
            f"{'camera':<12} {'offset (frames)':>18} {'offset (ms)':>18} {'residual (px)':>14}"
        ]
        for n, o, s, r in zip(
            self.names, self.offset_frames, self.sd_frames, self.residual_px, strict=True
        ):
            ms, sms = 1000 * o / self.rate_hz, 1000 * s / self.rate_hz
            lines.append(
                f"{n:<12} {o:>+9.3f} ± {_sd_text(s):<6} {ms:>+9.3f} ± {_sd_text(sms):<6} {r:>14.3f}"
            )
        same = [n for n, z in zip(self.names[1:], self.in_sync[1:], strict=True) if z]
        if same:
            lines.append(
                f"{', '.join(same)}: in sync with {self.names[0]} (offset within 2 sd and "
                f"{IN_SYNC_FRAMES:g} frame of 0; written as 0)"
            )
        lines.append(f"(at {self.rate_hz:g} Hz; offsets relative to camera {self.names[0]})")
        return "\n".join(lines)


def _sd_text(sd: float) -> str:
    """An uncertainty to three decimals, or to two significant figures below 0.001."""
    if not np.isfinite(sd):
        return "?"
    return f"{sd:.3f}" if sd == 0 or sd >= 0.001 else f"{sd:.2g}"


class _Pair:
    """The residual of cameras i and j against their relative offset."""

    def __init__(
        self,
        ci: Camera,
        cj: Camera,
        xi,
        ti,
        xj,
        tj,
        truncate_px: float,
        labelled: bool,
        fit_geometry: bool = False,
    ) -> None:
        Ri, ti_ = ci.cam_from_world.rotation, ci.cam_from_world.translation
        Rj, tj_ = cj.cam_from_world.rotation, cj.cam_from_world.translation
        R = Rj @ Ri.T
        t = tj_ - R @ ti_
        tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
        self.E = tx @ R  # x_j^T E x_i = 0 (normalised coordinates)
        self.R, self.t = R, t
        self.fi = 0.5 * (ci.K[0, 0] + ci.K[1, 1])
        self.fj = 0.5 * (cj.K[0, 0] + cj.K[1, 1])
        self.xi = _homogeneous(ci, xi)  # (Fi, Ni, 3)
        self.uj = _normalised(cj, xj)  # (Fj, Nj, 2)
        self.ti, self.tj = ti, tj
        self.cap2 = truncate_px**2
        self.labelled = labelled
        self.fit_geometry = fit_geometry
        if labelled and self.xi.shape[1] != self.uj.shape[1]:
            raise ValueError("labelled points: every camera needs the same points")
        if fit_geometry and not labelled:
            raise ValueError("fit_geometry: needs labelled points")

    def terms(self, d_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Per frame of i: the sum of capped squared distances (px²) and their count, with j
        resampled at i's instants shifted by ``d_s``."""
        uj = resample(self.uj, self.tj, self.ti - d_s)  # (Fi, Nj, 2)
        xj = np.concatenate([uj, np.ones((*uj.shape[:2], 1))], axis=-1)
        E = self._fitted(xj) if self.fit_geometry else self.E
        li = np.einsum("ab,fnb->fna", E, self.xi)  # lines in j of i's points
        lj = np.einsum("ba,fmb->fma", E, xj)  # lines in i of j's points (E^T x_j)
        ni = np.linalg.norm(li[..., :2], axis=-1)  # (Fi, Ni)
        nj = np.linalg.norm(lj[..., :2], axis=-1)  # (Fi, Nj)
        if self.labelled:  # point n of i is point n of j: only those distances
            num = np.abs(np.einsum("fna,fna->fn", self.xi, lj))
            d2 = 0.5 * ((num / nj * self.fi) ** 2 + (num / ni * self.fj) ** 2)
            best = np.where(np.isfinite(d2), d2, np.inf)
            seen = np.isfinite(self.xi[..., 0]) & np.isfinite(uj[..., 0])
        else:  # the nearest point of j, whichever it is; frames in chunks (Ni × Nj each)
            Fi, Ni = self.xi.shape[:2]
            Nj = xj.shape[1]
            best = np.full((Fi, Ni), np.inf)
            step = max(1, _CHUNK_ELEMENTS // max(1, Ni * Nj))
            for a in range(0, Fi, step):
                b = min(a + step, Fi)
                num = np.abs(np.einsum("fna,fma->fnm", self.xi[a:b], lj[a:b]))
                di = num / nj[a:b, None, :] * self.fi
                dj = num / ni[a:b, :, None] * self.fj
                d2 = 0.5 * (di**2 + dj**2)
                d2 = np.where(np.isfinite(d2), d2, np.inf)
                best[a:b] = d2.min(axis=2, initial=np.inf)
            seen = np.isfinite(self.xi[..., 0]) & np.isfinite(uj[..., 0]).any(axis=1)[:, None]
        best = np.where(seen, np.minimum(best, self.cap2), 0.0)
        return best.sum(axis=1), seen.sum(axis=1)

    def _fitted(self, xj: np.ndarray) -> np.ndarray:
        """The essential matrix of the relative pose that best fits the corresponding points
        at this offset: the cameras' relative pose refined (robust Sampson distance, px)
        from where the rig puts it."""
        from scipy.optimize import least_squares
        from scipy.spatial.transform import Rotation

        a = self.xi.reshape(-1, 3)
        b = xj.reshape(-1, 3)
        ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
        a, b = a[ok], b[ok]
        if len(a) < 8:
            return np.full((3, 3), np.nan)
        R0, t0 = self.R, self.t / np.linalg.norm(self.t)
        e1 = np.cross(t0, [1.0, 0, 0] if abs(t0[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(t0, e1)
        f = 0.5 * (self.fi + self.fj)

        def essential(p):
            R = Rotation.from_rotvec(p[:3]).as_matrix() @ R0
            t = t0 + p[3] * e1 + p[4] * e2
            t = t / np.linalg.norm(t)
            tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
            return tx @ R

        def sampson(p):
            E = essential(p)
            la, lb = a @ E.T, b @ E  # E x_i (lines in j), E^T x_j (lines in i)
            num = np.einsum("na,na->n", b, la)
            den = np.sqrt(la[:, 0] ** 2 + la[:, 1] ** 2 + lb[:, 0] ** 2 + lb[:, 1] ** 2)
            return num / den * f

        cap = np.sqrt(self.cap2)
        r = least_squares(sampson, np.zeros(5), loss="cauchy", f_scale=0.2 * cap, x_scale=1e-3)
        return essential(r.x)

    def residual(self, d_s: float, keep: np.ndarray | None = None) -> tuple[float, int]:
        s, n = self.terms(d_s)
        if keep is not None:
            s, n = s[keep], n[keep]
        total = int(n.sum())
        return (float(np.sqrt(s.sum() / total)) if total else np.nan), total


def _normalised(cam: Camera, px) -> np.ndarray:
    p = np.asarray(px, dtype=np.float64)
    flat = p.reshape(-1, 2)
    return cam.undistort(flat).reshape(p.shape)


def _homogeneous(cam: Camera, px) -> np.ndarray:
    u = _normalised(cam, px)
    return np.concatenate([u, np.ones((*u.shape[:2], 1))], axis=-1)


def _minimise(f, lo: float, hi: float) -> float:
    from scipy.optimize import minimize_scalar

    r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-5})
    return float(r.x)


def _pair_offset(pair: _Pair, i: int, j: int, names, rate: float, opt: SyncOptions):
    """(PairOffset or None, why not) for one pair of cameras, in frames.

    With a pose fitted at every trial offset (``pair.fit_geometry``, a first measurement
    that a second with the rig's poses refines) the fine grid is five times coarser and the
    uncertainty is not estimated (NaN)."""
    M = int(np.floor(opt.max_offset_frames))
    coarse = np.arange(-M, M + 1, dtype=float)
    r = np.array(
        [res if n >= opt.min_points else np.nan for res, n in map(pair.residual, coarse / rate)]
    )
    if not np.isfinite(r).any():
        return None, f"fewer than {opt.min_points} points seen by both at any offset"
    m0 = coarse[int(np.nanargmin(r))]
    step = opt.fine_step_frames * (5 if pair.fit_geometry else 1)
    fine = np.arange(m0 - opt.fine_range_frames, m0 + opt.fine_range_frames + 1e-9, step)
    rf = np.array([pair.residual(d / rate)[0] for d in fine])
    k = int(np.nanargmin(rf))
    lo = fine[max(k - 1, 0)]
    hi = fine[min(k + 1, len(fine) - 1)]
    best = _minimise(lambda d: pair.residual(d / rate)[0], lo, hi)
    r_best, n_best = pair.residual(best / rate)
    cap = np.sqrt(pair.cap2)
    depth = (np.nanmax(rf) - r_best) / cap
    if depth < opt.min_depth:
        return None, (
            f"the residual barely changes with the offset ({r_best:.2f} px at best, at most "
            f"{np.nanmax(rf):.2f} px within ±{opt.fine_range_frames:g} frames): the markers do "
            "not move across the epipolar lines"
        )
    if abs(m0) >= M:
        log.warning(
            "cameras %s and %s: the best whole-frame offset (%+d) is at the end of the search "
            "range; the true offset may be beyond it (raise the maximum offset)",
            names[i],
            names[j],
            int(m0),
        )
    if pair.fit_geometry:
        return PairOffset(i, j, best, np.nan, n_best, r_best), ""
    # jackknife over contiguous stretches of i's frames
    Fi = len(pair.ti)
    edges = np.linspace(0, Fi, opt.blocks + 1).astype(int)
    est = []
    for b in range(opt.blocks):
        keep = np.ones(Fi, bool)
        keep[edges[b] : edges[b + 1]] = False

        def left_out(d, keep=keep):
            return pair.residual(d / rate, keep)[0]

        width = 3 * opt.fine_step_frames
        while True:  # widened while the block's minimum sits at the bracket's end
            e = _minimise(left_out, best - width, best + width)
            if abs(e - best) < 0.9 * width or width >= opt.fine_range_frames:
                break
            width = min(4 * width, opt.fine_range_frames)
        est.append(e)
    est = np.array(est)
    B = len(est)
    sd = float(np.sqrt((B - 1) / B * np.sum((est - est.mean()) ** 2)))
    return PairOffset(i, j, best, sd, n_best, r_best), ""


_SD_FLOOR_FRAMES = 1e-4
_CHUNK_ELEMENTS = 2_000_000  # point pairs per step of the epipolar distances (memory bound)
_OUTLIER_PAIR = 3.0  # a pair whose offset misses the combined solution by this many sd
_OUTLIER_MIN_FRAMES = 0.05  # ... and by this many frames is left out


def estimate_offsets(
    cameras: Sequence[Camera],
    points: Sequence[np.ndarray],
    times: Sequence[np.ndarray],
    rate_hz: float,
    options: SyncOptions | None = None,
    *,
    labelled: bool = False,
    fit_geometry: bool = False,
) -> SyncResult:
    """Each camera's time offset relative to the first, from moving 2D points.

    Parameters
    ----------
    cameras : sequence (C) of Camera
        Calibrated (poses in one world).
    points : sequence (C) of (F_c, N_c, 2) float
        Per camera, the distorted pixels of its 2D tracks (labelled points or linked blobs,
        :func:`calib.timing.link_points`), NaN where missing.
    times : sequence (C) of (F_c,) float
        When each frame was exposed by the camera's own account, s.
    rate_hz : float
    options : SyncOptions
    labelled : bool
        Point n is the same point in every camera (board corners, wand markers in wand
        order); otherwise each point is compared with the nearest point of the other camera.
    fit_geometry : bool
        Do not trust the cameras' poses (a rig calibrated before the offsets were known bends
        to absorb them): for each pair and trial offset, refine the pair's relative pose from
        the rig's to fit the labelled points, and take the residual of that fit. Needs
        ``labelled``.

    Raises
    ------
    JcorError
        Naming the camera: one whose points never share an instant with another camera's
        while moving across the epipolar lines.
    """
    opt = options or SyncOptions()
    C = len(cameras)
    names = tuple(c.name for c in cameras)
    if C < 2:
        raise JcorError("time offsets need at least two cameras")
    if not (len(points) == len(times) == C):
        raise ValueError("cameras, points and times: one per camera")
    pts = [np.asarray(p, dtype=np.float64) for p in points]
    tms = [np.asarray(t, dtype=np.float64) for t in times]
    pairs: dict[tuple[int, int], _Pair] = {}
    found: list[PairOffset] = []
    why: dict[tuple[int, int], str] = {}
    for i in range(C):
        for j in range(i + 1, C):
            pair = _Pair(
                cameras[i],
                cameras[j],
                pts[i],
                tms[i],
                pts[j],
                tms[j],
                opt.truncate_px,
                labelled,
                fit_geometry,
            )
            pairs[(i, j)] = pair
            po, reason = _pair_offset(pair, i, j, names, rate_hz, opt)
            if po is None:
                why[(i, j)] = reason
                log.info("cameras %s and %s: no offset (%s)", names[i], names[j], reason)
            else:
                found.append(po)
                log.info(
                    "cameras %s -> %s: %+.3f ± %.3f frames (%d points, %.3f px)",
                    names[i],
                    names[j],
                    po.offset_frames,
                    po.sd_frames,
                    po.n_points,
                    po.residual_px,
                )
    offsets, sd = _combine(found, C, names, why)
    if fit_geometry:  # a first measurement: its curves would cost a pose fit per point
        curves, residual = (), np.array([np.nan] * C)
    else:
        curves, residual = _curves(pairs, offsets, rate_hz, names, opt)
    return SyncResult(names, float(rate_hz), offsets, sd, residual, tuple(found), curves)


def _combine(found, C: int, names, why) -> tuple[np.ndarray, np.ndarray]:
    """Weighted least squares of the pairs' offsets, the first camera's fixed at 0."""
    linked = _linked(found)
    lost = [c for c in range(C) if c not in linked]
    if lost:
        reasons = sorted({r for (i, j), r in why.items() if i in lost or j in lost})
        raise JcorError(
            f"camera{'s' if len(lost) > 1 else ''} {', '.join(names[c] for c in lost)}: no time "
            f"offset to the other cameras could be measured ({'; '.join(reasons)}); film "
            "markers moving through the volume the cameras share (wave the wand), and check "
            "that the rig belongs to this capture"
        )
    keep = list(found)
    while True:
        offsets, sd, normalised = _least_squares(keep, C)
        worst = int(np.argmax(normalised)) if len(normalised) else -1
        dof = len(keep) - (C - 1)
        if worst < 0 or dof <= 0 or normalised[worst] <= _OUTLIER_PAIR or _breaks(keep, worst, C):
            break
        p = keep.pop(worst)
        log.warning(
            "cameras %s and %s: their offset (%+.3f ± %.3f frames) disagrees with the other "
            "pairs' by %.1f sd; left out of the combination",
            names[p.i],
            names[p.j],
            p.offset_frames,
            p.sd_frames,
            normalised[worst],
        )
    return offsets, sd


def _breaks(pairs, k: int, C: int) -> bool:
    """Whether leaving out pair ``k`` leaves a camera without a path to the first."""
    return len(_linked([p for m, p in enumerate(pairs) if m != k])) < C


def _linked(pairs) -> set[int]:
    """The cameras joined to the first (0) through ``pairs``."""
    linked, grew = {0}, True
    while grew:
        grew = False
        for p in pairs:
            if (p.i in linked) != (p.j in linked):
                linked |= {p.i, p.j}
                grew = True
    return linked


def _least_squares(found, C: int):
    """Offsets (C,), their sd (C,), and each pair's |residual| / sd (0 where the residual is
    below ``_OUTLIER_MIN_FRAMES``), by weighted least squares with the first camera at 0;
    the sd scaled up by the pairs' scatter when it exceeds their own uncertainties."""
    A = np.zeros((len(found), C - 1))
    b = np.zeros(len(found))
    w = np.zeros(len(found))
    for r, p in enumerate(found):
        if p.j > 0:
            A[r, p.j - 1] += 1.0
        if p.i > 0:
            A[r, p.i - 1] -= 1.0
        b[r] = p.offset_frames
        w[r] = 1.0 / max(p.sd_frames, _SD_FLOOR_FRAMES) ** 2 if np.isfinite(p.sd_frames) else 1.0
    cov = np.linalg.inv(A.T @ (w[:, None] * A))
    x = cov @ (A.T @ (w * b))
    res = A @ x - b
    dof = len(found) - (C - 1)
    if dof > 0:
        cov = cov * max(1.0, float(np.sum(w * res**2)) / dof)
    offsets = np.concatenate([[0.0], x])
    sd = np.concatenate([[0.0], np.sqrt(np.diag(cov))])
    # a pair is an outlier only when it also misses by a visible part of a frame
    return offsets, sd, np.where(np.abs(res) > _OUTLIER_MIN_FRAMES, np.abs(res) * np.sqrt(w), 0.0)


def _curves(pairs, offsets, rate, names, opt: SyncOptions):
    """Each camera's residual against its own offset, the others at theirs."""
    C = len(names)
    M = int(np.floor(opt.max_offset_frames))
    curves, residual = [], np.zeros(C)

    def pooled(c: int, delta: float) -> float:
        s_tot, n_tot = 0.0, 0
        for (i, j), pair in pairs.items():
            if c == i:
                d = offsets[j] - delta
            elif c == j:
                d = delta - offsets[i]
            else:
                continue
            s, n = pair.terms(d / rate)
            s_tot += float(s.sum())
            n_tot += int(n.sum())
        return float(np.sqrt(s_tot / n_tot)) if n_tot else np.nan

    for c in range(C):
        coarse = np.arange(np.round(offsets[c]) - M, np.round(offsets[c]) + M + 1, dtype=float)
        fine = np.arange(
            offsets[c] - opt.fine_range_frames,
            offsets[c] + opt.fine_range_frames + 1e-9,
            opt.fine_step_frames,
        )
        curves.append(
            SyncCurve(
                names[c],
                coarse,
                np.array([pooled(c, d) for d in coarse]),
                fine,
                np.array([pooled(c, d) for d in fine]),
            )
        )
        residual[c] = pooled(c, offsets[c])
    return tuple(curves), residual


def synchronise(points, times, offsets_s, at=None) -> tuple[np.ndarray, np.ndarray]:
    """Labelled observations (C, F, N, D) of cameras exposed at ``times`` (C, F) +
    ``offsets_s`` (C,) resampled at the reference instants ``at`` (default the first camera's:
    ``times[0] + offsets_s[0]``). Returns (points (C, F', N, D), at (F',))."""
    tt = np.asarray(times, dtype=np.float64) + np.asarray(offsets_s, dtype=np.float64)[:, None]
    ref = tt[0] if at is None else np.asarray(at, dtype=np.float64)
    return resampled_points(points, tt, ref), ref


def calibrate_synchronised(
    calibrate: Callable[[np.ndarray], CalibrationResult],
    observations,
    times,
    rate_hz: float,
    *,
    offsets_s=None,
    options: SyncOptions | None = None,
    rounds: int = 8,
    pose_free_rounds: int = 3,
    cameras: Sequence[Camera] | None = None,
    time_base: str | None = None,
) -> tuple[CalibrationResult, SyncResult]:
    """A calibration of unsynchronised cameras, with their time offsets measured as a step.

    A calibration of unsynchronised cameras bends to absorb their offsets, so the offsets are
    first measured without trusting the poses: each pair's relative pose is fitted to the
    labelled points at each trial offset (``fit_geometry``), with the intrinsics of
    ``cameras`` (default: those of ``calibrate(observations)``). That measurement leans on the
    intrinsics, so it is repeated with the intrinsics calibrated at the offsets just found, up
    to ``pose_free_rounds`` times, until they change by less than :data:`STOP_FRAMES`; each
    repeat removes most of the error the intrinsics left. The observations are then brought to
    the first camera's instants and calibrated, the offsets measured again with that rig from
    the observations as filmed, and the calibration repeated, up to ``rounds`` times or until
    the offsets change by less than :data:`STOP_FRAMES`. ``offsets_s`` (e.g. from an earlier
    rig) replaces the pose-free measurement.

    Parameters
    ----------
    calibrate : callable (C, F, N, 2) -> CalibrationResult
        E.g. ``lambda obs: calibrate_wand(wand, obs, intrinsics)``.
    observations : (C, F, N, 2) float
        Labelled points (board corners, wand markers), NaN where unseen.
    times : (C, F) float
        When each camera exposed each frame by its own account (frame number / rate, or
        timestamps), s.
    rate_hz : float
    time_base : str or None
        What ``times`` are (``"frame-numbers"`` or ``"timestamps"``), recorded in the rig.

    Returns
    -------
    result : CalibrationResult
        Its rig carries the offsets, their uncertainties, the rate and the time base.
    sync : SyncResult
        The last measurement (its curves for :func:`plot_sync_curves`).
    """
    if rounds < 1:
        raise ValueError("rounds: at least 1 (one measurement of the offsets)")
    obs = np.asarray(observations, dtype=np.float64)
    tt = np.asarray(times, dtype=np.float64)
    if offsets_s is None or not np.any(offsets_s):
        cams = calibrate(obs).rig.cameras if cameras is None else cameras
        current = None
        for k in range(pose_free_rounds + 1):
            found = estimate_offsets(
                cams, list(obs), list(tt), rate_hz, options, labelled=True, fit_geometry=True
            ).offset_s
            log.info(
                "time offsets without the poses (%d): %s frames",
                k + 1,
                np.round(found * rate_hz, 4),
            )
            change = np.inf if current is None else float(np.max(np.abs(found - current)))
            current = found
            if change * rate_hz < STOP_FRAMES or k == pose_free_rounds:
                break
            # the intrinsics calibrated at these offsets, for the next pose-free measurement
            cams = calibrate(synchronise(obs, tt, current)[0]).rig.cameras
    else:
        current = np.asarray(offsets_s, dtype=np.float64)
    result = calibrate(synchronise(obs, tt, current)[0])
    sync = None
    for r in range(rounds):
        sync = estimate_offsets(
            result.rig.cameras, list(obs), list(tt), rate_hz, options, labelled=True
        )
        change = float(np.max(np.abs(sync.offset_s - current))) * rate_hz
        log.info("time offsets, round %d: %s frames", r + 1, np.round(sync.offset_frames, 4))
        current = sync.offset_s
        result = calibrate(synchronise(obs, tt, current)[0])
        if change < STOP_FRAMES:
            break
    return replace(result, rig=sync.applied_to(result.rig, time_base)), sync


def plot_sync_curves(result: SyncResult, path, *, title: str | None = None):
    """Draw each camera's residual against its offset (whole frames above, the fine grid
    below, the estimate ± 2 sd shaded) to ``path`` (PNG), atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jcor.fileio import atomic_path

    C = len(result.names)
    fig, axes = plt.subplots(2, C, figsize=(3.2 * C, 5.4), squeeze=False, constrained_layout=True)
    for c, curve in enumerate(result.curves):
        o, s = result.offset_frames[c], result.sd_frames[c]
        top, bottom = axes[0, c], axes[1, c]
        top.plot(curve.offsets_frames, curve.residual_px, "o-", ms=2.5, lw=1, color="0.3")
        top.axvline(o, color="tab:red", lw=1)
        top.set_title(f"{curve.camera}: {o:+.4f} ± {_sd_text(s)} frames", fontsize=9)
        top.set_xlabel("offset (frames)")
        bottom.plot(curve.fine_offsets_frames, curve.fine_residual_px, "-", lw=1.2, color="0.2")
        bottom.axvspan(o - 2 * s, o + 2 * s, color="tab:red", alpha=0.25, lw=0)
        bottom.axvline(o, color="tab:red", lw=1)
        bottom.set_xlabel("offset (frames)")
        if c == 0:
            top.set_ylabel("epipolar residual (px)")
            bottom.set_ylabel("epipolar residual (px)")
    fig.suptitle(
        title
        or f"Residual against each camera's time offset ({result.rate_hz:g} Hz, relative to "
        f"{result.names[0]})",
        fontsize=10,
    )
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path
