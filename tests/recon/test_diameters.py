"""Marker diameters learned from the capture: rendered markers up to a quarter smaller or
larger than the marker set declares are labelled as well as markers of the declared size; a
hand fit that fails for diameters says so; markers never measured are named."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from jcor.errors import JcorError
from recon.label import LabelError
from recon.markerset import MarkerSet, default_markerset
from recon.options import ReconOptions
from recon.pipeline import reconstruct

pytestmark = pytest.mark.render

OPT = ReconOptions(progress=False, workers=1)
FINGER = ("MCP3", "MCP2", "PIP2", "DIP2", "TIP2")
WRIST = ("RWRA", "RWRB")


def _render(root, finger_mm: float, wrist_mm: float, *, skin: bool = False):
    """A 40-frame trial of four 640×512 cameras; returns (trial folder, rig, truth)."""
    from calib.rigfile import read_rig
    from recon.formats import read_trajectory
    from synth_render.capture import render_capture
    from synth_render.scene import scene_from_dict

    doc = {
        "seed": 3,
        "hand": {
            "finger_marker_diameter_mm": finger_mm,
            "wrist_marker_diameter_mm": wrist_mm,
            "skin": skin,
        },
        "motion": {"cycles": 1, "cycle_s": 1.0, "rate_hz": 40.0},
        "rig": {"width_px": 640, "height_px": 512},
        "render": {"supersample": 1},
        "captures": {"board_frames": 0, "wand_frames": 0, "static_frames": 0},
    }
    out = render_capture(scene_from_dict(doc), root)
    return out.trial, read_rig(out.rig), read_trajectory(out.markers_c3d)


@pytest.fixture(scope="module")
def renders(tmp_path_factory, gl_context):
    cache = {}

    def get(finger_mm, wrist_mm, skin=False):
        key = (finger_mm, wrist_mm, skin)
        if key not in cache:
            root = tmp_path_factory.mktemp(f"f{finger_mm}w{wrist_mm}{'s' if skin else ''}")
            cache[key] = _render(root, finger_mm, wrist_mm, skin=skin)
        return cache[key]

    return get


def _errors(result, truth, ms):
    """(T, M) mm from the true positions, NaN where not measured."""
    order = [truth.markers.index(n) for n in ms.markers]
    return np.linalg.norm(result.measured.positions - truth.positions[:, order], axis=-1)


@pytest.mark.parametrize(
    ("finger_mm", "wrist_mm"),
    [(5.0, 10.0), (6.0, 8.0), (4.5, 7.5), (7.5, 12.5)],
    ids=["finger-5-of-6", "wrist-8-of-10", "all-quarter-smaller", "all-quarter-larger"],
)
def test_markers_of_other_sizes_are_labelled_correctly(renders, finger_mm, wrist_mm):
    trial, rig, truth = renders(finger_mm, wrist_mm)
    ms = default_markerset()  # declares 6 mm finger and 10 mm wrist markers
    res = reconstruct(trial, rig, ms, OPT)
    err = _errors(res, truth, ms)
    assert np.nanmax(err) < 1.0  # every measured sample is its own marker's
    s = {m.name: m for m in res.summary.markers}
    for name in ms.markers:
        assert s[name].measured > 0.9, (name, s[name].measured)
    assert res.summary.never_found == ()
    # the learned diameters are the rendered ones
    for name in FINGER:
        assert s[name].diameter_mm == pytest.approx(finger_mm, abs=0.2)
    for name in WRIST:
        assert s[name].diameter_mm == pytest.approx(wrist_mm, abs=0.3)
    assert res.summary.partial_points <= 0.02 * res.summary.n_frames * len(ms)


def test_smaller_wrist_markers_under_skin_are_measured(renders):
    trial, rig, truth = renders(6.0, 8.0, skin=True)
    ms = default_markerset()
    res = reconstruct(trial, rig, ms, OPT)
    s = {m.name: m for m in res.summary.markers}
    assert s["RWRA"].measured > 0.9 and s["RWRB"].measured > 0.9
    err = _errors(res, truth, ms)
    assert np.nanmax(err[:, [ms.index(n) for n in WRIST]]) < 1.0
    assert np.nanmedian(err) < 0.3


def _with_diameters(ms: MarkerSet, finger_mm: float, wrist_mm: float) -> MarkerSet:
    d = np.array([wrist_mm if n in WRIST else finger_mm for n in ms.markers])
    return dataclasses.replace(ms, diameters_mm=d)


def test_a_hand_fit_that_fails_for_diameters_names_them(renders):
    trial, rig, _ = renders(5.0, 10.0)
    ms = _with_diameters(default_markerset(), 12.0, 20.0)  # twice the real size
    with pytest.raises(LabelError) as info:
        reconstruct(trial, rig, ms, OPT)
    msg = str(info.value)
    assert "could not fit its hand markers" in msg
    assert (
        "the points found are 5.0 mm across where the marker set declares 12 mm for "
        "MCP3, MCP2, PIP2, DIP2, TIP2, and 10.0 mm across where it declares 20 mm for "
        "RWRA, RWRB; correct diameter_mm in the marker set" in msg
    )


def _with_unseen_marker(ms: MarkerSet) -> MarkerSet:
    """The default set plus PIP3, a finger marker 40 mm distal of MCP3 that is not there."""
    k = ms.index("MCP3")
    pos = np.vstack([ms.positions_mm, ms.positions_mm[k] + [0.0, 40.0, 0.0]])
    return dataclasses.replace(
        ms,
        markers=(*ms.markers, "PIP3"),
        positions_mm=pos,
        diameters_mm=np.append(ms.diameters_mm, 6.0),
        segments=(*ms.segments, "finger3"),
        chains={**ms.chains, "finger3": ("MCP3", "PIP3")},
        rigid=None if ms.rigid is None else (*ms.rigid, False),
    )


def test_a_marker_never_measured_is_never_found(renders):
    trial, rig, _ = renders(6.0, 8.0)
    ms = _with_unseen_marker(default_markerset())
    with pytest.raises(JcorError, match=r"markers never found in 40 frames: PIP3 \("):
        reconstruct(trial, rig, ms, OPT)
    res = reconstruct(trial, rig, ms, dataclasses.replace(OPT, allow_missing_markers=True))
    summary = res.summary
    assert summary.never_found == ("PIP3",)
    assert "PIP3" in summary.never_found_reasons
    for m in summary.markers:
        assert (m.measured == 0) == (m.name in summary.never_found), m
    assert "never found: PIP3 (" in summary.format()
