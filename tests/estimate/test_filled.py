"""The estimate counts the frames it used that hold gap-filled markers, and can leave them out."""

from __future__ import annotations

import json

import numpy as np
import pytest

from estimate.report import trial_dict
from estimate.trial import EstimateOptions, estimate_trial
from jcor.cli import main
from recon.formats import read_trajectory, write_trajectory
from recon.markerset import default_markerset
from recon.rigidfill import fill_gaps_rigid
from synth_render.fixtures.trials import synthetic_trial

GAP = slice(120, 150)  # 30 frames of RWRA hidden from every camera


@pytest.fixture(scope="module")
def trial():
    """A 300-frame flexion trial with measured residuals, its RWRA gap rigid-filled."""
    traj, *_ = synthetic_trial(n_frames=300, rng=np.random.default_rng(3), noise_mm=0.01)
    rng = np.random.default_rng(4)
    traj = traj.replace(residuals=rng.uniform(0.05, 0.3, (traj.n_frames, traj.n_markers)))
    pos = np.array(traj.positions)
    pos[GAP, traj.markers.index("RWRA")] = np.nan
    filled = fill_gaps_rigid(traj.replace(positions=pos), default_markerset())
    assert [(g.marker, g.start, g.stop) for g in filled.filled] == [("RWRA", 120, 150)]
    return traj, filled.trajectory


def test_filled_frames_used_are_counted(trial):
    _, filled = trial
    result = estimate_trial(filled)
    assert int(result.used.sum()) == 300 and result.used_filled == 30
    assert result.used_text == "used 300 frames, 30 of them with gap-filled markers"
    assert trial_dict(result)["frames_used_filled"] == 30


def test_no_filled_leaves_the_filled_frames_out(trial):
    measured, filled = trial
    result = estimate_trial(filled, EstimateOptions(use_filled=False))
    assert int(result.used.sum()) == 270 and result.used_filled == 0
    assert not result.used[GAP].any()
    # the fill is within tolerance, so with or without it the offsets agree (and with the
    # whole measured trial)
    full = estimate_trial(measured)
    with_fill = estimate_trial(filled)
    np.testing.assert_allclose(with_fill.d_fit_mm, full.d_fit_mm, atol=0.05)
    np.testing.assert_allclose(result.d_fit_mm, full.d_fit_mm, atol=0.1)


def test_no_filled_on_a_marker_filled_throughout_says_so(trial):
    _, filled = trial
    m = filled.markers.index("RWRA")
    every = np.array(filled.filled)
    every[:, m] = True
    from estimate.trial import TrialInputError

    with pytest.raises(TrialInputError, match=r"RWRA has only gap-filled samples.*--no-filled"):
        estimate_trial(filled.replace(filled=every), EstimateOptions(use_filled=False))
    estimate_trial(filled.replace(filled=every))  # with its fills, the trial estimates


def test_a_c3d_read_back_knows_its_filled_samples(trial, tmp_path, capsys):
    _, filled = trial
    path = write_trajectory(tmp_path / "t.c3d", filled)
    back = read_trajectory(path)
    np.testing.assert_array_equal(back.filled, filled.filled)

    out = tmp_path / "r.json"
    assert main(["estimate", str(path), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "used 300 frames, 30 of them with gap-filled markers (of 300)" in printed
    row = json.loads(out.read_text())["trials"][0]
    assert (row["frames_used"], row["frames_used_filled"]) == (300, 30)

    out2 = tmp_path / "r2.json"
    assert main(["estimate", str(path), "--no-filled", "--json", str(out2)]) == 0
    printed = capsys.readouterr().out
    assert "used 270 frames, 0 of them with gap-filled markers (of 300)" in printed
    row = json.loads(out2.read_text())["trials"][0]
    assert (row["frames_used"], row["frames_used_filled"]) == (270, 0)


def test_a_spline_fill_by_the_estimate_is_counted_and_a_start_gap_says_why(
    tmp_path, capsys, caplog
):
    traj, *_ = synthetic_trial(n_frames=150, rng=np.random.default_rng(0))
    pos = np.array(traj.positions)
    pos[30:34, 0] = np.nan  # filled by the spline (slow flexion: well within tolerance)
    pos[0:9, 2] = np.nan  # PIP2 at the trial's start: nothing before it
    path = write_trajectory(tmp_path / "t.trc", traj.replace(positions=pos))
    out = tmp_path / "r.json"
    assert main(["estimate", str(path), "--json", str(out)]) == 0
    row = json.loads(out.read_text())["trials"][0]
    assert (row["frames_used"], row["frames_used_filled"]) == (141, 4)
    assert "PIP2 frames 1-9 left empty: it touches the trial's start" in caplog.text
    assert "--max-gap" not in caplog.text
