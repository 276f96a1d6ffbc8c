"""Rig calibration: jcor against OpenCV 5's ``calibrateMultiview`` and aniposelib's
``CameraGroup.calibrate_rows``, side by side on one synthetic four-camera ChArUco capture.

The capture is the synthetic truth of ``synth_render.fixtures``, as in the test suite (four
1280×1024 cameras in a ring, a 9×7 ChArUco board of 60 mm squares, corners projected with
cv2.projectPoints plus 0.1 px noise). Only whole-board views are kept, since
calibrateMultiview needs them; every tool gets the same corners. The pose error is measured
after aligning the gauge (``calib.compare.align_rigs``: a rigid fit to the camera centres and
points along their optical axes). aniposelib runs in its own venv (it pulls a non-headless
OpenCV):

    python -m venv /tmp/anipose-venv && /tmp/anipose-venv/bin/pip install aniposelib
    python -m benchmarks.bench_calib [--frames 150] [--anipose-python /tmp/anipose-venv/bin/python]

Target: pose error no worse than the better of the two others, time within 2× of
OpenCV's.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.record import machine_info, machine_line, markdown_table, record
from calib.board import Board
from calib.calibrate import calibrate_board
from calib.camera import Camera
from calib.compare import calibration_errors
from calib.transform import RigidTransform
from synth_render.fixtures.observations import project_board
from synth_render.fixtures.rigs import ring_cameras

BOARD = "charuco:9x7:60:45:DICT_5X5_100"

ANIPOSE_SCRIPT = r"""
import contextlib, io, json, sys, time
import numpy as np
from aniposelib.boards import Checkerboard
from aniposelib.cameras import Camera, CameraGroup

d = np.load(sys.argv[1])
obs, sizes = d["obs"], d["sizes"]
C, F, N, _ = obs.shape
board = Checkerboard(int(d["cols"]), int(d["rows"]), square_length=float(d["square"]))
cameras = [Camera(name=f"cam{c}", size=tuple(int(v) for v in sizes[c])) for c in range(C)]
group = CameraGroup(cameras)
rows = [
    [
        {"framenum": (0, f), "corners": obs[c, f].reshape(-1, 1, 2).astype(np.float32),
         "ids": np.arange(N).reshape(-1, 1)}
        for f in range(F) if np.isfinite(obs[c, f]).all()
    ]
    for c in range(C)
]
t0 = time.perf_counter()
with contextlib.redirect_stdout(io.StringIO()):
    error = group.calibrate_rows(rows, board, verbose=False)
dt = time.perf_counter() - t0
out = {"time_s": dt, "error": float(error), "cameras": []}
for cam in group.cameras:
    out["cameras"].append({
        "K": np.asarray(cam.get_camera_matrix()).tolist(),
        "dist": np.asarray(cam.get_distortions()).ravel().tolist(),
        "rvec": np.asarray(cam.get_rotation()).ravel().tolist(),
        "tvec": np.asarray(cam.get_translation()).ravel().tolist(),
    })
print(json.dumps(out))
"""


def make_capture(n_frames: int, seed: int):
    rng = np.random.default_rng(seed)
    cams = ring_cameras()
    board = Board.parse(BOARD)
    obs, _ = project_board(cams, board.object_points, n_frames, rng, noise_px=0.1)
    full = np.isfinite(obs).all(axis=(-1, -2))
    obs[~full] = np.nan
    keep = full.any(axis=0)
    return cams, board, obs[:, keep]


def run_jcor(cams, board, obs):
    t0 = time.perf_counter()
    res = calibrate_board(board, obs, [c.size for c in cams], [c.name for c in cams])
    dt = time.perf_counter() - t0
    return dt, res.report.rms_px, list(res.rig.cameras)


def run_opencv(cams, board, obs):
    import cv2

    C, F = obs.shape[:2]
    full = np.isfinite(obs).all(axis=(-1, -2))
    # calibrateMultiview normalises the pattern by its squared size: give it metres
    objp = [(board.object_points / 1000.0).astype(np.float32)] * F
    imgp = [
        [np.where(full[c, f], obs[c, f].T, -1).T.astype(np.float32) for f in range(F)]
        for c in range(C)
    ]
    t0 = time.perf_counter()
    rms, Ks, ds, Rs, Ts = cv2.calibrateMultiview(
        objp,
        imgp,
        [c.size for c in cams],
        full.astype(np.uint8),
        np.zeros(C, np.uint8),
        None,
        None,
        None,
        None,
    )
    dt = time.perf_counter() - t0
    est = []
    for c in range(C):
        R = np.asarray(Rs[c], np.float64)
        R = cv2.Rodrigues(R.reshape(3, 1))[0] if R.size == 3 else R
        T = RigidTransform(R, 1000.0 * np.asarray(Ts[c], np.float64).ravel())
        est.append(
            Camera(
                name=cams[c].name,
                size=cams[c].size,
                K=np.asarray(Ks[c]),
                dist=np.asarray(ds[c]).ravel()[:5],
                cam_from_world=T,
            )
        )
    return dt, float(rms), est


def run_anipose(cams, board, obs, python: str):
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "obs.npz"
        np.savez(
            data,
            obs=obs,
            sizes=np.array([c.size for c in cams]),
            cols=board.cols - 1,
            rows=board.rows - 1,
            square=board.square_mm,
        )
        script = Path(tmp) / "run_anipose.py"
        script.write_text(ANIPOSE_SCRIPT)
        proc = subprocess.run(
            [python, str(script), str(data)],
            capture_output=True,
            text=True,
            check=False,
            timeout=3600,
        )
    if proc.returncode != 0:
        raise RuntimeError(f"aniposelib failed: {proc.stderr.strip()[-2000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    est = []
    for c, cam in enumerate(out["cameras"]):
        d = np.zeros(5)
        d[: len(cam["dist"])] = cam["dist"][:5]
        T = RigidTransform.from_rvec(np.array(cam["rvec"]), np.array(cam["tvec"]))
        est.append(
            Camera(
                name=cams[c].name, size=cams[c].size, K=np.array(cam["K"]), dist=d, cam_from_world=T
            )
        )
    return out["time_s"], out["error"], est


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3, help="timing repeats for jcor and OpenCV")
    ap.add_argument("--anipose-python", default="/tmp/anipose-venv/bin/python")
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args(argv)
    cams, board, obs = make_capture(args.frames, args.seed)
    n_views = int(np.isfinite(obs).all(axis=(-1, -2)).sum())
    rows, raw = [], {"frames": int(obs.shape[1]), "views": n_views, "methods": {}}
    methods = [
        ("jcor (pycolmap BA)", lambda: run_jcor(cams, board, obs)),
        ("OpenCV calibrateMultiview", lambda: run_opencv(cams, board, obs)),
    ]
    if Path(args.anipose_python).exists():
        methods.append(
            (
                "aniposelib calibrate_rows",
                lambda: run_anipose(cams, board, obs, args.anipose_python),
            )
        )
    else:
        print(f"aniposelib skipped: {args.anipose_python} not found", file=sys.stderr)
    for name, fn in methods:
        repeats = 1 if name.startswith("aniposelib") else args.repeats
        times = []
        for _ in range(repeats):
            dt, rms, est = fn()
            times.append(dt)
        err = calibration_errors(est, cams)
        rot = np.array([e.rotation_deg for e in err])
        pos = np.array([e.position_mm for e in err])
        f_err = max(abs(e.K[0, 0] / t.K[0, 0] - 1) for e, t in zip(est, cams, strict=True))
        t_med = float(np.median(times))
        spread = 0.5 * (max(times) - min(times))
        rows.append(
            [
                name,
                f"{t_med:.2f} ± {spread:.2f}",
                f"{rms:.3f}",
                f"{rot.max():.3f}",
                f"{pos.max():.2f}",
                f"{100 * f_err:.3f}",
            ]
        )
        raw["methods"][name] = {
            "time_s": times,
            "rms_px": rms,
            "rotation_deg": rot.tolist(),
            "position_mm": pos.tolist(),
            "focal_rel": f_err,
        }
        print(" | ".join(rows[-1]), flush=True)
    info = machine_info()
    raw["machine"] = info
    body = (
        f"`python -m benchmarks.bench_calib --frames {args.frames}`: four 1280×1024 cameras, "
        f"{board.spec} board, {obs.shape[1]} frames ({n_views} whole-board views), 0.1 px "
        "noise, same corners for every tool. Pose errors are the worst camera after a rigid "
        "gauge alignment; RMS is each tool's own reprojection figure (px; aniposelib reports "
        "its own error on a subsample of points with a robust loss, not an RMS, and models "
        "only k1/k2, so its figure is not comparable). Time: median of "
        f"{args.repeats} runs ± half the range (aniposelib: one run).\n\n"
        f"{machine_line(info)}\n\n"
        + markdown_table(
            ["method", "time s", "RMS px", "rotation err °", "position err mm", "focal err %"], rows
        )
    )
    if not args.no_record:
        record("bench_calib", "Rig calibration", body, raw)
    print(body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
