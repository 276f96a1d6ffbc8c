"""``jcor study``: a whole study (subjects, sessions, trials) in one command.

Thin: ``init`` writes the commented template of :mod:`study.config`; ``run`` reads the study
(:func:`study.config.load_study`) and runs its task graph (:func:`study.run.run_study`), or
with ``--dry-run`` lists what would run (:func:`study.run.plan`). Dask and the jcor libraries
are imported inside :func:`run`.
"""

from __future__ import annotations

import argparse

EXAMPLES = """\
examples:
  jcor study init lab_study/            # writes lab_study/study.toml to edit
  jcor study run lab_study/ --dry-run   # what would run, what is up to date
  jcor study run lab_study/             # a local Dask cluster, one worker per core
  jcor study run lab_study/ --workers 0 # in this process, one task after the other
  jcor study run lab_study/ --scheduler tcp://10.0.0.5:8786   # on a running cluster

Layout: STUDY/<subject>/<session>/calibration/{board,wand}/<camera>/... and
STUDY/<subject>/<session>/trials/<trial>/<camera>/...; products: rig.toml, trials/<trial>.c3d
and results/ in each session, and STUDY/results/ (per subject Table 1, the cohort table and
figure). Exit code 1 when a task failed (the others still ran); the summary names it.
"""


def configure(parser: argparse.ArgumentParser) -> None:
    from study.run import RunOptions

    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = EXAMPLES
    sub = parser.add_subparsers(dest="study_command", metavar="ACTION", required=True)
    init = sub.add_parser("init", help="write a commented study.toml to edit")
    init.add_argument("study", metavar="STUDY", help="study folder (created if missing)")
    init.add_argument("--force", action="store_true", help="replace an existing study.toml")
    run = sub.add_parser(
        "run",
        help="calibrate, reconstruct and estimate every session and trial; tabulate",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=EXAMPLES,
    )
    run.add_argument("study", metavar="STUDY", help="study folder holding study.toml")
    run.add_argument(
        "--dry-run", action="store_true", help="list what would run and what is up to date"
    )
    run.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=RunOptions().scheduler,
        help="a running Dask scheduler (tcp://host:8786) to run on (default: a local cluster)",
    )
    run.add_argument(
        "--workers",
        type=_workers,
        default=RunOptions().workers,
        metavar="N",
        help="local worker processes (default: one per core; 0: in this process, no Dask)",
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument(
        "--no-dashboard", action="store_true", help="do not serve the local cluster's dashboard"
    )


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number ≥ 0, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number ≥ 0, got {n}")
    return n


def run(args: argparse.Namespace) -> int:
    if args.study_command == "init":
        return _init(args)
    return _run(args)


def _init(args: argparse.Namespace) -> int:
    from pathlib import Path

    from jcor.errors import JcorError
    from jcor.fileio import write_text_atomic
    from study.config import STUDY_FILE, template

    path = Path(args.study) / STUDY_FILE
    if path.exists() and not args.force:
        raise JcorError(f"{path} exists; edit it, or give --force to replace it")
    write_text_atomic(path, template(args.study))
    print(f"wrote {path}: set the board spec (and a wand), then 'jcor study run {args.study}'")
    return 0


def _run(args: argparse.Namespace) -> int:
    import logging
    import os

    from study.config import load_study
    from study.run import RunOptions, plan, run_study
    from study.tasks import UP_TO_DATE

    study = load_study(args.study)
    n_trials = sum(len(s.trials) for s in study.sessions)
    print(
        f"study {study.root}: {len(study.subjects)} subjects, {len(study.sessions)} sessions, "
        f"{n_trials} trials"
    )
    if args.dry_run:
        rows = plan(study)
        width = max(len(t) for t, _ in rows)
        for task, status in rows:
            print(f"  {task:<{width}}  {status}")
        waiting = sum(s != UP_TO_DATE for _, s in rows)
        print(f"{waiting} of {len(rows)} tasks would run")
        return 0
    if not getattr(args, "verbose", 0):
        # the cluster's own comings and goings (here and in the workers it starts): -v shows
        # them; read by Dask's configuration when distributed is first imported
        os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")
        for name in list(logging.root.manager.loggerDict):
            if name.startswith("distributed"):
                logging.getLogger(name).setLevel(logging.WARNING)
    options = RunOptions(
        workers=args.workers,
        scheduler=args.scheduler,
        progress=not args.no_progress,
        dashboard=not args.no_dashboard,
    )
    result = run_study(study, options)
    print(result.summary())
    print(f"results: {study.results}/ (cohort.txt, cohort.json, cohort_<model>.png)")
    return 1 if result.failed else 0
