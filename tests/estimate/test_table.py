import json

import numpy as np
import pytest

from estimate.report import results_dict, write_results_json
from estimate.table import trial_table
from estimate.trial import estimate_trial
from synth_render.fixtures.trials import flexion_angles, synthetic_trial


@pytest.fixture(scope="module")
def results():
    out = []
    for k in range(3):
        rng = np.random.default_rng(k)
        angles = flexion_angles(150, peak_deg=(70, 100, 80 if k else 2))  # trial 1: MCP frozen
        traj, *_ = synthetic_trial(angles_deg=angles, rng=rng, noise_mm=0.05)
        out.append(estimate_trial(traj, name=f"t{k + 1}"))
    return out


def test_mean_and_sample_sd_skip_unidentifiable_entries(results):
    table = trial_table(results)
    assert table.values.shape == (3, 6)
    assert np.isnan(table.values[0, 2])
    assert table.counts.tolist() == [3, 3, 2, 3, 3, 3]
    d3 = table.values[1:, 2]
    assert table.mean[2] == pytest.approx(d3.mean())
    assert table.sd[2] == pytest.approx(np.std(d3, ddof=1))
    assert table.sd[3] == pytest.approx(np.std(table.values[:, 3], ddof=1))
    text = table.format()
    assert text.splitlines()[0].split()[:2] == ["trial", "|d1|"]
    assert "—" in text and "not identifiable" in text
    assert f"{table.mean[4]:.2f}" in text


def test_json_follows_the_design_schema(results, tmp_path):
    path = write_results_json(tmp_path / "out" / "estimate.json", results)
    data = json.loads(path.read_text())
    assert data["model"] == "consistent" and data["hand"] == "right"
    assert [t["name"] for t in data["trials"]] == ["t1", "t2", "t3"]
    first = data["trials"][0]
    assert first["d_mm"][2] is None and first["identifiable"] == [True, True, False]
    assert "MCP flexes through only" in first["not_identifiable_because"][2]
    for key in ("L_mm", "cost", "converged", "iterations", "flexion_range_deg"):
        assert key in first
    assert data["mean"]["L_mm"] == pytest.approx(results_dict(results)["mean"]["L_mm"])
    assert data["n"]["d_mm"] == [3, 3, 2]
    assert not list(tmp_path.glob("out/.*"))  # no temporary file left behind


def test_empty_results():
    with pytest.raises(ValueError, match="at least one trial"):
        trial_table([])
