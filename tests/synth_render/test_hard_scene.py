"""The shipped hard scene (synth_render/scenes/hard.toml) has each defect it declares, and the
validation counts the samples it hides apart from the rest."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from synth_render.scene import load_scene, scene_from_dict, scene_path
from synth_render.validate import TRIAL_SEED_STRIDE, hidden_outcome


@pytest.fixture(scope="module")
def hard():
    return load_scene(scene_path("hard"))


def _trial(scene, k):
    """Rig, hand body and truth of validation trial k of ``scene`` (as jcor validate draws it)."""
    from synth_render.capture import _streams, placed_in_world
    from synth_render.rig_generator import make_rig
    from synth_render.trial import trial_motion

    sc = dataclasses.replace(scene, seed=scene.seed + TRIAL_SEED_STRIDE * k)
    streams = _streams(np.random.default_rng(sc.seed))
    rig_spec, rigid = placed_in_world(sc)
    rig = make_rig(rig_spec, frame_rate_hz=sc.motion.rate_hz)
    body = sc.hand.body()
    motion = trial_motion(body, sc.motion, rigid, streams["flexion"], streams["rigid"])
    return rig, body, motion.truth_at(sc.motion.times_s()), np.array(rig_spec.look_at_mm)


def test_markers_are_smaller_than_the_marker_set_declares(hard):
    from recon.markerset import builtin_markerset

    ms = builtin_markerset("right_hand_7")
    declared = dict(zip(ms.markers, ms.diameters_mm, strict=True))
    body = hard.hand.body()
    rendered = {n: 2 * body.marker_radius_mm(n) for n in body.marker_names}
    assert set(rendered) == set(declared)
    for name, d in rendered.items():
        assert d == pytest.approx(0.9 * declared[name])  # 5.4 of 6 mm, 9 of 10 mm


def test_long_gaps_hide_a_wrist_and_a_finger_marker_twice(hard):
    names = hard.hand.body().marker_names
    mask = hard.occlusion.mask(names, hard.motion.n_frames)
    assert mask.shape == (480, 7)
    for marker in ("RWRA", "PIP2"):
        col = mask[:, names.index(marker)].astype(int)
        starts = np.flatnonzero(np.diff(np.r_[0, col]) == 1)
        stops = np.flatnonzero(np.diff(np.r_[col, 0]) == -1) + 1
        assert len(starts) == 2 and np.all(stops - starts == 30)
        assert starts[0] < 240 <= starts[1]  # one gap in the slow cycle, one in the fast ones
    assert mask.sum() == 4 * 30


def test_fast_flexion_is_four_cycles_in_two_seconds(hard):
    m = hard.motion
    assert (m.cycles, m.cycle_s, m.fast_cycles, m.fast_cycle_s) == (1, 2.0, 4, 0.5)
    assert m.n_frames == 480
    _, _, truth, _ = _trial(hard, 1)
    speed = np.abs(np.diff(truth.angles_deg, axis=0)).max(axis=1)  # deg per frame
    assert speed[250:].max() > 3.5 * speed[:230].max()


def _merge_gap_px(rig, body, truth, hidden, c):
    """``(T,)`` px between PIP2's and MCP3's projections in camera c, inf where neither is
    seen or one is hidden ([occlusion]); with visibility ``(T, C, M)``."""
    from synth_render.visibility import marker_visibility

    vis = marker_visibility(rig, truth, body, skin=True, hidden=hidden)
    a, b = truth.marker_names.index("PIP2"), truth.marker_names.index("MCP3")
    cam = rig.cameras[c]
    gap = np.linalg.norm(
        cam.project(truth.markers_world[:, a]) - cam.project(truth.markers_world[:, b]), axis=1
    )
    seen = (vis[:, c, a] | vis[:, c, b]) & ~hidden[:, a] & ~hidden[:, b]
    return np.where(seen, gap, np.inf), vis


def test_pip2_and_mcp3_merge_in_cam2_only(hard):
    """In every validation trial PIP2 and MCP3 project less than 5 px apart in cam2 (half a
    marker's 9-10 px disc; the nearer one covers the other's centre) for at least 4 frames
    and within a disc's diameter for at least 15; in the other cameras never within 40 px."""
    for k in range(1, 6):
        rig, body, truth, _ = _trial(hard, k)
        hidden = hard.occlusion.mask(truth.marker_names, truth.n_frames)
        for c, cam in enumerate(rig.cameras):
            gap, _ = _merge_gap_px(rig, body, truth, hidden, c)
            if cam.name == "cam2":
                assert (gap < 5.0).sum() >= 4 and (gap < 9.5).sum() >= 15, (k, np.sort(gap)[:20])
            else:
                a, b = truth.marker_names.index("PIP2"), truth.marker_names.index("MCP3")
                raw = cam.project(truth.markers_world[:, a]) - cam.project(
                    truth.markers_world[:, b]
                )
                assert np.linalg.norm(raw, axis=1).min() > 40.0, (k, cam.name)


@pytest.mark.render
def test_pip2_and_mcp3_render_as_one_blob_in_cam2(hard, gl_context):
    """A real render of trial 1's frames where PIP2 and MCP3 project less than 5 px apart:
    cam2 finds one blob there, between them, and the other cameras find both markers."""
    from recon.detect import detect_blobs
    from synth_render.render import RigRenderer
    from synth_render.sensor import expose
    from synth_render.trial import trial_bodies

    rig, body, truth, _ = _trial(hard, 1)
    hidden = hard.occlusion.mask(truth.marker_names, truth.n_frames)
    gap, vis = _merge_gap_px(rig, body, truth, hidden, 2)
    frames = np.flatnonzero(gap < 5.0)
    assert len(frames) >= 4
    a, b = truth.marker_names.index("PIP2"), truth.marker_names.index("MCP3")
    bodies = trial_bodies(
        body,
        truth,
        skin=True,
        subdivisions=hard.render.sphere_subdivisions,
        marker_level=hard.render.marker_level,
        skin_level=hard.render.skin_level,
    )
    rng = np.random.default_rng(0)
    found_both = 0
    with RigRenderer(rig, bodies, hard.render) as renderer:
        for t in frames[:4]:
            images = renderer.render_frame(int(t))
            for c, cam in enumerate(rig.cameras):
                blobs = detect_blobs(expose(images[c], hard.sensor, rng)).centroids
                pa = cam.project(truth.markers_world[t, a][None])[0]
                pb = cam.project(truth.markers_world[t, b][None])[0]
                da = np.linalg.norm(blobs - pa, axis=1)
                db = np.linalg.norm(blobs - pb, axis=1)
                if c == 2:
                    near = (da < 8.0) | (db < 8.0)
                    assert near.sum() == 1, (t, blobs[near], pa, pb)
                    assert np.linalg.norm(blobs[near][0] - (pa + pb) / 2) < 0.5 * gap[t] + 1.5
                elif vis[t, c, a] and vis[t, c, b]:
                    assert da.min() < 1.5 and db.min() < 1.5  # skin may cut a disc
                    found_both += 1
    assert found_both >= 4


def test_stray_sphere_and_glint_stay_clear_of_the_hand(hard):
    """The stray sphere is 50 mm or more from every marker, inside every image; the glint
    is 25 px or more from every marker's projection in its camera."""
    g = hard.stray.glints[0]
    assert g.camera == 1
    for k in range(1, 6):
        rig, _, truth, centre = _trial(hard, k)
        X = hard.stray.world_positions(centre)
        assert np.linalg.norm(truth.markers_world - X[0], axis=2).min() > 50.0
        for cam in rig.cameras:
            p = cam.project(X)[0]
            w, h = cam.size
            assert 50 < p[0] < w - 50 and 50 < p[1] < h - 50
        P = rig.cameras[g.camera].project(truth.markers_world.reshape(-1, 3))
        assert np.linalg.norm(P - [g.x_px, g.y_px], axis=1).min() > 25.0


def test_hidden_outcome_counts_what_was_put_in_the_hidden_samples():
    T = 10
    values = np.zeros((T, 3), int)
    values[2:6, 1] = 1  # marker B hidden in frames 2-5
    truth = {"markers": ["A", "B", "C"], "hidden": {"n_samples": 4, "values": values.tolist()}}
    err = np.full((T, 2), 0.1)  # reconstructed: C and B (another order, A left out)
    err[2:4, 1] = [3.0, 4.0]  # B filled in frames 2-3 ...
    err[4:6, 1] = np.nan  # ... and left empty in 4-5
    measured = np.ones((T, 2), bool)
    measured[2:6, 1] = [False, True, False, False]  # one hidden sample taken as measured
    out = hidden_outcome(truth, ["C", "B"], err, measured)
    assert (out.samples, out.filled, out.measured) == (4, 2, 1)
    assert out.rms_mm == pytest.approx(np.sqrt((9 + 16) / 2))
    assert out.max_mm == 4.0
    assert out.rest_rms_mm == pytest.approx(0.1)
    assert (
        hidden_outcome({"markers": ["A"], "hidden": {"n_samples": 0}}, ["A"], err, measured) is None
    )


@pytest.mark.render
def test_validation_reports_the_hidden_samples_apart(gl_context, tmp_path):
    """A small chain with RWRA hidden from every camera for 12 frames: the reconstruction
    takes none of them as measured, and the report and validation.json count them."""
    from synth_render.validate import ValidationOptions, run_validation
    from synth_render.validation_report import write_report

    doc = {
        "seed": 3,
        "motion": {"cycles": 1, "cycle_s": 0.3},
        "rig": {"width_px": 480, "height_px": 384, "focal_px": 675.0},
        "captures": {"board_frames": 20, "wand_frames": 40, "static_frames": 1},
        "occlusion": {"hide": [{"marker": "RWRA", "start": 10, "frames": 12}]},
    }
    v = run_validation(scene_from_dict(doc), tmp_path, ValidationOptions(n_trials=1))
    h = v.trials[0].hidden
    assert h.samples == 12 and h.measured == 0
    assert 0 <= h.filled <= 12
    assert v.trials[0].missing_samples >= h.samples - h.filled  # the others left empty
    assert h.rest_rms_mm < 2.5
    write_report(v)
    data = json.loads((tmp_path / "validation.json").read_text())
    assert data["trials"][0]["hidden"]["samples"] == 12
    assert "taken as measured" in (tmp_path / "report.md").read_text()
