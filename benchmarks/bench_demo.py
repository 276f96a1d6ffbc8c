"""The closed loop: ``jcor demo`` (render, calibrate from images, reconstruct, estimate,
compare with truth) timed end to end, with the stage figures from its ``validation.json``.

    python -m benchmarks.bench_demo [--repeats 1]

Target: the demo runs in under 2 minutes on 2 cores. Its accuracy rows are the demo scene's
(640×512 images); the accuracy targets are the validation targets for the 1280×1024 default
scene, so here they are indicative.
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

TITLE = "End to end: jcor demo"
TARGET_S = 120.0


def run_demo(out: Path) -> tuple[float, dict]:
    cmd = [sys.executable, "-m", "jcor.cli", "demo", "-o", str(out), "--no-progress"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=3600, check=False)
    dt = time.perf_counter() - t0
    vj = out / "validation.json"
    if not vj.exists():
        tail = "\n".join((proc.stderr or proc.stdout).strip().splitlines()[-5:])
        raise RuntimeError(f"jcor demo wrote no validation.json (exit {proc.returncode}): {tail}")
    return dt, json.loads(vj.read_text(encoding="utf-8"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args(argv)
    times, validation = [], {}
    for _ in range(max(args.repeats, 1)):
        with tempfile.TemporaryDirectory(prefix="jcor-demo-") as tmp:
            dt, validation = run_demo(Path(tmp) / "demo")
            times.append(dt)
    med = float(np.median(times))
    stages = validation.get("stages", [])
    targets = [
        {
            "target": "jcor demo < 2 min on 2 cores",
            "value": f"{med:.0f} s",
            "met": med < TARGET_S,
            "ratio": med / TARGET_S,
        }
    ]
    for s in stages:
        if s.get("target") is not None:
            targets.append(
                {
                    "target": (
                        f"demo scene, {s['stage']} ≤ {s['target']:g} {s['unit']} (validation "
                        "target for the 1280×1024 default scene)"
                    ),
                    "value": f"{s['value']:.3f} {s['unit']}",
                    "met": bool(s["met"]),
                    "ratio": s["value"] / s["target"],
                }
            )
    rows = [
        [
            s["stage"],  # markdown_table escapes the | of |d|
            f"{s['value']:.3f} {s['unit']}",
            "–" if s.get("target") is None else f"{s['target']:g}",
            {True: "met", False: "**missed**", None: "reported"}[s.get("met")],
        ]
        for s in stages
    ]
    timing = validation.get("timings_s", {})
    info = machine_info()
    body = (
        f"`python -m benchmarks.bench_demo --repeats {args.repeats}`: `jcor demo` as a user "
        f"runs it, wall time {med:.0f} s (runs: {', '.join(f'{t:.0f}' for t in times)} s; "
        f"target < {TARGET_S:.0f} s). Stage times (s): "
        + ", ".join(f"{k} {v:.1f}" for k, v in timing.items())
        + ".\n\n"
        f"{machine_line(info)}\n\n"
        + markdown_table(
            ["stage (demo scene)", "value", "validation target (1280×1024 default scene)", "met?"],
            rows,
        )
        + "\n"
    )
    print(body)
    if not args.no_record:
        record(
            "bench_demo",
            TITLE,
            body,
            {"machine": info, "runs_s": times, "stages": stages, "targets": targets},
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
