"""Learned distances from the hand markers off a finger's chain to its first marker past the
knuckle (PIP2 to MCP3 and the wrist markers): learnt, checked per sample, and in the fits."""

from __future__ import annotations

import numpy as np

from recon.label import LabelOptions, label_frame
from recon.label.plausibility import chain_check, hand_pairs, hand_ranges
from recon.markerset import default_markerset
from tests.recon.label.cases import static_trial
from tests.recon.label.test_plausibility import _assembled

RWRA, RWRB, MCP3, MCP2, PIP2, DIP2, TIP2 = range(7)


def test_the_default_marker_set_order():
    names = ("RWRA", "RWRB", "MCP3", "MCP2", "PIP2", "DIP2", "TIP2")
    assert default_markerset().markers == names


def test_hand_ranges_are_percentiles_for_the_first_marker_past_the_knuckle_only():
    ms = default_markerset()
    P = np.broadcast_to(ms.positions_mm, (50, 7, 3)).copy()
    P[:, PIP2, 1] += 0.2 * np.arange(50)  # PIP2 moves 0.2 mm per frame along +y
    trial = static_trial(ms.positions_mm, 1)
    ranges = hand_ranges(trial, _assembled(P))
    assert set(ranges) == {(RWRA, PIP2), (RWRB, PIP2), (MCP3, PIP2)}
    d = np.linalg.norm(P[:, PIP2] - P[:, RWRA], axis=1)
    assert ranges[(RWRA, PIP2)] == (np.percentile(d, 2), np.percentile(d, 98))
    # PIP2 seen by two cameras in 35 frames: 15 reliable frames are too few.
    views = np.full((50, 7), 4)
    views[:35, PIP2] = 2
    out = _assembled(P)
    out = type(out)(out.positions, out.residual, views, out.diameter, out.owner, 0, 0)
    assert hand_ranges(trial, out) == {}
    chain = ms.chain_indices["finger2"]
    assert hand_pairs(chain, ms, ranges) == [(RWRA, PIP2), (RWRB, PIP2), (MCP3, PIP2)]


def test_chain_check_refutes_a_point_too_near_the_wrist_with_its_own_slack():
    ms = default_markerset()
    P = np.broadcast_to(ms.positions_mm, (2, 7, 3)).copy()
    d = np.linalg.norm(P[0, PIP2] - P[0, RWRA])
    ranges = {(RWRA, PIP2): (d, d)}
    P[1, PIP2] = P[1, RWRA] + (P[1, PIP2] - P[1, RWRA]) * (d - 20.0) / d  # 20 mm nearer
    refuted = chain_check(P, ranges, ms, 5.0, 15.0)
    assert np.argwhere(refuted).tolist() == [[1, PIP2]]
    assert not chain_check(P, ranges, ms, 5.0, 25.0).any()  # within the hand slack
    assert np.argwhere(chain_check(P, ranges, ms, 25.0, 5.0)).tolist() == [[1, PIP2]]


def test_a_frame_fit_leaves_out_a_point_that_breaks_the_wrist_distance():
    """PIP2's point alone (DIP2, TIP2 hidden) 20 mm nearer the wrist than PIP2 ever was,
    at its template distance from MCP2: the fit without the wrist range takes it as PIP2,
    with it leaves it out (slack 15 mm), and with a 25 mm slack takes it again."""
    ms = default_markerset()
    X = ms.positions_mm.copy()
    d = np.linalg.norm(X[PIP2] - X[RWRA])
    link = X[PIP2] - X[MCP2]
    # Turn the MCP2 -> PIP2 link palmar (about the hand's z axis) until PIP2 is 20 mm nearer
    # RWRA; the MCP2-PIP2 distance is unchanged.
    best = None
    for a in np.deg2rad(np.linspace(0, 180, 3601)):
        R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        q = X[MCP2] + R @ link
        if best is None or abs(np.linalg.norm(q - X[RWRA]) - (d - 20.0)) < best[0]:
            best = (abs(np.linalg.norm(q - X[RWRA]) - (d - 20.0)), q)
    Y = np.vstack([X[:PIP2], best[1][None]])
    # The finger's own learned distances (the template's, ± 1 mm) keep DIP2 and TIP2 off it.
    chain = {
        (a, b): (np.linalg.norm(X[a] - X[b]) - 1.0, np.linalg.norm(X[a] - X[b]) + 1.0)
        for a, b in [(MCP2, PIP2), (MCP2, DIP2), (MCP2, TIP2)]
    }
    free_fit = label_frame(Y, ms, pair_ranges=chain)
    ranges = {**chain, (RWRA, PIP2): (d - 1.0, d + 1.0)}
    fit = label_frame(Y, ms, pair_ranges=ranges)
    assert free_fit.ok and fit.ok
    assert free_fit.labels.tolist() == [RWRA, RWRB, MCP3, MCP2, PIP2]
    assert fit.labels.tolist() == [RWRA, RWRB, MCP3, MCP2, -1]
    # 20 mm off is within a 25 mm slack.
    loose = label_frame(Y, ms, pair_ranges=ranges, options=LabelOptions(hand_range_tol_mm=25.0))
    assert loose.labels.tolist() == [RWRA, RWRB, MCP3, MCP2, PIP2]
