"""Triangulation: jcor's ``calib.triangulate`` against aniposelib's ``CameraGroup.triangulate``,
Pose2Sim's ``weighted_triangulation`` and OpenCV's ``cv2.triangulatePoints`` (two views), on
the same observations, in one run.

Truth: N points uniform in a 200 mm cube at the centre of four 1280×1024 cameras ~1 m away
(with lens distortion), projected with the true cameras (cv2 convention), plus Gaussian pixel
noise. Every method starts from the same distorted pixels and includes its own undistortion
in the timed work. aniposelib runs in the peer venv (``benchmarks.peers``) as a subprocess on
the same arrays; its first call (jax compilation) is not timed. Pose2Sim runs in its own venv
(``benchmarks.peers.ensure_pose2sim``) when that exists.

    python -m benchmarks.bench_triangulate [--points 100000] [--noise 0.1] [--repeats 5]
"""

from __future__ import annotations

import argparse
import logging
import sys

import numpy as np

from benchmarks.peers import ensure_peers, ensure_pose2sim, run_peer
from benchmarks.record import machine_info, machine_line, markdown_table, record
from benchmarks.timing import Timing, fmt_ratio, one_cv2_thread, timed

log = logging.getLogger(__name__)

TITLE = "Triangulation against aniposelib, Pose2Sim and OpenCV"

ANIPOSE_SCRIPT = r"""
import sys, time
import numpy as np
from aniposelib.cameras import Camera, CameraGroup

d = np.load(sys.argv[1])
cams = [Camera(matrix=d["K"][c], dist=d["dist"][c], size=tuple(int(v) for v in d["sizes"][c]),
               rvec=d["rvec"][c], tvec=d["tvec"][c], name=f"cam{c}")
        for c in range(d["K"].shape[0])]
group = CameraGroup(cams)
obs = d["obs"]
repeats = int(d["repeats"])
per_call = int(d["per_call"])
frames = int(d["frames"])


def per_frame(fast):
    return np.concatenate([
        group.triangulate(obs[:, k * per_call:(k + 1) * per_call], undistort=True, fast=fast)
        for k in range(frames)
    ])


out = {}
for label, fast in (("default", False), ("fast", True)):
    t0 = time.perf_counter()
    X = group.triangulate(obs, undistort=True, fast=fast)  # first call: jax compilation
    out[label + "_first_s"] = time.perf_counter() - t0
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        X = group.triangulate(obs, undistort=True, fast=fast)
        runs.append(time.perf_counter() - t0)
    out[label + "_runs_s"] = np.array(runs)
    out[label + "_points"] = np.asarray(X, float)
    per_frame(fast)  # compile for the small shape
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        Xf = per_frame(fast)
        runs.append(time.perf_counter() - t0)
    out[label + "_frame_runs_s"] = np.array(runs)
    out[label + "_frame_points"] = np.asarray(Xf, float)
np.savez(sys.argv[2], **out)
"""

POSE2SIM_SCRIPT = r"""
import sys, time
import numpy as np
import cv2
from Pose2Sim.common import weighted_triangulation

d = np.load(sys.argv[1])
C = d["K"].shape[0]
obs = d["obs"]
n_batch, repeats = int(d["n_batch"]), int(d["repeats"])
per_call, frames = int(d["per_call"]), int(d["frames"])
# As Pose2Sim's triangulation does with undistort_points: undistort to the optimal new camera
# matrix, and project with P = optim_K [R | t] (Pose2Sim.common.computeP(undistort=True)).
optK, P = [], []
for c in range(C):
    size = [int(v) for v in d["sizes"][c]]
    K2 = cv2.getOptimalNewCameraMatrix(d["K"][c], d["dist"][c], size, 1, size)[0]
    R = cv2.Rodrigues(d["rvec"][c])[0]
    optK.append(K2)
    P.append(np.block([K2, np.zeros((3, 1))]) @ np.block([[R, d["tvec"][c].reshape(3, 1)],
                                                        [np.zeros(3), 1.0]]))


def triangulate(sel):
    und = [cv2.undistortPoints(obs[c, sel].reshape(-1, 1, 2), d["K"][c], d["dist"][c], None,
                               optK[c]).reshape(-1, 2) for c in range(C)]
    like = np.ones(C)
    return np.array([weighted_triangulation(P, [u[n, 0] for u in und], [u[n, 1] for u in und],
                                            like)[:3] for n in range(und[0].shape[0])])


def per_frame():
    return np.concatenate([triangulate(slice(k * per_call, (k + 1) * per_call))
                           for k in range(frames)])


out = {}
for label, fn in (("batch", lambda: triangulate(slice(0, n_batch))), ("frame", per_frame)):
    fn()
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        X = fn()
        runs.append(time.perf_counter() - t0)
    out[label + "_runs_s"] = np.array(runs)
    out[label + "_points"] = X
np.savez(sys.argv[2], **out)
"""
POSE2SIM_BATCH = 5000  # Pose2Sim triangulates point by point in Python: time a subset


def make_observations(n_points: int, noise_px: float, seed: int):
    """The rig (4 cameras), (N, 3) truth in mm and (C, N, 2) noisy distorted pixels."""
    from synth_render.fixtures.rigs import four_camera_rig

    rng = np.random.default_rng(seed)
    rig = four_camera_rig(size=(1280, 1024), f_px=1800.0)
    X = rng.uniform(-100.0, 100.0, size=(n_points, 3))
    px = np.stack([cam.project(X) for cam in rig.cameras])
    px = px + rng.normal(0.0, noise_px, px.shape)
    return rig, X, px


def _jcor(cams, px, refine: bool):
    from calib.triangulate import ViewGeometry, triangulate

    xy = np.stack([cam.undistort(p) for cam, p in zip(cams, px, strict=True)])
    return triangulate(ViewGeometry.from_cameras(cams), xy, refine=refine).points


def _opencv_two_views(cams, px):
    import cv2

    pts = []
    for cam, p in zip(cams[:2], px[:2], strict=True):
        u = cv2.undistortPoints(p.reshape(-1, 1, 2), cam.K, cam.dist).reshape(-1, 2)
        pts.append(u.T)
    P = [cam.cam_from_world.matrix[:3] for cam in cams[:2]]
    Xh = cv2.triangulatePoints(P[0], P[1], pts[0], pts[1])
    return (Xh[:3] / Xh[3]).T


def _errors(est: np.ndarray, truth: np.ndarray) -> tuple[float, float, float]:
    e = np.linalg.norm(est - truth, axis=1)
    ok = np.isfinite(e)
    return float(np.sqrt(np.mean(e[ok] ** 2))), float(np.max(e[ok])), float(ok.mean())


PER_CALL = 7  # points per call in the per-frame mode: one hand's markers, as the pipeline calls


def _per_frame(fn, cams, px, frames: int):
    return np.concatenate(
        [fn(cams, px[:, k * PER_CALL : (k + 1) * PER_CALL]) for k in range(frames)]
    )


def run(
    points: int,
    noise_px: float,
    repeats: int,
    frames: int,
    seed: int = 11,
    peers=None,
    pose2sim=None,
):
    """All methods on one set of observations (see :func:`_run`), OpenCV on one thread."""
    with one_cv2_thread():
        return _run(points, noise_px, repeats, frames, seed, peers, pose2sim)


def _run(
    points: int,
    noise_px: float,
    repeats: int,
    frames: int,
    seed: int = 11,
    peers=None,
    pose2sim=None,
):
    """All methods on one set of observations; returns the raw figures.

    Two modes: ``batch`` triangulates all ``points`` in one call; ``per frame`` makes
    ``frames`` calls of 7 points each (the first ``7 · frames`` points), as a reconstruction
    does frame by frame.
    """
    rig, X, px = make_observations(points, noise_px, seed)
    cams = list(rig.cameras)
    n_frame_pts = PER_CALL * frames
    methods: dict[str, dict] = {}

    def add(name, views, mode, timing: Timing | None, est, note="", n=None):
        entry = {"method": name, "views": views, "mode": mode, "note": note}
        if n is None:
            n = points if mode == "batch" else n_frame_pts
        if timing is not None:
            rms, mx, frac = _errors(est, X[: len(est)])
            rate, spread = timing.rate(n)
            entry.update(
                runs_s=list(timing.runs_s),
                points_per_s=rate,
                points_per_s_spread=spread,
                rms_mm=rms,
                max_mm=mx,
                triangulated=frac,
            )
        methods[f"{name} | {views} views | {mode}"] = entry

    jcor_gn = lambda c, p: _jcor(c, p, True)  # noqa: E731
    jcor_dlt = lambda c, p: _jcor(c, p, False)  # noqa: E731
    local = [
        ("jcor triangulate (DLT + Gauss-Newton)", 4, jcor_gn, slice(None)),
        ("jcor triangulate_dlt only", 4, jcor_dlt, slice(None)),
        ("jcor triangulate (DLT + Gauss-Newton)", 2, jcor_gn, slice(0, 2)),
        ("OpenCV undistortPoints + triangulatePoints", 2, _opencv_two_views, slice(0, 2)),
    ]
    for name, views, fn, sel in local:
        t, est = timed(fn, cams[sel], px[sel], repeats=repeats)
        add(name, views, "batch", t, est)
        t, est = timed(_per_frame, fn, cams[sel], px[sel], frames, repeats=repeats)
        add(name, views, "per frame", t, est)

    peers = peers or ensure_peers()
    names = ("aniposelib triangulate", "aniposelib triangulate(fast=True)")
    if peers.available("aniposelib"):
        try:
            out = run_peer(
                peers,
                ANIPOSE_SCRIPT,
                {
                    "K": np.stack([c.K for c in cams]),
                    "dist": np.stack([c.dist for c in cams]),
                    "rvec": np.stack([c.cam_from_world.rvec for c in cams]),
                    "tvec": np.stack([c.cam_from_world.translation for c in cams]),
                    "sizes": np.array([c.size for c in cams]),
                    "obs": px,
                    "repeats": repeats,
                    "per_call": PER_CALL,
                    "frames": frames,
                },
            )
            for label, name in zip(("default", "fast"), names, strict=True):
                t = Timing(tuple(float(v) for v in out[f"{label}_runs_s"]))
                note = f"first call {out[f'{label}_first_s']:.2f} s (jit), not timed"
                add(name, 4, "batch", t, out[f"{label}_points"], note)
                t = Timing(tuple(float(v) for v in out[f"{label}_frame_runs_s"]))
                add(name, 4, "per frame", t, out[f"{label}_frame_points"])
        except RuntimeError as exc:
            for name in names:
                for mode in ("batch", "per frame"):
                    add(name, 4, mode, None, None, f"peer unavailable: {exc}")
    else:
        for name in names:
            for mode in ("batch", "per frame"):
                add(name, 4, mode, None, None, f"peer unavailable: {peers.reason('aniposelib')}")
    p2s = pose2sim or ensure_pose2sim()
    name = "Pose2Sim weighted_triangulation"
    common = {
        "K": np.stack([c.K for c in cams]),
        "dist": np.stack([c.dist for c in cams]),
        "rvec": np.stack([c.cam_from_world.rvec for c in cams]),
        "tvec": np.stack([c.cam_from_world.translation for c in cams]),
        "sizes": np.array([c.size for c in cams]),
        "obs": px,
        "repeats": repeats,
        "per_call": PER_CALL,
        "frames": frames,
    }
    n_batch = min(points, POSE2SIM_BATCH)
    if p2s.available("pose2sim"):
        try:
            out = run_peer(p2s, POSE2SIM_SCRIPT, {**common, "n_batch": n_batch})
            t = Timing(tuple(float(v) for v in out["batch_runs_s"]))
            note = f"first {n_batch:,} points (a Python loop per point)"
            add(name, 4, "batch", t, out["batch_points"], note, n=n_batch)
            t = Timing(tuple(float(v) for v in out["frame_runs_s"]))
            add(name, 4, "per frame", t, out["frame_points"])
        except RuntimeError as exc:
            for mode in ("batch", "per frame"):
                add(name, 4, mode, None, None, f"peer unavailable: {exc}")
    else:
        for mode in ("batch", "per frame"):
            add(name, 4, mode, None, None, f"peer unavailable: {p2s.reason('pose2sim')}")
    return {
        "points": points,
        "frames": frames,
        "points_per_call": PER_CALL,
        "noise_px": noise_px,
        "repeats": repeats,
        "methods": methods,
        "peer_versions": peers.versions,
        "pose2sim_versions": p2s.versions,
    }


HEADER = [
    "method",
    "views",
    "mode",
    "points/s (1 core)",
    "RMS error mm",
    "max error mm",
    "triangulated %",
    "jcor's speed ÷ this (same mode)",
    "note",
]


def table(raw: dict) -> str:
    ms = raw["methods"]
    rows = []
    for m in ms.values():
        ref = ms[f"jcor triangulate (DLT + Gauss-Newton) | 4 views | {m['mode']}"]
        if "points_per_s" not in m:
            rows.append([m["method"], str(m["views"]), m["mode"], *["–"] * 5, m["note"]])
            continue
        rows.append(
            [
                m["method"],
                str(m["views"]),
                m["mode"],
                f"{m['points_per_s']:,.0f} ± {m['points_per_s_spread']:,.0f}",
                f"{m['rms_mm']:.4f}",
                f"{m['max_mm']:.3f}",
                f"{100 * m['triangulated']:.1f}",
                fmt_ratio(ref["points_per_s"] / m["points_per_s"]),
                m["note"],
            ]
        )
    return markdown_table(HEADER, rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--noise", type=float, default=0.1, help="pixel noise sd")
    ap.add_argument("--frames", type=int, default=1000, help="calls in the per-frame mode")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="20,000 points, 200 frames, 3 repeats")
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        args.points, args.repeats = min(args.points, 20_000), min(args.repeats, 3)
        args.frames = min(args.frames, 200)
    args.frames = min(args.frames, args.points // PER_CALL)
    raw = run(args.points, args.noise, args.repeats, args.frames)
    raw["machine"] = machine_info()
    tab = table(raw)
    print(tab)
    body = (
        f"`python -m benchmarks.bench_triangulate --points {args.points} --noise {args.noise} "
        f"--frames {args.frames} --repeats {args.repeats}`: {args.points:,} points uniform in "
        "a 200 mm cube seen by "
        f"four 1280×1024 cameras ~1 m away (with lens distortion), {args.noise} px noise; the "
        "same distorted pixels for every method, undistortion included in the time. "
        "Points per second: median of the repeats ± half the range, OpenCV and numpy on one "
        "thread (aniposelib's jax as it comes). Two-view rows use cameras 0 and 1 only. Mode "
        f"*batch*: all points in one call; *per frame*: {args.frames} calls of {PER_CALL} "
        "points, as a reconstruction calls it frame by frame.\n\n"
        f"{machine_line(raw['machine'])} Peer venv: "
        + ", ".join(f"{k} {v}" for k, v in raw["peer_versions"].items())
        + "; Pose2Sim venv: "
        + (", ".join(f"{k} {v}" for k, v in raw["pose2sim_versions"].items()) or "none")
        + f".\n\n{tab}\n"
    )
    if not args.no_record:
        record("bench_triangulate", TITLE, body, raw)
    return 0


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    sys.exit(main())
