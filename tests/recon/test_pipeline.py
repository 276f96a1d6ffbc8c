"""The whole reconstruction on synthetic four-camera captures at ~1 m, and bad input."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from jcor.errors import InputFileError, JcorError
from recon.capture_detect import detect_capture
from recon.formats import read_trajectory
from recon.frames import Capture
from recon.markerset import builtin_markerset, default_markerset
from recon.options import ReconOptions
from recon.output import write_result
from recon.pipeline import reconstruct
from synth_render.fixtures.hands import hand_motion
from synth_render.fixtures.images import disc_frames, write_capture
from synth_render.fixtures.rigs import four_camera_rig

OPT = ReconOptions(progress=False, workers=1)


@pytest.fixture(scope="module")
def scene():
    rig = four_camera_rig()
    ms = default_markerset()
    X = hand_motion(ms, 12)
    return rig, ms, X, disc_frames(rig, X, ms.diameters_mm)


def test_four_camera_capture_accuracy(scene):
    rig, ms, X, frames = scene
    res = reconstruct(Capture.from_arrays(frames), rig, ms, OPT)
    assert res.trajectory.markers == ms.markers
    assert res.trajectory.positions.shape == (12, 7, 3)
    err = np.linalg.norm(res.measured.positions - X, axis=-1)
    assert np.isfinite(err).all()  # every marker in every frame
    assert np.sqrt((err**2).mean()) <= 0.05
    assert res.summary.unlabelled_points == 0 and res.summary.never_found == ()
    assert res.summary.partial_points == 0 and res.summary.refuted_points == 0
    assert "0 partly hidden and 0 implausible samples left as gaps" in res.summary.format()
    assert all(m.measured == 1.0 for m in res.summary.markers)
    assert np.nanmax(res.measured.residuals) < 0.05  # mm
    assert res.n_views.min() >= 2


def test_residuals_are_mm_from_the_triangulation(scene):
    """The trajectory's residuals are the points' ray distances in mm (from the matching, not
    the px figure); the summary holds both, with the units in its header."""
    rig, ms, X, frames = scene
    res = reconstruct(Capture.from_arrays(frames), rig, ms, OPT)
    mm, px = res.measured.residuals, res.labelling.residual_px
    for t, fp in enumerate(res.frame_points):
        for m in range(len(ms)):
            i = np.flatnonzero((fp.points == res.measured.positions[t, m]).all(axis=1))
            assert len(i) == 1
            assert mm[t, m] == fp.residual_mm[i[0]] and px[t, m] == fp.residual_px[i[0]]
    # At ~1 m a pixel is about depth / focal mm: the ratio of the two residuals lies within
    # the range of depth / focal over the cameras and markers.
    scale = np.stack(
        [(cam.cam_from_world.apply(X.reshape(-1, 3))[:, 2] / cam.K[0, 0]) for cam in rig.cameras]
    )
    ratio = mm / px
    assert 0.9 * scale.min() < ratio.min() and ratio.max() < 1.1 * scale.max()
    assert np.abs(scale.mean() - 1.0) > 0.1  # so that mm and px do differ here
    for k, row in enumerate(res.summary.markers):
        assert row.residual_mean_mm == pytest.approx(mm[:, k].mean(), rel=1e-12)
        assert row.residual_max_px == pytest.approx(px[:, k].max(), rel=1e-12)
    header = res.summary.format().splitlines()[1].split()
    assert header[5:13] == ["mean", "px", "max", "px", "mean", "mm", "max", "mm"]


def test_gaps_closed_by_rigid_fill_and_spline(scene):
    rig, ms, _X, _frames = scene
    X = hand_motion(ms, 24)
    tip, mcp3 = ms.index("TIP2"), ms.index("MCP3")
    X2 = X.copy()
    # Hidden from every camera: spline, checked on artificial gaps on both sides (3 frames
    # each, 3 measured frames either side of them: 9 frames before and after).
    X2[10:13, tip] = np.nan
    X2[2:9, mcp3] = np.nan  # hidden longer: rigid from MCP2, RWRA, RWRB
    fr = disc_frames(rig, X2, ms.diameters_mm)
    # MCP2 does not move in this synthetic hand: declared rigid, it joins the rigid fit
    rigid_mcp2 = replace(ms, rigid=tuple(n in ("RWRA", "RWRB", "MCP3", "MCP2") for n in ms.markers))
    opt = ReconOptions(progress=False, workers=1, max_gap_frames=4)
    res = reconstruct(Capture.from_arrays(fr), rig, rigid_mcp2, opt)
    s = {m.name: m for m in res.summary.markers}
    assert s["MCP3"].filled_rigid == 7 and s["TIP2"].filled_spline == 3
    assert res.trajectory.filled[2:9, mcp3].all() and res.trajectory.filled[10:13, tip].all()
    assert res.trajectory.valid.all()
    e_rigid = np.linalg.norm(res.trajectory.positions[2:9, mcp3] - X[2:9, mcp3], axis=-1)
    assert e_rigid.max() < 0.05  # the hand markers really are rigid here
    e_spline = np.linalg.norm(res.trajectory.positions[10:13, tip] - X[10:13, tip], axis=-1)
    assert e_spline.max() < opt.fill_tolerance_mm
    # the shipped set fills MCP3 from RWRA and RWRB alone (a circle), which needs a measured
    # stretch of 13 frames on each side of the gap to be checked against: 2 frames before it
    # are too few
    res = reconstruct(Capture.from_arrays(fr), rig, ms, opt)
    assert not res.trajectory.valid[2:9, mcp3].any()
    assert {m.name: m for m in res.summary.markers}["MCP3"].filled_rigid == 0


def test_folder_capture_outputs_and_corrupt_frame(scene, tmp_path):
    rig, ms, X, frames = scene
    cap = write_capture(tmp_path / "cap", frames)
    (cap / "cam2" / "f0005.png").write_bytes(b"garbage")
    res = reconstruct(cap, rig, ms, OPT)
    assert [(s.camera, s.frame) for s in res.summary.skipped] == [("cam2", 5)]
    assert res.n_views[5].max() == 3  # that frame from the other three cameras
    assert np.sqrt(np.nanmean(np.sum((res.measured.positions - X) ** 2, axis=-1))) <= 0.05
    out = write_result(
        res, [tmp_path / "trial.c3d", tmp_path / "trial.trc", tmp_path / "trial.csv"]
    )
    assert {p.name for p in out} == {"trial.c3d", "trial.trc", "trial.csv", "trial.summary.json"}
    back = read_trajectory(tmp_path / "trial.trc")
    np.testing.assert_allclose(back.positions, res.trajectory.positions, atol=1e-5)
    c3d = read_trajectory(tmp_path / "trial.c3d")
    assert c3d.n_cameras is not None and c3d.n_cameras[5].max() == 3
    # which cameras: all four (bits 0-3), but in frame 5 not cam2, whose image is broken
    valid = res.measured.valid
    assert (res.measured.camera_mask[valid] & ~0b1111 == 0).all()
    assert (res.measured.camera_mask[5][valid[5]] & 0b0100 == 0).all()
    np.testing.assert_array_equal(c3d.camera_mask[valid], res.measured.camera_mask[valid])
    counts = [[bin(v).count("1") for v in row] for row in res.measured.camera_mask]
    np.testing.assert_array_equal(counts, res.measured.n_cameras)
    assert c3d.residuals is not None and np.nanmax(c3d.residuals) < 0.1  # mm
    step = np.nanmax(res.trajectory.residuals) / 255  # the C3D field's 8-bit step
    np.testing.assert_allclose(c3d.residuals, res.trajectory.residuals, atol=0.51 * step)
    summary = json.loads((tmp_path / "trial.summary.json").read_text())
    assert summary["skipped"][0]["camera"] == "cam2" and summary["n_frames"] == 12
    assert summary["partial_points"] == 0 and summary["refuted_points"] == 0
    row = summary["markers"][0]
    assert row["residual_mean_mm"] == pytest.approx(res.summary.markers[0].residual_mean_mm)
    assert row["residual_mean_px"] == pytest.approx(res.summary.markers[0].residual_mean_px)


def test_image_size_mismatch(scene, tmp_path):
    rig, ms, _X, frames = scene
    small = {k: [im[:240, :320] for im in v[:2]] for k, v in frames.items()}
    cap = write_capture(tmp_path / "cap", small)
    with pytest.raises(
        InputFileError,
        match=r"camera cam0: image .*f0000\.png is 320×240 px "
        r"but the rig file says 640×480",
    ):
        reconstruct(cap, rig, ms, OPT)


def test_rig_names_do_not_match_folders(scene, tmp_path):
    rig, ms, _X, frames = scene
    renamed = {("left" if k == "cam0" else k): v[:2] for k, v in frames.items()}
    cap = write_capture(tmp_path / "cap", renamed)
    with pytest.raises(
        InputFileError,
        match=r"no folder or video for camera\(s\) cam0 of the "
        r"rig; found: cam1, cam2, cam3, left",
    ):
        reconstruct(cap, rig, ms, OPT)


def test_markers_never_found_are_named(scene):
    rig, ms, X, frames = scene
    four = builtin_markerset("right_hand_four_finger")
    initial = {n: X[0, ms.index(n)] for n in ms.markers if n in four.markers}
    with pytest.raises(JcorError, match=r"markers never found in 12 frames: .*TIP5"):
        reconstruct(
            Capture.from_arrays(frames),
            rig,
            four,
            ReconOptions(progress=False, workers=1, initial_labels=initial),
        )


def test_parallel_threads_give_the_same_answer(scene):
    rig, ms, _X, frames = scene
    a = reconstruct(Capture.from_arrays(frames), rig, ms, OPT)
    b = reconstruct(
        Capture.from_arrays(frames),
        rig,
        ms,
        ReconOptions(progress=False, workers=2, chunk_frames=4),
    )
    np.testing.assert_array_equal(a.measured.positions, b.measured.positions)


def test_process_pool_on_a_folder_capture(scene, tmp_path):
    rig, ms, _X, frames = scene
    cap = write_capture(tmp_path / "cap", {k: v[:6] for k, v in frames.items()})
    a = reconstruct(cap, rig, ms, OPT)
    b = reconstruct(
        cap, rig, ms, ReconOptions(progress=False, workers=2, chunk_frames=3, parallel="processes")
    )
    np.testing.assert_array_equal(a.measured.positions, b.measured.positions)


def test_video_capture(scene, tmp_path):
    import cv2

    rig, ms, X, frames = scene
    cap = tmp_path / "cap"
    cap.mkdir()
    for name, imgs in frames.items():
        vw = cv2.VideoWriter(
            str(cap / f"{name}.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 60.0, (640, 480), False
        )
        if not vw.isOpened():
            pytest.skip("this OpenCV build cannot write MJPG AVI")
        for im in imgs:
            vw.write(im)
        vw.release()
    res = reconstruct(cap, rig, ms, OPT)
    assert res.trajectory.rate_hz == 60.0 and res.trajectory.n_frames == 12
    err = np.linalg.norm(res.measured.positions - X, axis=-1)
    assert np.sqrt(np.nanmean(err**2)) < 0.5  # lossy JPEG frames
    assert res.summary.unlabelled_points == 0


@pytest.mark.parametrize("workers", [1, 2])
def test_frames_handed_on_in_order_while_detecting(scene, workers):
    """on_frames sees every frame once, in order, with every camera's blobs already in."""
    rig, _ms, _X, frames = scene
    calls = []

    def on_frames(blobs, start, stop):
        assert all(blobs[c][k] is not None for c in range(4) for k in range(start, stop))
        calls.append((start, stop))

    opt = ReconOptions(progress=False, workers=workers, chunk_frames=5)
    blobs, skipped = detect_capture(Capture.from_arrays(frames), rig, opt, on_frames=on_frames)
    assert calls == [(0, 5), (5, 10), (10, 12)] and skipped == []
    plain, _ = detect_capture(Capture.from_arrays(frames), rig, opt)  # without on_frames
    for cam_a, cam_b in zip(blobs, plain, strict=True):
        for a, b in zip(cam_a, cam_b, strict=True):
            np.testing.assert_array_equal(a[0], b[0])


def test_chunking_does_not_change_the_points(scene):
    """Matching chunk by chunk (while detecting) gives the same points as one big chunk."""
    rig, ms, _X, frames = scene
    a = reconstruct(Capture.from_arrays(frames), rig, ms, OPT)
    b = reconstruct(
        Capture.from_arrays(frames),
        rig,
        ms,
        ReconOptions(progress=False, workers=2, chunk_frames=3),
    )
    assert len(a.frame_points) == len(b.frame_points) == 12
    for p, q in zip(a.frame_points, b.frame_points, strict=True):
        np.testing.assert_array_equal(p.blob_index, q.blob_index)
        np.testing.assert_allclose(p.points, q.points, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.tracks.point_index, b.tracks.point_index)
    np.testing.assert_allclose(a.trajectory.positions, b.trajectory.positions, rtol=0, atol=1e-9)
    assert a.summary.blobs_per_camera == b.summary.blobs_per_camera
    assert sum(a.summary.blobs_per_camera.values()) >= 0.9 * 12 * 7 * 4


@pytest.mark.parametrize("marker", ["PIP2", "TIP2"])
def test_one_frame_capture_with_a_marker_left_out_is_refused(marker):
    """One frame, one finger marker seen by two cameras only: the likely-ghost rule leaves its
    one sample out, so the marker has no data and the run stops unless missing markers are
    allowed."""
    rig, ms = four_camera_rig(), default_markerset()
    X = hand_motion(ms, 1)
    hidden = X.copy()
    hidden[:, ms.index(marker)] = np.nan
    full, part = disc_frames(rig, X, ms.diameters_mm), disc_frames(rig, hidden, ms.diameters_mm)
    frames = {n: full[n] if n in ("cam0", "cam1") else part[n] for n in full}
    with pytest.raises(JcorError, match=rf"markers never found in 1 frame: {marker} "):
        reconstruct(Capture.from_arrays(frames), rig, ms, OPT)
    res = reconstruct(
        Capture.from_arrays(frames),
        rig,
        ms,
        ReconOptions(progress=False, workers=1, allow_missing_markers=True),
    )
    assert res.summary.never_found == (marker,)
    assert not res.measured.valid[:, ms.index(marker)].any()
    others = [i for i in range(len(ms)) if ms.markers[i] != marker]
    assert res.measured.valid[:, others].all()


def test_one_frame_capture_with_a_marker_absent_is_refused():
    rig, ms = four_camera_rig(), default_markerset()
    X = hand_motion(ms, 1)
    X[:, ms.index("DIP2")] = np.nan
    frames = disc_frames(rig, X, ms.diameters_mm)
    with pytest.raises(JcorError, match=r"markers never found in 1 frame: DIP2 "):
        reconstruct(Capture.from_arrays(frames), rig, ms, OPT)


def _scaled_rig(rig, factor):
    from dataclasses import replace

    from calib.rig import Rig
    from calib.transform import RigidTransform

    return Rig(
        cameras=tuple(
            replace(
                c,
                cam_from_world=RigidTransform(
                    c.cam_from_world.rotation, c.cam_from_world.translation * factor
                ),
            )
            for c in rig.cameras
        )
    )


def test_rig_causes_are_named_before_labelling(scene):
    from dataclasses import replace

    from calib.rig import Rig
    from calib.transform import RigidTransform

    rig, ms, _X, frames = scene
    few = {k: v[:3] for k, v in frames.items()}
    with pytest.raises(JcorError, match=r"the rig has only one camera \(cam0\)"):
        reconstruct(
            Capture.from_arrays({"cam0": few["cam0"]}), Rig(cameras=rig.cameras[:1]), ms, OPT
        )
    with pytest.raises(JcorError, match=r"the capture has only one camera of the rig \(cam0\)"):
        reconstruct(Capture.from_arrays({"cam0": few["cam0"]}), rig, ms, OPT)
    with pytest.raises(JcorError, match=r"cameras are at most 1\.8 mm apart.*look like metres"):
        reconstruct(Capture.from_arrays(few), _scaled_rig(rig, 1e-3), ms, OPT)
    cams = list(rig.cameras)
    T = cams[1].cam_from_world
    cams[1] = replace(cams[1], cam_from_world=RigidTransform(T.rotation, np.array([1e308, 0, 0])))
    with pytest.raises(JcorError, match=r"camera cam1: its translation \(1e\+308, 0, 0\) mm"):
        reconstruct(Capture.from_arrays(few), Rig(cameras=tuple(cams)), ms, OPT)


def _blank(frames, value, names=None):
    return {
        k: ([np.full_like(im, value) for im in v] if names is None or k in names else v)
        for k, v in frames.items()
    }


def test_frames_without_markers_name_the_cameras(scene):
    rig, ms, _X, frames = scene
    few = {k: v[:4] for k, v in frames.items()}
    with pytest.raises(
        JcorError,
        match=r"^cameras cam0, cam1, cam2, cam3 found no blob in 4 of 4 frames: the images are "
        r"uniformly black \(frame 0: grey levels 0–0\).*lens cap.*0 do\)$",
    ):
        reconstruct(Capture.from_arrays(_blank(few, 0)), rig, ms, OPT)
    with pytest.raises(
        JcorError,
        match=r"found no blob in 4 of 4 frames: the images are uniformly "
        r"saturated \(frame 0: grey levels 255–255\): lower the exposure",
    ):
        reconstruct(Capture.from_arrays(_blank(few, 255)), rig, ms, OPT)
    rng = np.random.default_rng(0)
    noise = {
        k: [rng.integers(0, 256, im.shape, dtype=np.uint8) for im in v] for k, v in few.items()
    }
    with pytest.raises(
        JcorError,
        match=r"found no blob in 4 of 4 frames: 50% of the image is "
        r"bright .*noise",
    ):
        reconstruct(Capture.from_arrays(noise), rig, ms, OPT)
    # three cameras black: one is left, not enough
    with pytest.raises(JcorError, match=r"^cameras cam1, cam2, cam3 found no blob.*1 do\)$"):
        reconstruct(Capture.from_arrays(_blank(few, 0, {"cam1", "cam2", "cam3"})), rig, ms, OPT)


def test_one_black_camera_is_named_and_the_others_reconstruct(scene, caplog):
    import logging

    rig, ms, X, frames = scene
    few = {k: v[:4] for k, v in frames.items()}
    with caplog.at_level(logging.WARNING, logger="recon"):
        res = reconstruct(Capture.from_arrays(_blank(few, 0, {"cam2"})), rig, ms, OPT)
    assert "camera cam2 found no blob in 4 of 4 frames: the images are uniformly black" in (
        caplog.text
    )
    err = np.linalg.norm(res.measured.positions - X[:4], axis=-1)
    assert np.sqrt(np.nanmean(err**2)) <= 0.05 and res.n_views.max() == 3


def test_blob_threshold_out_of_range_is_named(scene):
    from recon.detect import DetectOptions

    rig, ms, _X, frames = scene
    few = {k: v[:3] for k, v in frames.items()}
    opt = ReconOptions(progress=False, workers=1, detect=DetectOptions(threshold=300))
    with pytest.raises(
        JcorError,
        match=r"found no blob in 3 of 3 frames: with the blob threshold 300, above every pixel "
        r"\(frame 0: grey levels 0–230\): lower --threshold",
    ):
        reconstruct(Capture.from_arrays(few), rig, ms, opt)


def test_cameras_seeing_far_more_blobs_than_markers_are_named(scene):
    from synth_render.fixtures.images import disc_image

    rig, ms, _X, frames = scene
    rng = np.random.default_rng(5)
    few = {k: v[:3] for k, v in frames.items()}
    speckle = {
        k: [disc_image((640, 480), rng.uniform(10, 630, (60, 2)) * [1, 0.75], 2.5, 230) for _ in v]
        for k, v in few.items()
    }
    with pytest.raises(
        JcorError, match=r"found (\d+) or more blobs in every frame \(median \d+\) for 7 markers"
    ):
        reconstruct(Capture.from_arrays(speckle), rig, ms, OPT)


def test_camera_blob_problems_rules():
    from recon.summary import camera_blob_problems

    counts = np.array([[7, 7, 7, 7], [0, 0, 0, 7], [0, 7, 0, 7], [40, 36, 50, -1], [40, 7, 50, 50]])
    p = camera_blob_problems(
        counts,
        ["ok", "blank", "half", "noise", "busy"],
        7,
        blank_frac=0.5,
        noise_blobs_per_marker=5,
    )
    assert p == {
        "blank": "no blob in 3 of 4 frames",
        "noise": "36 or more blobs in every frame (median 40) for 7 markers",
    }
