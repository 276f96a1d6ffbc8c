"""The structure check that runs before ezc3d reads a C3D file (called directly: without it,
ezc3d would crash or hang on these files, so none of them is given to ezc3d here)."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from jcor.errors import InputFileError
from recon.formats import write_trajectory
from recon.formats.c3d_structure import check_c3d_structure
from recon.trajectory import Trajectory


@pytest.fixture
def c3d(tmp_path):
    """A C3D file written by jcor: 30 frames of 3 points."""
    rng = np.random.default_rng(3)
    traj = Trajectory(
        markers=("A", "B", "C"), positions=rng.uniform(-500, 500, (30, 3, 3)), rate_hz=100.0
    )
    return write_trajectory(tmp_path / "t.c3d", traj)


def _record(data: bytes, group: str, name: str) -> int:
    """Where the record of parameter ``group:name`` starts."""
    start = (data[0] - 1) * 512
    pos, ids = start + 4, {}
    while data[pos]:
        n, gid = (
            abs(struct.unpack_from("b", data, pos)[0]),
            struct.unpack_from("b", data, pos + 1)[0],
        )
        label = data[pos + 2 : pos + 2 + n].decode()
        if gid < 0:
            ids[-gid] = label
        elif ids.get(gid) == group and label == name:
            return pos
        offset = struct.unpack_from("<h", data, pos + 2 + n)[0]
        if offset == 0:
            break
        pos += 2 + n + offset
    raise AssertionError(f"{group}:{name} not in the file")


def _refused(path, data: bytes, match: str) -> None:
    path.write_bytes(data)
    with pytest.raises(InputFileError, match=match):
        check_c3d_structure(path)


def test_a_file_written_by_jcor_passes(c3d):
    layout = check_c3d_structure(c3d)
    assert (layout.processor, layout.n_frames, layout.n_points) == (84, 30, 3)


@pytest.mark.parametrize("cut", [1, 511, 512, 513, 1024, 1500, 2048])
def test_a_cut_file_is_refused_as_truncated(c3d, cut):
    data = c3d.read_bytes()
    _refused(c3d, data[:cut], r"t\.c3d: (truncated|not a C3D file)")


def test_a_negative_rotation_ratio_is_refused(c3d):
    """ezc3d counts up to ROTATION:RATIO as an unsigned number: it would run for ever."""
    data = bytearray(c3d.read_bytes())
    pos = _record(data, "ROTATION", "RATIO")
    data[pos + 2 + 5 + 4 : pos + 2 + 5 + 6] = struct.pack("<h", -1)
    _refused(c3d, bytes(data), r"ROTATION:RATIO is -1, a negative count")


def test_text_without_a_dimension_is_refused(c3d):
    """ezc3d crashes on a text parameter with no dimension."""
    data = bytearray(c3d.read_bytes())
    pos = _record(data, "POINT", "LABELS")
    data[pos + 2 + 6 + 3] = 0  # the dimension count
    _refused(c3d, bytes(data), r"'LABELS'\): text without a dimension")


def test_a_record_turned_into_a_group_is_refused(c3d):
    """A parameter read as a group: its data type (-1) becomes a description of 255 bytes."""
    data = bytearray(c3d.read_bytes())
    pos = _record(data, "POINT", "LABELS")
    data[pos + 1] = 0xFF  # group id -1: a second POINT group
    _refused(c3d, bytes(data), r"description length \(255\) is over 127")


def test_an_offset_out_of_the_section_is_refused(c3d):
    data = bytearray(c3d.read_bytes())
    pos = _record(data, "POINT", "USED")
    data[pos + 2 + 4 : pos + 2 + 6] = struct.pack("<h", -20)
    _refused(c3d, bytes(data), r"'USED'\): its offset to the next record \(-20\) leaves")


def test_a_bad_data_type_is_refused(c3d):
    data = bytearray(c3d.read_bytes())
    pos = _record(data, "POINT", "SCALE")
    data[pos + 2 + 5 + 2] = 3
    _refused(c3d, bytes(data), r"data type 3, not -1, 1, 2 or 4")


def test_analog_channels_need_a_scale_and_offset_each(c3d):
    """ezc3d reads ANALOG:SCALE and ANALOG:OFFSET by channel, past their end if short."""
    data = bytearray(c3d.read_bytes())
    pos = _record(data, "ANALOG", "OFFSET")
    data[pos + 3] = ord("X")  # renamed: no OFFSET any more
    used = _record(data, "ANALOG", "USED")
    data[used + 2 + 4 + 4 : used + 2 + 4 + 6] = struct.pack("<h", 2)
    data[4:6] = struct.pack("<H", 2)  # header word 3: analog words per frame
    data[18:20] = struct.pack("<H", 1)  # header word 10: samples per frame
    _refused(c3d, bytes(data), r"no ANALOG:OFFSET for the 2 analog channels")


def test_header_and_point_used_must_agree(c3d):
    data = bytearray(c3d.read_bytes())
    data[2:4] = struct.pack("<H", 300)
    _refused(c3d, bytes(data), r"the header says 300 points but POINT:USED says 3")


def test_too_many_events_are_refused(c3d):
    data = bytearray(c3d.read_bytes())
    data[300:302] = struct.pack("<H", 19)  # header word 151
    _refused(c3d, bytes(data), r"the header lists 19 events \(at most 18\)")


def test_a_rate_that_is_not_finite_is_refused(c3d):
    data = bytearray(c3d.read_bytes())
    pos = _record(data, "POINT", "RATE")
    value = pos + 2 + 4 + 4 + data[pos + 2 + 4 + 3]
    data[value : value + 4] = struct.pack("<f", float("nan"))
    _refused(c3d, bytes(data), r"the frame rate must be positive, the file says nan")


def test_mips_files_are_refused_naming_the_byte_order(c3d):
    data = bytearray(c3d.read_bytes())
    data[(data[0] - 1) * 512 + 3] = 86
    _refused(c3d, bytes(data), r"SGI/MIPS byte order \(processor type 86\)")


def test_the_messages_say_what_to_do(c3d):
    data = bytearray(c3d.read_bytes())
    data[2:4] = struct.pack("<H", 300)
    _refused(c3d, bytes(data), r"; the file is damaged: copy or export it again$")
