"""A whole study on one machine: the same small study with 1 and 2 local Dask workers, the
scheduler's overhead per task, and the figures a cluster plan needs.

1. A study of ``study.synthetic.render_study`` (``--subjects`` × ``--trials``, the small
   scene: four 320×256 cameras, 30-frame trials at 120 Hz, one board + wand calibration per
   session) is rendered once. Each repeat runs it from a fresh copy (no product up to date)
   in this process (``--workers 0``), on a LocalCluster of 1 worker and of 2 workers (one
   thread each); the cluster's start and stop are inside the time, as a user sees them.
   Speed-up = 1-worker time ÷ 2-worker time.
2. The scheduler's overhead: 200 no-op tasks on a running 2-worker LocalCluster, submitted
   at once (throughput) and as a chain where each waits on the one before (latency of one
   dependent task: a trial waits on its calibration, a table on its trials); and the time to
   start a LocalCluster and import NumPy, OpenCV, pycolmap and jcor in its workers, which a
   small study pays in full and a large one once.
3. Per task, from the records of the 2-worker runs: the calibration's and the trials' time,
   and a trial's frame-sets/s; the bytes per PNG frame of the renders.

The cores are shared with other work: every time is the median of the repeats with half the
range, and the load average before and after is recorded.

    python -m benchmarks.bench_study [--subjects 2] [--trials 2] [--repeats 1] [--tasks 200]
        [--quick] [--no-record]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.record import machine_info, machine_line, markdown_table, record
from benchmarks.timing import Timing

TITLE = "Whole studies on Dask (jcor study)"
NAME = "bench_study"
MODES = (("this process (--workers 0)", 0), ("LocalCluster, 1 worker", 1), ("2 workers", 2))


def _noop(x):
    return x


def _import_stack() -> int:
    """What a worker imports before its first trial (NumPy, OpenCV, pycolmap, SciPy, jcor)."""
    import cv2  # noqa: F401
    import nlopt  # noqa: F401
    import pycolmap  # noqa: F401
    import scipy.optimize  # noqa: F401

    import calib.calibrate  # noqa: F401
    import estimate.trial  # noqa: F401
    import recon.pipeline  # noqa: F401

    return os.getpid()


@contextlib.contextmanager
def _local_client(workers: int):
    """A client of a LocalCluster of ``workers`` processes, one thread each, no dashboard."""
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def cluster_start_s(workers: int) -> float:
    """Seconds to start a LocalCluster of ``workers`` and import the jcor stack in each."""
    t0 = time.perf_counter()
    with _local_client(workers) as client:
        client.run(_import_stack)
        return time.perf_counter() - t0


def scheduler_overhead(n_tasks: int = 200, workers: int = 2) -> dict:
    """ms per task of ``n_tasks`` no-op tasks on a LocalCluster: independent and chained."""
    from distributed import wait

    with _local_client(workers) as client:
        client.submit(_noop, 0, pure=False).result()  # warm: functions shipped, workers up
        t0 = time.perf_counter()
        futures = client.map(_noop, range(n_tasks), pure=False)
        wait(futures)
        independent = time.perf_counter() - t0
        t0 = time.perf_counter()
        f = client.submit(_noop, 0, pure=False)
        for _ in range(n_tasks - 1):
            f = client.submit(_noop, f, pure=False)
        f.result()
        chained = time.perf_counter() - t0
    return {
        "tasks": n_tasks,
        "workers": workers,
        "independent_ms_per_task": 1e3 * independent / n_tasks,
        "chained_ms_per_task": 1e3 * chained / n_tasks,
    }


def _frames_bytes(root: Path) -> tuple[int, int]:
    """(PNG frames, their bytes) in the trials of a study."""
    files = list(root.glob("*/*/trials/*/*/*.png"))
    return len(files), sum(p.stat().st_size for p in files)


def run(subjects: int, trials: int, repeats: int, n_tasks: int) -> dict:
    from study.config import load_study
    from study.run import RunOptions, run_study
    from study.run import n_tasks as graph_tasks
    from study.synthetic import render_study

    load_before = os.getloadavg()
    work = Path(tempfile.mkdtemp(prefix="bench_study-"))
    try:
        t0 = time.perf_counter()
        rendered = render_study(work / "rendered", subjects, trials, seed=0)
        render_s = time.perf_counter() - t0
        frames, nbytes = _frames_bytes(rendered.root)
        study0 = load_study(rendered.root)
        n_frame_sets = frames // 4
        modes = {}
        per_task: dict[str, list[float]] = {"calibrate": [], "trial": []}
        for label, workers in MODES:
            runs = []
            for k in range(repeats):
                root = work / f"run-{workers}-{k}"
                shutil.copytree(rendered.root, root)
                study = load_study(root)
                opts = RunOptions(workers=workers, progress=False, dashboard=False)
                t0 = time.perf_counter()
                result = run_study(study, opts)
                runs.append(time.perf_counter() - t0)
                if result.failed:
                    raise RuntimeError(f"bench_study: {result.summary()}")
                if workers == 2:
                    for r in result.records:
                        kind = r["task"].split(" ", 1)[0]
                        if kind in per_task:
                            per_task[kind].append(r["seconds"])
                shutil.rmtree(root)
            modes[label] = {"workers": workers, "runs_s": runs}
        overhead = scheduler_overhead(n_tasks, 2)
        overhead["cluster_start_s"] = {
            str(w): statistics.median(cluster_start_s(w) for _ in range(repeats)) for w in (1, 2)
        }
    finally:
        shutil.rmtree(work, ignore_errors=True)
    trial_s = statistics.median(per_task["trial"])
    frames_per_trial = n_frame_sets / (subjects * trials)
    return {
        "subjects": subjects,
        "trials": trials,
        "sessions": len(study0.sessions),
        "tasks": graph_tasks(study0),
        "render_s": render_s,
        "modes": modes,
        "overhead": overhead,
        "calibrate_s_median": statistics.median(per_task["calibrate"]),
        "trial_s_median": trial_s,
        "trial_frame_sets": frames_per_trial,
        "trial_frame_sets_per_s": frames_per_trial / trial_s,
        "png_frames": frames,
        "png_bytes_per_frame": nbytes / frames,
        "image_px": [320, 256],
        "load_average": {"before": list(load_before), "after": list(os.getloadavg())},
    }


def table(raw: dict) -> str:
    one = Timing(tuple(raw["modes"]["LocalCluster, 1 worker"]["runs_s"]))
    rows = []
    for label, m in raw["modes"].items():
        t = Timing(tuple(m["runs_s"]))
        rows.append(
            [
                label,
                f"{t.median_s:.1f} ± {t.half_range_s:.1f}",
                f"{one.median_s / t.median_s:.2f}×",
            ]
        )
    first = markdown_table(["run", "wall s (median ± half range)", "speed-up over 1 worker"], rows)
    o = raw["overhead"]
    second = markdown_table(
        ["measure", "value"],
        [
            [
                f"{o['tasks']} no-op tasks at once, {o['workers']} workers",
                f"{o['independent_ms_per_task']:.2f} ms/task",
            ],
            [
                f"{o['tasks']} no-op tasks in a chain (each waits on the one before)",
                f"{o['chained_ms_per_task']:.2f} ms/task",
            ],
            *[
                [
                    f"start a LocalCluster of {w} worker{'s' if w != '1' else ''} and import the "
                    "jcor stack in each",
                    f"{t:.1f} s",
                ]
                for w, t in o.get("cluster_start_s", {}).items()
            ],
            ["calibration task (board + wand), median", f"{raw['calibrate_s_median']:.2f} s"],
            [
                f"trial task ({raw['trial_frame_sets']:.0f} frame-sets, reconstruct + estimate)",
                f"{raw['trial_s_median']:.2f} s = {raw['trial_frame_sets_per_s']:.0f} frame-sets/s",
            ],
            [
                f"PNG bytes per frame ({raw['image_px'][0]}×{raw['image_px'][1]}, rendered)",
                f"{raw['png_bytes_per_frame']:,.0f}",
            ],
            ["rendering the study (not in the runs)", f"{raw['render_s']:.1f} s"],
        ],
    )
    return first + "\n\n" + second


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subjects", type=int, default=2)
    p.add_argument("--trials", type=int, default=2)
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("--tasks", type=int, default=200)
    p.add_argument("--quick", action="store_true", help="one repeat, 100 no-op tasks")
    p.add_argument("--no-record", action="store_true")
    a = p.parse_args(argv)
    if a.quick:
        a.repeats, a.tasks = 1, 100
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")
    raw = run(a.subjects, a.trials, a.repeats, a.tasks)
    info = machine_info()
    raw["machine"] = info
    load = raw["load_average"]
    tab = table(raw)
    body = (
        f"`python -m benchmarks.bench_study --subjects {a.subjects} --trials {a.trials} "
        f"--repeats {a.repeats} --tasks {a.tasks}`: a rendered study of {a.subjects} subjects × "
        f"{a.trials} trials ({raw['tasks']} tasks: a calibration, the trials and a table per "
        "session, the cohort), four 320×256 cameras, 30-frame trials, run from a fresh copy "
        "each time in this process and on a LocalCluster of 1 and 2 worker processes (one "
        "thread each; the cluster's start and stop included). The 2 cores are shared with "
        f"other work (load average {load['before'][0]:.1f} before, {load['after'][0]:.1f} "
        "after), so the speed-up is a lower bound of what 2 free cores give.\n\n"
        f"{machine_line(info)}\n\n{tab}\n"
    )
    print(tab)
    if not a.no_record:
        record(NAME, TITLE, body, raw)
    return 0


if __name__ == "__main__":
    sys.exit(main())
