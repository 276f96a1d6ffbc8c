"""study.toml: what a study is made of, and the sessions it names.

::

    markers = "right_hand_7"        # marker set: a built-in name or a TOML file
    hand = "right"                  # right | left
    models = ["consistent"]         # link models to estimate (consistent, paper)
    rate_hz = 120.0                 # frame rate of image folders (videos carry their own)

    [calibration]
    board = "charuco:7x5:40:30:DICT_5X5_100"   # board spec (intrinsics, then the world frame)
    wand = "linear3"                # optional: wand file or built-in name (extrinsics)
    origin = "board"                # world frame: board | first-camera
    origin_frame = 0                # board frame whose pose is the world (omit: most seen)
    up = "z"
    fix_k3 = false                  # hold k3 = 0 (few board views, or a mild lens)

    [subjects.s02]                  # overrides for one subject ...
    hand = "left"
    [subjects.s02.sessions.day2.calibration]   # ... or one of its sessions
    wand = "tee5"

    [[sessions]]                    # sessions laid out differently: explicit paths
    subject = "s03"
    session = "day1"
    board = "elsewhere/s03/board"   # folders relative to the study folder
    wand = "elsewhere/s03/wand"
    trials = ["elsewhere/s03/t1", "elsewhere/s03/t2"]

Without ``[[sessions]]`` the sessions are found in the folders:
``STUDY/<subject>/<session>/`` with ``calibration/board``, ``calibration/wand`` (optional) and
``trials/<trial>/``. With ``[[sessions]]`` only the sessions listed are run. Every key is
optional except the board (a session needs intrinsics). Paths are relative to the study
folder. An unknown key or a bad value raises :class:`jcor.errors.InputFileError` naming the
file and the key.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

from jcor.errors import InputFileError, MissingInputError
from jcor.fileio import read_toml
from jcor.names import is_file_spec, path_name_problem

STUDY_FILE = "study.toml"
#: Folder names under STUDY/ that are no subject (outputs).
RESERVED = ("results",)
LINK_MODELS = ("consistent", "paper")
ORIGINS = ("board", "first-camera")
UPS = ("y", "z")
TOP_KEYS = ("markers", "hand", "models", "rate_hz")
CALIBRATION_KEYS = ("board", "wand", "origin", "origin_frame", "up", "fix_k3")


@dataclass(frozen=True, kw_only=True)
class Settings:
    """What a session is processed with (study.toml, after the overrides).

    ``markers`` and ``wand`` are a built-in name or an absolute path; ``board`` a board spec
    (:meth:`calib.board.Board.parse`).
    """

    markers: str = "right_hand_7"
    hand: str = "right"
    models: tuple[str, ...] = ("consistent",)
    rate_hz: float | None = None
    board: str | None = None
    wand: str | None = None
    origin: str = "board"
    origin_frame: int | None = 0
    up: str = "z"
    fix_k3: bool = False


@dataclass(frozen=True)
class Trial:
    """One trial: its name (unique in its session) and its capture folder."""

    name: str
    capture: Path


@dataclass(frozen=True)
class Session:
    """One subject's session: its calibration footage, its trials and where its outputs go.

    Attributes
    ----------
    subject, name : str
    board, wand : Path or None
        Capture folders of the board and the wand (one folder or video per camera).
    trials : tuple of Trial
    settings : Settings
    out : Path
        ``STUDY/<subject>/<session>``: rig.toml, trials/<trial>.c3d and results/ go here.
    """

    subject: str
    name: str
    board: Path | None
    wand: Path | None
    trials: tuple[Trial, ...]
    settings: Settings
    out: Path

    @property
    def label(self) -> str:
        return f"{self.subject}/{self.name}"

    @property
    def rig(self) -> Path:
        return self.out / "rig.toml"

    def c3d(self, trial: Trial) -> Path:
        return self.out / "trials" / f"{trial.name}.c3d"

    def trial_result(self, trial: Trial) -> Path:
        return self.out / "results" / f"{trial.name}.json"

    @property
    def results(self) -> Path:
        return self.out / "results"


@dataclass(frozen=True)
class Study:
    """A study folder and its sessions, in subject then session order."""

    root: Path
    sessions: tuple[Session, ...]
    source: Path = field(default=Path(STUDY_FILE))

    @property
    def results(self) -> Path:
        return self.root / "results"

    @property
    def subjects(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(s.subject for s in self.sessions))


def _err(source: Path, key: str, what: str) -> InputFileError:
    return InputFileError(f"{source}: {key} {what}")


def _settings(base: Settings, doc: dict, source: Path, where: str, root: Path) -> Settings:
    """``base`` with the keys of ``doc`` (one table of study.toml) applied."""
    allowed = set(TOP_KEYS) | {"calibration"}
    changes: dict = {}
    for key, value in doc.items():
        name = f"{where}{key}"
        if key not in allowed:
            raise _err(source, name, f"is not a study setting; use one of {sorted(allowed)}")
        if key == "calibration":
            if not isinstance(value, dict):
                raise _err(source, name, "must be a table ([calibration])")
            for ck, cv in value.items():
                if ck not in CALIBRATION_KEYS:
                    raise _err(
                        source,
                        f"{name}.{ck}",
                        f"is not a calibration setting; use one of {list(CALIBRATION_KEYS)}",
                    )
                changes[ck] = _value(ck, cv, source, f"{name}.{ck}", root)
        else:
            changes[key] = _value(key, value, source, name, root)
    return dataclasses.replace(base, **changes)


def _value(key: str, value, source: Path, name: str, root: Path):
    """One setting checked (and a file spec made absolute)."""
    if key in ("markers", "wand"):
        if not isinstance(value, str) or not value:
            raise _err(source, name, f"= {value!r}: give a built-in name or a TOML file path")
        if is_file_spec(value):
            p = root / value  # an absolute path stays as it is
            if not p.is_file():
                raise _err(source, name, f"= {value!r}: no such file ({p})")
            return str(p)
        return value
    if key == "hand":
        if value not in ("right", "left"):
            raise _err(source, name, f"= {value!r}: must be 'right' or 'left'")
        return value
    if key == "models":
        if (
            not isinstance(value, list)
            or not value
            or not all(isinstance(v, str) and v in LINK_MODELS for v in value)
        ):
            raise _err(source, name, f"= {value!r}: give a list of {list(LINK_MODELS)}")
        return tuple(dict.fromkeys(value))
    if key == "rate_hz":
        if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
            raise _err(source, name, f"= {value!r}: must be a frame rate > 0 in Hz")
        return float(value)
    if key == "board":
        from calib.board import Board

        if not isinstance(value, str):
            raise _err(source, name, f"= {value!r}: give a board spec string")
        try:
            Board.parse(value)
        except ValueError as exc:
            raise _err(source, name, f"= {value!r}: {exc}") from None
        return value
    if key == "origin":
        if value not in ORIGINS:
            raise _err(source, name, f"= {value!r}: must be one of {list(ORIGINS)}")
        return value
    if key == "origin_frame":
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise _err(source, name, f"= {value!r}: must be a frame index ≥ 0")
        return value
    if key == "fix_k3":
        if not isinstance(value, bool):
            raise _err(source, name, f"= {value!r}: must be true or false")
        return value
    if key == "up":
        if value not in UPS:
            raise _err(source, name, f"= {value!r}: must be one of {list(UPS)}")
        return value
    raise AssertionError(key)  # pragma: no cover - keys are checked by the caller


def _name(value, source: Path, key: str) -> str:
    problem = path_name_problem(value)
    if problem is not None:
        raise _err(source, key, f"= {value!r} {problem}; give a plain folder name")
    if value in RESERVED or str(value).startswith("."):
        raise _err(source, key, f"= {value!r} is reserved for outputs; choose another name")
    return str(value)


def _folder(value, source: Path, key: str, root: Path) -> Path:
    if not isinstance(value, str) or not value:
        raise _err(source, key, f"= {value!r}: give a folder path (relative to {root})")
    p = root / value  # an absolute path stays as it is
    if not p.exists():
        raise _err(source, key, f"= {value!r}: no such folder or file ({p})")
    return p


def _subdirs(folder: Path) -> list[Path]:
    try:
        entries = sorted(folder.iterdir())
    except OSError:
        return []
    return [p for p in entries if p.is_dir() and not p.name.startswith(".")]


def load_study(root: str | os.PathLike) -> Study:
    """Read ``root/study.toml`` and find the sessions (see the module docstring).

    Raises
    ------
    MissingInputError
        No study.toml in ``root`` (``jcor study init`` writes one).
    InputFileError
        A bad key or value, naming the file and the key; a session without board footage or
        board spec; a study without sessions.
    """
    root = Path(root)
    source = root / STUDY_FILE
    if not source.is_file():
        raise MissingInputError(
            f"{source}: not found; write one with 'jcor study init {root}' and edit it"
        )
    doc = read_toml(source, "study file")
    top = {k: v for k, v in doc.items() if k not in ("subjects", "sessions")}
    base = _settings(Settings(), top, source, "", root)
    subjects = doc.get("subjects", {})
    if not isinstance(subjects, dict):
        raise _err(source, "subjects", "must be a table of subjects ([subjects.NAME])")
    sub_settings: dict[str, Settings] = {}
    ses_docs: dict[tuple[str, str], dict] = {}
    for subject, sdoc in subjects.items():
        _name(subject, source, f"[subjects.{subject}]")
        if not isinstance(sdoc, dict):
            raise _err(source, f"subjects.{subject}", "must be a table")
        own = {k: v for k, v in sdoc.items() if k != "sessions"}
        sub_settings[subject] = _settings(base, own, source, f"subjects.{subject}.", root)
        sessions = sdoc.get("sessions", {})
        if not isinstance(sessions, dict):
            raise _err(source, f"subjects.{subject}.sessions", "must be a table of sessions")
        for session, sesdoc in sessions.items():
            _name(session, source, f"[subjects.{subject}.sessions.{session}]")
            if not isinstance(sesdoc, dict):
                raise _err(source, f"subjects.{subject}.sessions.{session}", "must be a table")
            ses_docs[(subject, session)] = sesdoc

    def settings_of(subject: str, session: str) -> Settings:
        s = sub_settings.get(subject, base)
        sdoc = ses_docs.get((subject, session))
        if sdoc is not None:
            s = _settings(s, sdoc, source, f"subjects.{subject}.sessions.{session}.", root)
        return s

    listed = doc.get("sessions")
    found: list[Session] = []
    if listed is not None:
        if not isinstance(listed, list) or not all(isinstance(e, dict) for e in listed):
            raise _err(source, "sessions", "must be an array of tables ([[sessions]])")
        for i, entry in enumerate(listed):
            found.append(_listed_session(entry, i, source, root, settings_of))
    else:
        for sdir in _subdirs(root):
            if sdir.name in RESERVED:
                continue
            for sesdir in _subdirs(sdir):
                if not ((sesdir / "trials").is_dir() or (sesdir / "calibration").is_dir()):
                    continue
                cal = sesdir / "calibration"
                trials = tuple(
                    Trial(p.name, p) for p in _subdirs(sesdir / "trials") if p.name != "results"
                )
                found.append(
                    Session(
                        subject=sdir.name,
                        name=sesdir.name,
                        board=cal / "board" if (cal / "board").is_dir() else None,
                        wand=cal / "wand" if (cal / "wand").is_dir() else None,
                        trials=trials,
                        settings=settings_of(sdir.name, sesdir.name),
                        out=sesdir,
                    )
                )
    if not found:
        raise InputFileError(
            f"{source}: no sessions found: lay them out as {root}/<subject>/<session>/"
            "{calibration/board, trials/<trial>}/<camera>/..., or list them in [[sessions]]"
        )
    seen: set[tuple[str, str]] = set()
    for s in found:
        if (s.subject, s.name) in seen:
            raise _err(source, "sessions", f"name {s.label} twice; give each session once")
        seen.add((s.subject, s.name))
        if s.settings.board is None:
            raise _err(
                source,
                "calibration.board",
                f"is not set for session {s.label}: give the board spec (the intrinsics come "
                "from the board)",
            )
        if s.board is None:
            raise InputFileError(
                f"{source}: session {s.label} has no board footage ({s.out}/calibration/board/"
                "<camera>/... or board = ... in [[sessions]])"
            )
    return Study(root=root, sessions=tuple(found), source=source)


def _listed_session(entry: dict, i: int, source: Path, root: Path, settings_of) -> Session:
    where = f"sessions[{i}]"
    keys = {"subject", "session", "board", "wand", "trials"}
    for k in entry:
        if k not in keys and k not in TOP_KEYS and k != "calibration":
            raise _err(source, f"{where}.{k}", f"is not a session key; use one of {sorted(keys)}")
    for k in ("subject", "session", "board", "trials"):
        if k not in entry:
            raise _err(source, f"{where}.{k}", "is missing")
    subject = _name(entry["subject"], source, f"{where}.subject")
    session = _name(entry["session"], source, f"{where}.session")
    trials_v = entry["trials"]
    if not isinstance(trials_v, list):
        raise _err(source, f"{where}.trials", "must be a list of trial folders ([] for none)")
    trials = []
    names: set[str] = set()
    for j, t in enumerate(trials_v):
        p = _folder(t, source, f"{where}.trials[{j}]", root)
        if p.name in names:
            raise _err(source, f"{where}.trials[{j}]", f"= {t!r}: a second trial named {p.name}")
        names.add(p.name)
        trials.append(Trial(p.name, p))
    overrides = {k: v for k, v in entry.items() if k in TOP_KEYS or k == "calibration"}
    settings = _settings(settings_of(subject, session), overrides, source, f"{where}.", root)
    return Session(
        subject=subject,
        name=session,
        board=_folder(entry["board"], source, f"{where}.board", root),
        wand=_folder(entry["wand"], source, f"{where}.wand", root) if "wand" in entry else None,
        trials=tuple(trials),
        settings=settings,
        out=root / subject / session,
    )


TEMPLATE = """\
# A jcor study: `jcor study run {root}` calibrates each session once, then reconstructs
# and estimates every trial, and writes the tables across subjects to {root}/results/.
#
# Layout the sessions are found in (one folder of frames, or one video, per camera):
#   {root}/<subject>/<session>/calibration/board/<camera>/...   board footage
#   {root}/<subject>/<session>/calibration/wand/<camera>/...    wand footage (optional)
#   {root}/<subject>/<session>/trials/<trial>/<camera>/...      one folder per trial

# marker set: a built-in name (right_hand_7, left_hand_7, ...) or a TOML file
markers = "right_hand_7"
# the hand the markers are on: right | left
hand = "right"
# link models to estimate: consistent (default), paper
models = ["consistent"]
# frame rate of image folders in Hz (videos carry their own); omit for 120 Hz
# rate_hz = 120.0

[calibration]
# the board filmed for the intrinsics (and, with origin = "board", the world frame)
board = "charuco:7x5:40:30:DICT_5X5_100"
# a wand for the extrinsics (a wand file or a built-in name: linear3, tee5, lframe4);
# used only in the sessions that hold calibration/wand footage
# wand = "linear3"
# world frame: board (the board at origin_frame lying on the floor) | first-camera
origin = "board"
origin_frame = 0
up = "z"
# hold the third radial distortion term at 0 (few board views, or a mild lens)
fix_k3 = false

# Overrides for one subject, or one of its sessions (any key above):
# [subjects.s02]
# hand = "left"
# markers = "left_hand_7"
# [subjects.s02.sessions.day2.calibration]
# wand = "tee5"

# Sessions laid out differently: list them (only the listed sessions are run then).
# [[sessions]]
# subject = "s03"
# session = "day1"
# board = "elsewhere/s03/board"
# wand = "elsewhere/s03/wand"
# trials = ["elsewhere/s03/t1", "elsewhere/s03/t2"]
"""


def template(root: str | os.PathLike) -> str:
    """The commented study.toml that ``jcor study init`` writes."""
    return TEMPLATE.format(root=os.fspath(root).rstrip("/") or ".")
