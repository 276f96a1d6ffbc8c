import numpy as np
import pytest
from scipy.optimize import minimize

from estimate.link_models import LinkFunction
from estimate.optimize import Bounds, SolverOptions, fit_link_model, link_cost, reduced_cost
from synth_render.finger import FingerGeometry, planar_finger
from synth_render.fixtures.trials import flexion_angles

GEOMETRY = FingerGeometry()
TRUE = np.r_[GEOMETRY.d_mm, GEOMETRY.L_mm]


@pytest.fixture(scope="module")
def markers():
    # The standard synthetic finger: 0 → 70/100/80° at DIP/PIP/MCP, markers on the bone bisector.
    return planar_finger(GEOMETRY, flexion_angles(200)).markers


@pytest.mark.parametrize("model", ["paper", "consistent"])
def test_cost_gradient_matches_finite_differences(markers, model):
    links = LinkFunction(markers, model, "axis")
    x = np.array([4.0, 10.0, 13.0, 14.0, 27.5, 38.0])
    f, g = link_cost(x, links)
    fd = np.empty(6)
    for k in range(6):
        e = np.zeros(6)
        e[k] = 1e-6
        fd[k] = (link_cost(x + e, links)[0] - link_cost(x - e, links)[0]) / 2e-6
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6)
    assert f > 0


def test_consistent_model_recovers_noise_free_truth_within_0_01_mm(markers):
    fit = fit_link_model(markers, SolverOptions(model="consistent"))
    assert fit.converged, fit.message
    np.testing.assert_allclose(np.r_[fit.d_mm, fit.L_mm], TRUE, atol=0.01)
    assert fit.cost < 1e-8


def test_paper_model_shows_its_documented_bias(markers):
    # docs/method.md: the paper's model misses |d_i| and |L_i| by up to about 0.9-1 mm on such data.
    fit = fit_link_model(markers, SolverOptions(model="paper"))
    err = np.r_[fit.d_mm, fit.L_mm] - TRUE
    assert fit.converged
    assert 0.5 < np.abs(err[:3]).max() < 1.2
    assert 0.5 < np.abs(err[3:]).max() < 1.2
    assert err[0] == pytest.approx(-0.85, abs=0.1)  # DIP offset underestimated
    assert err[3] == pytest.approx(+0.99, abs=0.1)  # distal phalanx overestimated


@pytest.mark.parametrize("model", ["paper", "consistent"])
def test_solution_agrees_with_the_reduced_problem_and_scipy_slsqp(markers, model):
    fit = fit_link_model(markers, SolverOptions(model=model))
    links = LinkFunction(markers, model, "axis")
    # Reduced problem: |L_i| is the mean of |L_i(t)| at the optimum, and its gradient vanishes.
    f_red, g_red, L_best = reduced_cost(fit.d_mm, links)
    np.testing.assert_allclose(fit.L_mm, L_best, atol=1e-6)
    assert f_red == pytest.approx(fit.cost, rel=1e-6, abs=1e-10)
    assert np.abs(g_red).max() < 1e-4
    # scipy's SLSQP with finite differences (the paper's way) finds the same point.
    bounds = Bounds()
    res = minimize(
        lambda x: link_cost(x, links)[0] / markers.shape[0],
        np.r_[5.25, 8.87, 13.39, 14.0, 27.0, 38.0],
        method="SLSQP",
        bounds=list(zip(bounds.lower, bounds.upper, strict=True)),
        options={"ftol": 1e-14, "maxiter": 500},
    )
    np.testing.assert_allclose(res.x, np.r_[fit.d_mm, fit.L_mm], atol=2e-3)


def test_noise_keeps_the_error_within_the_stated_bound(rng):
    # 0.3 mm marker noise, 300 frames: |d| within 1 mm and |L| within 0.4 mm (docs/estimate.md).
    pose = planar_finger(GEOMETRY, flexion_angles(300))
    errors = []
    for _ in range(5):
        noisy = pose.markers + rng.normal(scale=0.3, size=pose.markers.shape)
        fit = fit_link_model(noisy)
        errors.append(np.r_[fit.d_mm, fit.L_mm] - TRUE)
    errors = np.abs(np.array(errors))
    assert errors[:, :3].max() < 1.0
    assert errors[:, 3:].max() < 0.4


def test_bounds_are_respected_and_reported(markers):
    tight = Bounds(thickness_mm=(3.0, 16.0, 22.0))
    fit = fit_link_model(markers, SolverOptions(bounds=tight))
    assert fit.d_mm[0] == pytest.approx(3.0, abs=1e-6)
    assert fit.at_upper_bound.tolist() == [True, False, False, False, False, False]
    assert np.all(fit.d_mm <= tight.upper[:3] + 1e-9)


def test_bounds_validation():
    with pytest.raises(ValueError, match=r"thickness_mm: must be a number > 0, got 0\.0"):
        Bounds(thickness_mm=(0.0, 1.0, 1.0))
