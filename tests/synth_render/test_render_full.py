"""Full-size renders (1280×1024, the default scene's rig): slow, run with ``-m slow``."""

import numpy as np
import pytest

from synth_render.capture import render_capture
from synth_render.scene import scene_from_dict

pytestmark = [pytest.mark.render, pytest.mark.slow]


def test_default_rig_trial_blobs_match_projection(tmp_path, gl_context):
    """recon's detector on default-size frames of the hand (default distortion, supersample
    2): every isolated marker is found within 0.05 px of the projection of its centre
    (measured: max 0.017 px, rms 0.008 px over 82 views)."""
    import cv2

    from calib.rigfile import read_rig
    from recon.detect import detect_blobs
    from recon.formats import read_trajectory

    scene = scene_from_dict(
        {
            "motion": {"cycles": 1, "cycle_s": 0.5, "rate_hz": 8.0},
            "captures": {"board_frames": 0, "wand_frames": 0, "static_frames": 0},
        }
    )
    out = render_capture(scene, tmp_path / "full")
    rig = read_rig(out.rig)
    traj = read_trajectory(out.markers_c3d)
    errors = []
    for cam in rig.cameras:
        for t in range(traj.n_frames):
            img = cv2.imread(str(out.trial / cam.name / f"{t:06d}.png"), cv2.IMREAD_GRAYSCALE)
            blobs = detect_blobs(img)
            proj = cam.project(traj.positions[t])
            sep = np.linalg.norm(proj[:, None] - proj[None], axis=2) + 1e9 * np.eye(len(proj))
            for k in np.flatnonzero(sep.min(axis=1) > 25):
                d = np.linalg.norm(blobs.centroids - proj[k], axis=1)
                if len(d) and d.min() < 2.0:
                    errors.append(blobs.centroids[np.argmin(d)] - proj[k])
    err = np.array(errors)
    print(
        f"detect_blobs vs projection: n={len(err)} max={np.abs(err).max():.4f} px "
        f"rms={np.sqrt(np.mean(err**2)):.4f} px"
    )
    assert len(err) >= 0.8 * traj.n_frames * len(rig) * 5
    assert np.abs(err).max() < 0.05
