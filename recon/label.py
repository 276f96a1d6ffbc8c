"""Labelling: which track is which marker of the marker set.

Per frame, :func:`label_frame` fits the marker set to the frame's points:

1. the rigid *hand* markers (segment ``"hand"``, e.g. MCP2, MCP3, RWRA, RWRB) by a similarity
   transform (rotation, translation and a modest scale, default 0.8–1.25, since hands differ):
   every ordered triple of points whose distances agree with the template's three most spread
   hand markers is a hypothesis; the remaining hand markers are placed by the fit and take the
   nearest points; the blob-size cue (10 mm wrist markers against 6 mm finger markers) is a
   penalty. Only proper rotations are allowed, so a left hand never fits a right-hand set;
2. each *finger chain* (knuckle → tip, e.g. MCP2 → PIP2 → DIP2 → TIP2) from its knuckle, by
   the assignment of free points that best keeps the template's link lengths (the finger
   flexes, so positions along the chain are only a weak prior).

Over a trial, :func:`label_tracks` labels a key frame where all markers are seen (or uses the
user's labelled frame), carries labels along the tracks, and labels every track that starts
later (a marker reappearing after a gap) by fitting with the already labelled markers fixed.
Then it learns the trial's finger geometry (the range of every distance between two markers
of one finger, over the frames where they and the markers between them are seen reliably)
and labels the fingers again under it, so a neighbour's point, a ghost, or a tip whose middle
markers are hidden cannot take a label that breaks a distance. Points much smaller than a
marker (a blob partly hidden by skin or another marker, whose centroid is millimetres off)
take no label, and short two-view finger tracks (likely ghosts) are left out: a gap, which
gap filling fills or the summary reports, is preferred to a wrong point.

Shapes: ``(N, 3)`` points of one frame, ``(T, M, 3)`` labelled marker positions.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from jcor.errors import JcorError
from recon.markerset import MarkerSet
from recon.match import FramePoints
from recon.track import Tracks

log = logging.getLogger(__name__)

__all__ = [
    "FrameLabels",
    "LabelError",
    "LabelOptions",
    "Labelling",
    "label_frame",
    "label_tracks",
    "similarity_fit",
]


class LabelError(JcorError):
    """The marker set cannot be fitted to the data."""


@dataclass(frozen=True, kw_only=True)
class LabelOptions:
    """Attributes
    ----------
    scale_range : (float, float)
        Allowed scale of the template (hand size).
    hand_tol_mm : float
        Largest RMS distance of the fitted hand markers.
    link_sigma_mm : float
        Tolerance of a finger link length: the distance between neighbouring skin markers
        changes with flexion (by about marker offset × flexion angle, often 10-15 mm).
    link_tol_mm : float
        Largest accepted error of one finger link length.
    lateral_sigma_mm : float
        Tolerance of a finger marker's sideways offset from its finger's flexion plane.
    size_weight : float
        Penalty per mm of diameter mismatch (the blob-size cue), in mm of fit error.
    max_keyframe_attempts : int
        Frames tried when looking for a first frame with all markers.
    max_track_attempts : int
        Consecutive frames tried to label one unlabelled track when it appears.
    retry_every_frames : int
        After those, an unlabelled track is tried again every this many frames (a marker
        that reappears among fragments of partly hidden markers is often ambiguous at
        first); 0: never.
    reid_max_gap_frames, reid_gate_mm, reid_gate_per_frame_mm : int, float, float
        A track that begins within ``reid_max_gap_frames`` of where a marker was lost takes
        that marker's label when it starts within ``reid_gate_mm + reid_gate_per_frame_mm ×
        gap`` of the marker's constant-velocity prediction (continuity re-identification).
    ambiguity : float
        When re-identifying by geometry, a finger chain whose best and second-best
        assignments cost within this much of each other (in squared-σ units) is left for a
        later frame rather than guessed.
    min_diameter_ratio : float
        A point whose estimated diameter is below this fraction of the smallest marker
        diameter is a partly hidden marker (skin or another marker covers part of its disc,
        which shifts the blob centroid by up to millimetres): it takes no label. A labelled
        sample below this fraction of its marker's median diameter over the trial is left
        out (a gap the spline fills or the summary reports). 0 disables the check; points
        without a diameter estimate are always kept.
    min_diameter_ratio_two_views : float
        The same for a point seen by two cameras only: its diameter is the mean of two
        blobs, so one half-hidden blob lowers it less, and two views cannot outvote a
        shifted centroid.
    max_overlap_frames : int
        A track may take the label of a track it overlaps by at most this many frames at
        the ends (a marker whose track restarts while a fragment of it is still tracked);
        frames where a marker then has two points are left out (gaps).
    chain_tol_mm : float
        Slack of the chain check: a finger sample whose distance to another marker of its
        finger leaves that distance's range over the trial (2nd–98th percentile of the
        reliable samples) by more than this is not taken when labelling.
    chain_check_tol_mm : float
        The same slack for the final per-frame check of the labelled samples (looser: the
        learned ranges cover only the flexion seen with the whole finger in view).
    min_two_view_track_frames : int
        A finger marker's track shorter than this whose points all have two views is left
        out (likely a ghost: two rays of different markers meeting where the marker could
        be).
    """

    scale_range: tuple[float, float] = (0.8, 1.25)
    hand_tol_mm: float = 15.0
    link_sigma_mm: float = 4.0
    link_tol_mm: float = 20.0
    lateral_sigma_mm: float = 6.0
    size_weight: float = 1.0
    max_keyframe_attempts: int = 40
    max_track_attempts: int = 8
    retry_every_frames: int = 10
    reid_max_gap_frames: int = 10
    reid_gate_mm: float = 4.0
    reid_gate_per_frame_mm: float = 1.0
    ambiguity: float = 4.0
    min_diameter_ratio: float = 0.85
    min_diameter_ratio_two_views: float = 0.9
    max_overlap_frames: int = 10
    chain_tol_mm: float = 2.5
    chain_check_tol_mm: float = 5.0
    min_two_view_track_frames: int = 3

    def __post_init__(self) -> None:
        lo, hi = self.scale_range
        if not 0 < lo <= 1 <= hi:
            raise ValueError(f"scale_range: need 0 < lo ≤ 1 ≤ hi, got {self.scale_range}")
        for name in ("min_diameter_ratio", "min_diameter_ratio_two_views"):
            if not 0 <= getattr(self, name) < 1:
                raise ValueError(f"{name}: need 0 ≤ ratio < 1, got {getattr(self, name)}")
        for name in ("chain_tol_mm", "chain_check_tol_mm"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}: must be ≥ 0 mm, got {getattr(self, name)}")
        for name in ("max_overlap_frames", "retry_every_frames", "min_two_view_track_frames"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be ≥ 0, got {getattr(self, name)}")


def similarity_fit(src, dst, scale_range=(0.8, 1.25)):
    """Umeyama fit ``dst ≈ s R src + t`` for batches, proper rotations only.

    Parameters
    ----------
    src, dst : (B, n, 3) float
        n ≥ 3 corresponding points per batch.

    Returns
    -------
    s : (B,) float
        Clipped to ``scale_range``.
    R : (B, 3, 3) float
    t : (B, 3) float
    rms : (B,) float
        RMS distance after the fit, mm.
    """
    src = np.asarray(src, float)
    dst = np.asarray(dst, float)
    ms, md = src.mean(axis=1, keepdims=True), dst.mean(axis=1, keepdims=True)
    a, b = src - ms, dst - md
    cov = np.einsum("bni,bnj->bij", b, a) / src.shape[1]
    U, S, Vt = np.linalg.svd(cov)
    d = np.sign(np.linalg.det(U @ Vt))
    d[d == 0] = 1.0
    D = np.ones((len(d), 3))
    D[:, 2] = d
    R = np.einsum("bij,bj,bjk->bik", U, D, Vt)
    var = (a**2).sum(axis=(1, 2)) / src.shape[1]
    s = (S * D).sum(axis=1) / np.maximum(var, 1e-12)
    s = np.clip(s, *scale_range)
    t = md[:, 0] - s[:, None] * np.einsum("bij,bj->bi", R, ms[:, 0])
    fit = s[:, None, None] * np.einsum("bij,bnj->bni", R, src) + t[:, None, :]
    rms = np.sqrt(((fit - dst) ** 2).sum(axis=2).mean(axis=1))
    return s, R, t, rms


@dataclass(frozen=True)
class FrameLabels:
    """Labels of one frame's points.

    Attributes
    ----------
    labels : (N,) int
        Marker index per point, -1 for unlabelled points.
    hand_rms_mm : float
        RMS of the hand fit (NaN if no fit).
    ok : bool
    message : str
    """

    labels: np.ndarray
    hand_rms_mm: float
    ok: bool
    message: str = ""


def _anchor_triple(tmpl: np.ndarray) -> list[int]:
    d = np.linalg.norm(tmpl[:, None] - tmpl[None], axis=-1)
    i, j = np.unravel_index(np.argmax(d), d.shape)
    u = (tmpl[j] - tmpl[i]) / d[i, j]
    off = tmpl - tmpl[i]
    perp = np.linalg.norm(off - (off @ u)[:, None] * u, axis=1)
    perp[[i, j]] = -1
    return [int(i), int(j), int(np.argmax(perp))]


def _size_cost(diam_obs: np.ndarray, diam_tmpl: np.ndarray) -> np.ndarray:
    c = np.abs(diam_obs - diam_tmpl)
    return np.where(np.isfinite(c), c, 0.0)


def label_frame(
    points,
    markerset: MarkerSet,
    *,
    diameters_mm=None,
    fixed: Mapping[int, int] | None = None,
    candidates=None,
    options: LabelOptions | None = None,
    strict: bool = False,
    pair_ranges: Mapping[tuple[int, int], tuple[float, float]] | None = None,
) -> FrameLabels:
    """Fit the marker set to one frame's points.

    Parameters
    ----------
    points : (N, 3) float
    markerset : MarkerSet
    diameters_mm : (N,) float, optional
        Estimated marker diameters (NaN unknown), the size cue.
    fixed : Mapping[int, int], optional
        Marker index -> point index already known (from tracks or the user).
    candidates : (N,) bool, optional
        Points that may take a new label (default: all points not in ``fixed``).
    options : LabelOptions, optional
    strict : bool
        Leave an ambiguous finger chain unlabelled instead of taking the best guess.
    pair_ranges : Mapping[(int, int), (float, float)], optional
        Marker pair (a < b in chain order) -> (lo, hi) mm: the distances between markers of
        one finger seen over the trial. A finger assignment that leaves a range by more
        than ``options.chain_tol_mm`` is rejected (this also checks non-neighbours, e.g.
        a tip whose middle markers are hidden).

    Returns
    -------
    FrameLabels
    """
    from scipy.optimize import linear_sum_assignment

    opt = options or LabelOptions()
    P = np.asarray(points, float).reshape(-1, 3)
    N = len(P)
    diam = np.full(N, np.nan) if diameters_mm is None else np.asarray(diameters_mm, float).ravel()
    fixed = dict(fixed or {})
    labels = np.full(N, -1, dtype=np.int64)
    for m, i in fixed.items():
        labels[i] = m
    labels0 = labels.copy()
    free = labels < 0 if candidates is None else (np.asarray(candidates, bool) & (labels < 0))
    hand = markerset.hand_indices
    tmpl = markerset.positions_mm
    dtm = markerset.diameters_mm
    lo, hi = opt.scale_range

    fixed_hand = [m for m in hand if m in fixed]
    if len(fixed_hand) >= 3:
        src = tmpl[fixed_hand][None]
        dst = P[[fixed[m] for m in fixed_hand]][None]
        s, R, t, rms = similarity_fit(src, dst, opt.scale_range)
        s, R, t = s[0], R[0], t[0]
    else:
        anchors = [int(hand[k]) for k in _anchor_triple(tmpl[hand])]
        pool = [np.nonzero(free)[0] if a not in fixed else np.array([fixed[a]]) for a in anchors]
        combos = [c for c in itertools.product(*pool) if len(set(c)) == 3]
        if not combos:
            return FrameLabels(labels, np.nan, False, "fewer than 3 candidate hand points")
        C = np.asarray(combos)
        # Prune by pairwise distances against the template (within the scale range).
        keep = np.ones(len(C), bool)
        for u, v in ((0, 1), (0, 2), (1, 2)):
            dt = np.linalg.norm(tmpl[anchors[u]] - tmpl[anchors[v]])
            do = np.linalg.norm(P[C[:, u]] - P[C[:, v]], axis=1)
            keep &= (do >= 0.8 * lo * dt) & (do <= 1.2 * hi * dt)
        C = C[keep]
        if len(C) == 0:
            return FrameLabels(labels, np.nan, False, "no point triple matches the hand's shape")
        s_b, R_b, t_b, rms_b = similarity_fit(
            np.broadcast_to(tmpl[anchors], (len(C), 3, 3)), P[C], opt.scale_range
        )
        # Score every hypothesis over all hand markers.
        pred = s_b[:, None, None] * np.einsum("bij,hj->bhi", R_b, tmpl[hand]) + t_b[:, None]
        dist = np.linalg.norm(pred[:, :, None, :] - P[None, None, :, :], axis=-1)  # (B, h, N)
        best_cost, best = np.inf, None
        for b in np.argsort(rms_b, kind="stable")[:400]:
            cost_m = dist[b] + opt.size_weight * _size_cost(diam[None, :], dtm[hand][:, None])
            allowed = np.tile(free, (len(hand), 1))
            for k, m in enumerate(hand):
                if m in fixed:
                    allowed[k] = False
                    allowed[k, fixed[m]] = True
            for k, a in enumerate(anchors):
                row = list(hand).index(a)
                allowed[row] = False
                allowed[row, C[b, k]] = True
            cm = np.where(allowed, cost_m, 1e6)
            r, c = linear_sum_assignment(cm)
            ok = cm[r, c] < opt.hand_tol_mm * 2
            miss = len(hand) - ok.sum()
            total = float(np.sqrt((cm[r[ok], c[ok]] ** 2).mean())) + miss * opt.hand_tol_mm
            if total < best_cost:
                best_cost, best = total, dict(zip(hand[r[ok]], c[ok], strict=True))
        if best is None or len(best) < 3:
            return FrameLabels(labels0, np.nan, False, "hand markers not found")
        ms_ = sorted(best)
        s, R, t, rms = similarity_fit(tmpl[ms_][None], P[[best[m] for m in ms_]][None])
        s, R, t = s[0], R[0], t[0]
        for m, i in best.items():
            labels[i] = m
        free = free & (labels < 0)
    # Any hand markers still unlabelled: nearest free point to the prediction.
    pred_all = s * tmpl @ R.T + t
    missing_hand = [m for m in hand if m not in set(labels[labels >= 0].tolist())]
    if missing_hand and free.any():
        idx = np.nonzero(free)[0]
        cm = np.linalg.norm(pred_all[missing_hand][:, None] - P[idx][None], axis=-1)
        cm = cm + opt.size_weight * _size_cost(diam[idx][None], dtm[missing_hand][:, None])
        r, c = linear_sum_assignment(cm)
        for rr, cc in zip(r, c, strict=True):
            if cm[rr, cc] < opt.hand_tol_mm:
                labels[idx[cc]] = missing_hand[rr]
        free = free & (labels < 0)
    hl = [m for m in hand if m in set(labels.tolist())]
    if len(hl) < 3:
        return FrameLabels(labels0, np.nan, False, "fewer than 3 hand markers found")
    _, _, _, rms = similarity_fit(
        tmpl[hl][None],
        P[[int(np.nonzero(labels == m)[0][0]) for m in hl]][None],
        opt.scale_range,
    )
    hand_rms = float(rms[0])
    if hand_rms > opt.hand_tol_mm:
        return FrameLabels(
            labels0, hand_rms, False, f"hand fit RMS {hand_rms:.1f} mm > {opt.hand_tol_mm} mm"
        )
    # Finger chains.
    for chain in markerset.chain_indices.values():
        _label_chain(
            P, diam, chain, labels, free, (s, R, t), pred_all, markerset, opt, strict, pair_ranges
        )
        free = free & (labels < 0)
    return FrameLabels(labels, hand_rms, True, "")


def _label_chain(
    P, diam, chain, labels, free, fit, pred_all, ms: MarkerSet, opt, strict=False, ranges=None
) -> None:
    """Assign the missing markers of one chain (in place).

    The cost keeps the template's link lengths and keeps each marker near its finger's
    flexion plane: its lateral (hand-frame z) offset changes little as the finger flexes,
    while its position in that plane is only a weak prior.
    """
    scale, R, t = fit
    hand_xyz = (P - t) @ R / scale
    lateral = hand_xyz[:, 2]
    hand_xy = hand_xyz[:, :2]
    where = {int(m): int(np.nonzero(labels == m)[0][0]) for m in chain if (labels == m).any()}
    missing = [m for m in chain if m not in where]
    if not missing:
        return
    idx = list(np.nonzero(free)[0])
    if not idx:
        return
    tmpl = ms.positions_mm
    links = [
        (chain[k], chain[k + 1], scale * np.linalg.norm(tmpl[chain[k + 1]] - tmpl[chain[k]]))
        for k in range(len(chain) - 1)
    ]
    # Neighbours get the looser slack: their distance changes most with flexion, and the
    # learned range covers only the flexion seen with the whole finger in view; their
    # template link check below still applies.
    pos = {int(m): k for k, m in enumerate(chain)}
    pairs = [
        (
            a,
            b,
            *ranges[(a, b)],
            opt.chain_check_tol_mm if pos[b] - pos[a] == 1 else opt.chain_tol_mm,
        )
        for a, b in itertools.combinations(chain, 2)
        if ranges and (a, b) in ranges
    ]
    options_per = [[*idx, -1] for _ in missing]
    best, best_cost = None, np.inf
    runner_cost = np.inf  # best cost of an assignment that conflicts with the best one
    for combo in itertools.product(*options_per):
        used = [c for c in combo if c >= 0]
        if len(set(used)) != len(used):
            continue
        assign = dict(where)
        assign.update({m: c for m, c in zip(missing, combo, strict=True) if c >= 0})
        cost = 0.0
        bad = False
        for a, b, length in links:
            if a in assign and b in assign:
                err = abs(np.linalg.norm(P[assign[a]] - P[assign[b]]) - length)
                if err > opt.link_tol_mm:
                    bad = True
                    break
                cost += (err / opt.link_sigma_mm) ** 2
        for a, b, lo, hi, tol in pairs:
            if a in assign and b in assign:
                dist = np.linalg.norm(P[assign[a]] - P[assign[b]])
                if dist < lo - tol or dist > hi + tol:
                    bad = True
                    break
        if bad:
            continue
        # Fingers flex palmar: in the hand's x-y plane (x dorsal, y distal) each link turns
        # from the previous one (the first from +y) counterclockwise, or slightly the other way
        # (hyperextension). A chain that turns dorsal is in the wrong order.
        seq = [assign[m] for m in chain if m in assign]
        prev = np.array([0.0, 1.0])
        for a_, b_ in itertools.pairwise(seq):
            u = hand_xy[b_] - hand_xy[a_]
            u = u / max(np.linalg.norm(u), 1e-9)
            turn = prev[0] * u[1] - prev[1] * u[0]  # sin of the signed turn, + = palmar
            if prev @ u < 0 and turn < 0:
                bad = True
                break
            if turn < -0.2:
                cost += ((turn + 0.2) / 0.1) ** 2
            prev = u
        if bad:
            continue
        # A missing marker costs more than its two links at the tolerance: any assignment
        # within tolerance beats leaving a marker out.
        cost += sum(c < 0 for c in combo) * (2.0 * (opt.link_tol_mm / opt.link_sigma_mm) ** 2 + 10)
        for m, c in zip(missing, combo, strict=True):
            if c >= 0:
                cost += 0.02 * np.linalg.norm(P[c] - pred_all[m]) / opt.link_sigma_mm
                cost += ((lateral[c] - tmpl[m, 2]) / opt.lateral_sigma_mm) ** 2
                sc = _size_cost(diam[c : c + 1], ms.diameters_mm[m : m + 1])[0]
                cost += opt.size_weight * sc / opt.link_sigma_mm
        if cost < best_cost:
            if best is not None and _conflict(best, combo):
                runner_cost = best_cost
            best_cost, best = cost, combo
        elif cost < runner_cost and _conflict(best, combo):
            runner_cost = cost
    if best is None:
        return
    if strict and runner_cost - best_cost < opt.ambiguity:
        return
    for m, c in zip(missing, best, strict=True):
        if c >= 0:
            labels[c] = m


def _conflict(a, b) -> bool:
    """Two chain assignments (point or -1 per marker) give a point to different markers, or
    a marker to different points; merely leaving a marker out is no conflict."""
    if any(x >= 0 and y >= 0 and x != y for x, y in zip(a, b, strict=True)):
        return True
    where_b = {y: i for i, y in enumerate(b) if y >= 0}
    return any(x >= 0 and x in where_b and where_b[x] != i for i, x in enumerate(a))


@dataclass(frozen=True)
class Labelling:
    """Labelled marker tracks of a trial.

    Attributes
    ----------
    track_label : (K,) int
        Marker index of each track, -1 if unlabelled.
    positions : (T, M, 3) float
        mm, NaN where a marker was not seen.
    residual_px : (T, M) float
    n_views : (T, M) int
        Cameras that saw the marker (0 in gaps).
    key_frame : int
        The frame the labelling started from.
    unlabelled_points : int
        Points (over all frames) on tracks that no label fits.
    never_found : tuple of str
        Markers with no data at all.
    partial_points : int
        Labelled samples left out because the point looked like a partly hidden marker
        (diameter below ``LabelOptions.min_diameter_ratio`` × the marker's).
    refuted_points : int
        Labelled finger samples left out because their distances to the other markers of
        their finger broke the ranges learned from the trial (``LabelOptions.chain_check_tol_mm``),
        or because they were short two-view tracks (likely ghosts).
    """

    track_label: np.ndarray
    positions: np.ndarray
    residual_px: np.ndarray
    n_views: np.ndarray
    key_frame: int
    unlabelled_points: int
    never_found: tuple[str, ...]
    partial_points: int = 0
    refuted_points: int = 0


def _partial(fp: FramePoints, diameter_mm, ratio: float) -> np.ndarray:
    """(N,) bool: points smaller than ``ratio × diameter_mm`` (a scalar or (N,))."""
    d = np.asarray(fp.diameter_mm, float)
    return np.isfinite(d) & (d < ratio * np.asarray(diameter_mm, float))


def _overlaps(
    tracks: Tracks, k: int, label: int, track_label: np.ndarray, max_overlap: int = 0
) -> bool:
    """Track ``k`` cannot take ``label``: a track with that label shares frames with it.

    Up to ``max_overlap`` shared frames at the ends are tolerated (a marker's track that
    begins while a fragment of the same marker, e.g. from a partly hidden blob, is still
    going); neither track may lie within the other. The shared frames are left out.
    """
    same = np.nonzero(track_label == label)[0]
    s, e = tracks.start[k], tracks.stop[k]
    s2, e2 = tracks.start[same], tracks.stop[same]
    shared = np.minimum(e, e2) - np.maximum(s, s2)
    hit = shared > 0
    if not hit.any():
        return False
    if max_overlap <= 0:
        return True
    inside = ((s2 <= s) & (e2 >= e)) | ((s <= s2) & (e >= e2))
    return bool(np.any(hit & ((shared > max_overlap) | inside)))


def _reidentify(tracks: Tracks, track_label, todo, present, t, direction, M, opt) -> dict:
    """Labels for tracks that begin at ``t`` from markers lost nearby just before.

    Returns track -> marker for the unambiguous ones (nothing is assigned here).
    """
    from scipy.optimize import linear_sum_assignment

    first = tracks.start if direction > 0 else tracks.stop - 1
    new = [k for k in todo if first[k] == t]
    if not new:
        return {}
    preds, gates, labels = [], [], []
    for m in range(M):
        if m in present:
            continue
        ks = np.nonzero(track_label == m)[0]
        if direction > 0:
            ks = ks[tracks.stop[ks] <= t]
            if not len(ks):
                continue
            k = ks[np.argmax(tracks.stop[ks])]
            t_ref = int(tracks.stop[k]) - 1
        else:
            ks = ks[tracks.start[ks] > t]
            if not len(ks):
                continue
            k = ks[np.argmin(tracks.start[ks])]
            t_ref = int(tracks.start[k])
        gap = abs(t - t_ref)
        if gap > opt.reid_max_gap_frames:
            continue
        p = tracks.positions[t_ref, k]
        prev = t_ref - direction
        v = (
            p - tracks.positions[prev, k]
            if 0 <= prev < tracks.n_frames and tracks.point_index[prev, k] >= 0
            else np.zeros(3)
        )
        preds.append(p + v * gap)
        gates.append(opt.reid_gate_mm + opt.reid_gate_per_frame_mm * gap)
        labels.append(m)
    if not labels:
        return {}
    pts = tracks.positions[t, new]
    cost = np.linalg.norm(pts[:, None] - np.asarray(preds)[None], axis=-1)
    gated = np.where(cost <= np.asarray(gates)[None], cost, 1e9)
    r, c = linear_sum_assignment(gated)
    out = {}
    for i, j in zip(r, c, strict=True):
        if gated[i, j] >= 1e9:
            continue
        # Unambiguous only: clearly nearer than any other prediction or any other new track.
        others = np.r_[np.delete(cost[i], j), np.delete(cost[:, j], i)]
        if others.size and cost[i, j] > 0.5 * others.min():
            continue
        out[new[i]] = labels[j]
    return out


def _trial_template(
    ms: MarkerSet, fp: FramePoints, tracks: Tracks, track_label, t: int, opt: LabelOptions
) -> MarkerSet:
    """The marker set with the positions measured at frame ``t`` (mapped into the template's
    frame by the hand fit) for every marker labelled there; the rest keep the template's."""
    pos = {}
    for k in np.nonzero(tracks.point_index[t] >= 0)[0]:
        if track_label[k] >= 0:
            pos[int(track_label[k])] = fp.points[tracks.point_index[t, k]]
    hand = [m for m in ms.hand_indices if m in pos]
    if len(hand) < 3 or len(pos) < len(ms):
        return ms
    _, R, tr, _ = similarity_fit(
        ms.positions_mm[hand][None], np.array([pos[m] for m in hand])[None], opt.scale_range
    )
    new = ms.positions_mm.copy()
    for m, p in pos.items():
        new[m] = R[0].T @ (p - tr[0])  # hand frame, at the measured size
    return dataclasses.replace(ms, positions_mm=new)


def label_tracks(
    tracks: Tracks,
    frames: Sequence[FramePoints],
    markerset: MarkerSet,
    *,
    initial: Mapping[str, Sequence[float]] | None = None,
    initial_frame: int = 0,
    options: LabelOptions | None = None,
) -> Labelling:
    """Label tracks with the markers of ``markerset``.

    Parameters
    ----------
    tracks : Tracks
        From :func:`recon.track.link_tracks` on ``frames``.
    frames : sequence of FramePoints, length T
    markerset : MarkerSet
    initial : Mapping[str, (3,) float], optional
        A user-labelled frame: marker name -> position (mm) at ``initial_frame``. It overrides
        the automatic key-frame fit for the markers it names.
    options : LabelOptions, optional

    Raises
    ------
    LabelError
        When no frame can be fitted at all.
    """
    opt = options or LabelOptions()
    T, K, M = tracks.n_frames, tracks.n_tracks, len(markerset)
    track_label = np.full(K, -1, dtype=np.int64)

    fit_set, fit_opt = markerset, opt
    ranges: dict[tuple[int, int], tuple[float, float]] = {}
    d_min = float(np.min(markerset.diameters_mm))
    small = [_partial(fp, d_min, opt.min_diameter_ratio) for fp in frames]

    def frame_fit(t: int, candidate_tracks=None, strict: bool = False) -> FrameLabels:
        fp = frames[t]
        ks = np.nonzero(tracks.point_index[t] >= 0)[0]
        fixed = {}
        cand = np.zeros(len(fp), bool)
        for k in ks:
            i = tracks.point_index[t, k]
            if track_label[k] >= 0:
                fixed[int(track_label[k])] = int(i)
            elif (candidate_tracks is None or k in candidate_tracks) and not small[t][i]:
                cand[i] = True
        return label_frame(
            fp.points,
            fit_set,
            diameters_mm=fp.diameter_mm,
            fixed=fixed,
            candidates=cand,
            options=fit_opt,
            strict=strict,
            pair_ranges=ranges,
        )

    def adopt(t: int, fl: FrameLabels) -> int:
        n = 0
        for k in np.nonzero(tracks.point_index[t] >= 0)[0]:
            if track_label[k] >= 0:
                continue
            lab = fl.labels[tracks.point_index[t, k]]
            if lab >= 0 and not _overlaps(tracks, k, lab, track_label, opt.max_overlap_frames):
                track_label[k] = lab
                n += 1
        return n

    key = -1
    if initial:
        fp = frames[initial_frame]
        for name, pos in initial.items():
            m = markerset.index(name)
            if len(fp) == 0:
                break
            d = np.linalg.norm(fp.points - np.asarray(pos, float), axis=1)
            i = int(np.argmin(d))
            if d[i] < 10.0:
                k = np.nonzero(tracks.point_index[initial_frame] == i)[0]
                if len(k):
                    track_label[k[0]] = m
        key = initial_frame
        adopt(initial_frame, frame_fit(initial_frame))
    else:
        counts = np.array([len(f) for f in frames])
        order = [t for t in range(T) if counts[t] >= M]
        order += [int(t) for t in np.argsort(-counts, kind="stable") if counts[t] < M]
        best = None
        for t in order[: opt.max_keyframe_attempts]:
            fl = frame_fit(t)
            if fl.ok:
                n_lab = int((fl.labels >= 0).sum())
                if best is None or n_lab > best[0]:
                    best = (n_lab, t, fl)
                if n_lab == M:
                    break
        if best is None:
            raise LabelError(
                f"marker set {markerset.name}: could not fit its hand markers "
                f"({', '.join(markerset.markers[i] for i in markerset.hand_indices)}) to any "
                f"of {min(len(order), opt.max_keyframe_attempts)} frames tried; check the "
                "marker set (hand side, positions) or give a labelled first frame"
            )
        _, key, fl = best
        adopt(key, fl)
    # From here on, fit this hand: the key frame's own marker geometry replaces the template
    # (exact link lengths and hand shape, scale ~1), which makes re-identification sharp.
    fit_set = _trial_template(markerset, frames[key], tracks, track_label, key, opt)
    if fit_set is not markerset:
        fit_opt = dataclasses.replace(opt, scale_range=(0.97, 1.03))
    banned: set[tuple[int, int]] = set()  # (track, marker) pairs the chain check refuted

    def may_take(k: int, m: int) -> bool:
        return (k, m) not in banned and not _overlaps(
            tracks, k, m, track_label, opt.max_overlap_frames
        )

    def displace(k: int, m: int) -> None:
        """Give ``m`` to track ``k`` when the tracks holding it that overlap ``k`` are shorter
        fragments within ``k``'s span (e.g. a partly hidden marker's blob that the tracker
        followed for a few frames while the marker's own track began): they lose it."""
        same = np.nonzero(track_label == m)[0]
        s0, e0 = tracks.start[k], tracks.stop[k]
        hit = same[(tracks.stop[same] > s0) & (tracks.start[same] < e0)]
        inside = (tracks.start[hit] >= s0) & (tracks.stop[hit] <= e0)
        shorter = (tracks.stop[hit] - tracks.start[hit]) < (e0 - s0)
        at_key = tracks.point_index[key, hit] >= 0
        lose = inside & shorter & ~at_key
        shared = np.minimum(e0, tracks.stop[hit]) - np.maximum(s0, tracks.start[hit])
        contains = (tracks.start[hit] <= s0) & (tracks.stop[hit] >= e0)
        end_overlap = (shared <= opt.max_overlap_frames) & ~contains
        if lose.any() and np.all(lose | end_overlap):
            for j in hit[lose]:
                banned.add((int(j), m))
                track_label[j] = -1
            if may_take(k, m):
                track_label[k] = m

    def sweep() -> None:
        """Forward, then backward, labelling tracks as they appear."""
        attempts = np.zeros(K, dtype=np.int64)
        for t in [*range(key, T), *range(key - 1, -1, -1)]:
            ks = np.nonzero(tracks.point_index[t] >= 0)[0]
            age = np.abs(t - np.where(t >= key, tracks.start[ks], tracks.stop[ks] - 1))
            retry = (age % opt.retry_every_frames == 0) if opt.retry_every_frames > 0 else False
            todo = [
                k
                for k, r in zip(ks, np.broadcast_to(retry, ks.shape), strict=True)
                if track_label[k] < 0 and (attempts[k] < opt.max_track_attempts or r)
            ]
            if not todo:
                continue
            present = set(track_label[ks][track_label[ks] >= 0].tolist())
            if len(present) == M:
                continue
            # Two cues: continuity (a marker lost just before, nearby) and geometry (the fit
            # with the labelled markers held fixed). Take a label only where they agree.
            by_motion = _reidentify(
                tracks, track_label, todo, present, t, 1 if t >= key else -1, M, opt
            )
            for k in todo:
                attempts[k] += 1
            fl = frame_fit(t, set(todo), strict=True)
            for k in todo:
                g = int(fl.labels[tracks.point_index[t, k]]) if fl.ok else -1
                m = by_motion.get(k, -1)
                choice = m if g < 0 else (g if m < 0 or m == g else -1)
                if choice >= 0 and may_take(k, choice):
                    track_label[k] = choice
                elif choice >= 0 and (k, choice) not in banned:
                    displace(k, choice)

    sweep()
    out = _assemble(tracks, frames, markerset, track_label, opt)
    ref_diameter = _reference_diameters(out, markerset)
    # Learn this trial's finger geometry (the distances between the markers of each finger
    # over the reliable samples), then label the fingers again under it: a wrong label (a
    # neighbour's point, a ghost, a tip whose middle markers are hidden) breaks a distance.
    ranges = _chain_ranges(out, markerset)
    if ranges:
        hand = set(markerset.hand_indices.tolist())
        at_key = tracks.point_index[key] >= 0
        for k in range(K):
            if track_label[k] >= 0 and track_label[k] not in hand and not at_key[k]:
                track_label[k] = -1
        sweep()
        out = _assemble(tracks, frames, markerset, track_label, opt, ref_diameter)
    refuted = _chain_check(out.positions, ranges, markerset, opt.chain_check_tol_mm)
    # A track refuted in most of its frames loses its label; the sweep runs again without it.
    redo = False
    for k in np.nonzero(track_label >= 0)[0]:
        m = int(track_label[k])
        own = out.owner[:, m] == k
        if own.any() and refuted[own, m].mean() > 0.5:
            banned.add((int(k), m))
            track_label[k] = -1
            redo = True
    if redo:
        sweep()
        out = _assemble(tracks, frames, markerset, track_label, opt, ref_diameter)
        refuted = _chain_check(out.positions, ranges, markerset, opt.chain_check_tol_mm)
    # A finger label on a track of one or two frames seen by two cameras only is likely a
    # ghost (two rays of different markers that happen to meet where the marker could be).
    hand = set(markerset.hand_indices.tolist())
    length = tracks.stop - tracks.start
    ghosts = 0
    for k in np.nonzero((track_label >= 0) & (length < opt.min_two_view_track_frames))[0]:
        m = int(track_label[k])
        rows = np.nonzero(tracks.point_index[:, k] >= 0)[0]
        if m in hand:
            continue
        nv = [(frames[t].blob_index[tracks.point_index[t, k]] >= 0).sum() for t in rows]
        if max(nv) <= 2:
            own = out.owner[:, m] == k
            ghosts += int(own.sum())
            out.positions[own, m] = np.nan
            out.residual[own, m] = np.nan
            out.views[own, m] = 0
    positions, residual, views = out.positions, out.residual, out.views
    positions[refuted] = np.nan
    residual[refuted] = np.nan
    views[refuted] = 0
    unlabelled, partial = out.unlabelled, out.partial
    never = tuple(markerset.markers[m] for m in range(M) if not (track_label == m).any())
    return Labelling(
        track_label,
        positions,
        residual,
        views,
        key,
        unlabelled,
        never,
        partial,
        int(refuted.sum()) + ghosts,
    )


@dataclass(frozen=True)
class _Assembled:
    positions: np.ndarray  # (T, M, 3)
    residual: np.ndarray  # (T, M)
    views: np.ndarray  # (T, M)
    diameter: np.ndarray  # (T, M)
    owner: np.ndarray  # (T, M) track of each sample, -1 in gaps
    unlabelled: int
    partial: int


def _assemble(
    tracks: Tracks, frames, markerset: MarkerSet, track_label, opt, ref_diameter=None
) -> _Assembled:
    """The labelled samples per frame and marker, without partly hidden markers (diameter
    below the ratio × ``ref_diameter`` (M,), default the marker set's) and without frames
    where one marker has two tracks."""
    ref = markerset.diameters_mm if ref_diameter is None else ref_diameter
    T, K, M = tracks.n_frames, tracks.n_tracks, len(markerset)
    positions = np.full((T, M, 3), np.nan)
    residual = np.full((T, M), np.nan)
    diameter = np.full((T, M), np.nan)
    views = np.zeros((T, M), dtype=np.int64)
    owner = np.full((T, M), -1, dtype=np.int64)
    unlabelled = partial = 0
    for k in range(K):
        rows = np.nonzero(tracks.point_index[:, k] >= 0)[0]
        if track_label[k] < 0:
            unlabelled += len(rows)
            continue
        m = track_label[k]
        for t in rows:
            i = tracks.point_index[t, k]
            d = frames[t].diameter_mm[i]
            ratio = opt.min_diameter_ratio
            if (frames[t].blob_index[i] >= 0).sum() <= 2:
                ratio = opt.min_diameter_ratio_two_views
            if np.isfinite(d) and d < ratio * ref[m]:
                partial += 1
                continue
            positions[t, m] = frames[t].points[i]
            residual[t, m] = frames[t].residual_px[i]
            diameter[t, m] = d
            views[t, m] = int((frames[t].blob_index[i] >= 0).sum())
            owner[t, m] = k
    # Frames where two tracks of one marker overlap: which point is right is unknown.
    double = np.zeros((T, M), bool)
    for m in range(M):
        ks = np.nonzero(track_label == m)[0]
        if len(ks) > 1:
            double[:, m] = (tracks.point_index[:, ks] >= 0).sum(axis=1) > 1
    positions[double] = np.nan
    residual[double] = np.nan
    diameter[double] = np.nan
    views[double] = 0
    owner[double] = -1
    return _Assembled(positions, residual, views, diameter, owner, unlabelled, partial)


def _reference_diameters(out: _Assembled, markerset: MarkerSet) -> np.ndarray:
    """(M,) mm: each marker's median estimated diameter over its samples with ≥ 3 views (the
    blob-size estimate of a whole marker in this capture, which lighting and thresholds bias
    a little), within 20 % of the marker set's; the marker set's where fewer than 20."""
    nominal = markerset.diameters_mm
    out_d = nominal.astype(float).copy()
    for m in range(len(nominal)):
        d = out.diameter[(out.views[:, m] >= 3), m]
        d = d[np.isfinite(d)]
        if len(d) >= 20:
            out_d[m] = np.clip(np.median(d), 0.8 * nominal[m], 1.2 * nominal[m])
    return out_d


def _chain_pairs(markerset: MarkerSet) -> list[tuple[int, int]]:
    out = []
    for chain in markerset.chain_indices.values():
        out += [(int(a), int(b)) for a, b in itertools.combinations(chain, 2)]
    return out


def _chain_ranges(out: _Assembled, markerset: MarkerSet) -> dict[tuple[int, int], tuple]:
    """(lo, hi) mm of each within-finger marker distance, over the frames where both markers
    and every marker between them on the finger are seen reliably (≥ 3 views, diameter
    within 10 % or unknown): the 2nd and 98th percentiles, so a few wrong labels do not widen
    them. Requiring the markers between leaves out the frames where wrong labels occur (a
    tip whose middle markers are hidden). Pairs with fewer than 20 such frames get none."""
    ok = out.views >= 3
    d = out.diameter
    dm = markerset.diameters_mm[None]
    ok &= ~np.isfinite(d) | (np.abs(d - dm) <= 0.1 * dm)
    ok &= np.isfinite(out.positions[..., 0])
    ranges = {}
    for chain in markerset.chain_indices.values():
        chain = list(chain)
        for i, j in itertools.combinations(range(len(chain)), 2):
            full = ok[:, chain[i : j + 1]].all(axis=1)
            if full.sum() < 20:
                continue
            a, b = chain[i], chain[j]
            dist = np.linalg.norm(out.positions[full, a] - out.positions[full, b], axis=1)
            ranges[(int(a), int(b))] = (
                float(np.percentile(dist, 2)),
                float(np.percentile(dist, 98)),
            )
    return ranges


def _chain_check(positions, ranges, markerset: MarkerSet, tol_mm: float) -> np.ndarray:
    """(T, M) bool: finger samples whose distances to the other markers of their finger
    leave the learned ranges by more than ``tol_mm``. Per frame, the marker with the most
    violations goes first (the most distal on a tie; never the knuckle, a hand marker),
    until the rest agree."""
    T, M = positions.shape[:2]
    refuted = np.zeros((T, M), bool)
    if not ranges:
        return refuted
    hand = set(markerset.hand_indices.tolist())
    seen = np.isfinite(positions[..., 0])
    for chain in markerset.chain_indices.values():
        pairs = [(a, b) for a, b in itertools.combinations(chain, 2) if (a, b) in ranges]
        if not pairs:
            continue
        bad = np.zeros((T, len(pairs)), bool)
        for p, (a, b) in enumerate(pairs):
            lo, hi = ranges[(a, b)]
            dist = np.linalg.norm(positions[:, a] - positions[:, b], axis=1)
            bad[:, p] = seen[:, a] & seen[:, b] & ((dist < lo - tol_mm) | (dist > hi + tol_mm))
        for t in np.nonzero(bad.any(axis=1))[0]:
            alive = [m for m in chain if seen[t, m]]
            active = {p for p in range(len(pairs)) if bad[t, p]}
            while active:
                votes = {m: 0 for m in alive if m not in hand}
                for p in active:
                    for m in pairs[p]:
                        if m in votes:
                            votes[m] += 1
                if not votes:
                    break
                worst = max(votes, key=lambda m: (votes[m], list(chain).index(m)))
                refuted[t, worst] = True
                alive.remove(worst)
                active = {p for p in active if worst not in pairs[p]}
    return refuted
