"""Joint-centre optimiser: nlopt LD_SLSQP with the analytic gradient against scipy's SLSQP
with finite differences (the paper's way: an SQP with a numerical gradient), on the same
1,000-frame trials, in the same run.

Target: at least 20× faster than that baseline, and under 20 ms per trial. A second row fits
all four fingers of the four-finger hand (digits 2-5, each in its own flexion plane, digit 3
with its MCP centre fixed in the wrist frame) on one trial of the same length: under 80 ms.

    python -m benchmarks.bench_estimate [--repeats 7] [--frames 1000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import minimize

from benchmarks.record import machine_info, machine_line, markdown_table, record
from estimate.directions import eq12_direction
from estimate.link_models import LinkFunction
from estimate.optimize import ZHANG_D_MM, Bounds, SolverOptions, fit_link_model, link_cost
from synth_render.finger import FingerGeometry, planar_finger

TARGET_SPEEDUP = 20.0
TARGET_MS = 20.0
TARGET_FOUR_MS = 80.0


def four_finger_markers(
    n_frames: int, rng: np.random.Generator
) -> tuple[dict[int, tuple[np.ndarray, bool]], dict[str, dict]]:
    """Each digit's markers in its own fitted plane, ``(T, 4, 2)``, and whether its MCP
    centre is fixed in {w}, from the four-finger scene's first trial resampled to
    ``n_frames`` frames, with 0.1 mm noise in the lab; and the scene's digit geometry."""
    import dataclasses

    from estimate.fingers import digit
    from estimate.trial import EstimateOptions, prepare_finger
    from synth_render.scene import load_scene, scene_path
    from synth_render.validate import exact_trial

    scene = load_scene(scene_path("four_finger"))
    rate = n_frames / scene.motion.duration_s
    scene = dataclasses.replace(scene, motion=dataclasses.replace(scene.motion, rate_hz=rate))
    traj, truth = exact_trial(scene, 1)
    traj = traj.replace(positions=traj.positions + rng.normal(scale=0.1, size=traj.positions.shape))
    out = {}
    for n in (2, 3, 4, 5):
        opts = EstimateOptions(finger_markers=digit(n).markers)
        finger = prepare_finger(traj, opts)
        out[n] = (finger.markers_plane[finger.used], opts.mcp_fixed)
    return out, truth["digit_geometry"]


def four_fingers(planes: dict[int, tuple[np.ndarray, bool]]) -> tuple[np.ndarray, int]:
    """The four fits: digit 3's MCP centre fixed (its MCP marker is the hand's MCP3)."""
    from estimate.optimize import fit_fixed_mcp

    x, evals = [], 0
    for markers, mcp_fixed in planes.values():
        fit = fit_fixed_mcp(markers) if mcp_fixed else fit_link_model(markers)
        x.append(np.r_[fit.d_mm, fit.L_mm])
        evals += fit.evaluations
    return np.concatenate(x), evals


def trial_markers(n_frames: int, rng: np.random.Generator) -> np.ndarray:
    s = (1 - np.cos(np.linspace(0, np.pi, n_frames))) / 2
    angles = s[:, None] * np.array([70.0, 100.0, 80.0])
    markers = planar_finger(FingerGeometry(), angles).markers
    return markers + rng.normal(scale=0.1, size=markers.shape)


def scipy_fd(markers: np.ndarray, model: str) -> tuple[np.ndarray, int]:
    """The baseline: scipy SLSQP, cost only, gradient by finite differences."""
    links = LinkFunction(markers, model, "axis")
    bounds = Bounds()
    d0 = np.asarray(ZHANG_D_MM)
    x0 = np.r_[d0, links(d0).lengths.mean(axis=0)]
    T = markers.shape[0]
    res = minimize(
        lambda x: link_cost(x, links)[0] / T,
        x0,
        method="SLSQP",
        bounds=list(zip(bounds.lower, bounds.upper, strict=True)),
        options={"ftol": 1e-12, "maxiter": 500},
    )
    return res.x, int(res.nfev)


def paper_way_cost(x: np.ndarray, markers: np.ndarray) -> float:
    """Eq 14 as the paper computes it: u_i from eq 12 (with eqs 7/8) in every evaluation."""
    links = markers[:, 1:] - markers[:, :-1]  # l_1..l_3
    T = markers.shape[0]
    l4 = np.tile([0.0, -1.0], (T, 1)) * 10.0  # the MCP reference along −y of {w}
    nxt = np.concatenate([links[:, 1:], l4[:, None]], axis=1)
    u = np.empty((T, 3, 2))
    for i in range(3):
        a = links[:, i] / np.linalg.norm(links[:, i], axis=1, keepdims=True)
        b = nxt[:, i] / np.linalg.norm(nxt[:, i], axis=1, keepdims=True)
        theta = np.arctan2(b[:, 0] * a[:, 1] - b[:, 1] * a[:, 0], (a * b).sum(axis=1))
        u[:, i] = eq12_direction(links[:, i], nxt[:, i], theta)
    d = np.r_[0.0, x[:3]]
    U = np.concatenate([np.zeros((T, 1, 2)), u], axis=1)
    L_t = links + d[None, :3, None] * U[:, :3] - d[None, 1:, None] * U[:, 1:]  # eq 13
    r = x[3:][None, :] - np.linalg.norm(L_t, axis=2)
    return float(np.sum(r * r)) / T


def paper_way(markers: np.ndarray, model: str) -> tuple[np.ndarray, int]:
    """The paper's way end to end: eq 12 in the cost, scipy SLSQP, finite differences."""
    bounds = Bounds()
    d0 = np.asarray(ZHANG_D_MM)
    x0 = np.r_[d0, LinkFunction(markers, "paper", "axis")(d0).lengths.mean(axis=0)]
    res = minimize(
        paper_way_cost,
        x0,
        args=(markers,),
        method="SLSQP",
        bounds=list(zip(bounds.lower, bounds.upper, strict=True)),
        options={"ftol": 1e-12, "maxiter": 500},
    )
    return res.x, int(res.nfev)


def jcor_nlopt(markers: np.ndarray, model: str) -> tuple[np.ndarray, int]:
    fit = fit_link_model(markers, SolverOptions(model=model))
    return np.r_[fit.d_mm, fit.L_mm], fit.evaluations


def timed(fn, *args, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn(*args)
        times.append(time.perf_counter() - t0)
    return np.array(times) * 1e3, out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--no-record", action="store_true", help="print only")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(7)
    markers = trial_markers(args.frames, rng)
    truth = np.r_[FingerGeometry().d_mm, FingerGeometry().L_mm]
    rows, raw = [], {"machine": machine_info(), "frames": args.frames, "models": {}}
    # (model, baseline, function, which targets the row is judged on). The target's baseline is
    # the paper's way (first row); the FD rows on jcor's own cost isolate what the analytic
    # gradient alone buys (bounded by ~7 cost evaluations per FD gradient), for information.
    cases = [
        ("paper", "scipy SLSQP + FD, eq 12 in the cost (the paper's way)", paper_way, "both"),
        ("paper", "scipy SLSQP + FD, jcor's cost", scipy_fd, "none"),
        ("consistent", "scipy SLSQP + FD, jcor's cost", scipy_fd, "time"),
    ]
    for model, baseline_name, baseline, judged in cases:
        jcor_nlopt(markers, model)  # warm-up (imports, caches)
        t_j, (x_j, n_j) = timed(jcor_nlopt, markers, model, repeats=args.repeats)
        t_s, (x_s, n_s) = timed(baseline, markers, model, repeats=max(3, args.repeats // 2))
        med_j, med_s = np.median(t_j), np.median(t_s)
        ratio = med_s / med_j
        met = {
            "both": bool(ratio >= TARGET_SPEEDUP and med_j < TARGET_MS),
            "time": bool(med_j < TARGET_MS),
            "none": None,
        }[judged]
        agree = float(np.abs(x_j - x_s).max())
        err = float(np.abs(x_j - truth).max())
        rows.append(
            [
                model,
                f"{med_j:.1f} ({t_j.min():.1f}–{t_j.max():.1f})",
                f"{n_j}",
                baseline_name,
                f"{med_s:.1f} ({t_s.min():.1f}–{t_s.max():.1f})",
                f"{n_s}",
                f"{ratio:.1f}×",
                f"{agree:.1e}",
                f"{err:.3f}",
                {True: "met", False: "missed", None: "(information)"}[met]
                + (" (< 20 ms only)" if judged == "time" else ""),
            ]
        )
        raw["models"][f"{model}: {baseline_name}"] = {
            "jcor_ms": t_j.tolist(),
            "baseline_ms": t_s.tolist(),
            "jcor_evaluations": n_j,
            "baseline_evaluations": n_s,
            "speedup": ratio,
            "max_abs_difference_mm": agree,
            "max_abs_error_vs_truth_mm": err,
            "target_met": met,
        }
    # all four fingers of one trial, each in its own plane (no baseline: the time target only)
    planes, geo = four_finger_markers(args.frames, np.random.default_rng(8))
    truth4 = np.concatenate([np.r_[geo[str(n)]["d_mm"], geo[str(n)]["L_mm"]] for n in planes])
    four_fingers(planes)  # warm-up
    t_4, (x_4, n_4) = timed(four_fingers, planes, repeats=args.repeats)
    med_4 = float(np.median(t_4))
    met_4 = bool(med_4 < TARGET_FOUR_MS)
    err_4 = float(np.abs(x_4 - truth4).max())
    rows.append(
        [
            "consistent, four fingers (2-5)",
            f"{med_4:.1f} ({t_4.min():.1f}–{t_4.max():.1f})",
            f"{n_4}",
            "—",
            "—",
            "—",
            "—",
            "—",
            f"{err_4:.3f}",
            ("met" if met_4 else "missed") + f" (< {TARGET_FOUR_MS:g} ms)",
        ]
    )
    raw["four_fingers"] = {
        "jcor_ms": t_4.tolist(),
        "evaluations": n_4,
        "max_abs_error_vs_truth_mm": err_4,
        "target_ms": TARGET_FOUR_MS,
        "target_met": met_4,
    }
    header = [
        "model",
        "jcor nlopt, analytic grad (ms)",
        "evals",
        "baseline",
        "baseline (ms)",
        "evals",
        "speed-up",
        "max |Δx| (mm)",
        "max error vs truth (mm)",
        f"target ≥{TARGET_SPEEDUP:g}× and <{TARGET_MS:g} ms",
    ]
    table = markdown_table(header, rows)
    print(table)
    if not args.no_record:
        body = (
            f"`python -m benchmarks.bench_estimate`: one {args.frames}-frame flexion trial "
            "(0→70/100/80°, 0.1 mm noise), median (min–max) of "
            f"{args.repeats} runs for jcor and {max(3, args.repeats // 2)} for the baseline.\n\n"
            f"{machine_line(raw['machine'])}\n\n{table}\n\n"
            "The error vs truth of the `paper` model is its documented bias (docs/method.md), not "
            "solver error; both solvers agree on it. The four-finger row fits digits 2-5 of the "
            "`four_finger` scene's first trial resampled to the same length (0.1 mm noise), each "
            "in its own flexion plane, digit 3 with its MCP centre fixed in the wrist frame; its "
            "error vs truth is the noise's."
        )
        record("bench_estimate", "Joint-centre optimiser", body, raw)
        print("recorded in benchmarks/RESULTS.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
