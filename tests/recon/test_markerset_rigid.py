"""The marker set's rigid flag: which hand markers the rigid-body gap fill may use."""

from __future__ import annotations

import pytest

from jcor.errors import InputFileError
from recon.markerset import builtin_markerset, read_markerset

HEAD = '[markerset]\nname = "t"\nhand = "right"\n'


def _row(name, pos, segment, extra=""):
    return (
        f'[[markers]]\nname = "{name}"\ndiameter_mm = 6.0\nposition = {pos}\n'
        f'segment = "{segment}"\n{extra}\n'
    )


def _set(tmp_path, extra_k="", extra_f=""):
    text = (
        HEAD
        + _row("A", [0, 0, 25], "hand")
        + _row("B", [0, 0, -25], "hand")
        + _row("C", [0, 80, 0], "hand")
        + _row("K", [0, 85, 20], "hand", extra_k)
        + _row("F", [0, 120, 20], "f", extra_f)
        + '[chains]\nf = ["K", "F"]\n'
    )
    path = tmp_path / "t.toml"
    path.write_text(text)
    return path


def test_rigid_defaults_to_the_hand_segment_and_false_takes_a_marker_out(tmp_path):
    ms = read_markerset(_set(tmp_path))
    assert ms.rigid == (True, True, True, True, False)
    ms = read_markerset(_set(tmp_path, extra_k="rigid = false"))
    assert [ms.markers[i] for i in ms.rigid_indices] == ["A", "B", "C"]
    assert [ms.markers[i] for i in ms.hand_indices] == ["A", "B", "C", "K"]
    assert ms.renamed({"K": "MCP2"}).rigid == ms.rigid


@pytest.mark.parametrize(
    ("extra_k", "extra_f", "match"),
    [
        ('rigid = "no"', "", r"t\.toml: markers\[3\] \(K\): rigid must be true or false"),
        ("", "rigid = true", "only hand markers can be rigid, not F"),
    ],
)
def test_bad_rigid_flags_are_refused_naming_the_file_and_marker(tmp_path, extra_k, extra_f, match):
    with pytest.raises(InputFileError, match=match):
        read_markerset(_set(tmp_path, extra_k, extra_f))


def test_the_four_finger_set_keeps_only_the_wrist_pair_and_mcp3_rigid():
    ms = builtin_markerset("right_hand_four_finger")
    loose = [
        m
        for m, r, s in zip(ms.markers, ms.rigid, ms.segments, strict=True)
        if s == "hand" and not r
    ]
    assert loose == ["MCP2", "MCP4", "MCP5"]
