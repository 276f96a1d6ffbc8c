"""jcor.names: names from input files that become file or folder names."""

from __future__ import annotations

import pytest

from jcor.errors import InputFileError
from jcor.names import MAX_NAME_LENGTH, check_path_name, is_file_spec, path_name_problem


@pytest.mark.parametrize(
    "name",
    ["cam_0", "A", "Camera 1", "cam+2", "left-1.5", "é1", "cam(1)", "cam#1", "-x", "x" * 100],
)
def test_plain_names_pass(name):
    assert check_path_name(name, "[cam_0] name", "rig.toml") == name


@pytest.mark.parametrize(
    ("name", "why"),
    [
        ("x/../../elsewhere", "holds a path separator"),
        ("/etc", "holds a path separator"),
        ("a\\b", "holds a path separator"),
        ("..", "is a reference to a folder"),
        (".", "is a reference to a folder"),
        ("", "is empty"),
        ("a\x00b", "holds a control or unprintable character"),
        ("a\nb", "holds a control or unprintable character"),
        ("a\x1b[31m", "holds a control or unprintable character"),
        ("C:evil", "holds ':'"),
        ("a*b", "holds '\\*'"),
        (".hidden", "starts or ends with a space or '.'"),
        (" cam", "starts or ends with a space or '.'"),
        ("cam.", "starts or ends with a space or '.'"),
        ('a"b', "holds '\"'"),
        ("a|b", "holds '\\|'"),
        ("x" * (MAX_NAME_LENGTH + 1), "is 101 characters long"),
        (5, "must be a string, got int"),
    ],
)
def test_names_that_could_leave_their_folder_are_refused(name, why):
    assert path_name_problem(name) is not None
    with pytest.raises(InputFileError, match=f"^rig.toml: \\[cam_0\\] name.*: {why}; ") as exc:
        check_path_name(name, "[cam_0] name", "rig.toml")
    message = str(exc.value)
    assert "\n" not in message and "\x00" not in message
    assert "may hold only printable characters other than" in message


def test_the_message_names_the_bad_name():
    with pytest.raises(InputFileError, match=r"^\[rig\] name_prefix 'x/\.\./\.\./e': holds"):
        check_path_name("x/../../e", "[rig] name_prefix")


@pytest.mark.parametrize(
    ("spec", "is_path"),
    [
        ("linear3", False),
        ("upper.TOML", True),
        ("upper.toml", True),
        ("wands/upper", True),
        ("wands\\upper", True),
    ],
)
def test_a_spec_is_a_path_or_a_builtin_name(spec, is_path):
    assert is_file_spec(spec) is is_path


def test_an_existing_file_is_a_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mywand").write_text("")
    assert is_file_spec("mywand")


def test_file_input_and_builtin_file(tmp_path, monkeypatch):
    from jcor.errors import MissingInputError
    from jcor.names import builtin_file, file_input

    monkeypatch.chdir(tmp_path)
    assert file_input(None) is None and file_input("linear3") is None
    assert file_input("w.TOML") == "w.TOML" and file_input("dir/w") == "dir/w"
    (tmp_path / "right_hand_7").write_text("x")  # an existing file is a file, whatever its name
    assert file_input("right_hand_7") == "right_hand_7"
    assert builtin_file(tmp_path, "a", ("a", "b"), "wand", "wands") == tmp_path / "a.toml"
    with pytest.raises(MissingInputError, match=r"no built-in wand 'c'; built-in wands: a, b"):
        builtin_file(tmp_path, "c", ("a", "b"), "wand", "wands")
