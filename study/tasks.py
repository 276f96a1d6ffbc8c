"""The tasks of a study, one function each: calibrate a session, reconstruct and estimate a
trial, tabulate a session, tabulate the cohort.

Each task takes plain, picklable values (the :mod:`study.config` dataclasses and the records
the tasks before it returned), so that it runs the same in this process or on a Dask worker.
Each one first computes the key of its inputs (:mod:`study.keys`); when the stored key matches
and the products exist it returns at once (``status = "up to date"``). Otherwise it removes
the stored key, computes, writes every product atomically (:mod:`jcor.fileio`), and stores the
key last.

A record is a dict: ``task`` (its name), ``status`` (``done``, ``up to date``, ``failed``),
``error`` (the message of a failure), ``seconds``, and what the next tasks need: the rig of a
calibration, the result file of a trial. A failure in a session or a trial is caught and
returned as a record, so that the other trials go on; only an error in the study's own
bookkeeping propagates.
"""

from __future__ import annotations

import functools
import logging
import os
import time
import traceback
from pathlib import Path

from jcor import __version__
from jcor.errors import JcorError
from jcor.fileio import write_json, write_text_atomic
from jcor.names import is_file_spec
from study import keys
from study.config import Session, Study, Trial

log = logging.getLogger(__name__)

UP_TO_DATE = "up to date"
DONE = "done"
FAILED = "failed"


def calibration_task_name(session: Session) -> str:
    return f"calibrate {session.label}"


def trial_task_name(session: Session, trial: Trial) -> str:
    return f"trial {session.label}/{trial.name}"


def session_task_name(session: Session) -> str:
    return f"tables {session.label}"


COHORT_TASK = "cohort tables"


def _error_text(exc: BaseException) -> str:
    if isinstance(exc, JcorError | OSError):
        return str(exc)
    # not an input problem jcor knows how to name: keep where it came from
    where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    at = f" (at {Path(where.filename).name}:{where.lineno})" if where else ""
    return f"{type(exc).__name__}: {exc}{at}"


class _Collector(logging.Handler):
    """Keeps the warnings logged while a task runs, for its record."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self.messages.append(f"{record.name}: {record.getMessage()}")
        except Exception:  # a log line must never break the task
            self.handleError(record)


def collecting_warnings(task):
    """``task`` with the warnings it logs added to its record as ``warnings`` (a list of
    ``logger: message``): on a Dask worker they would otherwise go to the worker's own
    standard error without saying which session or trial they are about; the run reports
    them under the task's name."""

    @functools.wraps(task)
    def run(*args, **kwargs):
        handler = _Collector()
        root = logging.getLogger()
        root.addHandler(handler)
        try:
            record = task(*args, **kwargs)
        finally:
            root.removeHandler(handler)
        return {**record, "warnings": handler.messages}

    return run


def _name_or_file(spec: str | None) -> str | None:
    """A built-in's name, or ``"file"`` for a file (keyed by its bytes, not its path, so that
    a study moved elsewhere stays up to date)."""
    return None if spec is None else ("file" if is_file_spec(spec) else spec)


def _fresh(products: list[Path]) -> None:
    """Before computing: forget the stored key, and remove the temporaries that a worker
    killed while writing these products left behind."""
    from jcor.outputs import remove_stale

    keys.forget(products[0])
    for p in products:
        remove_stale(p)


def _record(task: str, status: str, t0: float, **extra) -> dict:
    return {"task": task, "status": status, "seconds": time.perf_counter() - t0, **extra}


# ---------------------------------------------------------------------------------------
# calibration


def calibration_key(session: Session) -> dict:
    s = session.settings
    files = {}
    if session.wand is not None and s.wand is not None and is_file_spec(s.wand):
        files["wand file"] = s.wand
    folders = {"board": session.board}
    if session.wand is not None and s.wand is not None:
        folders["wand"] = session.wand
    options = {
        "jcor": __version__,
        "board": s.board,
        # a wand file counts by its bytes (above), a built-in wand by its name
        "wand": _name_or_file(s.wand) if session.wand is not None else None,
        "origin": s.origin,
        "origin_frame": s.origin_frame,
        "up": s.up,
        "fix_k3": s.fix_k3,
    }
    return keys.make_key("calibration", files, folders, options)


def calibration_products(session: Session) -> list[Path]:
    return [session.rig, session.out / "rig.report.txt"]


@collecting_warnings
def calibrate_session(session: Session) -> dict:
    """Calibrate ``session``'s rig: the board gives the intrinsics (and the world frame, with
    ``origin = "board"``), then the wand, when the session holds wand footage and the study
    names a wand, the extrinsics. Writes ``rig.toml`` and ``rig.report.txt``.

    Returns a record with ``rig`` (the path) and ``rig_digest`` (its bytes' SHA-256: the trials'
    key), or a failed record.
    """
    name = calibration_task_name(session)
    t0 = time.perf_counter()
    try:
        key = calibration_key(session)
        products = calibration_products(session)
        status = UP_TO_DATE
        if not keys.up_to_date(key, products):
            _fresh(products)
            report = _calibrate(session)
            write_text_atomic(products[1], report + "\n")
            keys.store(products[0], key)
            log.info("%s: done in %.1f s", name, time.perf_counter() - t0)
            status = DONE
        return _record(
            name, status, t0, rig=str(session.rig), rig_digest=keys.file_digest(session.rig)
        )
    except Exception as exc:
        log.error("%s failed: %s", name, _error_text(exc))
        return _record(name, FAILED, t0, error=_error_text(exc))


def _calibrate(session: Session) -> str:
    """The calibration itself; writes the rig, returns the report's text."""
    from calib.board import Board
    from calib.calibrate import CalibrationOptions, calibrate_board, calibrate_wand, wand_options
    from calib.rigfile import write_rig
    from calib.wand import load_wand
    from recon.frames import open_capture
    from recon.observations import board_detections, camera_names, wand_observations

    s = session.settings
    board = Board.parse(s.board)
    names = camera_names(session.board)
    capture = open_capture(session.board, names)
    found = board_detections(capture, board, 1, False)
    common = {"origin": s.origin, "origin_frame": s.origin_frame, "up": s.up}
    result = calibrate_board(
        board,
        found.corners,
        found.sizes,
        names,
        options=CalibrationOptions(fix_k3=s.fix_k3, **common),
        polarity_views=found.polarity_views,
    )
    texts = [f"board ({session.board}):", result.report.to_text()]
    if session.wand is not None and s.wand is not None:
        wand = load_wand(s.wand)
        capture = open_capture(session.wand, names)
        obs, _ = wand_observations(capture, wand, result.rig.cameras, 1, False)
        result = calibrate_wand(wand, obs, result.rig, options=wand_options())
        texts += ["", f"wand ({session.wand}):", result.report.to_text()]
    write_rig(session.rig, result.rig)
    return "\n".join(texts)


# ---------------------------------------------------------------------------------------
# trials


def trial_key(session: Session, trial: Trial, rig_digest: str) -> dict:
    s = session.settings
    files = {}
    if is_file_spec(s.markers):
        files["marker set"] = s.markers
    options = {
        "jcor": __version__,
        "rig": rig_digest,
        "markers": _name_or_file(s.markers),
        "hand": s.hand,
        "models": list(s.models),
        "rate_hz": s.rate_hz,
    }
    return keys.make_key("trial", files, {"capture": trial.capture}, options)


def trial_products(session: Session, trial: Trial) -> list[Path]:
    return [session.trial_result(trial), session.c3d(trial)]


@collecting_warnings
def run_trial(session: Session, trial: Trial, calibration: dict, detect_workers: int = 1) -> dict:
    """Reconstruct and estimate one trial with its session's rig.

    ``detect_workers``: the reconstruction's detection processes (1 on a Dask worker, where
    the trials themselves run side by side; the results do not depend on it).

    Writes ``trials/<trial>.c3d`` and ``results/<trial>.json`` (every model's estimate, as
    ``jcor estimate`` reports a trial, with the key of the inputs it came from). Returns a
    record with ``result`` (the JSON's path), or a failed one (also when the session's
    calibration failed).
    """
    name = trial_task_name(session, trial)
    t0 = time.perf_counter()
    if calibration["status"] == FAILED:
        return _record(name, FAILED, t0, error=f"the calibration of {session.label} failed")
    products = trial_products(session, trial)
    try:
        key = trial_key(session, trial, calibration["rig_digest"])
        if keys.up_to_date(key, products):
            return _record(name, UP_TO_DATE, t0, result=str(products[0]))
        _fresh(products)
        doc = _trial(session, trial, key["key"], detect_workers)
        write_json(products[0], doc)
        keys.store(products[0], key)
        log.info("%s: done in %.1f s", name, time.perf_counter() - t0)
        return _record(name, DONE, t0, result=str(products[0]))
    except Exception as exc:
        log.error("%s failed: %s", name, _error_text(exc))
        _remove_unkeyed(products)
        return _record(name, FAILED, t0, error=_error_text(exc))


def _remove_unkeyed(products: list[Path]) -> None:
    """After a failure: remove the previous products, whose key was forgotten because their
    inputs changed, so that no stale result sits among the others."""
    if keys.stored_key(products[0]) is not None:
        return
    for p in products:
        try:
            p.unlink()
        except OSError:
            pass


def _trial(session: Session, trial: Trial, key: str, detect_workers: int) -> dict:
    from calib.rigfile import read_rig
    from estimate.optimize import SolverOptions
    from estimate.report import trial_dict
    from estimate.trial import EstimateOptions, estimate_trial
    from recon.formats import write_trajectory
    from recon.markerset import load_markerset
    from recon.options import ReconOptions
    from recon.pipeline import reconstruct

    s = session.settings
    rig = read_rig(session.rig)
    rec = reconstruct(
        trial.capture,
        rig,
        load_markerset(s.markers),
        ReconOptions(rate_hz=s.rate_hz, progress=False, workers=max(1, detect_workers)),
    )
    write_trajectory(session.c3d(trial), rec.trajectory)
    models = {}
    for model in s.models:
        options = EstimateOptions(hand=s.hand, solver=SolverOptions(model=model))
        models[model] = trial_dict(estimate_trial(rec.trajectory, options, name=trial.name))
    return {
        "subject": session.subject,
        "session": session.name,
        "trial": trial.name,
        # relative to the session folder, so that a study moved elsewhere reads the same
        "capture": os.path.relpath(trial.capture, session.out),
        "c3d": os.path.relpath(session.c3d(trial), session.out),
        "frames": rec.trajectory.n_frames,
        "hand": s.hand,
        "inputs": key,
        "models": models,
    }


# ---------------------------------------------------------------------------------------
# tables


def table_key(kind: str, results: list, failed: dict[str, str]) -> dict:
    """The key of a table: the bytes of its trials' result files and the failures it names."""
    files = {f"trial {i:05d}": p for i, p in enumerate(results)}
    return keys.make_key(kind, files, {}, {"jcor": __version__, "failed": failed})


def _results_and_failures(trials: list[dict]) -> tuple[list[str], dict[str, str]]:
    """The result files of the trial records that did not fail, and the failed ones' errors
    by task name."""
    done = [r["result"] for r in trials if r["status"] != FAILED]
    failed = {r["task"]: r["error"] for r in trials if r["status"] == FAILED}
    return done, failed


def session_products(session: Session) -> list[Path]:
    return [session.results / "table1.json", session.results / "table1.txt"]


@collecting_warnings
def tabulate_session(session: Session, trials: list[dict]) -> dict:
    """Table 1 of a session's trials (text and JSON in ``results/``), per model."""
    from study.cohort import table_json, table_text, trial_rows

    name = session_task_name(session)
    t0 = time.perf_counter()
    try:
        done, failed = _results_and_failures(trials)
        products = session_products(session)
        if not done:
            return _record(name, FAILED, t0, error=f"no trial of {session.label} gave a result")
        key = table_key("session", done, failed)
        if keys.up_to_date(key, products):
            return _record(name, UP_TO_DATE, t0)
        _fresh(products)
        rows = trial_rows(done)
        title = f"Table 1 of {session.label}"
        write_text_atomic(products[1], table_text(rows, title, failed))
        write_json(products[0], table_json(rows, {"subject": session.subject}, failed))
        keys.store(products[0], key)
        return _record(name, DONE, t0)
    except Exception as exc:
        log.error("%s failed: %s", name, _error_text(exc))
        return _record(name, FAILED, t0, error=_error_text(exc))


def cohort_products(study: Study) -> list[Path]:
    return [study.results / "cohort.json", study.results / "cohort.txt"]


@collecting_warnings
def tabulate_cohort(study: Study, trials: list[dict]) -> dict:
    """Per subject Table 1 and the cohort table and figure, in ``STUDY/results/``."""
    from study.cohort import write_cohort

    t0 = time.perf_counter()
    try:
        done, failed = _results_and_failures(trials)
        if not done:
            return _record(COHORT_TASK, FAILED, t0, error="no trial gave a result")
        key = table_key("cohort", done, failed)
        products = cohort_products(study)
        if keys.up_to_date(key, products):
            return _record(COHORT_TASK, UP_TO_DATE, t0)
        _fresh(products)
        write_cohort(study, done, failed, products)
        keys.store(products[0], key)
        return _record(COHORT_TASK, DONE, t0)
    except Exception as exc:
        log.error("%s failed: %s", COHORT_TASK, _error_text(exc))
        return _record(COHORT_TASK, FAILED, t0, error=_error_text(exc))
