"""Rig files: camera names that would leave the capture folder, and files that are not text."""

from __future__ import annotations

import pytest

from calib.rigfile import read_rig, write_rig
from jcor.errors import InputFileError
from tests.calib.test_rigfile import ANIPOSE


@pytest.mark.parametrize(
    "name",
    ["x/../../elsewhere", "..", ".", "/etc/passwd", "a\\\\b", "a\\u0000b", "cam\\n1", "C:cam"],
)
def test_a_camera_name_that_is_not_a_plain_name_is_refused(tmp_path, name):
    p = tmp_path / "rig.toml"
    p.write_text(ANIPOSE.replace('name = "A"', f'name = "{name}"'))
    with pytest.raises(InputFileError, match=r"rig\.toml: \[cam_0\]\.name '.*': ") as exc:
        read_rig(p)
    assert "may hold only printable characters other than" in str(exc.value)
    assert "\n" not in str(exc.value)


def test_a_table_key_that_becomes_the_name_is_checked_too(tmp_path):
    p = tmp_path / "rig.toml"
    text = ANIPOSE.replace('name = "A"\n', "").replace("[cam_0]", '["../cam_0"]')
    p.write_text(text)
    with pytest.raises(InputFileError, match=r"\[\.\./cam_0\]\.name '\.\./cam_0': holds a path"):
        read_rig(p)


@pytest.mark.parametrize("suffix", [".yaml", ".json", ".xml"])
def test_a_filestorage_camera_name_is_checked(tmp_path, suffix):
    good = tmp_path / "rig.toml"
    good.write_text(ANIPOSE)
    fs = tmp_path / f"rig{suffix}"
    write_rig(fs, read_rig(good))
    text = fs.read_text()
    bad = text.replace('"A"', '"../A"').replace(">A<", ">../A<")
    bad = bad.replace("name: A\n", "name: ../A\n")
    assert bad != text
    fs.write_text(bad)
    with pytest.raises(InputFileError, match=r"\[cam_0\]\.name '\.\./A': holds a path separator"):
        read_rig(fs)


@pytest.mark.parametrize("suffix", [".yaml", ".yml", ".json", ".xml", ".toml", ".TOML"])
@pytest.mark.parametrize(
    ("data", "why"),
    [
        (bytes(range(256)) * 4, "binary|not a UTF-8"),
        (b"%YAML:1.0\ncam_0:\n  name: \xff\xfe\n", "not UTF-8|not a UTF-8"),
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "binary|not a UTF-8"),
    ],
)
def test_a_binary_or_non_utf8_rig_is_refused_naming_it(tmp_path, suffix, data, why):
    p = tmp_path / f"rig{suffix}"
    p.write_bytes(data)
    with pytest.raises(InputFileError, match=rf"{p.name}.*({why})") as exc:
        read_rig(p)
    assert "\n" not in str(exc.value)
