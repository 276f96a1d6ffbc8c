"""A user-labelled frame beyond the capture is refused naming its source and the frame count."""

from __future__ import annotations

import pytest

from jcor.errors import JcorError
from recon.frames import Capture
from recon.markerset import default_markerset
from recon.options import ReconOptions
from recon.pipeline import reconstruct
from synth_render.fixtures.hands import hand_motion
from synth_render.fixtures.images import disc_frames
from synth_render.fixtures.rigs import four_camera_rig


@pytest.fixture(scope="module")
def scene():
    rig = four_camera_rig()
    ms = default_markerset()
    X = hand_motion(ms, 3)
    return rig, ms, X, disc_frames(rig, X, ms.diameters_mm)


@pytest.mark.parametrize("frame", [3, 4, 1000])
def test_a_labelled_frame_beyond_the_capture_is_refused(scene, frame):
    rig, ms, X, frames = scene
    initial = {n: X[0, k] for k, n in enumerate(ms.markers)}
    options = ReconOptions(
        progress=False,
        workers=1,
        initial_labels=initial,
        initial_frame=frame,
        initial_labels_source="labels file labels.toml",
    )
    with pytest.raises(
        JcorError,
        match=rf"^labels file labels\.toml: frame = {frame} is beyond the capture, which holds "
        r"3 frames \(0 to 2\); label a frame within it$",
    ):
        reconstruct(Capture.from_arrays(frames), rig, ms, options)


def test_a_negative_labelled_frame_is_refused_by_the_options():
    with pytest.raises(ValueError, match="initial_frame: must be a whole number ≥ 0, got -1"):
        ReconOptions(initial_frame=-1)


def test_the_last_frame_can_be_labelled(scene):
    rig, ms, X, frames = scene
    initial = {n: X[2, k] for k, n in enumerate(ms.markers)}
    options = ReconOptions(progress=False, workers=1, initial_labels=initial, initial_frame=2)
    result = reconstruct(Capture.from_arrays(frames), rig, ms, options)
    assert result.trajectory.positions.shape == (3, 7, 3)


def test_jcor_reconstruct_names_the_labels_file_and_the_frame_count(scene, tmp_path, capsys):
    from calib.rigfile import write_rig
    from jcor.cli import main
    from synth_render.fixtures.images import write_capture

    rig, ms, X, frames = scene
    cap = write_capture(tmp_path / "cap", frames)
    write_rig(tmp_path / "rig.toml", rig)
    labels = tmp_path / "labels.toml"
    rows = "\n".join(f"{n} = {X[0, k].tolist()}" for k, n in enumerate(ms.markers))
    labels.write_text(f"frame = 7\n[positions]\n{rows}\n")
    argv = ["reconstruct", str(cap), "--rig", str(tmp_path / "rig.toml"), "--no-progress"]
    argv += ["-o", str(tmp_path / "t.csv"), "--labels", str(labels), "--workers", "1"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert f"labels file {labels}: frame = 7 is beyond the capture, which holds 3 frames" in err
    assert not (tmp_path / "t.csv").exists()
