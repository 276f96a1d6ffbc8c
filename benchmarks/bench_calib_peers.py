"""Calibration under more pixel noise: jcor's ``calibrate_board`` against OpenCV 5's
``calibrateMultiview`` (and aniposelib's ``calibrate_rows``) at 0.1-0.3 px corner noise.

``benchmarks.bench_calib`` compares the three tools at 0.1 px. This sweep reuses its
runners on the same kind of capture (four 1280×1024 cameras in a ring, a 9×7 ChArUco board of
60 mm squares, whole-board views only, corners from cv2.projectPoints plus Gaussian noise) at
several noise levels, to show how each tool's pose and focal error grow with noise.
aniposelib runs in the peer venv, once, at the largest noise (it takes a minute or more).

    python -m benchmarks.bench_calib_peers [--frames 150] [--noise 0.1,0.2,0.3] [--repeats 3]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from benchmarks.record import machine_info, machine_line, markdown_table, record

TITLE = "Calibration against pixel noise"


def make_capture(n_frames: int, noise_px: float, seed: int):
    """As ``bench_calib.make_capture``, with the noise as a parameter."""
    from benchmarks.bench_calib import BOARD
    from calib.board import Board
    from synth_render.fixtures.observations import project_board
    from synth_render.fixtures.rigs import ring_cameras

    rng = np.random.default_rng(seed)
    cams = ring_cameras()
    board = Board.parse(BOARD)
    obs, _ = project_board(cams, board.object_points, n_frames, rng, noise_px=noise_px)
    full = np.isfinite(obs).all(axis=(-1, -2))
    obs[~full] = np.nan
    keep = full.any(axis=0)
    return cams, board, obs[:, keep]


def run(n_frames: int, noises, repeats: int, anipose_python: str | None, seed: int = 3) -> dict:
    from benchmarks.bench_calib import run_anipose, run_jcor, run_opencv
    from calib.compare import calibration_errors

    out = {"frames": n_frames, "repeats": repeats, "cases": []}
    for noise in noises:
        cams, board, obs = make_capture(n_frames, noise, seed)
        methods = [
            ("jcor (pycolmap BA)", run_jcor, (), repeats),
            ("OpenCV calibrateMultiview", run_opencv, (), repeats),
        ]
        if anipose_python and noise == max(noises):
            methods.append(("aniposelib calibrate_rows", run_anipose, (anipose_python,), 1))
        for name, fn, extra, reps in methods:
            times = []
            try:
                for _ in range(reps):
                    dt, rms, est = fn(cams, board, obs, *extra)
                    times.append(dt)
            except Exception as exc:  # a peer that fails is reported, not fatal
                out["cases"].append({"noise_px": noise, "method": name, "error": str(exc)[:300]})
                continue
            err = calibration_errors(est, cams)
            f_err = max(abs(e.K[0, 0] / t.K[0, 0] - 1) for e, t in zip(est, cams, strict=True))
            out["cases"].append(
                {
                    "noise_px": noise,
                    "method": name,
                    "views": int(np.isfinite(obs).all(axis=(-1, -2)).sum()),
                    "time_s": times,
                    "rms_px": float(rms),
                    "rotation_deg": max(e.rotation_deg for e in err),
                    "position_mm": max(e.position_mm for e in err),
                    "focal_rel": float(f_err),
                }
            )
    return out


def table(raw: dict) -> str:
    rows = []
    for c in raw["cases"]:
        if "error" in c:
            rows.append([f"{c['noise_px']:.2f}", c["method"], "–", "–", "–", "–", "–", c["error"]])
            continue
        t = np.asarray(c["time_s"])
        rows.append(
            [
                f"{c['noise_px']:.2f}",
                c["method"],
                f"{np.median(t):.2f} ± {0.5 * (t.max() - t.min()):.2f}",
                f"{c['rms_px']:.3f}",
                f"{c['rotation_deg']:.3f}",
                f"{c['position_mm']:.2f}",
                f"{100 * c['focal_rel']:.3f}",
                "",
            ]
        )
    return markdown_table(
        [
            "noise px",
            "method",
            "time s",
            "RMS px",
            "rotation err ° (worst camera)",
            "position err mm",
            "focal err %",
            "note",
        ],
        rows,
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--noise", default="0.1,0.2,0.3", help="comma-separated px")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="40 frames, 0.3 px, no aniposelib")
    ap.add_argument("--no-anipose", action="store_true")
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args(argv)
    noises = [float(v) for v in args.noise.split(",")]
    if args.quick:
        args.frames, args.repeats, noises = min(args.frames, 40), min(args.repeats, 1), [0.3]
    anipose = None
    if not (args.quick or args.no_anipose):
        from benchmarks.peers import ensure_peers

        peers = ensure_peers()
        anipose = str(peers.python) if peers.available("aniposelib") else None
    raw = run(args.frames, noises, args.repeats, anipose)
    raw["machine"] = machine_info()
    tab = table(raw)
    print(tab)
    ani = (
        "aniposelib once at the largest noise"
        if anipose
        else "aniposelib not run (--quick, --no-anipose or peer unavailable)"
    )
    body = (
        f"`python -m benchmarks.bench_calib_peers --frames {args.frames} --noise "
        f"{','.join(str(n) for n in noises)} --repeats {args.repeats}`: the capture of "
        f"`bench_calib` ({args.frames} board frames drawn, whole-board views kept) at each "
        f"corner noise; errors after a rigid gauge alignment, worst camera; {ani}. Time: "
        "median ± half the range.\n\n"
        f"{machine_line(raw['machine'])}\n\n{tab}\n"
    )
    if not args.no_record:
        record("bench_calib_peers", TITLE, body, raw)
    return 0


if __name__ == "__main__":
    sys.exit(main())
