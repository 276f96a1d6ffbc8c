"""Marker-set files: the built-in sets load, and bad files name the problem."""

from __future__ import annotations

import numpy as np
import pytest

from jcor.errors import InputFileError
from recon.markerset import BUILTIN_SETS, builtin_markerset, default_markerset, read_markerset


def test_default_is_the_papers_seven_marker_set():
    ms = default_markerset()
    assert set(ms.markers) == {"TIP2", "DIP2", "PIP2", "MCP2", "MCP3", "RWRA", "RWRB"}
    assert ms.hand == "right" and ms.positions_mm.shape == (7, 3)
    assert ms.diameters_mm[ms.index("RWRA")] == 10.0 and ms.diameters_mm[ms.index("TIP2")] == 6.0
    assert ms.chains["finger2"] == ("MCP2", "PIP2", "DIP2", "TIP2")
    assert sorted(ms.markers[i] for i in ms.hand_indices) == ["MCP2", "MCP3", "RWRA", "RWRB"]


@pytest.mark.parametrize("name", BUILTIN_SETS)
def test_builtin_sets_load(name):
    ms = builtin_markerset(name)
    assert len(ms) >= 7 and len(ms.hand_indices) >= 3


def test_left_is_mirror_of_right():
    r, left = builtin_markerset("right_hand_7"), builtin_markerset("left_hand_7")
    assert left.hand == "left" and r.markers == left.markers
    np.testing.assert_allclose(left.positions_mm, r.positions_mm * [1, 1, -1])
    assert len(builtin_markerset("right_hand_four_finger")) == 18


def test_bad_files(tmp_path):
    with pytest.raises(InputFileError, match="marker set not found"):
        read_markerset(tmp_path / "none.toml")
    p = tmp_path / "bad.toml"
    p.write_text('[[markers]]\nname = "A"\nposition = [0, 0, 0]\n')
    with pytest.raises(InputFileError, match=r"markers\[0\] has no 'diameter_mm'"):
        read_markerset(p)
    p.write_text('[[markers]]\nname = "A"\nposition = [0, 0]\ndiameter_mm = 6\n')
    with pytest.raises(InputFileError, match="positions_mm: expected shape"):
        read_markerset(p)
    with pytest.raises(InputFileError, match="no built-in marker set"):
        builtin_markerset("nope")
