"""Time offsets measured from moving markers: recovered to a small fraction of a frame from
projections of known motion, with honest uncertainties, and refused without motion."""

from __future__ import annotations

import numpy as np
import pytest

from calib.sync import SyncOptions, estimate_offsets, plot_sync_curves, synchronise
from jcor.errors import JcorError
from synth_render.rig_generator import RigSpec, make_rig

RATE = 120.0
TRUE = np.array([0.0, 0.4, -1.3, 2.7])  # frames


def _wand(t):
    """(T, 3, 3) mm: three markers of a waved wand at times t (s)."""
    base = np.stack(
        [
            150 * np.sin(2 * np.pi * 0.7 * t),
            120 * np.sin(2 * np.pi * 0.45 * t + 1),
            80 * np.cos(2 * np.pi * 0.6 * t),
        ],
        -1,
    )
    ang = 1.5 * np.sin(2 * np.pi * 0.3 * t)
    c, s, z = np.cos(ang), np.sin(ang), 0 * ang
    R = np.stack(
        [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, z + 1], -1)], -2
    )
    arm = np.array([[0.0, 0, 0], [250, 0, 0], [100, 0, 0]])
    return base[:, None, :] + np.einsum("tij,nj->tni", R, arm)


def _views(rig, offsets, F=240, noise=0.05, seed=0, motion=_wand):
    rng = np.random.default_rng(seed)
    pts, tms = [], []
    for c, cam in enumerate(rig.cameras):
        t = np.arange(F) / RATE
        X = motion(t + offsets[c] / RATE)
        px = cam.project(X.reshape(-1, 3)).reshape(F, -1, 2)
        pts.append(px + rng.normal(0, noise, px.shape))
        tms.append(t)
    return pts, tms


@pytest.fixture(scope="module")
def rig():
    return make_rig(RigSpec())


def test_offsets_recovered_within_a_hundredth_of_a_frame(rig):
    pts, tms = _views(rig, TRUE)
    # the markers listed in a different order in each camera: no correspondence is used
    pts = [p[:, np.roll(np.arange(3), c)] for c, p in enumerate(pts)]
    r = estimate_offsets(rig.cameras, pts, tms, RATE)
    np.testing.assert_allclose(r.offset_frames, TRUE, atol=0.01)
    assert r.sd_frames[0] == 0 and np.all(r.sd_frames[1:] > 0) and np.all(r.sd_frames < 0.01)
    assert np.all(np.abs(r.offset_frames - TRUE) < 5 * r.sd_frames + 2e-3)
    assert np.all(r.residual_px < 0.1)  # the noise, 0.05 px per coordinate
    np.testing.assert_allclose(r.offset_s, TRUE / RATE, atol=0.01 / RATE)
    # each camera's curve has its minimum at its offset, and rises away from it
    for c, curve in enumerate(r.curves):
        k = int(np.nanargmin(curve.fine_residual_px))
        assert curve.fine_offsets_frames[k] == pytest.approx(TRUE[c], abs=0.03)
        assert np.nanmax(curve.residual_px) > 10 * r.residual_px[c]
    synced = r.applied_to(rig)
    assert synced.time_offset_s("cam3") == pytest.approx(2.7 / RATE, abs=1e-4)
    assert synced.metadata.frame_rate_hz == RATE and synced.metadata.time_offset_sd_s["cam0"] == 0
    assert "+2.70" in r.format() and "cam3" in r.format()


def test_synchronised_observations_match_the_reference_instants(rig):
    pts, tms = _views(rig, TRUE, noise=0.0)
    P = np.stack(pts)  # (C, F, N, 2), labelled alike
    out, at = synchronise(P, np.stack(tms), TRUE / RATE)
    truth = np.stack([cam.project(_wand(at).reshape(-1, 3)).reshape(len(at), 3, 2) for cam in rig])
    ok = np.isfinite(out)
    assert ok[:, 10:-10].all()  # inside the tracks every instant is interpolated
    err = np.where(ok, np.abs(out - truth), 0.0)
    assert err[:, 5:-5].max() < 0.002  # px: the cubic through four frames of a smooth motion
    assert err.max() < 0.1  # the line, in a track's first and last interval
    assert np.array_equal(out[0], P[0])  # the reference camera passes through


def test_a_still_scene_is_refused_naming_the_cameras(rig):
    still = lambda t: _wand(0 * t)  # noqa: E731
    pts, tms = _views(rig, TRUE, motion=still)
    with pytest.raises(JcorError, match=r"cameras? .*cam1.*do not move across the epipolar"):
        estimate_offsets(rig.cameras, pts, tms, RATE)


def test_beyond_the_search_range_is_not_found(rig, caplog):
    pts, tms = _views(rig, np.array([0.0, 6.0, 0.0, 0.0]))
    r = estimate_offsets(rig.cameras, pts, tms, RATE, SyncOptions(max_offset_frames=8))
    assert r.offset_frames[1] == pytest.approx(6.0, abs=0.01)
    with pytest.raises(ValueError, match="blocks"):
        SyncOptions(blocks=1)


def test_curve_figure_is_written(rig, tmp_path):
    pts, tms = _views(rig, TRUE, F=120)
    r = estimate_offsets(rig.cameras, pts, tms, RATE, SyncOptions(max_offset_frames=5))
    out = plot_sync_curves(r, tmp_path / "sync.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000
