"""The dispatcher turns any OSError into one line naming the path and what to do."""

import errno

import pytest

from jcor.cli import main


@pytest.mark.parametrize(
    ("exc", "line"),
    [
        (
            PermissionError(errno.EACCES, "Permission denied", "/data/t.c3d"),
            "/data/t.c3d: Permission denied; check its permissions or choose another path",
        ),
        (
            IsADirectoryError(errno.EISDIR, "Is a directory", "/data/out"),
            "/data/out: Is a directory; it is a folder; give a file name",
        ),
        (
            NotADirectoryError(errno.ENOTDIR, "Not a directory", "/data/f/x"),
            "/data/f/x: Not a directory; a part of the path is a file",
        ),
        (
            OSError(errno.ENOSPC, "No space left on device", "/data/r.json"),
            "/data/r.json: No space left on device; free some disk space and run again",
        ),
        (
            FileNotFoundError(errno.ENOENT, "No such file or directory", "t.c3d"),
            "t.c3d: No such file or directory; check the path",
        ),
    ],
)
def test_an_oserror_is_one_line_without_traceback(exc, line, monkeypatch, capsys):
    import estimate.cli

    def fail(args):
        raise exc

    monkeypatch.setattr(estimate.cli, "run", fail)
    assert main(["estimate", "t.c3d"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"jcor estimate: error: {line}")
    assert err.count("\n") == 1 and "Traceback" not in err
