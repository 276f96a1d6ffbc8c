"""The scene keys of a harder capture: [occlusion] (markers hidden from every camera),
[stray] (static reflective spheres and one camera's glints) and [motion] fast_cycles; their
values refused naming the key, and their effect on a real render."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from jcor.errors import InputFileError
from synth_render.defects import Glint, glint_image
from synth_render.motion import FlexionMotion
from synth_render.scene import load_scene, scene_from_dict, scene_path, scene_to_dict

BAD = [
    (
        {"occlusion": {"hide": [{"marker": "XX", "start": 1, "frames": 3}]}},
        r"\[occlusion\] hide\[0\]: the hand has no marker 'XX'",
    ),
    (
        {"occlusion": {"hide": [{"marker": "RWRA", "start": 700, "frames": 30}]}},
        r"\[occlusion\] hide\[0\]: frames 700-729 run past the trial's 720 frames",
    ),
    (
        {"occlusion": {"hide": [{"marker": "RWRA", "frames": 30}]}},
        r"\[occlusion\] hide\[0\]: missing key 'start'",
    ),
    (
        {"occlusion": {"hide": [{"marker": "RWRA", "start": 1, "frames": 0}]}},
        r"\[occlusion\] hide\[0\]: frames: must be a whole number ≥ 1",
    ),
    (
        {"occlusion": {"hide": [{"marker": "RWRA", "start": -1, "frames": 3}]}},
        r"\[occlusion\] hide\[0\]: start: must be a whole number ≥ 0",
    ),
    (
        {"occlusion": {"hide": [{"marker": "RWRA", "start": 1.5, "frames": 3}]}},
        r"\[occlusion\] hide\[0\]: start: must be a whole number",
    ),
    (
        {"occlusion": {"hide": [{"mark": "RWRA"}]}},
        r"\[occlusion\] hide\[0\]: unknown key 'mark'; known keys: marker, start, frames",
    ),
    (
        {"occlusion": {"hide": [{"marker": 3, "start": 1, "frames": 3}]}},
        r"\[occlusion\] hide\[0\]: marker: expected a string",
    ),
    ({"occlusion": {"hide": [1, 2]}}, r"\[occlusion\] hide: expected a list of tables"),
    ({"occlusion": {"hide": "RWRA"}}, r"\[occlusion\] hide: expected a list of tables"),
    ({"occlusion": {"show": []}}, r"\[occlusion\] unknown key 'show'; known keys: hide"),
    (
        {
            "occlusion": {
                "hide": [
                    {"marker": "RWRA", "start": 1, "frames": 10},
                    {"marker": "RWRA", "start": 5, "frames": 10},
                ]
            }
        },
        r"\[occlusion\] hide\[1\]: RWRA frames 5-14 overlap hide\[0\] \(frames 1-10\)",
    ),
    ({"stray": {"positions_mm": [[0, 1]]}}, r"\[stray\] positions_mm: expected a list of \[x, y"),
    ({"stray": {"positions_mm": [0, 1, 2]}}, r"\[stray\] positions_mm: expected a list of \[x, y"),
    (
        {"stray": {"positions_mm": [[0, 1, float("nan")]]}},
        r"\[stray\] positions_mm: expected a list of \[x, y, z\] lists of finite numbers",
    ),
    ({"stray": {"diameter_mm": -1}}, r"\[stray\] diameter_mm: must be in \(0, 100\] mm"),
    ({"stray": {"diameter_mm": "big"}}, r"\[stray\] diameter_mm: expected a finite number"),
    (
        {"stray": {"glints": [{"camera": 4, "x_px": 1.0, "y_px": 1.0}]}},
        r"\[stray\] glints\[0\]: camera 4, but the rig has 4 cameras \(0-3\)",
    ),
    (
        {"stray": {"glints": [{"camera": 0, "x_px": 5000.0, "y_px": 1.0}]}},
        r"\[stray\] glints\[0\]: centre \(5000, 1\) px is outside the 1280×1024 image",
    ),
    (
        {"stray": {"glints": [{"camera": 0, "x_px": 1.0, "y_px": 1.0, "radius_px": 0}]}},
        r"\[stray\] glints\[0\]: radius_px: must be in \[0.5, 100\]",
    ),
    (
        {"stray": {"glints": [{"camera": 0, "x_px": 1.0, "y_px": 1.0, "level": 2}]}},
        r"\[stray\] glints\[0\]: level: must be in \(0, 1\]",
    ),
    (
        {"stray": {"glints": [{"camera": 0, "y_px": 1.0}]}},
        r"\[stray\] glints\[0\]: missing key 'x_px'",
    ),
    ({"motion": {"fast_cycles": -1}}, r"\[motion\] fast_cycles: must be a whole number ≥ 0"),
    ({"motion": {"fast_cycles": 1.5}}, r"\[motion\] fast_cycles: must be a whole number"),
    ({"motion": {"fast_cycle_s": 0}}, r"\[motion\] fast_cycle_s: must be > 0"),
]


@pytest.mark.parametrize(("doc", "match"), BAD)
def test_bad_defect_values_are_refused_naming_the_file_and_key(doc, match):
    with pytest.raises(InputFileError, match=r"^s\.toml: " + match):
        scene_from_dict(doc, source="s.toml")


def test_defect_keys_round_trip_through_the_scene_dict():
    doc = {
        "occlusion": {"hide": [{"marker": "RWRA", "start": 10, "frames": 30}]},
        "stray": {
            "positions_mm": [[0, 50, 20]],
            "diameter_mm": 7.0,
            "glints": [{"camera": 1, "x_px": 100.0, "y_px": 50.0}],
        },
        "motion": {"fast_cycles": 2},
    }
    scene = scene_from_dict(doc)
    out = scene_to_dict(scene)
    assert out["occlusion"] == {"hide": [{"marker": "RWRA", "start": 10, "frames": 30}]}
    assert out["stray"]["positions_mm"] == [[0.0, 50.0, 20.0]]
    assert out["stray"]["glints"][0] == {
        "camera": 1,
        "x_px": 100.0,
        "y_px": 50.0,
        "radius_px": 3.0,
        "level": 1.0,
    }
    assert scene_from_dict(out) == scene
    assert scene.motion.n_frames == 720 + 120  # two 0.5 s cycles after three of 2 s
    mask = scene.occlusion.mask(scene.hand.body().marker_names, scene.motion.n_frames)
    assert mask.shape == (840, 7)
    assert mask.sum() == 30 and mask[10:40, 5].all()


def test_fast_cycles_follow_the_slow_ones_at_their_own_pace():
    """Four cycles in two seconds after one of two: the first 2 s are the slow motion's, the
    fast cycles repeat every 0.5 s and peak at their middles, and the angles do not jump."""
    slow = FlexionMotion(cycles=1, cycle_s=2.0, amplitude_jitter=0.0, lag=(0.0, 0.0, 0.0))
    fast = dataclasses.replace(slow, fast_cycles=4, fast_cycle_s=0.5)
    assert fast.n_frames == 480
    rng = np.random.default_rng
    a_fast = fast.path(rng(3)).angles_deg(fast.times_s())
    a_slow = slow.path(rng(3)).angles_deg(slow.times_s())
    np.testing.assert_array_equal(a_fast[:240], a_slow)
    t = np.arange(240, 480) / 120.0
    path = fast.path(rng(3))
    np.testing.assert_allclose(path.angles_deg(t), path.angles_deg(t + 0.5), atol=1e-9)
    peaks = 2.0 + 0.5 * (np.arange(4) + 0.5)
    np.testing.assert_allclose(path.angles_deg(peaks), [[70.0, 100.0, 85.0]] * 4, atol=1e-9)
    np.testing.assert_allclose(path.angles_deg(2.0 + 0.5 * np.arange(5)), 0.0, atol=1e-9)
    # 120 frames per second: the fast part moves 4x further per frame at most
    step_slow = np.abs(np.diff(a_fast[:241], axis=0)).max()
    step_fast = np.abs(np.diff(a_fast[240:], axis=0)).max()
    assert 3.9 < step_fast / step_slow < 4.01
    # with jitter, each fast cycle has its own amplitude (cycles + fast_cycles + 1 draws)
    jittered = dataclasses.replace(fast, amplitude_jitter=0.05).path(rng(3))
    assert jittered.jitter.shape == (6, 3)


def test_glint_disc_has_its_area_and_centre():
    g = Glint(camera=0, x_px=20.3, y_px=11.6, radius_px=3.0)
    img = glint_image((32, 48), g)
    assert abs(img.sum() - np.pi * 9.0) < 0.05
    ys, xs = np.mgrid[:32, :48]
    assert abs((img * xs).sum() / img.sum() - 20.3) < 0.01
    assert abs((img * ys).sum() / img.sum() - 11.6) < 0.01
    assert img.max() == 1.0


HIDE = (3, 5)  # RWRA hidden in frames 3-7
STRAY_MM = (0.0, 90.0, -10.0)
GLINT = (1, 40.0, 30.0)  # camera, x, y


@pytest.fixture(scope="module")
def defect_capture(tmp_path_factory, gl_context):
    from synth_render.capture import render_capture

    base = load_scene(scene_path("small"))
    doc = scene_to_dict(base)
    doc["captures"] = {"trial": True, "board_frames": 0, "wand_frames": 0, "static_frames": 0}
    doc["motion"]["cycle_s"] = 0.1  # 12 frames
    doc["occlusion"] = {"hide": [{"marker": "RWRA", "start": HIDE[0], "frames": HIDE[1]}]}
    doc["stray"] = {
        "positions_mm": [list(STRAY_MM)],
        "diameter_mm": 8.0,
        "glints": [{"camera": GLINT[0], "x_px": GLINT[1], "y_px": GLINT[2], "radius_px": 2.5}],
    }
    scene = scene_from_dict(doc)
    out = tmp_path_factory.mktemp("defects")
    return render_capture(scene, out)


def _blobs(cap, cam, t):
    import cv2

    from recon.detect import detect_blobs

    img = cv2.imread(str(cap.root / "trial" / cam.name / f"{t:06d}.png"), 0)
    return detect_blobs(img).centroids


def _nearest(blobs, p) -> float:
    return float(np.min(np.linalg.norm(blobs - p, axis=1))) if len(blobs) else np.inf


def test_hidden_marker_is_absent_from_every_camera_in_its_frames(defect_capture):
    from calib.rigfile import read_rig

    cap = defect_capture
    rig = read_rig(cap.rig)
    truth = json.loads(cap.truth.read_text())["trial"]
    names = truth["markers"]
    m = names.index("RWRA")
    from recon.formats import read_trajectory

    tracks = read_trajectory(cap.markers_c3d).positions  # truth keeps every sample
    assert np.isfinite(tracks).all()
    hidden = np.array(truth["hidden"]["values"], bool)
    visible = np.array(truth["visible"]["values"], bool)
    assert hidden.shape == (12, 7) and hidden.sum() == HIDE[1]
    assert hidden[HIDE[0] : HIDE[0] + HIDE[1], m].all()
    assert truth["hidden"]["spans"] == [{"marker": "RWRA", "start": 3, "frames": 5}]
    assert not visible[hidden[:, m], :, m].any()  # hidden: unseen in every camera
    found_before = found_hidden = 0
    for c, cam in enumerate(rig.cameras):
        for t in range(12):
            d = _nearest(_blobs(cap, cam, t), cam.project(tracks[t, m][None])[0])
            if hidden[t, m]:
                found_hidden += d < 3.0
            elif visible[t, c, m]:
                found_before += d < 0.3
                assert d < 0.3, (cam.name, t, d)
    assert found_hidden == 0  # no blob within 3 px of RWRA in 5 frames × 4 cameras
    assert found_before == visible[~hidden[:, m], :, m].sum() > 20


def test_stray_sphere_is_a_blob_where_it_projects_and_the_glint_in_its_camera_only(
    defect_capture,
):
    from calib.rigfile import read_rig

    cap = defect_capture
    rig = read_rig(cap.rig)
    doc = json.loads(cap.truth.read_text())
    stray = doc["trial"]["stray"]
    centre = np.array(doc["volume_centre_world_mm"])
    X = np.array(stray["positions_world_mm"])
    np.testing.assert_allclose(X, [centre + STRAY_MM], atol=1e-9)
    assert stray["diameter_mm"] == 8.0
    assert stray["glints"][0]["camera"] == GLINT[0]
    stray_err, glint_err, elsewhere = [], [], []
    for c, cam in enumerate(rig.cameras):
        p = cam.project(X)[0]
        for t in (0, 5, 11):
            blobs = _blobs(cap, cam, t)
            stray_err.append(_nearest(blobs, p))
            d = _nearest(blobs, np.array(GLINT[1:]))
            (glint_err if c == GLINT[0] else elsewhere).append(d)
    assert max(stray_err) < 0.1  # 12 views of a still 8 mm sphere at 320×256
    assert max(glint_err) < 0.05  # the anti-aliased disc's centroid
    assert min(elsewhere) > 20.0  # no glint in the other cameras
