"""Which camera sees which marker: analytic truth for the gaps a capture should have.

A marker counts as visible to a camera when its centre projects inside the image and the
line of sight from the optical centre to the marker's near surface point misses every other
marker sphere, every skin capsule and the palm box. This is a centre-ray test: a marker that
is partly covered but whose centre is seen counts as visible (its rendered blob is then cut,
and its centroid biased).

Shapes: ``(T, C, M)`` bool visibility for T frames, C cameras and M markers.
"""

from __future__ import annotations

import numpy as np

from calib.rig import Rig
from synth_render.hand import HandBody, point_segment_distance, to_world
from synth_render.trial import TrialTruth


def _segment_segment_distance(p0, p1, q0, q1) -> np.ndarray:
    """Closest distance between segments p0-p1 and q0-q1, broadcast over leading dims."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.sum(d1 * d1, axis=-1)
    e = np.sum(d2 * d2, axis=-1)
    f = np.sum(d2 * r, axis=-1)
    c = np.sum(d1 * r, axis=-1)
    b = np.sum(d1 * d2, axis=-1)
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12 * a * e, np.clip((b * f - c * e) / denom, 0, 1), 0.0)
        t = (b * s + f) / e
        t_c = np.clip(t, 0, 1)
        s = np.where(t != t_c, np.clip((b * t_c - c) / a, 0, 1), s)
    p = p0 + s[..., None] * d1
    q = q0 + t_c[..., None] * d2
    return np.linalg.norm(p - q, axis=-1)


def _segment_hits_box(p0, p1, half) -> np.ndarray:
    """Slab test: does segment p0-p1 (in the box frame, box centred at 0) cross the box?"""
    d = p1 - p0
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - p0) / d
        t2 = (half - p0) / d
    lo = np.where(
        np.abs(d) < 1e-12, np.where(np.abs(p0) <= half, -np.inf, np.inf), np.minimum(t1, t2)
    )
    hi = np.where(
        np.abs(d) < 1e-12, np.where(np.abs(p0) <= half, np.inf, -np.inf), np.maximum(t1, t2)
    )
    t_in = np.maximum(lo.max(axis=-1), 0.0)
    t_out = np.minimum(hi.min(axis=-1), 1.0)
    return t_in <= t_out


def marker_visibility(
    rig: Rig,
    truth: TrialTruth,
    body: HandBody,
    *,
    skin: bool,
    hidden: np.ndarray | None = None,
    spheres: tuple[np.ndarray, float] | None = None,
) -> np.ndarray:
    """``(T, C, M)`` bool: marker m's centre is seen by camera c in frame t (module docstring).

    Parameters
    ----------
    rig : Rig
    truth : TrialTruth
    body : HandBody
        The hand that made ``truth`` (marker radii, skin geometry).
    skin : bool
        Whether the skin was rendered (otherwise only markers occlude markers).
    hidden : (T, M) bool, optional
        Samples not rendered at all (``[occlusion]``): not visible, and occluding nothing.
    spheres : ((K, 3) float, float), optional
        Static spheres (``[stray]``): their world centres, mm, and their radius; they
        occlude markers behind them.
    """
    X = truth.markers_world  # (T, M, 3)
    T, M, _ = X.shape
    radii = np.array([body.marker_radius_mm(n) for n in truth.marker_names])
    R, t = truth.world_from_wrist_R, truth.world_from_wrist_t
    capsules = []
    if skin:
        for start, end, r in body.skin_capsules(truth.digit_angles_deg):
            capsules.append((to_world(start, R, t), to_world(end, R, t), r))
        box_c, box_half = body.palm_box()
    drawn = np.ones((T, M), bool) if hidden is None else ~np.asarray(hidden, dtype=bool)
    if drawn.shape != (T, M):
        raise ValueError(f"hidden: expected shape {(T, M)}, got {drawn.shape}")
    out = np.zeros((T, len(rig), M), bool)
    for c, cam in enumerate(rig.cameras):
        w, h = cam.size
        px = cam.project(X.reshape(-1, 3)).reshape(T, M, 2)
        inside = (
            np.isfinite(px[..., 0])
            & (px[..., 0] >= 0)
            & (px[..., 0] <= w - 1)
            & (px[..., 1] >= 0)
            & (px[..., 1] <= h - 1)
        )
        o = np.broadcast_to(cam.center_world, X.shape)
        ray = X - o
        dist = np.linalg.norm(ray, axis=-1, keepdims=True)
        front = X - radii[None, :, None] * ray / dist  # near surface point of each marker
        seen = inside & drawn
        for k in range(M):  # other markers
            dk = point_segment_distance(X[:, k : k + 1], o, front)  # (T, M)
            hit = (dk < radii[k]) & drawn[:, k : k + 1]
            hit[:, k] = False
            seen &= ~hit
        if spheres is not None:
            centres, radius = spheres
            for s in np.asarray(centres, dtype=float).reshape(-1, 3):
                seen &= ~(point_segment_distance(np.broadcast_to(s, X.shape), o, front) < radius)
        for a, b, r in capsules:
            dc = _segment_segment_distance(o, front, a[:, None], b[:, None])
            seen &= ~(dc < r)
        if skin:
            # into the palm box's frame: wrist frame shifted to the box centre
            o_w = np.einsum("tji,tmj->tmi", R, o - t[:, None]) - box_c
            f_w = np.einsum("tji,tmj->tmi", R, front - t[:, None]) - box_c
            seen &= ~_segment_hits_box(o_w, f_w, box_half)
        out[:, c] = seen
    return out
