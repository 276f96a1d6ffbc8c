"""Marker diameters on analytically drawn disc captures (no renderer): markers of other
sizes than declared reconstruct exactly, and the summary's never-found list agrees with its
coverage table."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from recon.frames import Capture
from recon.markerset import default_markerset
from recon.options import ReconOptions
from recon.pipeline import reconstruct
from recon.summary import summarise
from recon.trajectory import Trajectory
from synth_render.fixtures.hands import hand_motion
from synth_render.fixtures.images import disc_frames
from synth_render.fixtures.rigs import four_camera_rig

OPT = ReconOptions(progress=False, workers=1)


@pytest.fixture(scope="module")
def scene():
    rig = four_camera_rig()
    ms = default_markerset()
    return rig, ms, hand_motion(ms, 12)


@pytest.mark.parametrize("factor", [0.8, 1.25])
def test_markers_of_other_sizes_reconstruct_exactly(scene, factor):
    rig, ms, X = scene
    frames = disc_frames(rig, X, factor * ms.diameters_mm)
    res = reconstruct(Capture.from_arrays(frames), rig, ms, OPT)
    err = np.linalg.norm(res.measured.positions - X, axis=-1)
    assert np.isfinite(err).all() and err.max() < 0.05  # every marker, every frame, its own
    assert res.summary.never_found == () and res.summary.partial_points == 0
    got = [m.diameter_mm for m in res.summary.markers]
    np.testing.assert_allclose(got, factor * ms.diameters_mm, rtol=0.02)


def test_a_marker_without_a_measured_sample_is_never_found_in_the_summary(scene):
    rig, ms, X = scene
    frames = disc_frames(rig, X, ms.diameters_mm)
    res = reconstruct(Capture.from_arrays(frames), rig, ms, OPT)
    tip = ms.index("TIP2")
    positions = res.labelling.positions.copy()
    positions[:, tip] = np.nan  # every sample left out after the labelling
    lab = dataclasses.replace(res.labelling, positions=positions)
    assert lab.never_found == ()
    measured = Trajectory(
        markers=ms.markers, positions=positions, rate_hz=100.0, residuals=lab.residual_mm
    )
    none = np.zeros(positions.shape[:2], bool)
    s = summarise(
        Capture.from_arrays(frames),
        ms,
        measured,
        measured,
        lab,
        res.frame_points,
        {},
        (),
        none,
        none,
    )
    assert s.never_found == ("TIP2",)
    assert s.never_found_reasons == {"TIP2": "no measured sample"}
    assert [m.name for m in s.markers if m.measured == 0] == ["TIP2"]
    assert "never found: TIP2 (no measured sample)" in s.format()
    assert s.to_dict()["never_found_reasons"] == {"TIP2": "no measured sample"}
