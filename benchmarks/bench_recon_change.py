"""The reconstruction before and after a code change, timed in the same run on the same captures.

The base revision (default ``24173ca``, the code before the per-view handling of partly covered
markers: the coverage and circle-fit blob measurement ``DetectOptions(fit="auto")`` and the
per-view outlier, shared-blob and oversized-blob checks of the matching) is checked out into a
temporary git worktree, removed at the end (``git worktree add --detach``). The current code is
the working tree's ``jcor``, ``calib`` and ``recon``, copied when the benchmark starts so that
edits made meanwhile do not change it (``--current REV``: a second worktree of REV instead).
``recon.pipeline.reconstruct`` then runs on the same capture folders with the base code and with
the current code, each run in a subprocess of its own whose ``PYTHONPATH`` is that tree (the
subprocess prints the ``recon`` it imported, and refuses to run from any other tree). Base and
current alternate within every repeat (base first in even repeats, current first in odd ones),
so that other work on the shared cores slows both alike.

Two captures, written once to a temporary folder with the rig file beside:

1. clean: the capture of ``benchmarks.bench_chain.make_capture`` (same rig, marker set and
   motion, drawn a chunk of frames at a time), the paper's 7-marker hand as anti-aliased discs
   (exact area coverage, no renderer) seen by four 1280×1024 cameras, as PNGs;
2. skinned: the shipped scene ``skinned`` (skin hiding markers, sensor noise 1.5, blur 0.6)
   rendered with pyrender, trial only, one flexion cycle over the benchmark's frames at 120 Hz,
   reconstructed with the rendered true rig; many blobs there are partly covered by skin and
   take the slow measurement.

Each run is the whole of ``reconstruct`` (reading the PNGs, detection, matching,
triangulation, tracking, labelling, gap filling) with 2 workers; wall time per capture is the
median of the repeats ± half the range. The same runs' CPU seconds (the subprocess and its
detection workers, start and imports left out) are shown beside: on shared cores they do not
count the time spent waiting for a core. The 3D error is that of the measured (unfilled)
samples against the true marker centres.

    python -m benchmarks.bench_recon_change [--base REV] [--repeats 3] [--frames 240]
        [--current REV] [--no-skinned] [--no-record]

Target: current ÷ base ≤ 1.3× on every capture.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.record import machine_info, machine_line, markdown_table, record
from benchmarks.timing import Timing

TITLE = "Reconstruction before and after a change, same run"
NAME = "bench_recon_change"
DEFAULT_BASE = "24173ca"
TARGET_RATIO = 1.3
REPO = Path(__file__).resolve().parents[1]
CODES = ("base", "current")
CLEAN = "clean discs (bench_chain), PNG"
SKINNED = "skinned scene (pyrender, noise 1.5, blur 0.6), PNG"
WORKERS = 2

# Run in a subprocess with PYTHONPATH = one tree: argv = tree, capture, rig, output stem.
CHILD = r"""
import json, resource, sys, time
from pathlib import Path
tree, capture, rig, out = (Path(a) for a in sys.argv[1:5])
import numpy as np
import cv2
import recon
import recon.pipeline
from recon.options import ReconOptions
source = Path(recon.__file__).resolve()
if tree.resolve() not in source.parents:
    sys.exit(f"recon imported from {source}, not from the tree {tree}")
print(f"recon from {source}", flush=True)
cv2.setNumThreads(1)
opts = ReconOptions(progress=False, workers=int(sys.argv[5]))
u = resource.getrusage(resource.RUSAGE_SELF)
cpu_before = u.ru_utime + u.ru_stime
t0 = time.perf_counter()
res = recon.pipeline.reconstruct(str(capture), str(rig), None, opts)
seconds = time.perf_counter() - t0
np.savez(str(out) + ".npz", names=np.array(res.measured.markers, dtype=str),
         measured=res.measured.positions, trajectory=res.trajectory.positions)
Path(str(out) + ".json").write_text(json.dumps(
    {"seconds": seconds, "cpu_before_s": cpu_before, "recon": str(source),
     "frames": int(res.measured.positions.shape[0])}))
"""


# --- the two trees -----------------------------------------------------------------------


def _git(*args: str, cwd: Path = REPO) -> str:
    out = subprocess.run(
        ["git", "-C", str(cwd), *args], capture_output=True, text=True, check=False
    )
    if out.returncode != 0:
        raise RuntimeError(f"git {' '.join(args)} failed: {out.stderr.strip()}")
    return out.stdout.rstrip()


@contextlib.contextmanager
def worktree(rev: str, path: Path):
    """``rev`` checked out (detached) into a git worktree at ``path``; removed on exit.

    Yields the full commit hash.
    """
    try:
        full = _git("rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}")
    except RuntimeError:
        raise RuntimeError(
            f"{rev!r} is not a commit of {REPO}: give a revision that git log shows"
        ) from None
    _git("worktree", "add", "--detach", str(path), full)
    try:
        yield full
    finally:
        try:
            _git("worktree", "remove", "--force", str(path))
        except RuntimeError:
            shutil.rmtree(path, ignore_errors=True)
            _git("worktree", "prune")


CODE_PACKAGES = ("jcor", "calib", "recon")


def snapshot_working_tree(path: Path) -> dict:
    """Copy the working tree's code (``jcor``, ``calib``, ``recon``) to ``path`` as it is now.

    Edits made to the checkout while the benchmark runs then do not change what "current"
    times. Returns HEAD and the code files that differ from it.
    """
    for pkg in CODE_PACKAGES:
        shutil.copytree(REPO / pkg, path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    changed = _git("status", "--porcelain", "--", *CODE_PACKAGES).splitlines()
    return {"rev": _git("rev-parse", "HEAD"), "changed": [line[3:] for line in changed if line]}


def run_child(tree: Path, capture: Path, rig: Path, out: Path, workers: int = WORKERS) -> dict:
    """One ``reconstruct`` of ``capture`` with the code of ``tree``, in its own process.

    Returns the wall seconds of the call, its CPU seconds (``cpu_s``: the child's and its
    worker processes', less what the child spent before the call: starting and importing), the
    ``recon`` it imported, and its measured positions.
    """
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1")
    args = [sys.executable, "-c", CHILD, str(tree), str(capture), str(rig), str(out), str(workers)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(args, cwd=tree, env=env, capture_output=True, text=True, check=False)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        tail = "\n".join(proc.stderr.strip().splitlines()[-15:])
        raise RuntimeError(f"reconstruct with the code of {tree} failed:\n{tail}")
    info = json.loads(Path(f"{out}.json").read_text())
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    info["cpu_s"] = cpu - info["cpu_before_s"]
    with np.load(f"{out}.npz") as z:
        info["names"] = [str(n) for n in z["names"]]
        info["measured"] = z["measured"]
    print(proc.stdout.strip(), flush=True)
    return info


# --- the captures -----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class CaptureCase:
    """A capture folder, its rig file and the true marker centres (T, M, 3) mm by name."""

    folder: Path
    rig: Path
    names: tuple[str, ...]
    truth: np.ndarray

    @property
    def n_frames(self) -> int:
        return int(self.truth.shape[0])


def clean_capture(root: Path, n_frames: int, chunk: int = 24) -> CaptureCase:
    """bench_chain's disc capture as PNGs in ``root/capture``, ``root/rig.toml`` beside."""
    import cv2

    from benchmarks.bench_chain import SIZE
    from calib.rigfile import write_rig
    from recon.markerset import default_markerset
    from synth_render.fixtures.hands import hand_motion
    from synth_render.fixtures.images import disc_frames
    from synth_render.fixtures.rigs import four_camera_rig

    # the same rig, marker set and motion as bench_chain.make_capture, drawn a chunk at a time
    rig = four_camera_rig(size=SIZE, f_px=1800.0)
    ms = default_markerset()
    X = hand_motion(ms, n_frames)
    folder = root / "capture"
    for k0 in range(0, n_frames, chunk):
        for name, imgs in disc_frames(rig, X[k0 : k0 + chunk], ms.diameters_mm).items():
            (folder / name).mkdir(parents=True, exist_ok=True)
            for k, img in enumerate(imgs, start=k0):
                path = folder / name / f"f{k:04d}.png"
                if not cv2.imwrite(str(path), img):
                    raise RuntimeError(f"could not write {path}")
    rig_path = write_rig(root / "rig.toml", rig)
    return CaptureCase(folder, rig_path, tuple(ms.markers), np.asarray(X, float))


def skinned_capture(root: Path, n_frames: int, rate_hz: float = 120.0) -> CaptureCase:
    """The shipped ``skinned`` scene, trial only, one flexion cycle of ``n_frames`` frames."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    from recon.formats import read_trajectory
    from synth_render.capture import render_capture
    from synth_render.scene import CaptureSpec, load_scene, scene_path

    scene = load_scene(scene_path("skinned"))
    motion = dataclasses.replace(
        scene.motion, rate_hz=rate_hz, cycles=1, cycle_s=n_frames / rate_hz
    )
    captures = CaptureSpec(trial=True, board_frames=0, wand_frames=0, static_frames=0)
    scene = dataclasses.replace(scene, motion=motion, captures=captures)
    cap = render_capture(scene, root)
    truth = read_trajectory(cap.markers_c3d)
    return CaptureCase(cap.trial, cap.rig, tuple(truth.markers), np.asarray(truth.positions, float))


# --- scoring ----------------------------------------------------------------------------


def errors_vs_truth(names, measured: np.ndarray, case: CaptureCase) -> dict:
    """3D RMS and maximum error of the measured samples, mm, and the fraction measured."""
    if measured.shape[0] != case.n_frames:
        raise RuntimeError(
            f"{case.folder}: reconstructed {measured.shape[0]} frames, the truth has "
            f"{case.n_frames}"
        )
    index = {n: i for i, n in enumerate(names)}
    err = np.full(case.truth.shape[:2], np.nan)
    for j, name in enumerate(case.names):
        if name in index:
            err[:, j] = np.linalg.norm(measured[:, index[name]] - case.truth[:, j], axis=-1)
    ok = np.isfinite(err)
    if not ok.any():
        return {"rms_mm": float("nan"), "max_mm": float("nan"), "measured_fraction": 0.0}
    return {
        "rms_mm": float(np.sqrt(np.mean(err[ok] ** 2))),
        "max_mm": float(err[ok].max()),
        "measured_fraction": float(ok.mean()),
    }


def ratio(case: dict, key: str = "runs_s") -> float:
    """current ÷ base of the median wall times (``key="cpu_s"``: of the CPU times)."""
    base, cur = (Timing(tuple(case[c][key])).median_s for c in CODES)
    return cur / base if base > 0 else float("inf")


def paired_ratios(case: dict) -> list[float]:
    """current ÷ base of each repeat (the two runs of a repeat ran back to back)."""
    return [c / b for b, c in zip(case["base"]["runs_s"], case["current"]["runs_s"], strict=True)]


HEADER = [
    "capture",
    "code",
    "frames",
    "wall s per capture",
    "frame-sets/s",
    "current ÷ base (medians)",
    "current ÷ base per repeat",
    "CPU s per capture",
    "current ÷ base, CPU",
    "3D RMS mm",
    "3D max mm",
    "measured %",
]


def table(raw: dict) -> str:
    rows = []
    for name, case in raw["captures"].items():
        n = case["frames"]
        for code in CODES:
            m = case[code]
            t, cpu = Timing(tuple(m["runs_s"])), Timing(tuple(m["cpu_s"]))
            if code == "current":
                pr = paired_ratios(case)
                r_text = f"{ratio(case):.2f}×"
                pr_text = f"{np.median(pr):.2f} ± {0.5 * (max(pr) - min(pr)):.2f}"
                cpu_r_text = f"{ratio(case, 'cpu_s'):.2f}×"
            else:
                r_text = pr_text = cpu_r_text = "1 (reference)"
            rows.append(
                [
                    name,
                    f"{code} ({raw['revisions'][code]['rev'][:7]})",
                    str(n),
                    f"{t.median_s:.2f} ± {t.half_range_s:.2f}",
                    t.rate_text(n, 1),
                    r_text,
                    pr_text,
                    f"{cpu.median_s:.2f} ± {cpu.half_range_s:.2f}",
                    cpu_r_text,
                    f"{m['rms_mm']:.4f}",
                    f"{m['max_mm']:.3f}",
                    f"{100 * m['measured_fraction']:.1f}",
                ]
            )
    return markdown_table(HEADER, rows)


def targets(raw: dict) -> list[dict]:
    ratios = {name: ratio(case) for name, case in raw["captures"].items()}
    worst = max(ratios.values())
    value = "; ".join(f"{name}: {r:.2f}×" for name, r in ratios.items())
    return [
        {
            "target": f"current ÷ base ≤ {TARGET_RATIO:g}× on every capture",
            "value": value,
            "met": bool(worst <= TARGET_RATIO),
            "ratio": worst / TARGET_RATIO,
        }
    ]


def targets_table(rows: list[dict]) -> str:
    return markdown_table(
        ["target", "measured", "met", "measured ÷ target"],
        [
            [t["target"], t["value"], "met" if t["met"] else "MISSED", f"{t['ratio']:.2f}"]
            for t in rows
        ],
    )


def load_text(raw: dict) -> str:
    la = raw["load_average"]
    b, a = (", ".join(f"{x:.2f}" for x in la[k]) for k in ("before", "after"))
    return f"Load average (1, 5, 15 min) before: {b}; after: {a}."


# --- the run ----------------------------------------------------------------------------


def run(
    base_rev: str,
    repeats: int,
    n_frames: int,
    skinned: bool = True,
    current_rev: str | None = None,
) -> dict:
    """Time both codes on both captures; ``current_rev`` None: the working tree's code."""
    load_before = os.getloadavg()
    repeats = max(int(repeats), 1)
    raw: dict = {"frames": n_frames, "repeats": repeats, "workers": WORKERS, "captures": {}}
    with tempfile.TemporaryDirectory(prefix="jcor-bench-change-") as tmp_s:
        tmp = Path(tmp_s)
        print("writing the clean capture ...", flush=True)
        cases = {CLEAN: clean_capture(tmp / "clean", n_frames)}
        if skinned:
            print("rendering the skinned capture ...", flush=True)
            cases[SKINNED] = skinned_capture(tmp / "skinned", n_frames)
        with contextlib.ExitStack() as stack:
            trees = {"base": tmp / "base-tree", "current": tmp / "current-tree"}
            base_full = stack.enter_context(worktree(base_rev, trees["base"]))
            if current_rev is None:
                current = snapshot_working_tree(trees["current"])
            else:
                full = stack.enter_context(worktree(current_rev, trees["current"]))
                current = {"rev": full, "changed": []}
            raw["revisions"] = {"base": {"rev": base_full, "changed": []}, "current": current}
            for name, case in cases.items():
                out = {"frames": case.n_frames}
                out.update({code: {"runs_s": [], "cpu_s": []} for code in CODES})
                for k in range(repeats):
                    order = CODES if k % 2 == 0 else CODES[::-1]
                    for code in order:
                        print(f"{name}: repeat {k + 1}/{repeats}, {code}", flush=True)
                        res = run_child(trees[code], case.folder, case.rig, tmp / f"out-{code}")
                        out[code]["runs_s"].append(res["seconds"])
                        out[code]["cpu_s"].append(res["cpu_s"])
                        # where the subprocess's recon came from, inside the temporary folder
                        out[code]["recon"] = str(Path(res["recon"]).relative_to(tmp))
                        out[code].update(errors_vs_truth(res["names"], res["measured"], case))
                raw["captures"][name] = out
    raw["load_average"] = {"before": list(load_before), "after": list(os.getloadavg())}
    return raw


def body_markdown(raw: dict, argv_text: str) -> str:
    revs = raw["revisions"]
    cur = revs["current"]
    dirty = f" plus uncommitted changes to {', '.join(cur['changed'])}" if cur["changed"] else ""
    return "\n\n".join(
        [
            f"`{argv_text}`: `recon.pipeline.reconstruct` (2 workers, default options) of the "
            f"same PNG capture folders with the base revision `{revs['base']['rev'][:7]}` "
            "(a temporary git worktree) and with the working tree's code "
            f"(`{cur['rev'][:7]}`{dirty}), each run in a subprocess importing `recon` from its "
            "tree; base and current alternate within every repeat. Wall s: median of "
            f"{raw['repeats']} repeats ± half the range; frame-sets/s likewise. CPU s: the "
            "same runs' CPU time, the subprocess's and its detection workers' (less its start "
            "and imports); on shared cores it does not count the time spent waiting for a "
            "core (the target is judged on wall time). 3D error: "
            "measured (unfilled) samples against the true marker centres. Clean: "
            "`bench_chain`'s anti-aliased discs, four 1280×1024 cameras. Skinned: the shipped "
            "scene `skinned` rendered with pyrender (trial only, one flexion cycle), "
            "reconstructed with its true rig.",
            machine_line(raw["machine"]) + " " + load_text(raw),
            "### Targets\n\n" + targets_table(raw["targets"]),
            "### Wall time and error, base and current\n\n" + table(raw),
        ]
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=DEFAULT_BASE, help="the revision to compare against")
    ap.add_argument(
        "--current",
        default=None,
        metavar="REV",
        help="time REV as current (default: the working tree's code, copied at the start)",
    )
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--frames", type=int, default=240, help="frames of each capture")
    ap.add_argument("--no-skinned", action="store_true", help="the clean capture only")
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args(argv)
    if args.frames < 24:
        ap.error("--frames: give at least 24 (the labelling needs a run of frames)")
    raw = run(
        args.base, args.repeats, args.frames, skinned=not args.no_skinned, current_rev=args.current
    )
    raw["machine"] = machine_info()
    raw["targets"] = targets(raw)
    cmd = (
        f"python -m benchmarks.{NAME} --base {args.base} --repeats {args.repeats} "
        f"--frames {args.frames}{' --no-skinned' if args.no_skinned else ''}"
        f"{f' --current {args.current}' if args.current else ''}"
    )
    body = body_markdown(raw, cmd)
    print(body)
    if not args.no_record:
        record(NAME, TITLE, body, raw)
    return 0


if __name__ == "__main__":
    sys.exit(main())
