"""A run's outputs as one set: checked first, written to temporaries, renamed together.

Every jcor command declares its inputs and outputs in one :class:`OutputSet` before the long
work starts::

    with OutputSet("jcor reconstruct", inputs=[capture, rig]) as outputs:
        outputs.file("-o", "trial.c3d", suffixes=TRAJECTORY_SUFFIXES)
        outputs.check()
        ...                       # the long work; every writer goes through atomic_path
    # here every output is in place, or (on any error, Ctrl-C or SIGTERM) none changed

What the set does:

- :meth:`OutputSet.check` refuses, as a :class:`~jcor.errors.JcorError` naming the option and
  the path, an output that resolves to an input (symlinks followed) or lies inside an input
  folder, two outputs on the same path, a file output that is an existing folder (or a folder
  output that is an existing file), an unknown suffix where the format follows the suffix, and
  a parent folder that cannot be created or written.
- It takes an exclusive lock (``.NAME.jcor-lock`` beside each output) so that two runs sharing
  an output cannot mix their files; a second run is refused.
- While the set is open, :func:`jcor.fileio.atomic_path` (and so every writer) writes each
  file to a temporary beside its target (``.NAME.jcor-tmp-PID-N``), verifies it (not empty,
  every byte written, a C3D header that covers the file, fsync) and only stages it. When the
  work is done, all staged files are renamed into place together, with SIGINT and SIGTERM held
  back for the few renames. On an exception the temporaries are removed and the previous files
  are untouched. SIGTERM raises :class:`Terminated` (a KeyboardInterrupt) so that the same
  clean-up runs.
- A folder output that a run replaces as a whole (``jcor render -o``, ``jcor validate -o``) is
  built in a temporary sibling folder and swapped in at the end (:meth:`OutputSet.folder`);
  its files are flushed to disk once, before the swap, not one fsync per file.
  jcor marks such folders with a ``.jcor-output`` file so that a later run can recognise, and
  replace, its own previous output.
- Temporaries left by a run that was killed with SIGKILL (their process is gone) are removed by
  the next run on the same targets.
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import itertools
import os
import re
import shutil
import signal
from collections.abc import Iterable, Sequence
from pathlib import Path

from jcor.errors import JcorError

TMP_TAG = ".jcor-tmp-"
OLD_TAG = ".jcor-old-"
LOCK_TAG = ".jcor-lock"
MARKER = ".jcor-output"  # written into the folders jcor replaces as a whole

_current: contextvars.ContextVar[OutputSet | None] = contextvars.ContextVar(
    "jcor_output_set", default=None
)
_counter = itertools.count(1)
_last_abort: list[str] = []


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that a run's temporaries are removed."""


class OutputError(JcorError, OSError):
    """An output that could not be written; the message names it and says what to do."""


def hint(exc: OSError) -> str:
    """What to do about ``exc``, in a few words."""
    return {
        errno.ENOSPC: "free some disk space and run again",
        errno.EDQUOT: "free some disk space and run again",
        errno.EACCES: "check its permissions or choose another path",
        errno.EPERM: "check its permissions or choose another path",
        errno.EROFS: "the disk is read-only; choose another path",
        errno.EISDIR: "it is a folder; give a file name",
        errno.ENOTDIR: "a part of the path is a file, not a folder; choose another path",
        errno.ENOENT: "check the path",
        errno.EEXIST: "it already exists; choose another path",
    }.get(exc.errno or 0, "check the path and run again")


def write_error(target: Path, exc: OSError) -> OutputError:
    """``exc`` while writing ``target`` as one clear message."""
    what = exc.strerror or str(exc)
    return OutputError(
        f"{target}: cannot be written ({what}); {hint(exc)}; the previous file, "
        "if any, is unchanged"
    )


def current() -> OutputSet | None:
    """The output set open in this context, if any."""
    return _current.get()


def aborted_note() -> str:
    """After a failed run: which outputs it left unchanged ('' when none was declared)."""
    if not _last_abort:
        return ""
    names = ", ".join(_last_abort)
    _last_abort.clear()
    return f"nothing was written; {names} unchanged"


# ---------------------------------------------------------------------------------------
# temporaries


def temp_path(target: Path, suffix: str | None = None) -> Path:
    """A fresh temporary name beside ``target``: ``.NAME.jcor-tmp-PID-N[SUFFIX]``."""
    sfx = target.suffix if suffix is None else suffix
    return target.with_name(f".{target.name}{TMP_TAG}{os.getpid()}-{next(_counter)}{sfx}")


def create_temp(target: Path, suffix: str | None = None) -> Path:
    """Create an empty private temporary beside ``target`` and return its path."""
    tmp = temp_path(target, suffix)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    os.close(fd)
    return tmp


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` is running (someone else's counts)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


_STALE = re.compile(r"(?:" + re.escape(TMP_TAG) + "|" + re.escape(OLD_TAG) + r")(\d+)")


def remove_stale(target: str | os.PathLike) -> list[Path]:
    """Remove the temporaries of ``target`` left by jcor runs that are no longer running.

    A previous folder set aside during a swap (``.NAME.jcor-old-PID``) is put back when the
    target is missing, otherwise removed. Returns what was removed or restored.
    """
    target = Path(target)
    parent = target.parent
    if not parent.is_dir():
        return []
    done = []
    prefix = f".{target.name}"
    try:
        entries = list(parent.iterdir())
    except OSError:
        return []
    for p in entries:
        if not p.name.startswith(prefix):
            continue
        m = _STALE.match(p.name, len(prefix))
        if m is None or process_alive(int(m.group(1))):
            continue
        try:
            if OLD_TAG in p.name and not os.path.lexists(target):
                os.replace(p, target)
            elif p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
        except OSError:
            continue
        done.append(p)
    return done


def _fsync_dir(d: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_all(tmp: Path, data: bytes, *, sync: bool = True) -> None:
    """Write ``data`` to ``tmp`` (created if missing), checking every byte went out, and fsync it
    (unless not ``sync``: a file inside a folder that is synced once, as a whole)."""
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
    try:
        view = memoryview(data)
        while view:
            n = os.write(fd, view)
            if n <= 0:
                raise OSError(errno.EIO, "short write", str(tmp))
            view = view[n:]
        if sync:
            os.fsync(fd)
        size = os.fstat(fd).st_size
    finally:
        os.close(fd)
    if size != len(data):
        raise OSError(errno.EIO, f"wrote {size} of {len(data)} bytes", str(tmp))


def verify(
    tmp: Path, target: Path, expected_size: int | None = None, *, synced: bool = False
) -> None:
    """Check a written temporary before it may replace ``target``; fsync it (unless the
    writer already did: ``synced``).

    Not empty (unless ``expected_size`` is 0), exactly ``expected_size`` bytes when given,
    and for ``.c3d`` a C3D header whose parameter and data blocks lie inside the file.
    Raises :class:`OutputError` naming ``target``.
    """
    size = tmp.stat().st_size
    if expected_size is not None and size != expected_size:
        raise OutputError(
            f"{target}: only {size} of {expected_size} bytes could be written; "
            "check the free disk space and run again"
        )
    if size == 0 and expected_size != 0:
        raise OutputError(f"{target}: the writer produced an empty file; nothing was replaced")
    if target.suffix.lower() == ".c3d":
        _check_c3d(tmp, target, size)
    if not synced:
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())


def _check_c3d(tmp: Path, target: Path, size: int) -> None:
    with open(tmp, "rb") as f:
        head = f.read(512)
    bad = None
    if len(head) < 512 or head[1] != 0x50:
        bad = "no C3D header"
    else:
        param_block = head[0]
        data_block = int.from_bytes(head[16:18], "little")
        if param_block < 2 or size < param_block * 512:
            bad = "its parameter section is cut short"
        elif data_block < 2 or size < (data_block - 1) * 512:
            bad = "its data section is cut short"
    if bad:
        raise OutputError(
            f"{target}: the written C3D file is incomplete ({bad}); check the free "
            "disk space and run again; nothing was replaced"
        )


# ---------------------------------------------------------------------------------------
# the set


def _resolve(p: Path) -> Path:
    try:
        return p.expanduser().resolve()
    except (OSError, RuntimeError):
        return p.expanduser().absolute()


def _same(a: Path, b: Path) -> bool:
    if _resolve(a) == _resolve(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _inside(p: Path, folder: Path) -> bool:
    rp, rf = _resolve(p), _resolve(folder)
    return rp != rf and rp.is_relative_to(rf)


def _lock_target(path: Path) -> Path:
    """What to lock for ``path``: itself, or the first of its folders that does not exist yet
    (so that taking the lock creates no folder)."""
    p = _resolve(path)
    while not p.parent.exists() and p.parent != p.parent.parent:
        p = p.parent
    return p


def _check_parent(option: str, path: Path) -> None:
    """The nearest existing ancestor of ``path`` must be a writable folder."""
    anc = _resolve(path).parent
    while not anc.exists():
        if anc.parent == anc:
            break
        anc = anc.parent
    if not anc.is_dir():
        raise JcorError(f"{option} {path}: {anc} is a file, not a folder; choose another path")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise JcorError(
            f"{option} {path}: the folder {anc} is not writable; check its "
            "permissions or choose another path"
        )


class OutputSet:
    """The outputs of one run, written together or not at all (see the module docstring).

    Parameters
    ----------
    command : str
        ``"jcor estimate"``, for the messages.
    inputs : paths
        Every file and folder the run reads; no output may be one of them or lie inside a
        folder among them. ``None`` entries are ignored.
    """

    def __init__(self, command: str, inputs: Iterable[str | os.PathLike | None] = ()):
        self.command = command
        self.inputs = [Path(p) for p in inputs if p is not None]
        self._files: list[tuple[str, Path, Sequence[str] | None]] = []
        self._folders: list[tuple[str, Path]] = []
        # option, target, the temporary sibling it is built in, overwrite, own commands
        self._replace: list[tuple[str, Path, Path, bool, tuple[str, ...]]] = []
        self._staged: list[tuple[Path, Path]] = []
        self._made_dirs: list[Path] = []
        self._locks: list[tuple[int, Path]] = []
        self._token = None
        self._handlers: dict[int, object] = {}
        self.written: list[Path] = []
        self._declared: set[Path] = set()
        self._checked = False

    # declaring --------------------------------------------------------------------------

    def file(self, option: str, path: str | os.PathLike, suffixes: Sequence[str] | None = None):
        """Declare an output file; ``suffixes`` (lower case, with the dot) when the format
        follows the suffix. Returns the path."""
        p = Path(path)
        self._files.append((option, p, suffixes))
        self._checked = False
        return p

    def files_in(self, option: str, folder: str | os.PathLike) -> Path:
        """Declare a folder that the run adds files to (``--plot``, ``--report``); declare
        its files with :meth:`file` too when their names are known."""
        p = Path(folder)
        self._folders.append((option, p))
        self._checked = False
        return p

    def folder(
        self,
        option: str,
        path: str | os.PathLike,
        *,
        overwrite: bool = False,
        own: Sequence[str] = (),
    ) -> Path:
        """Declare a folder the run creates or replaces as a whole; returns the temporary
        sibling folder to build it in (swapped in at the end).

        An existing non-empty folder is refused unless ``overwrite`` or it holds jcor's
        marker file naming one of the commands in ``own``.
        """
        p = _resolve(Path(path))  # '.' and 'out/' have a name once resolved
        self._checked = False
        self._replace.append(
            (option, p, p.with_name(f".{p.name}{TMP_TAG}{os.getpid()}"), overwrite, tuple(own))
        )
        return self._replace[-1][2]

    def _all(self) -> list[tuple[str, Path, str]]:
        # folders first, so that a folder that cannot be one is named before its files
        return (
            [(o, p, "folder") for o, p in self._folders]
            + [(o, p, "whole") for o, p, *_ in self._replace]
            + [(o, p, "file") for o, p, _ in self._files]
        )

    # checking ---------------------------------------------------------------------------

    def check(self) -> None:
        """Refuse the outputs that cannot or must not be written (a :class:`JcorError`)."""
        seen: dict[Path, str] = {}
        for option, p, kind in self._all():
            r = _resolve(p)
            if r in seen and not (kind == "folder" and seen[r].endswith(" folder")):
                raise JcorError(
                    f"{option} {p}: the same path is given twice as an output "
                    f"({seen[r].split(' ')[0]}); give each output its own path"
                )
            seen.setdefault(r, f"{option} {kind}")
            for inp in self.inputs:
                if _same(p, inp):
                    raise JcorError(
                        f"{option} {p}: is an input of this run; writing it would "
                        "replace the input, choose another output path"
                    )
                if inp.is_dir() and _inside(p, inp):
                    raise JcorError(
                        f"{option} {p}: lies inside the input folder {inp}, where "
                        "it would be read as input; choose a path outside it"
                    )
                if kind == "whole" and _inside(inp, p):
                    raise JcorError(
                        f"{option} {p}: holds the input {inp}, which replacing "
                        "the folder would delete; choose another output folder"
                    )
            if kind == "file":
                if p.is_dir():
                    raise JcorError(f"{option} {p}: is a folder; give a file name")
            elif p.exists() and not p.is_dir():
                raise JcorError(f"{option} {p}: is a file; give a folder name")
            _check_parent(option, p)
        for option, p, suffixes in self._files:
            if suffixes and p.suffix.lower() not in suffixes:
                raise JcorError(
                    f"{option} {p}: unknown file type {p.suffix or '(none)'!r}; "
                    f"use {', '.join(suffixes)}"
                )
        for option, p, _work, overwrite, own in self._replace:
            if overwrite or not p.is_dir() or not any(p.iterdir()):
                continue
            if not own or not self._own_output(p, own):
                what = "a previous output of jcor " + "/".join(own) if own else ""
                raise JcorError(
                    f"{option} {p}: the folder is not empty"
                    + (f" and is not {what}" if what else "")
                    + "; choose a new folder"
                    + ("" if own else ", or pass --overwrite to replace its contents")
                )
        self._checked = True

    @staticmethod
    def _own_output(p: Path, own: Sequence[str]) -> bool:
        marker = p / MARKER
        try:
            text = marker.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            # folders written before the marker existed: a validation's own two files
            return (p / "validation.json").is_file() and (p / "report.md").is_file()
        return any(f"jcor {c}" in text for c in own)

    # running ----------------------------------------------------------------------------

    def _targets(self) -> list[Path]:
        return [p for _o, p, _k in self._all()]

    def __enter__(self) -> OutputSet:
        _last_abort.clear()
        if not self._checked:  # a command may have checked before its long work started
            self.check()
        targets = self._targets()
        self._declared = {Path(os.path.abspath(t)) for t in targets}
        try:
            # one lock per output file or folder (files inside a --plot folder included), so
            # that two runs sharing any output exclude each other
            for t in dict.fromkeys(_lock_target(t) for t in targets):
                self._take_lock(t)
        except BaseException:
            self._release_lock()
            raise
        for t in targets:
            remove_stale(t)
        for _o, p, work, *_ in self._replace:
            if work.exists():
                shutil.rmtree(work)
            p.parent.mkdir(parents=True, exist_ok=True)
            work.mkdir()
        self._install_handlers()
        self._token = _current.set(self)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                self.commit()
        except BaseException:
            self._abort()
            raise
        else:
            if exc_type is not None:
                self._abort()
        finally:
            if self._token is not None:
                _current.reset(self._token)
                self._token = None
            self._restore_handlers()
            self._release_lock()

    def stages(self, target: Path) -> bool:
        """Whether a write to ``target`` is staged (not inside a folder being built).

        Called for every file a run writes (every frame of a render): the work folders are
        absolute and resolved when declared, and writers build their paths from them, so an
        absolute path is compared without touching the file system.
        """
        t = Path(os.path.abspath(target))
        return not any(t.is_relative_to(work) for _o, _p, work, *_ in self._replace)

    def declared(self, target: Path) -> bool:
        """Whether ``target`` is one of the declared outputs (their stale temporaries were
        removed when the run began)."""
        return Path(os.path.abspath(target)) in self._declared

    def make_parent(self, target: Path) -> None:
        """Create ``target``'s parent folders, remembering them to remove if the run fails."""
        missing = []
        d = target.parent
        while not d.exists():
            missing.append(d)
            d = d.parent
        for d in reversed(missing):
            d.mkdir()
            self._made_dirs.append(d)

    def stage(self, tmp: Path, target: Path) -> None:
        """Hold a verified temporary until :meth:`commit` renames it onto ``target``."""
        for earlier in [t for t, g in self._staged if g == target]:
            with contextlib.suppress(OSError):
                earlier.unlink()
        self._staged = [(t, g) for t, g in self._staged if g != target]
        self._staged.append((tmp, target))

    def commit(self) -> None:
        """Rename every staged file and swap every built folder into place, together.

        SIGINT and SIGTERM are held until the set is in place, then delivered: blocked for
        this thread, and, since the kernel may hand a process signal to any other thread
        (a progress bar's, a pool's), also deferred by the handlers Python runs in the main
        thread.
        """
        blocked = _block_signals()
        held: list[int] = []
        deferred = _defer_signals(held)
        try:
            for _o, _p, work, *_ in self._replace:
                (work / MARKER).write_text(f"written by {self.command}\n", encoding="utf-8")
            if self._replace and hasattr(os, "sync"):
                # the files of a folder built whole were not fsynced one by one: sync them once
                os.sync()
            for tmp, _target in self._staged:
                os.chmod(tmp, file_mode())
            self._rename_staged()
            for _o, p, work, *_ in self._replace:
                old = p.with_name(f".{p.name}{OLD_TAG}{os.getpid()}")
                if p.is_dir():
                    os.replace(p, old)
                try:
                    os.replace(work, p)
                except OSError as exc:
                    if old.exists():
                        os.replace(old, p)
                    raise write_error(p, exc) from exc
                _fsync_dir(p.parent)
                self.written.append(p)
                if old.exists():
                    shutil.rmtree(old, ignore_errors=True)
        finally:
            for sig, handler in deferred.items():
                signal.signal(sig, handler)
            _unblock_signals(blocked)
            if held:  # now that the set is in place, as if it had just arrived
                signal.raise_signal(held[0])

    def _rename_staged(self) -> None:
        """Rename every staged file onto its target; if one rename fails, put back the ones
        already done (from hard-linked copies of the previous files) and raise."""
        backups: dict[Path, Path | None] = {}
        for _tmp, target in self._staged:
            backup = target.with_name(f".{target.name}{OLD_TAG}{os.getpid()}")
            try:
                if target.is_file():
                    with contextlib.suppress(FileNotFoundError):
                        backup.unlink()
                    os.link(target, backup)
                    backups[target] = backup
                else:
                    backups[target] = None
            except OSError:
                backups[target] = None  # no hard links here: the rename alone
        done: list[Path] = []
        try:
            for tmp, target in self._staged:
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    raise write_error(target, exc) from exc
                done.append(target)
        except BaseException:
            for target in done:
                with contextlib.suppress(OSError):
                    if backups[target] is not None:
                        os.replace(backups[target], target)
                    else:
                        target.unlink()
            raise
        finally:
            for backup in backups.values():
                if backup is not None:
                    with contextlib.suppress(OSError):
                        backup.unlink()
        self.written.extend(done)
        for d in {t.parent for _tmp, t in self._staged}:
            _fsync_dir(d)
        self._staged = []

    def _abort(self) -> None:
        for tmp, _target in self._staged:
            with contextlib.suppress(OSError):
                tmp.unlink()
        self._staged = []
        for _o, _p, work, *_ in self._replace:
            shutil.rmtree(work, ignore_errors=True)
        for d in reversed(self._made_dirs):
            with contextlib.suppress(OSError):
                d.rmdir()
        files = [p for _o, p, _s in self._files] + [p for _o, p, *_ in self._replace]
        _last_abort[:] = [str(p) for p in files if p not in self.written]

    # locking ----------------------------------------------------------------------------

    def _take_lock(self, target: Path) -> None:
        import fcntl

        lock = target.with_name(f".{target.name}{LOCK_TAG}")
        while True:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise JcorError(
                    f"{target}: another jcor run is writing this output now; wait "
                    "for it to finish or choose another output path"
                ) from None
            try:
                same = os.stat(lock).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.write(fd, f"{os.getpid()} {self.command}\n".encode())
                self._locks.append((fd, lock))
                return
            os.close(fd)  # removed by the run that held it; take the new one

    def _release_lock(self) -> None:
        while self._locks:
            fd, lock = self._locks.pop()
            with contextlib.suppress(OSError):
                lock.unlink()
            os.close(fd)

    # signals ----------------------------------------------------------------------------

    def _install_handlers(self) -> None:
        owner = os.getpid()

        def on_term(signum, frame):
            if os.getpid() != owner:  # a forked worker: die as it would have
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
                os.kill(os.getpid(), signal.SIGTERM)
                return
            raise Terminated()

        with contextlib.suppress(ValueError):  # not the main thread: no handlers
            self._handlers[signal.SIGTERM] = signal.signal(signal.SIGTERM, on_term)
            if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
                return
            self._handlers[signal.SIGINT] = signal.signal(signal.SIGINT, signal.default_int_handler)

    def _restore_handlers(self) -> None:
        for sig, h in self._handlers.items():
            with contextlib.suppress(ValueError, TypeError):
                signal.signal(sig, h)
        self._handlers = {}


def _defer_signals(held: list[int]) -> dict:
    """Replace the SIGINT and SIGTERM handlers with ones that only note the signal in
    ``held``; returns the handlers replaced (none outside the main thread)."""

    def note(signum, frame):
        held.append(signum)

    previous = {}
    with contextlib.suppress(ValueError):  # not the main thread: Python runs no handler here
        for sig in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(sig) is not signal.SIG_IGN:
                previous[sig] = signal.signal(sig, note)
    return previous


def _block_signals():
    with contextlib.suppress(AttributeError, ValueError, OSError):
        return signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    return None


def _unblock_signals(previous) -> None:
    if previous is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The permissions a plain ``open()`` gives a new file (0666 less the umask)."""
    return 0o666 & ~_umask()
