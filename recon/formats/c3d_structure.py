"""The structure of a C3D file, checked in pure Python before ezc3d reads it.

ezc3d is a native library: a C3D file whose header or parameter section points outside the
file, or outside the section, can make it read out of bounds and take the whole process down,
or loop for ever. :func:`check_c3d_structure` therefore walks the file first and raises
:class:`jcor.errors.InputFileError`, naming the file and the part that is wrong, for anything
that ezc3d could not read safely:

- the 512-byte header: the C3D key, the parameter block, the first and last frame, the
  first block of frame data, the event count;
- the parameter section: its first 4 bytes (processor type 84 Intel or 85 DEC; 86 SGI/MIPS is
  refused, ezc3d cannot read it), the number of parameter blocks and that the file holds them;
  every group and parameter record: its name, that the offset to the next record moves forward
  and stays inside the section, the data type (-1, 1, 2, 4), the dimensions and that their
  product times the type size fits in the section, the description;
- POINT:USED, POINT:SCALE (finite), POINT:RATE (finite, > 0), POINT:DATA_START, the
  ANALOG parameters that ezc3d indexes per channel, and that the frame data the header and
  parameters announce (frames × (4 words per point + analog words) × 2 or 4 bytes) fits in
  the file.
"""

from __future__ import annotations

import math
import pathlib
import struct
from dataclasses import dataclass

from jcor.errors import InputFileError

BLOCK = 512
#: Processor types of the parameter section, and what they mean.
PROCESSORS = {84: "Intel", 85: "DEC", 86: "SGI/MIPS"}
#: Parameter data types: size in bytes of one element.
TYPE_SIZES = {-1: 1, 1: 1, 2: 2, 4: 4}
#: Parameters that ezc3d reads by index, and how many values each must hold when present.
MINIMUM_VALUES = {
    ("POINT", "USED"): 1,
    ("POINT", "SCALE"): 1,
    ("POINT", "RATE"): 1,
    ("POINT", "DATA_START"): 1,
    ("POINT", "FRAMES"): 1,
    ("ANALOG", "USED"): 1,
    ("ANALOG", "GEN_SCALE"): 1,
    ("ANALOG", "RATE"): 1,
    ("FORCE_PLATFORM", "USED"): 1,
    ("FORCE_PLATFORM", "ZERO"): 2,
    ("TRIAL", "ACTUAL_START_FIELD"): 2,
    ("TRIAL", "ACTUAL_END_FIELD"): 2,
    ("ROTATION", "USED"): 1,
    ("ROTATION", "DATA_START"): 1,
    ("ROTATION", "RATE"): 1,
}
#: Events the header has room for.
MAX_EVENTS = 18


@dataclass(frozen=True)
class Parameter:
    """One parameter record: data type, dimensions and raw data bytes."""

    type: int
    dims: tuple[int, ...]
    data: bytes

    @property
    def count(self) -> int:
        """Number of elements (a character parameter: strings of ``dims[0]`` characters)."""
        n = 1
        for d in self.dims[1:] if self.type == -1 else self.dims:
            n *= d
        return n


@dataclass(frozen=True)
class C3DLayout:
    """What the structure check found: the frame count announced (None: unknown)."""

    processor: int
    n_frames: int | None
    n_points: int


AGAIN = "the file is damaged: copy or export it again"


def _fail(path: pathlib.Path, what: str) -> InputFileError:
    return InputFileError(f"{path}: not a readable C3D file: {what}; {AGAIN}")


def _vax_float(raw: bytes) -> float:
    """A DEC (VAX F) float32 as a Python float."""
    return struct.unpack("<f", raw[2:4] + raw[0:2])[0] / 4.0


class _Reader:
    def __init__(self, path: pathlib.Path, processor: int) -> None:
        self.path = path
        self.processor = processor
        self.int_order = ">" if processor == 86 else "<"

    def ints(self, p: Parameter, name: str) -> list[int]:
        if p.type == 2:
            fmt = "h"
        elif p.type == 1:
            fmt = "b"
        else:
            raise _fail(self.path, f"parameter {name} is not an integer (data type {p.type})")
        return list(struct.unpack(f"{self.int_order}{p.count}{fmt}", p.data))

    def floats(self, p: Parameter, name: str) -> list[float]:
        if p.type == 4:
            if self.processor == 85:
                return [_vax_float(p.data[i : i + 4]) for i in range(0, 4 * p.count, 4)]
            return list(struct.unpack(f"{self.int_order}{p.count}f", p.data))
        if p.type in (1, 2):
            return [float(v) for v in self.ints(p, name)]
        raise _fail(self.path, f"parameter {name} is not a number (data type {p.type})")


def _description_end(path: pathlib.Path, section: bytes, at: int, limit: int, what: str) -> int:
    """Where the description (a length byte, then text) that starts at ``at`` ends."""
    length = section[at]
    if length > 127:  # read as a signed byte by ezc3d: a negative length
        raise _fail(path, f"{what}: its description length ({length}) is over 127")
    if at + 1 + length > limit:
        raise _fail(path, f"{what}: its description runs into the next record")
    return at + 1 + length


def _parameters(path: pathlib.Path, section: bytes, order: str) -> dict[str, dict[str, Parameter]]:
    """Walk the records of the parameter section; ``{group: {parameter: Parameter}}``."""
    end = len(section)
    groups: dict[int, str] = {}
    members: dict[int, dict[str, Parameter]] = {}
    pos = 4
    while pos + 2 <= end:
        n_chars = struct.unpack_from("b", section, pos)[0]
        if n_chars == 0:
            break
        group_id = struct.unpack_from("b", section, pos + 1)[0]
        at = f"parameter record at byte {pos} of the parameter section"
        name_len = abs(n_chars)
        head = pos + 2 + name_len
        if head + 2 > end:
            raise _fail(path, f"{at}: its name runs past the end of the section")
        name = section[pos + 2 : head].decode("latin-1").strip()  # ezc3d matches names exactly
        offset = struct.unpack_from(f"{order}h", section, head)[0]
        nxt = head + offset
        if offset != 0 and (offset < 0 or nxt <= pos or nxt > end):
            raise _fail(
                path,
                f"{at} ({name!r}): its offset to the next record ({offset}) leaves the section",
            )
        limit = end if offset == 0 else nxt  # the record must end where the next one starts
        if group_id == 0:
            raise _fail(path, f"{at} ({name!r}): group id 0")
        body = head + 2
        if group_id < 0:
            if body + 1 > limit:
                raise _fail(path, f"{at} (group {name!r}): cut off")
            _description_end(path, section, body, limit, f"{at} (group {name!r})")
            if -group_id in groups or name in groups.values():
                raise _fail(path, f"{at}: group {name!r} (id {-group_id}) is defined twice")
            groups[-group_id] = name
            members.setdefault(-group_id, {})
        else:
            if body + 2 > limit:
                raise _fail(path, f"{at} (parameter {name!r}): cut off")
            data_type = struct.unpack_from("b", section, body)[0]
            if data_type not in TYPE_SIZES:
                raise _fail(
                    path, f"{at} (parameter {name!r}): data type {data_type}, not -1, 1, 2 or 4"
                )
            n_dims = section[body + 1]
            if n_dims > 7:
                raise _fail(path, f"{at} (parameter {name!r}): {n_dims} dimensions (at most 7)")
            if body + 2 + n_dims > limit:
                raise _fail(path, f"{at} (parameter {name!r}): its dimensions run past the section")
            if data_type == -1 and n_dims == 0:  # ezc3d reads text by its first dimension
                raise _fail(path, f"{at} (parameter {name!r}): text without a dimension")
            dims = tuple(section[body + 2 : body + 2 + n_dims])
            size = TYPE_SIZES[data_type]
            for d in dims:
                size *= d
            data_start = body + 2 + n_dims
            if data_start + size + 1 > limit:
                raise _fail(
                    path,
                    f"{at} (parameter {name!r}): its data ({'x'.join(map(str, dims)) or 'scalar'}"
                    f" of type {data_type}) runs past the end of the section",
                )
            _description_end(path, section, data_start + size, limit, f"{at} (parameter {name!r})")
            param = Parameter(data_type, dims, section[data_start : data_start + size])
            if name in members.setdefault(group_id, {}):
                raise _fail(path, f"{at}: parameter {name!r} appears twice in its group")
            members[group_id][name] = param
        if offset == 0:
            break
        pos = nxt
    # parameters of a group id that no group record defines are skipped, as ezc3d does
    return {groups[g]: params for g, params in members.items() if g in groups}


def check_c3d_structure(path: pathlib.Path) -> C3DLayout:
    """Check that ezc3d can read ``path`` without reading out of bounds; see the module.

    Raises
    ------
    InputFileError
        Naming the file and the part of it that is wrong.
    """
    size = path.stat().st_size
    with path.open("rb") as f:
        header = f.read(BLOCK)
        if len(header) < BLOCK or header[1] != 0x50:
            raise InputFileError(
                f"{path}: not a C3D file (its first 512 bytes are not a C3D header); give the "
                "path of a C3D file"
            )
        param_block = header[0]
        if param_block < 2:
            raise _fail(path, f"the header puts the parameter section at block {param_block}")
        start = (param_block - 1) * BLOCK
        f.seek(start)
        first4 = f.read(4)
        if len(first4) < 4:
            raise InputFileError(
                f"{path}: truncated: the file ends at byte {size}, before its parameter section "
                f"(which starts at byte {start}); {AGAIN}"
            )
        n_blocks, processor = first4[2], first4[3]
        if processor not in PROCESSORS:
            raise _fail(
                path, f"processor type {processor} in the parameter section (not 84, 85, 86)"
            )
        if processor == 86:
            raise InputFileError(
                f"{path}: SGI/MIPS byte order (processor type 86), which the C3D reader cannot "
                "read; convert the file to Intel byte order"
            )
        if n_blocks == 0:
            raise _fail(path, "the parameter section says it has 0 blocks")
        if start + n_blocks * BLOCK > size:
            raise InputFileError(
                f"{path}: truncated: the file ends at byte {size}, inside its parameter section "
                f"({n_blocks} blocks from byte {start}); {AGAIN}"
            )
        words = struct.unpack("<256H", header)  # word k of the standard is words[k - 1]
        # some writers let the records run past the announced blocks, up to the frame data
        # (ezc3d reads them so), so the records may use the space up to the frame data
        section_end = max(start + n_blocks * BLOCK, min((words[8] - 1) * BLOCK, size))
        f.seek(start)
        section = f.read(section_end - start)
    order = "<"
    reader = _Reader(path, processor)
    params = _parameters(path, section, order)
    point = params.get("POINT")
    if point is None:
        raise _fail(path, "no POINT group in the parameter section")

    def one(group: dict[str, Parameter], gname: str, name: str, kind: str) -> float | None:
        p = group.get(name)
        if p is None:
            return None
        values = (
            reader.ints(p, f"{gname}:{name}")
            if kind == "int"
            else reader.floats(p, f"{gname}:{name}")
        )
        if not values:
            raise _fail(path, f"parameter {gname}:{name} is empty")
        return values[0]

    for (gname, name), least in MINIMUM_VALUES.items():
        p = params.get(gname, {}).get(name)
        if p is not None and p.count < least:
            raise _fail(path, f"parameter {gname}:{name} holds {p.count} values (it needs {least})")
    used = one(point, "POINT", "USED", "int")
    if used is None:
        raise _fail(path, "no POINT:USED parameter")
    used &= 0xFFFF  # stored as a signed word; counts above 32767 are unsigned
    scale = one(point, "POINT", "SCALE", "float")
    if scale is not None and not math.isfinite(scale):
        raise _fail(path, f"POINT:SCALE is {scale}, not a finite number")
    rate = one(point, "POINT", "RATE", "float")
    if rate is not None and not (math.isfinite(rate) and rate > 0):
        raise InputFileError(
            f"{path}: the frame rate must be positive, the file says {rate} (POINT:RATE)"
        )
    one(point, "POINT", "DATA_START", "int")  # an integer, when present
    for label in ("LABELS", "DESCRIPTIONS"):
        p = point.get(label)
        if p is not None and p.type != -1:
            raise _fail(path, f"POINT:{label} is not text (data type {p.type})")

    header_points, analog_words, first, last = words[1], words[2], words[3], words[4]
    data_start = words[8]
    if words[150] > MAX_EVENTS:
        raise _fail(path, f"the header lists {words[150]} events (at most {MAX_EVENTS})")
    if data_start < param_block + n_blocks:
        raise _fail(
            path,
            f"the header puts the frame data at block {data_start}, inside the header or the "
            f"parameter section (blocks 1 to {param_block + n_blocks - 1})",
        )
    if header_points != used:
        raise _fail(path, f"the header says {header_points} points but POINT:USED says {used}")

    analog = params.get("ANALOG", {})
    analog_used = one(analog, "ANALOG", "USED", "int")
    analog_used = 0 if analog_used is None else analog_used & 0xFFFF
    if analog_used:
        samples = words[9]
        if samples == 0 or analog_words != analog_used * samples:
            raise _fail(
                path,
                f"the header's {analog_words} analog words per frame are not ANALOG:USED "
                f"({analog_used}) × {samples} samples per frame",
            )
        for name in ("SCALE", "OFFSET"):  # ezc3d reads one of each per channel
            if name not in analog:
                raise _fail(path, f"no ANALOG:{name} for the {analog_used} analog channels")
        for name in ("SCALE", "OFFSET", "LABELS", "DESCRIPTIONS", "UNITS"):
            p = analog.get(name)
            if p is not None and (p.count or name in ("SCALE", "OFFSET")) and p.count < analog_used:
                raise _fail(
                    path,
                    f"ANALOG:{name} has {p.count} entries for ANALOG:USED = {analog_used} channels",
                )

    rotation = params.get("ROTATION", {})
    for name in ("USED", "RATIO", "DATA_START"):
        value = one(rotation, "ROTATION", name, "int") if name in rotation else None
        if value is not None and value < 0:  # ezc3d counts up to it as an unsigned number
            raise _fail(path, f"ROTATION:{name} is {value}, a negative count")
    rotation_rate = one(rotation, "ROTATION", "RATE", "float") if "RATE" in rotation else None
    if rotation_rate is not None and not math.isfinite(rotation_rate):
        raise _fail(path, f"ROTATION:RATE is {rotation_rate}, not a finite number")

    if last == 0xFFFF:
        n_frames = None  # long files keep the true count in TRIAL:ACTUAL_END_FIELD
        frames_for_size = 0
        trial = params.get("TRIAL", {}).get("ACTUAL_END_FIELD")
        if trial is not None:
            end_field = reader.ints(trial, "TRIAL:ACTUAL_END_FIELD")
            if len(end_field) >= 2:
                frames_for_size = (end_field[0] & 0xFFFF) + ((end_field[1] & 0xFFFF) << 16)
                frames_for_size -= first - 1
    else:
        if last < first:
            raise _fail(path, f"the header's last frame ({last}) comes before its first ({first})")
        n_frames = frames_for_size = last - first + 1
    value_bytes = 4 if scale is not None and scale < 0 else 2
    frame_bytes = (used * 4 + analog_words) * value_bytes
    needed = (data_start - 1) * BLOCK + max(frames_for_size, 0) * frame_bytes
    if needed > size:
        held = max(size - (data_start - 1) * BLOCK, 0) // frame_bytes if frame_bytes else 0
        raise InputFileError(
            f"{path}: truncated: the header announces {frames_for_size} frames but the file "
            f"holds only {held} (it ends at byte {size}, {needed} bytes are needed); {AGAIN}"
        )
    return C3DLayout(processor=processor, n_frames=n_frames, n_points=used)
