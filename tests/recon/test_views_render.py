"""Real renders of the cases where a view is not what it seems: a two-view ghost, two
markers in one blob, skin over a marker. Windows of the validation scenes' trials are
rendered (pyrender) and reconstructed with the true rig; every measured sample is held to
the truth.

Before the per-view handling of the matcher and the detector, the first window gave a TIP2
ghost 12.6 mm off for 8 frames and MCP3/RWRB points 0.45 mm off where their blobs merged
with another marker's in one camera; in the second PIP2 was never triangulated while it
and MCP3 shared a blob in cam2, though three other cameras saw it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from synth_render.scene import load_scene, scene_path

pytestmark = [pytest.mark.render, pytest.mark.slow]


def _window(tmp_path, scene_name, trial, frames):
    """Render ``frames`` of validation trial ``trial`` of a shipped scene; reconstruct them
    with the true rig. Returns (result, truth positions (F, M, 3), truth markers)."""
    from recon.formats import read_trajectory
    from recon.options import ReconOptions
    from recon.pipeline import reconstruct
    from synth_render.capture import render_capture
    from synth_render.validate import _trial_scene

    scene = _trial_scene(load_scene(scene_path(scene_name)), trial)
    cap = render_capture(scene, tmp_path / "cap", trial_frames=frames)
    truth = read_trajectory(cap.markers_c3d)
    rec = reconstruct(cap.trial, cap.rig, None, ReconOptions(progress=False))
    names = list(truth.markers)
    hidden = json.loads(cap.truth.read_text())["trial"].get("hidden")
    return rec, truth.positions[frames.start : frames.stop], names, hidden


def _errors(rec, true, names):
    est = rec.measured.select(names).positions
    return np.linalg.norm(est - true, axis=2)  # (F, M), NaN in gaps


def test_no_ghost_and_no_merged_view_on_the_clean_scene(tmp_path, gl_context):
    frames = range(480, 640)
    rec, true, names, _ = _window(tmp_path, "default", 1, frames)
    err = _errors(rec, true, names)
    assert np.nanmax(err) < 0.06, np.nanmax(err, axis=0)
    measured = np.isfinite(err).mean(axis=0)
    assert measured.min() > 0.95, dict(zip(names, measured, strict=True))


def test_a_marker_in_one_blob_with_another_is_triangulated_from_the_other_views(
    tmp_path, gl_context
):
    """Hard scene, trial 1, frames 0-109: PIP2 and MCP3 project less than 5 px apart in
    cam2 in frames 77-82 (skin on, markers smaller than declared, RWRA hidden from every
    camera in frames 60-89); both are measured there, from the other cameras."""
    from calib.rigfile import read_rig

    frames = range(0, 110)
    rec, true, names, _ = _window(tmp_path, "hard", 1, frames)
    err = _errors(rec, true, names)
    pip2, mcp3 = names.index("PIP2"), names.index("MCP3")
    cam = read_rig(tmp_path / "cap" / "rig.toml").camera("cam2")
    gap = np.linalg.norm(cam.project(true[:, pip2]) - cam.project(true[:, mcp3]), axis=1)
    merged = np.flatnonzero(gap < 5.0)
    assert len(merged) >= 4
    assert np.isfinite(err[merged, pip2]).all() and np.isfinite(err[merged, mcp3]).all()
    assert np.nanmax(err[merged][:, [pip2, mcp3]]) < 0.25
    assert np.nanmax(err) < 0.5, np.nanmax(err, axis=0)
