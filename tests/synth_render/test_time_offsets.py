"""Cameras that are not synchronised: the scene key, the motions as functions of time, the
true rig's offsets, and renders in which each camera sees the scene at its own instants."""

from __future__ import annotations

import dataclasses
import json

import cv2
import numpy as np
import pytest

from jcor.errors import InputFileError
from synth_render.capture import _streams, camera_frames, placed_in_world
from synth_render.rig_generator import RigSpec, make_rig
from synth_render.scene import load_scene, scene_from_dict, scene_path
from synth_render.shutter import exposure_frames, in_step
from synth_render.targets import interpolated_poses
from synth_render.trial import trial_motion

OFFSETS = (0.0, 0.4, -1.3, 2.7)

# 6 trial frames at 24 Hz (one quick 0.25 s flexion), 3 board and 4 wand frames, 640x512.
TINY = {
    "seed": 3,
    "motion": {"cycles": 1, "cycle_s": 0.25, "rate_hz": 24.0},
    "rig": {
        "width_px": 640,
        "height_px": 512,
        "focal_px": 900.0,
        "time_offset_frames": list(OFFSETS),
    },
    "captures": {"board_frames": 3, "wand_frames": 4, "static_frames": 0},
}


def _motions(scene):
    """The trial's motion, the board's key poses and the wand's path, drawn from the
    capture's streams in its order (synth_render.capture.render_capture)."""
    rig_spec, rigid = placed_in_world(scene)
    streams = _streams(np.random.default_rng(scene.seed))
    motion = trial_motion(
        scene.hand.body(), scene.motion, rigid, streams["flexion"], streams["rigid"]
    )
    centre = np.array(rig_spec.look_at_mm)
    n_board = scene.captures.board_frames
    static = np.diag([1.0, -1.0, -1.0, 1.0])
    board = scene.board.random_poses(max(n_board - 1, 0), centre, streams["board"])
    board = np.concatenate([static[None], board])[:n_board]
    wand = scene.wand.path(max(scene.captures.wand_frames, 2), centre, streams["wand"])
    return motion, board, wand


# --- the scene key -----------------------------------------------------------------------


def test_the_key_gives_each_camera_its_offset(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[rig]\ntime_offset_frames = [0.0, 0.4, -1.3, 2.7]\n")
    scene = load_scene(p)
    assert scene.rig.time_offset_frames == OFFSETS and not scene.rig.synchronised
    np.testing.assert_array_equal(scene.rig.offsets_frames(), OFFSETS)
    for text in ("", "[rig]\ntime_offset_frames = []\n"):
        p.write_text(text)
        rig = load_scene(p).rig
        assert rig.synchronised and rig.time_offset_frames == ()
        np.testing.assert_array_equal(rig.offsets_frames(), np.zeros(4))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            "[rig]\ntime_offset_frames = [0.0, 0.4]\n",
            r"s\.toml: \[rig\] time_offset_frames: expected one offset per camera \(4\)",
        ),
        (
            "[rig]\nn_cameras = 2\ntime_offset_frames = [0.0, 0.4, 1.0]\n",
            r"\[rig\] time_offset_frames: expected one offset per camera \(2\).* got 3",
        ),
        (
            "[rig]\ntime_offset_frames = [0.0, inf, 0.0, 0.0]\n",
            r"\[rig\] time_offset_frames: expected a list of numbers, each finite",
        ),
        (
            "[rig]\ntime_offset_frames = [0.0, nan, 0.0, 0.0]\n",
            r"\[rig\] time_offset_frames: expected a list of numbers, each finite",
        ),
        (
            "[rig]\ntime_offset_frames = [0.5, 0.4, 0.0, 0.0]\n",
            r"\[rig\] time_offset_frames: the first camera's offset must be 0, .* got 0\.5",
        ),
        (
            "[rig]\ntime_offset_frames = 0.4\n",
            r"\[rig\] time_offset_frames: expected a list of numbers",
        ),
        (
            "[rig]\ntime_offset_frames = [0.0, 1000.5, 0.0, 0.0]\n",
            r"\[rig\] time_offset_frames: each offset must be a finite number of frames within "
            r"±1000",
        ),
        (
            "[motion]\nrate_hz = 0.1\n[rig]\ntime_offset_frames = [0.0, 0.0, 500.0, 0.0]\n",
            r"s\.toml: \[rig\] time_offset_frames: 500 frames at \[motion\] rate_hz = 0\.1 is "
            r"5000 s, beyond the ±3600 s",
        ),
        (
            "[sensor]\nexposure_s = 0.01\n",
            r"\[sensor\] exposure_s: 0\.01 s is longer than a frame at \[motion\] rate_hz = 120",
        ),
        ("[sensor]\nexposure_s = -0.001\n", r"\[sensor\] exposure_s: must be finite and ≥ 0"),
        (
            "[sensor]\nexposure_samples = 0\n",
            r"\[sensor\] exposure_samples: must be a whole number in 1\.\.64",
        ),
        (
            "[sensor]\nexposure_samples = 2.5\n",
            r"\[sensor\] exposure_samples: must be a whole number in 1\.\.64",
        ),
    ],
)
def test_bad_offsets_and_exposures_are_refused_naming_the_key(tmp_path, text, match):
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(InputFileError, match=match):
        load_scene(p)


def test_the_unsynced_scene_and_the_same_scene_in_sync():
    scene = load_scene(scene_path("unsynced"))
    assert scene.rig.time_offset_frames == OFFSETS and scene.motion.rate_hz == 120.0
    assert scene.motion.cycle_s == 0.5 and scene.captures.wand_frames == 240
    assert (scene.rig.width_px, scene.rig.height_px) == (640, 512)
    synced = scene.in_sync()
    assert synced.rig.synchronised and synced.seed == scene.seed
    assert synced == dataclasses.replace(
        scene, rig=dataclasses.replace(scene.rig, time_offset_frames=())
    )
    # the override in the scene's own terms gives the same scene
    doc = {"rig": {"width_px": 640, "height_px": 512, "focal_px": 900.0}, "seed": 2}
    doc |= {"motion": {"cycles": 2, "cycle_s": 0.5}}
    doc |= {"captures": {"board_frames": 24, "wand_frames": 240, "static_frames": 1}}
    assert scene_from_dict(doc) == synced
    assert dataclasses.replace(synced, rig=scene.rig) == scene


# --- when each camera exposes ------------------------------------------------------------


def test_exposure_frames_are_the_offsets_and_the_exposure_window():
    f = exposure_frames(3, [0.0, 0.4, -1.3])
    assert f.shape == (3, 3, 1)
    np.testing.assert_allclose(
        f[:, :, 0], [[0, 1, 2], [0.4, 1.4, 2.4], [-1.3, -0.3, 0.7]], rtol=0, atol=1e-15
    )
    f = exposure_frames(3, [0.0, 0.4, -1.3], exposure_frames=0.5, samples=5)
    assert f.shape == (3, 3, 5)
    np.testing.assert_allclose(f[1, 2], 2.4 + 0.5 * np.array([-0.4, -0.2, 0.0, 0.2, 0.4]))
    middle = exposure_frames(3, [0.0, 0.4, -1.3])[..., 0]
    np.testing.assert_allclose(f.mean(axis=2), middle, rtol=0, atol=1e-15)
    # samples only count with an exposure
    assert exposure_frames(3, [0.0, 0.4], samples=5).shape == (2, 3, 1)
    assert in_step(exposure_frames(4, np.zeros(3)))
    assert not in_step(exposure_frames(4, [0.0, 0.0, 1e-9]))
    assert not in_step(exposure_frames(4, np.zeros(3), exposure_frames=0.1, samples=2))
    with pytest.raises(ValueError, match="offsets_frames: must be finite"):
        exposure_frames(3, [0.0, np.nan])


def _max_step(f, t0, t1, h):
    """The largest change of ``f`` (array per instant) between instants ``h`` apart."""
    t = np.arange(t0, t1, h)
    v = f(t).reshape(len(t), -1)
    return np.abs(np.diff(v, axis=0)).max()


def _continuous(f, t0, t1, h):
    """A jump keeps its size as the step shrinks; a continuous, piecewise smooth function's
    largest change shrinks with the step (tenfold here)."""
    big, small = _max_step(f, t0, t1, h), _max_step(f, t0, t1, h / 10)
    return big / small


def test_motions_are_continuous_functions_of_time_and_keep_their_frames():
    """Before the first frame, between frames and after the last, every moving target is a
    continuous function of time; at the frames it is exactly what the frame-sampled truth
    was (the same numbers, bit for bit)."""
    scene = scene_from_dict(TINY)
    motion, board, wand = _motions(scene)
    rate, T = scene.motion.rate_hz, scene.motion.n_frames
    _, rigid = placed_in_world(scene)
    streams = _streams(np.random.default_rng(scene.seed))
    np.testing.assert_array_equal(
        motion.flexion.angles_deg(scene.motion.times_s()),
        scene.motion.angles_deg(streams["flexion"]),
    )
    R, t = rigid.world_from_wrist(scene.motion.times_s(), streams["rigid"])
    np.testing.assert_array_equal(motion.rigid.world_from_wrist(scene.motion.times_s())[0], R)
    np.testing.assert_array_equal(motion.rigid.world_from_wrist(scene.motion.times_s())[1], t)
    np.testing.assert_array_equal(
        wand.poses_at(np.arange(4)), scene.wand.poses(4, *_wand_args(scene))
    )
    np.testing.assert_array_equal(interpolated_poses(board, np.arange(3.0)), board)
    # from 3 frames before the trial to 4 after it, in steps of a thousandth of a frame
    t0, t1, h = -3 / rate, (T + 4) / rate, 1e-3 / rate
    assert _continuous(lambda s: motion.truth_at(s).markers_world, t0, t1, h) > 8
    assert _continuous(motion.flexion.angles_deg, t0, t1, h) > 8
    f0, f1 = -3.0, 7.0
    assert _continuous(lambda f: wand.poses_at(f)[:, :3, 3], f0, f1, 1e-3) > 8
    assert _continuous(lambda f: interpolated_poses(board, f)[:, :3], f0, f1, 1e-3) > 8
    # a flexion cycle of 0.25 s: the fingertip reaches 2.4 m/s, and no faster anywhere
    tip = motion.truth_at(np.arange(t0, t1, h)).markers_world[:, 0]
    speed_m_s = np.linalg.norm(np.diff(tip, axis=0), axis=1).max() / h / 1000
    assert 2.0 < speed_m_s < 3.0


def _wand_args(scene):
    """The wand's volume centre and its own random stream, as the capture draws them."""
    rig_spec, _ = placed_in_world(scene)
    return np.array(rig_spec.look_at_mm), _streams(np.random.default_rng(scene.seed))["wand"]


def test_board_poses_between_frames():
    """Halfway between two poses the board's centre is halfway along the straight line and
    its rotation halfway along the shortest turn; before and after the capture it rests."""
    rng = np.random.default_rng(4)
    spec = scene_from_dict({}).board
    poses = spec.random_poses(3, np.array([140.0, -100.0, 180.0]), rng)
    mid = interpolated_poses(poses, [0.5, 1.25, -2.0, 7.0], spec.centre_mm)
    centre = poses[:, :3, :3] @ spec.centre_mm + poses[:, :3, 3]
    got = mid[:, :3, :3] @ spec.centre_mm + mid[:, :3, 3]
    np.testing.assert_allclose(got[0], (centre[0] + centre[1]) / 2, atol=1e-9)
    np.testing.assert_allclose(got[1], 0.75 * centre[1] + 0.25 * centre[2], atol=1e-9)
    np.testing.assert_array_equal(mid[2], poses[0])
    np.testing.assert_array_equal(mid[3], poses[2])

    def angle(a, b):
        return np.degrees(np.linalg.norm(cv2.Rodrigues(a.T @ b)[0]))

    whole = angle(poses[0, :3, :3], poses[1, :3, :3])
    assert whole > 5
    assert angle(poses[0, :3, :3], mid[0, :3, :3]) == pytest.approx(whole / 2, abs=1e-9)
    assert angle(mid[0, :3, :3], poses[1, :3, :3]) == pytest.approx(whole / 2, abs=1e-9)
    np.testing.assert_allclose(
        mid[:, :3, :3] @ np.transpose(mid[:, :3, :3], (0, 2, 1)), [np.eye(3)] * 4, atol=1e-12
    )


# --- the true rig ------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".toml", ".yaml", ".json"])
def test_the_true_rig_round_trips_the_offsets_in_seconds(tmp_path, suffix):
    from calib.rigfile import read_rig, write_rig

    rig = make_rig(RigSpec(time_offset_frames=OFFSETS), frame_rate_hz=120.0)
    back = read_rig(write_rig(tmp_path / f"rig{suffix}", rig))
    assert back.metadata.frame_rate_hz == 120.0 and not back.synchronised
    assert back.metadata.time_offset_s == {
        "cam0": 0.0,
        "cam1": 0.4 / 120,
        "cam2": -1.3 / 120,
        "cam3": 2.7 / 120,
    }
    assert back.time_offset_s("cam3") * 120.0 == pytest.approx(2.7, abs=1e-12)
    plain = make_rig(RigSpec(), frame_rate_hz=120.0)
    assert plain.synchronised and plain.metadata.frame_rate_hz is None
    assert plain.metadata.time_offset_s == {}


# --- renders -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def renders(tmp_path_factory, gl_context):
    from synth_render.capture import render_capture

    root = tmp_path_factory.mktemp("offsets")
    scene = scene_from_dict(TINY)
    return (
        scene,
        render_capture(scene, root / "unsynced"),
        render_capture(scene.in_sync(), root / "synced"),
    )


def _image(folder, cam, n):
    return cv2.imread(str(folder / cam / f"{n:06d}.png"), cv2.IMREAD_UNCHANGED)


def _blob_errors(rig, folder, n_frames, points_at, offsets, rate):
    """Per camera, for every isolated marker: the distance of its detected blob from the
    projection at the camera's instant, from the projection at the first camera's instant,
    and between those two projections (px)."""
    from recon.detect import detect_blobs

    out = {}
    for c, cam in enumerate(rig.cameras):
        rows = []
        for n in range(n_frames):
            blobs = detect_blobs(_image(folder, cam.name, n))
            p = cam.project(points_at(np.array([n + offsets[c]])))
            p0 = cam.project(points_at(np.array([float(n)])))
            gaps = np.linalg.norm(p[:, None] - p[None], axis=2) + np.diag([np.inf] * len(p))
            for m in np.flatnonzero(gaps.min(axis=1) > 10.0):
                d = np.linalg.norm(blobs.centroids - p[m], axis=1)
                if len(d) and d.min() < 1.0:
                    b = blobs.centroids[d.argmin()]
                    rows.append((d.min(), np.linalg.norm(b - p0[m]), np.linalg.norm(p[m] - p0[m])))
        out[cam.name] = np.array(rows).reshape(-1, 3)
    return out


def test_each_camera_sees_the_hand_at_its_own_instants(renders):
    """Camera c's trial frame n shows the hand at (n + offset_c) / rate: the blobs lie on the
    projections of the truth at that instant (to the renderer's 0.1 px), and away from the
    truth at n / rate by the motion between the two instants."""
    from calib.rigfile import read_rig

    scene, out, _ = renders
    motion, _, _ = _motions(scene)
    rig, rate = read_rig(out.rig), scene.motion.rate_hz
    errors = _blob_errors(
        rig,
        out.trial,
        6,
        lambda f: motion.truth_at(f / rate).markers_world[0],
        OFFSETS,
        rate,
    )
    for c, name in enumerate(rig.names):
        e = errors[name]
        assert len(e) >= 25, name  # of 42 marker views, 10 px from any other
        assert e[:, 0].max() < 0.1, name
        moved = e[:, 2] > 1.0
        if OFFSETS[c] == 0:
            assert not moved.any()
            # the same instant: equal but for rounding (one distance comes from a vectorised
            # norm over every blob, the other from one vector's)
            np.testing.assert_allclose(e[:, 0], e[:, 1], rtol=0, atol=1e-12)
            continue
        assert moved.sum() >= 10, name
        # the blob is as far from the first camera's projection as the motion predicts
        np.testing.assert_allclose(e[moved, 1], e[moved, 2], atol=0.1)
    # 2.7 frames of a quick flexion (and 0.4 frame): tens of pixels (and a few) at the tip
    assert errors["cam3"][:, 2].max() > 40 and errors["cam1"][:, 2].max() > 5


def test_each_camera_sees_the_wand_and_the_board_at_its_own_instants(renders):
    from calib.board import Board
    from calib.rigfile import read_rig

    scene, out, _ = renders
    _, board_poses, wand = _motions(scene)
    rig, rate = read_rig(out.rig), scene.motion.rate_hz
    truth = json.loads(out.truth.read_text())
    # the recomputed paths are the ones whose whole frames the truth holds
    np.testing.assert_allclose(
        truth["wand"]["world_from_wand"], wand.poses_at(np.arange(4)), atol=1e-8
    )
    np.testing.assert_allclose(truth["board"]["world_from_board"], board_poses, atol=1e-8)
    errors = _blob_errors(
        rig, out.wand, 4, lambda f: scene.wand.marker_tracks(wand.poses_at(f))[0], OFFSETS, rate
    )
    for c, name in enumerate(rig.names):
        e = errors[name]
        assert len(e) >= 9, name  # of 12 marker views
        assert e[:, 0].max() < 0.1, name
        if OFFSETS[c]:
            np.testing.assert_allclose(e[:, 1], e[:, 2], atol=0.1)
            assert e[:, 2].min() > 5.0, name  # a 4-frame wave: the wand moves fast
    board = Board.parse(truth["board"]["spec"])
    spec = scene.board
    for c, cam in enumerate(rig.cameras):
        det = board.detect(cv2.imread(str(out.board / cam.name / "000001.png"), 0))
        ok = np.isfinite(det[:, 0])
        assert ok.sum() >= 12, cam.name
        P = interpolated_poses(board_poses, [1.0 + OFFSETS[c]], spec.centre_mm)[0]
        P0 = board_poses[1]
        at = cam.project(board.object_points[ok] @ P[:3, :3].T + P[:3, 3])
        at0 = cam.project(board.object_points[ok] @ P0[:3, :3].T + P0[:3, 3])
        assert np.median(np.linalg.norm(det[ok] - at, axis=1)) < 0.3, cam.name
        if OFFSETS[c]:
            assert np.median(np.linalg.norm(det[ok] - at0, axis=1)) > 5.0, cam.name


def test_the_first_camera_and_the_synced_render_are_unchanged(renders):
    """Camera 0 (offset 0) renders the same bytes with and without the others' offsets; the
    other cameras differ in every moving capture."""
    _, out, synced = renders
    for folder in ("trial", "board", "wand"):
        for f in sorted((out.root / folder / "cam0").glob("*.png")):
            assert f.read_bytes() == (synced.root / folder / "cam0" / f.name).read_bytes()
        for cam in ("cam1", "cam2", "cam3"):
            a = (out.root / folder / cam / "000001.png").read_bytes()
            assert a != (synced.root / folder / cam / "000001.png").read_bytes(), (folder, cam)


def test_the_truth_records_the_offsets_and_stays_at_the_first_cameras_instants(renders):
    from calib.rigfile import read_rig
    from recon.formats import read_trajectory

    scene, out, synced = renders
    motion, _, _ = _motions(scene)
    rate = scene.motion.rate_hz
    rig = read_rig(out.rig)
    assert rig.metadata.frame_rate_hz == rate
    for name, off in zip(rig.names, OFFSETS, strict=True):
        assert rig.time_offset_s(name) == off / rate
    truth = json.loads(out.truth.read_text())
    timing = truth["timing"]
    assert timing["frame_rate_hz"] == rate and timing["synchronised"] is False
    assert list(timing["time_offset_frames"].values()) == list(OFFSETS)
    assert timing["time_offset_s"]["cam2"] == -1.3 / rate
    assert truth["scene"]["rig"]["time_offset_frames"] == list(OFFSETS)
    at_frames = motion.truth_at(np.arange(6) / rate)
    np.testing.assert_allclose(
        truth["trial"]["centres_world_mm"]["2"], at_frames.centres_world[2], atol=1e-8
    )
    markers = read_trajectory(out.markers_c3d)
    np.testing.assert_allclose(markers.positions, at_frames.markers_world, atol=1e-3)
    # the synced render: the same truth, no timing in its rig
    other = json.loads(synced.truth.read_text())
    assert other["timing"]["synchronised"] is True
    assert other["trial"]["centres_world_mm"] == truth["trial"]["centres_world_mm"]
    assert read_rig(synced.rig).metadata.frame_rate_hz is None
    # visibility: each camera at its own instants (cam0 as in the synced render)
    vis, vis0 = (
        np.array(truth["trial"]["visible"]["values"]),
        np.array(other["trial"]["visible"]["values"]),
    )
    np.testing.assert_array_equal(vis[:, 0], vis0[:, 0])


def test_per_camera_poses_render_the_same_pixels(gl_context):
    """Poses given per camera (and per exposure sample) that are all the same render the
    same images as poses shared by every camera."""
    from synth_render.render import Body, RenderOptions, RigRenderer, sphere_mesh

    rig = make_rig(RigSpec(width_px=160, height_px=128, focal_px=300.0))
    v, f = sphere_mesh(8.0, 2)
    P = np.tile(np.eye(4), (2, 1, 1))
    P[:, :3, 3] = [[0.0, 0.0, 0.0], [30.0, -20.0, 10.0]]
    shared = [Body(name="m", vertices=v, faces=f, level=1.0, poses=P)]
    tiled = [dataclasses.replace(shared[0], poses=np.tile(P, (4, 1, 1, 1)))]
    sampled = [dataclasses.replace(shared[0], poses=np.tile(P[:, None], (4, 1, 1, 1, 1)))]
    opts = RenderOptions(supersample=1)
    images = []
    for bodies in (shared, tiled, sampled):
        with RigRenderer(rig, bodies, opts) as r:
            images.append([r.render_frame(t) for t in range(2)])
    assert np.asarray(images[0]).max() == 1.0
    np.testing.assert_array_equal(images[0], images[1])
    np.testing.assert_array_equal(images[0], images[2])
    with pytest.raises(ValueError, match="has poses for 3 cameras, the rig has 4"):
        RigRenderer(rig, [dataclasses.replace(shared[0], poses=np.tile(P, (3, 1, 1, 1)))], opts)


def _moments(patch):
    """Centroid (x, y) and covariance (2, 2) of a patch's intensity."""
    ys, xs = np.mgrid[: patch.shape[0], : patch.shape[1]]
    w = patch.astype(float)
    c = np.array([np.sum(w * xs), np.sum(w * ys)]) / w.sum()
    dx, dy = xs - c[0], ys - c[1]
    cov = np.array(
        [[np.sum(w * dx * dx), np.sum(w * dx * dy)], [np.sum(w * dx * dy), np.sum(w * dy * dy)]]
    )
    return c, cov / w.sum()


def test_an_exposure_blurs_the_wand_along_its_motion(tmp_path, gl_context):
    """With [sensor] exposure_s, a frame is the mean of renders over the exposure: a moving
    marker's image is centred on the mean of its projections over the exposure, and stretched
    along its motion by the spread of those projections (variances add)."""
    from calib.rigfile import read_rig
    from synth_render.capture import render_capture

    doc = {**TINY, "rig": {**TINY["rig"], "time_offset_frames": []}}
    doc["captures"] = {"trial": False, "board_frames": 0, "wand_frames": 8, "static_frames": 0}
    doc["sensor"] = {"exposure_s": 0.002, "exposure_samples": 8}
    scene = scene_from_dict(doc)
    out = render_capture(scene, tmp_path / "blur")
    sharp = render_capture(
        dataclasses.replace(scene, sensor=dataclasses.replace(scene.sensor, exposure_s=0.0)),
        tmp_path / "sharp",
    )
    rig = read_rig(out.rig)
    _, _, wand = _motions(scene)
    frames = camera_frames(scene, 8)  # (C, 8, 8)
    assert frames.shape == (4, 8, 8)
    checked, spreads = 0, []
    for c, cam in enumerate(rig.cameras):
        for n in (2, 5):
            img = _image(out.wand, cam.name, n).astype(float)
            ref = _image(sharp.wand, cam.name, n).astype(float)
            samples = np.stack(
                [cam.project(scene.wand.marker_tracks(wand.poses_at([f]))[0]) for f in frames[c, n]]
            )  # (S, M, 2)
            middles = samples.mean(axis=0)  # (M, 2)
            gaps = np.linalg.norm(middles[:, None] - middles[None], axis=2)
            for m in range(samples.shape[1]):
                centre = middles[m]
                x, y = np.round(centre).astype(int)
                inside = 25 <= x < img.shape[1] - 25 and 25 <= y < img.shape[0] - 25
                if not inside or np.sort(gaps[m])[1] < 45:  # alone in its 41 px window
                    continue
                win = (slice(y - 20, y + 21), slice(x - 20, x + 21))
                got, cov = _moments(img[win])
                _, cov_sharp = _moments(ref[win])
                assert np.abs(got + np.array([x - 20, y - 20]) - centre).max() < 0.05
                # the added variance is that of the samples' projections
                added = np.cov(samples[:, m].T, bias=True)
                # (to the 8-bit images' ~0.07 px² on these few-pixel discs)
                np.testing.assert_allclose(
                    cov - cov_sharp, added, atol=0.03 * np.abs(added).max() + 0.08
                )
                spreads.append(np.sqrt(np.trace(added)))
                checked += 1
    assert checked >= 18  # of 24 marker views
    assert np.median(spreads) > 1.5  # px: the blur is well resolved


def test_render_in_sync_from_the_command_line(tmp_path, gl_context):
    """``jcor render --in-sync`` renders the scene as if it had no time offsets."""
    from jcor.cli import main

    p = tmp_path / "s.toml"
    p.write_text(
        "[motion]\ncycles = 1\ncycle_s = 0.25\nrate_hz = 8\n"
        "[rig]\nwidth_px = 160\nheight_px = 128\nfocal_px = 250\n"
        "time_offset_frames = [0.0, 0.5, -0.5, 1.0]\n"
        "[render]\nsupersample = 1\n"
        "[captures]\nboard_frames = 0\nwand_frames = 2\nstatic_frames = 0\n"
    )
    args = ["render", str(p), "--no-progress", "-o"]
    assert main([*args, str(tmp_path / "in_sync"), "--in-sync"]) == 0
    assert main([*args, str(tmp_path / "offsets")]) == 0
    plain = tmp_path / "plain.toml"
    plain.write_text(p.read_text().replace("time_offset_frames = [0.0, 0.5, -0.5, 1.0]", ""))
    assert main(["render", str(plain), "--no-progress", "-o", str(tmp_path / "plain")]) == 0
    for cap in ("trial", "wand"):
        for n in range(2):
            name = f"{cap}/cam1/{n:06d}.png"
            image = (tmp_path / "in_sync" / name).read_bytes()
            assert image == (tmp_path / "plain" / name).read_bytes()
            assert image != (tmp_path / "offsets" / name).read_bytes()
    truth = json.loads((tmp_path / "in_sync" / "truth" / "truth.json").read_text())
    assert truth["timing"]["synchronised"] is True
    assert truth["scene"]["rig"]["time_offset_frames"] == []
