"""jcor.outputs: a run's outputs checked first, written to temporaries, renamed together."""

import errno
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from jcor import outputs as out_mod
from jcor.errors import JcorError
from jcor.fileio import atomic_path, write_bytes_atomic, write_json, write_text_atomic
from jcor.outputs import MARKER, OutputError, OutputSet

ROOT = Path(__file__).resolve().parents[2]


def leftovers(folder: Path) -> list[str]:
    """jcor temporaries, backups and locks left in ``folder``."""
    return sorted(p.name for p in folder.iterdir() if ".jcor-" in p.name and p.name != MARKER)


def test_an_output_that_is_an_input_is_refused_also_through_a_symlink(tmp_path):
    trial = tmp_path / "t.c3d"
    trial.write_bytes(b"data")
    link = tmp_path / "link.c3d"
    link.symlink_to(trial)
    hard = tmp_path / "hard.c3d"
    os.link(trial, hard)
    for given in (trial, link, hard, tmp_path / "sub" / ".." / "t.c3d"):
        outputs = OutputSet("jcor estimate", inputs=[trial])
        outputs.file("--json", given)
        with pytest.raises(JcorError, match=r"--json .*: is an input of this run"):
            outputs.check()
    assert trial.read_bytes() == b"data"


def test_an_output_inside_an_input_folder_and_a_folder_holding_an_input_are_refused(tmp_path):
    cap = tmp_path / "cap"
    (cap / "cam0").mkdir(parents=True)
    outputs = OutputSet("jcor reconstruct", inputs=[cap])
    outputs.file("-o", cap / "cam0" / "t.c3d")
    with pytest.raises(JcorError, match=r"lies inside the input folder .*cap"):
        outputs.check()
    outputs = OutputSet("jcor calibrate", inputs=[cap])
    outputs.files_in("--report", cap)
    with pytest.raises(JcorError, match=r"--report .*cap: is an input"):
        outputs.check()
    scene = tmp_path / "out" / "s.toml"
    scene.parent.mkdir()
    scene.write_text("")
    outputs = OutputSet("jcor render", inputs=[scene])
    outputs.folder("-o", tmp_path / "out", overwrite=True)
    with pytest.raises(JcorError, match=r"holds the input .*s.toml"):
        outputs.check()


def test_folders_files_suffixes_and_duplicates_are_checked(tmp_path):
    (tmp_path / "d.json").mkdir()
    (tmp_path / "f").write_text("x")
    cases = [
        (lambda o: o.file("--json", tmp_path / "d.json"), r"--json .*d.json: is a folder"),
        (lambda o: o.files_in("--plot", tmp_path / "f"), r"--plot .*f: is a file"),
        (lambda o: o.file("-o", tmp_path / "t.txt", (".c3d", ".trc")), r"unknown file type '.txt'"),
        (lambda o: o.file("-o", tmp_path / "f" / "t.c3d"), r"is a file, not a folder"),
        (
            lambda o: (o.file("-o", tmp_path / "a.c3d"), o.file("-o", tmp_path / "x/../a.c3d")),
            r"the same path is given twice",
        ),
    ]
    for declare, message in cases:
        outputs = OutputSet("jcor x")
        declare(outputs)
        with pytest.raises(JcorError, match=message):
            outputs.check()


def test_an_unwritable_parent_is_refused(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    try:
        if os.access(d, os.W_OK):
            pytest.skip("running as root: chmod does not restrict writing")
        outputs = OutputSet("jcor x")
        outputs.file("-o", d / "new" / "t.c3d")
        with pytest.raises(JcorError, match=r"-o .*t.c3d: the folder .*ro is not writable"):
            outputs.check()
    finally:
        d.chmod(0o755)


def test_an_unwritable_parent_is_refused_also_for_root(tmp_path, monkeypatch):
    d = tmp_path / "ro"
    d.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: Path(p) != d and real(p, mode))
    outputs = OutputSet("jcor x")
    outputs.file("--json", d / "r.json")
    with pytest.raises(JcorError, match=r"--json .*r.json: the folder .*ro is not writable"):
        outputs.check()


def test_a_permission_error_while_writing_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "rig.toml"
    target.write_text("old")

    def denied(src, dst):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(os, "replace", denied)
    with pytest.raises(
        OutputError,
        match=r"rig.toml: cannot be written \(Permission denied\); "
        r"check its permissions",
    ):
        write_text_atomic(target, "new")
    monkeypatch.undo()
    assert target.read_text() == "old" and leftovers(tmp_path) == []


def test_disk_full_names_the_file_keeps_the_old_one_and_leaves_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / "r.json"
    target.write_text("old")

    def full(fd, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "write", full)
    with pytest.raises(OutputError, match=r"r.json: cannot be written \(No space left on dev"):
        write_json(target, {"a": 1})
    with pytest.raises(OutputError, match="free some disk space and run again"):
        write_text_atomic(target, "new")
    monkeypatch.undo()
    assert target.read_text() == "old"
    assert leftovers(tmp_path) == []


def test_an_empty_or_short_write_never_replaces_the_file(tmp_path, monkeypatch):
    target = tmp_path / "p.png"
    target.write_bytes(b"old")
    with pytest.raises(OutputError, match=r"p.png: the writer produced an empty file"):
        with atomic_path(target):
            pass  # a writer that wrote nothing
    monkeypatch.setattr(os, "write", lambda fd, data: 0)  # a device that takes nothing
    with pytest.raises(OutputError, match=r"p.png: cannot be written \(short write\)"):
        write_bytes_atomic(target, b"new")
    monkeypatch.undo()
    assert target.read_bytes() == b"old" and leftovers(tmp_path) == []


def test_a_truncated_c3d_is_refused(tmp_path):
    target = tmp_path / "t.c3d"
    target.write_bytes(b"old")
    header = bytearray(512)
    header[0], header[1] = 2, 0x50
    header[16:18] = (10).to_bytes(2, "little")  # data from block 10: > 4.5 kB, not there
    with pytest.raises(OutputError, match=r"t.c3d: the written C3D file is incomplete"):
        write_bytes_atomic(target, bytes(header) + bytes(512))
    with pytest.raises(OutputError, match="no C3D header"):
        write_bytes_atomic(target, b"not a c3d file")
    assert target.read_bytes() == b"old" and leftovers(tmp_path) == []


def test_the_outputs_of_a_run_are_renamed_together_or_not_at_all(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "plots" / "b.txt"
    a.write_text("old a")
    outputs = OutputSet("jcor estimate")
    outputs.file("--json", a)
    outputs.file("--plot", b)
    with pytest.raises(RuntimeError, match="second writer"):
        with outputs:
            write_json(a, {"new": True})
            assert a.read_text() == "old a"  # staged, not yet in place
            raise RuntimeError("second writer failed")
    assert a.read_text() == "old a" and not b.parent.exists()
    assert leftovers(tmp_path) == []
    assert "a.json" in out_mod.aborted_note()
    with OutputSet("jcor estimate") as outputs:
        write_json(a, {"new": True})
        write_text_atomic(b, "b\n")
        assert a.read_text() == "old a" and not b.exists()
    assert a.read_text().startswith("{") and b.read_text() == "b\n"
    assert outputs.written == [a, b] and leftovers(tmp_path) == []
    assert (a.stat().st_mode & 0o777) == 0o666 & ~out_mod._umask()


def test_a_failed_rename_puts_back_the_ones_already_done(tmp_path, monkeypatch):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    b.write_text("old b")
    real = os.replace

    def failing(src, dst):
        if Path(dst) == b:
            raise OSError(errno.EIO, "Input/output error")
        return real(src, dst)

    with pytest.raises(OutputError, match=r"b.txt: cannot be written \(Input/output error\)"):
        with OutputSet("jcor x"):
            write_text_atomic(a, "new a")
            write_text_atomic(b, "new b")
            monkeypatch.setattr(os, "replace", failing)
    monkeypatch.undo()
    assert a.read_text() == "old a" and b.read_text() == "old b"
    assert leftovers(tmp_path) == []


def test_stale_temporaries_of_a_dead_run_are_removed(tmp_path):
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    pid = int(dead.stdout)
    target = tmp_path / "t.c3d"
    stale = tmp_path / f".t.c3d.jcor-tmp-{pid}-3.c3d"
    stale.write_bytes(b"")
    stale.chmod(0o600)
    stale_dir = tmp_path / f".t.c3d.jcor-tmp-{pid}"
    stale_dir.mkdir()
    mine = tmp_path / f".t.c3d.jcor-tmp-{os.getpid()}-999999.c3d"  # a live run's: kept
    mine.write_bytes(b"")
    other = tmp_path / f".u.c3d.jcor-tmp-{pid}-1.c3d"  # another target's: not ours to touch
    other.write_bytes(b"")
    outputs = OutputSet("jcor x")
    outputs.file("-o", target)
    with outputs:
        pass
    assert not stale.exists() and not stale_dir.exists()
    assert mine.exists() and other.exists()


def test_a_second_run_on_the_same_outputs_is_refused(tmp_path):
    target = tmp_path / "t.c3d"
    first = OutputSet("jcor reconstruct")
    first.file("-o", target)
    second = OutputSet("jcor reconstruct")
    second.file("-o", target)
    with first:
        assert (tmp_path / ".t.c3d.jcor-lock").exists()
        with pytest.raises(JcorError, match=r"t.c3d: another jcor run is writing this output"):
            with second:
                pass
    assert not (tmp_path / ".t.c3d.jcor-lock").exists()
    with second:  # free again
        pass
    both = OutputSet("jcor reconstruct")
    both.file("-o", tmp_path / "a.c3d")
    both.file("-o", tmp_path / "new" / "b.trc")
    shared = OutputSet("jcor reconstruct")
    shared.file("-o", tmp_path / "new" / "b.trc")
    with both:
        assert not (tmp_path / "new").exists()  # locked without creating the folder
        with pytest.raises(JcorError, match=r"new: another jcor run is writing this output"):
            with shared:
                pass
    assert leftovers(tmp_path) == []


def test_a_lock_held_by_another_process_is_refused(tmp_path):
    target = tmp_path / "t.c3d"
    script = textwrap.dedent(f"""
        import sys
        from jcor.outputs import OutputSet
        o = OutputSet("jcor reconstruct")
        o.file("-o", {str(target)!r})
        with o:
            print("holding", flush=True)
            sys.stdin.readline()
    """)
    holder = subprocess.Popen(
        [sys.executable, "-c", script],
        cwd=ROOT,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "holding"
        outputs = OutputSet("jcor reconstruct")
        outputs.file("-o", target)
        with pytest.raises(JcorError, match="another jcor run is writing this output"):
            with outputs:
                pass
    finally:
        holder.communicate("\n", timeout=30)
    assert holder.returncode == 0 and leftovers(tmp_path) == []


def test_sigterm_removes_the_temporaries_and_keeps_the_old_files(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    script = textwrap.dedent(f"""
        import os, signal, time
        from jcor.fileio import write_text_atomic
        from jcor.outputs import OutputSet
        with OutputSet("jcor x"):
            write_text_atomic({str(a)!r}, "new a")
            write_text_atomic({str(b)!r}, "new b")
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(30)
    """)
    run = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert run.returncode != 0 and "Terminated" in run.stderr
    assert a.read_text() == "old a" and not b.exists()
    assert leftovers(tmp_path) == []


def test_a_folder_is_built_beside_and_swapped_in_only_when_complete(tmp_path):
    out = tmp_path / "render"
    out.mkdir()
    (out / "old.png").write_bytes(b"old")
    refused = OutputSet("jcor render")
    refused.folder("-o", out)
    with pytest.raises(JcorError, match=r"-o .*render: the folder is not empty.*--overwrite"):
        refused.check()
    outputs = OutputSet("jcor render")
    work = outputs.folder("-o", out, overwrite=True)
    with pytest.raises(KeyboardInterrupt):
        with outputs:
            write_bytes_atomic(work / "cam0" / "0.png", b"new")
            raise KeyboardInterrupt
    assert sorted(p.name for p in out.iterdir()) == ["old.png"] and leftovers(tmp_path) == []
    outputs = OutputSet("jcor render")
    work = outputs.folder("-o", out, overwrite=True)
    with outputs:
        write_bytes_atomic(work / "cam0" / "0.png", b"new")
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "cam0"]
    assert (out / MARKER).read_text() == "written by jcor render\n"
    assert leftovers(tmp_path) == []


def test_a_folder_built_whole_is_synced_once_not_file_by_file(tmp_path, monkeypatch):
    calls = {"fsync": 0, "sync": 0}
    real_fsync = os.fsync

    def fsync(fd):
        calls["fsync"] += 1
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "sync", lambda: calls.__setitem__("sync", calls["sync"] + 1))
    outputs = OutputSet("jcor render")
    work = outputs.folder("-o", tmp_path / "render")
    with outputs:
        for k in range(20):
            write_bytes_atomic(work / "cam0" / f"{k}.png", b"frame %d" % k)
        assert calls["fsync"] == 0  # the frames of a folder built whole
    assert calls["sync"] == 1  # once, before the folder is swapped in
    assert len(list((tmp_path / "render" / "cam0").iterdir())) == 20
    calls["fsync"] = 0
    write_bytes_atomic(tmp_path / "alone.json", b"{}")
    assert calls["fsync"] == 1  # a file on its own: its bytes, once


def test_validate_and_demo_replace_only_their_own_previous_output(tmp_path):
    own, foreign, legacy = tmp_path / "own", tmp_path / "foreign", tmp_path / "legacy"
    for d in (own, foreign, legacy):
        d.mkdir()
    (own / MARKER).write_text("written by jcor demo\n")
    (own / "report.md").write_text("old")
    (foreign / "thesis.tex").write_text("mine")
    (legacy / "validation.json").write_text("{}")
    (legacy / "report.md").write_text("")
    for d in (own, legacy):
        outputs = OutputSet("jcor demo")
        outputs.folder("-o", d, own=("validate", "demo"))
        outputs.check()
    outputs = OutputSet("jcor demo")
    outputs.folder("-o", foreign, own=("validate", "demo"))
    with pytest.raises(
        JcorError,
        match=r"foreign: the folder is not empty and is not a "
        r"previous output of jcor validate/demo; choose a new folder",
    ):
        outputs.check()


@pytest.fixture
def python_sigint():
    """Python's own Ctrl-C handler, whatever the test run inherited: a run started in the
    background of a non-interactive shell begins with SIGINT ignored."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def test_sigint_during_commit_is_held_until_the_set_is_in_place(
    tmp_path, monkeypatch, python_sigint
):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    real = os.replace
    calls = []

    def replace_then_interrupt(src, dst):
        real(src, dst)
        calls.append(dst)
        if len(calls) == 1:
            os.kill(os.getpid(), signal.SIGINT)  # blocked during the renames: delivered after

    monkeypatch.setattr(os, "replace", replace_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        with OutputSet("jcor x"):
            write_text_atomic(a, "a")
            write_text_atomic(b, "b")
    assert a.read_text() == "a" and b.read_text() == "b"


def test_sigint_to_another_thread_during_commit_is_held_too(tmp_path, monkeypatch, python_sigint):
    """The kernel may hand Ctrl-C to any thread (a progress bar's, a pool's), which the
    block of the committing thread does not cover; Python then runs the SIGINT handler in the
    main thread, mid-commit. That handler too waits until the set is in place."""
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    real = os.replace
    calls = []

    def replace_then_interrupt(src, dst):
        real(src, dst)
        calls.append(dst)
        if len(calls) == 1:  # what Python does when another thread took the signal
            signal.getsignal(signal.SIGINT)(signal.SIGINT, None)

    monkeypatch.setattr(os, "replace", replace_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        with OutputSet("jcor x"):
            write_text_atomic(a, "a")
            write_text_atomic(b, "b")
    assert a.read_text() == "a" and b.read_text() == "b"
