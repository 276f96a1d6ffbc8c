import os
import subprocess
import sys

import numpy as np
import pytest

from jcor.cli import SUBCOMMANDS, main
from jcor.fileio import atomic_path, write_text_atomic
from jcor.shapes import check_shape


def test_check_shape_names_argument_expected_and_actual():
    assert check_shape("p", np.zeros((4, 3)), (None, 3)).shape == (4, 3)
    with pytest.raises(ValueError, match=r"points: expected shape \(\*, 3\), got \(4, 2\)"):
        check_shape("points", np.zeros((4, 2)), (None, 3))
    with pytest.raises(ValueError, match=r"x: expected shape \(T, T\) with equal 'T'"):
        check_shape("x", np.zeros((2, 3)), ("T", "T"))
    assert check_shape("b", np.zeros((5, 7, 2)), ("*", 2)).shape == (5, 7, 2)
    with pytest.raises(ValueError, match=r"got \(3,\)"):
        check_shape("b", np.zeros(3), ("*", 4, 2))


def test_atomic_write_replaces_only_on_success(tmp_path):
    target = tmp_path / "out.txt"
    write_text_atomic(target, "first")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("writer failed")
    assert target.read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]
    # Not the private 0600 of the temporary file: what a plain open() would give.
    mask = os.umask(0)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask


def test_help_is_instant_and_imports_nothing_heavy():
    code = (
        "import sys, io, contextlib\n"
        "from jcor.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    main([])\n"
        "heavy = [m for m in ('numpy', 'cv2', 'pycolmap', 'pyrender', 'scipy', 'matplotlib')"
        " if m in sys.modules]\n"
        "print(','.join(heavy))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env={**os.environ}
    )
    assert out.stdout.strip() == ""


def test_every_subcommand_is_listed_in_help(capsys):
    assert main([]) == 0
    text = capsys.readouterr().out
    for name in SUBCOMMANDS:
        assert name in text
