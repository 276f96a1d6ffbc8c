"""A study as a task graph: each session's calibration → its trials → its tables → the cohort.

With ``workers = 0`` the tasks run one after the other in this process (no Dask). Otherwise
the graph is submitted to a ``dask.distributed`` cluster: a :class:`distributed.LocalCluster`
on this machine (``workers`` processes, one thread each: the detection and the solvers hold
the GIL for long stretches), or an existing cluster given by its scheduler's address. A trial
waits on its session's calibration only, so one session's trials run while the next session
calibrates. The tasks (:mod:`study.tasks`) are the same functions either way, and write the
same bytes.

A worker that dies (killed, out of memory) loses the task it was running; the scheduler runs
that task again on another worker (up to ``distributed.scheduler.allowed-failures`` times),
and because every product is written atomically and its key last, nothing half-written is
ever taken for a product.
"""

from __future__ import annotations

import contextlib
import logging
import os
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from jcor.errors import JcorError
from jcor.options import POSITIVE, at_least, check_ranges
from jcor.outputs import process_alive
from jcor.progress import progress
from study import keys, tasks
from study.config import Study

log = logging.getLogger(__name__)


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True, kw_only=True)
class RunOptions:
    """How a study runs.

    Attributes
    ----------
    workers : int or None
        Local worker processes (None: one per core; 0: in this process, without Dask).
        Ignored with ``scheduler``.
    scheduler : str or None
        Address of a running Dask scheduler (``tcp://host:8786``) to run on instead.
    progress : bool
        A bar on a terminal; one line at the end in a log.
    dashboard : bool
        Serve the Dask dashboard of a local cluster (on a free port; its address is logged).
    connect_timeout_s : float
        How long to wait for the ``scheduler`` to answer.
    """

    workers: int | None = field(default=None, metadata={"range": at_least(0)})
    scheduler: str | None = None
    progress: bool = True
    dashboard: bool = True
    connect_timeout_s: float = field(default=10.0, metadata={"range": POSITIVE})

    def __post_init__(self) -> None:
        check_ranges(self)


@dataclass(frozen=True)
class StudyRun:
    """What a run did: every task's record (see :mod:`study.tasks`), in graph order."""

    records: tuple[dict, ...]

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.records if r["status"] == tasks.FAILED]

    def count(self, status: str) -> int:
        return sum(r["status"] == status for r in self.records)

    def summary(self) -> str:
        """A few lines: how many tasks ran, were up to date, failed, and each failure."""
        n = len(self.records)
        lines = [
            f"{n} tasks: {self.count(tasks.DONE)} computed, {self.count(tasks.UP_TO_DATE)} up "
            f"to date, {len(self.failed)} failed"
        ]
        lines += [f"  failed: {r['task']}: {r.get('error', '')}" for r in self.failed]
        return "\n".join(lines)


def n_tasks(study: Study) -> int:
    """Tasks in the graph: a calibration, the trials and a table per session, the cohort."""
    with_trials = [s for s in study.sessions if s.trials]
    return len(study.sessions) + sum(1 + len(s.trials) for s in with_trials) + bool(with_trials)


def run_sequential(study: Study, *, show_progress: bool = True) -> StudyRun:
    """Every task in this process, in graph order."""
    records: list[dict] = []
    trial_records: list[dict] = []
    detect_workers = default_workers()
    with progress(n_tasks(study), "study", unit="task", enabled=show_progress) as bar:
        for s in study.sessions:
            cal = tasks.calibrate_session(s)
            records.append(cal)
            bar.update(1)
            mine = []
            for t in s.trials:
                mine.append(tasks.run_trial(s, t, cal, detect_workers=detect_workers))
                bar.update(1)
            records += mine
            trial_records += mine
            if s.trials:
                records.append(tasks.tabulate_session(s, mine))
                bar.update(1)
        if trial_records:
            records.append(tasks.tabulate_cohort(study, trial_records))
            bar.update(1)
    return StudyRun(tuple(records))


def submit_study(client, study: Study) -> list:
    """Submit the study's graph to ``client``; returns the futures in graph order.

    Each task's key is its name and a token of this run, so that a shared cluster tells
    the runs apart and shows the tasks by name on its dashboard.
    """
    token = uuid.uuid4().hex[:8]
    futures = []
    trial_futures = []
    for s in study.sessions:
        cal = client.submit(
            tasks.calibrate_session, s, key=f"{tasks.calibration_task_name(s)}-{token}"
        )
        mine = [
            client.submit(tasks.run_trial, s, t, cal, key=f"{tasks.trial_task_name(s, t)}-{token}")
            for t in s.trials
        ]
        futures += [cal, *mine]
        if mine:
            futures.append(
                client.submit(
                    tasks.tabulate_session, s, mine, key=f"{tasks.session_task_name(s)}-{token}"
                )
            )
        trial_futures += mine
    if trial_futures:
        futures.append(
            client.submit(
                tasks.tabulate_cohort, study, trial_futures, key=f"{tasks.COHORT_TASK}-{token}"
            )
        )
    return futures


def _task_of(future) -> str:
    return str(future.key).rsplit("-", 1)[0]


def gather(futures, *, show_progress: bool = True) -> StudyRun:
    """Wait for ``futures`` with a progress count; a task whose workers kept dying (or any
    other error the task did not catch) becomes a failed record."""
    from distributed import as_completed

    with progress(len(futures), "study", unit="task", enabled=show_progress) as bar:
        for _ in as_completed(futures):
            bar.update(1)
    records = []
    for f in futures:
        try:
            records.append(f.result())
            for message in records[-1].get("warnings", ()):
                log.warning("%s: %s", records[-1]["task"], message)
        except Exception as exc:
            records.append(
                {
                    "task": _task_of(f),
                    "status": tasks.FAILED,
                    "error": f"{type(exc).__name__}: {exc}",
                    "seconds": float("nan"),
                }
            )
    return StudyRun(tuple(records))


def _bokeh() -> str:
    """A note when the dashboard cannot be drawn (it needs bokeh)."""
    import importlib.util

    if importlib.util.find_spec("bokeh") is None:
        return " (to see it: pip install 'bokeh>=3.1')"
    return ""


LOCK_NAME = ".jcor-study-lock"


@contextlib.contextmanager
def study_lock(root: Path):
    """Hold ``root/.jcor-study-lock`` (this process's id) while a run writes into the study.

    Raises
    ------
    JcorError
        Another run of the same study is going on (its process is alive).
    """
    path = Path(root) / LOCK_NAME
    for _ in range(2):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            try:
                pid = int(path.read_text(encoding="ascii").strip() or "0")
            except (OSError, ValueError):
                pid = 0
            if pid > 0 and process_alive(pid):
                raise JcorError(
                    f"{root}: another jcor study run (process {pid}) is writing into this study; "
                    f"wait for it to end (or, if no such run is going on, remove {path})"
                ) from None
            with contextlib.suppress(FileNotFoundError):
                path.unlink()  # left by a run that was killed
            continue
        with os.fdopen(fd, "w", encoding="ascii") as f:
            f.write(f"{os.getpid()}\n")
        break
    else:
        raise JcorError(f"{path}: cannot take the study's lock; remove the file and run again")
    try:
        yield path
    finally:
        with contextlib.suppress(OSError):
            path.unlink()


def run_study(study: Study, options: RunOptions | None = None, *, client=None) -> StudyRun:
    """Run ``study`` (see the module docstring); ``client``: a ``distributed.Client`` to use
    as it is (the caller owns it). One run at a time per study (:func:`study_lock`)."""
    with study_lock(study.root):
        return _run_study(study, options, client)


def _run_study(study: Study, options: RunOptions | None, client) -> StudyRun:
    opt = options or RunOptions()
    if client is not None:
        return gather(submit_study(client, study), show_progress=opt.progress)
    if opt.scheduler is None and opt.workers == 0:
        return run_sequential(study, show_progress=opt.progress)
    from distributed import Client, LocalCluster

    if opt.scheduler is not None:
        try:
            connected = Client(opt.scheduler, timeout=opt.connect_timeout_s)
        except (OSError, TimeoutError, ValueError) as exc:
            raise JcorError(
                f"--scheduler {opt.scheduler}: no Dask scheduler answered within "
                f"{opt.connect_timeout_s:g} s ({type(exc).__name__}: {exc}); start one with "
                "'dask scheduler' (docs/study.md) or check the address"
            ) from None
        with connected as c:
            log.info("Dask scheduler %s, dashboard %s", opt.scheduler, c.dashboard_link)
            return gather(submit_study(c, study), show_progress=opt.progress)
    n = opt.workers or default_workers()
    with (
        LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0" if opt.dashboard else None,
        ) as cluster,
        Client(cluster) as c,
    ):
        if opt.dashboard:
            log.info("Dask: %d local workers, dashboard %s%s", n, c.dashboard_link, _bokeh())
        else:
            log.info("Dask: %d local workers", n)
        return gather(submit_study(c, study), show_progress=opt.progress)


# ---------------------------------------------------------------------------------------
# what would run


WOULD_RUN = "would run"


def plan(study: Study) -> list[tuple[str, str]]:
    """(task, ``up to date`` or ``would run`` and why) for every task, without running any."""
    out: list[tuple[str, str]] = []
    all_current = True
    trial_results = []
    for s in study.sessions:
        cal_key = tasks.calibration_key(s)
        cal_ok = keys.up_to_date(cal_key, tasks.calibration_products(s))
        out.append(
            (tasks.calibration_task_name(s), tasks.UP_TO_DATE if cal_ok else _why(s.rig, "rig"))
        )
        session_ok = cal_ok
        rig_digest = keys.file_digest(s.rig) if cal_ok and s.trials else None
        for t in s.trials:
            name = tasks.trial_task_name(s, t)
            if not cal_ok:
                out.append((name, f"{WOULD_RUN} (after its session's calibration)"))
                session_ok = False
                continue
            key = tasks.trial_key(s, t, rig_digest)
            ok = keys.up_to_date(key, tasks.trial_products(s, t))
            out.append((name, tasks.UP_TO_DATE if ok else _why(s.trial_result(t), "result")))
            session_ok &= ok
            trial_results.append(s.trial_result(t))
        if not s.trials:
            continue
        results = [s.trial_result(t) for t in s.trials]
        ok = session_ok and keys.up_to_date(
            tasks.table_key("session", results, {}), tasks.session_products(s)
        )
        out.append((tasks.session_task_name(s), tasks.UP_TO_DATE if ok else WOULD_RUN))
        all_current &= session_ok
    if any(s.trials for s in study.sessions):
        cohort_ok = all_current and keys.up_to_date(
            tasks.table_key("cohort", trial_results, {}), tasks.cohort_products(study)
        )
        out.append((tasks.COHORT_TASK, tasks.UP_TO_DATE if cohort_ok else WOULD_RUN))
    return out


def _why(product, what: str) -> str:
    if not product.exists():
        return f"{WOULD_RUN} (no {what} yet)"
    if keys.stored_key(product) is None:
        return f"{WOULD_RUN} (no record of its inputs)"
    return f"{WOULD_RUN} (inputs or options changed)"
