"""jcor estimate: option values out of range stop at parsing, naming the option."""

from __future__ import annotations

import pytest

from jcor.cli import main


@pytest.mark.parametrize(
    "args",
    [
        ["--thickness", "-1", "16", "22"],
        ["--thickness", "12", "nan", "22"],
        ["--thickness", "12", "16", "0"],
        ["--finger-length", "0"],
        ["--finger-length", "nan"],
        ["--min-flexion-range", "-10"],
        ["--min-flexion-range", "nan"],
        ["--max-gap", "-1"],
    ],
)
def test_a_value_out_of_range_is_refused_naming_the_option(capsys, args):
    with pytest.raises(SystemExit) as exc:
        main(["estimate", "trial.c3d", *args])
    assert exc.value.code == 2
    assert f"argument {args[0]}: must be" in capsys.readouterr().err


NAN = float("nan")


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: _bounds(thickness_mm=(12.0, NAN, 22.0)), "thickness_mm"),
        (lambda: _bounds(thickness_mm=(-1.0, 16.0, 22.0)), "thickness_mm"),
        (lambda: _bounds(finger_length_mm=NAN), "finger_length_mm"),
        (lambda: _bounds(finger_length_mm=0.0), "finger_length_mm"),
        (lambda: _estimate(min_flexion_range_deg=NAN), "min_flexion_range_deg"),
        (lambda: _estimate(min_flexion_range_deg=-10.0), "min_flexion_range_deg"),
        (lambda: _estimate(max_se_mm=NAN), "max_se_mm"),
        (lambda: _estimate(outlier_k=float("inf")), "outlier_k"),
        (lambda: _estimate(outlier_floor_mm=NAN), "outlier_floor_mm"),
        (lambda: _estimate(min_frames=1), "min_frames"),
        (lambda: _solver(xtol_abs_mm=NAN), "xtol_abs_mm"),
    ],
)
def test_the_options_refuse_the_same_values(make, field):
    with pytest.raises(ValueError, match=f"^{field}: must be "):
        make()


def _bounds(**kwargs):
    from estimate.optimize import Bounds

    return Bounds(**kwargs)


def _estimate(**kwargs):
    from estimate.trial import EstimateOptions

    return EstimateOptions(**kwargs)


def _solver(**kwargs):
    from estimate.optimize import SolverOptions

    return SolverOptions(**kwargs)
