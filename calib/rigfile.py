"""Reading and writing rig files: jcor TOML (a superset of anipose's ``calibration.toml``)
and OpenCV FileStorage YAML / JSON / XML.

TOML layout (one table per camera, then ``[metadata]``)::

    [cam_0]
    name = "cam0"
    size = [1280, 1024]                       # width, height, px
    matrix = [[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]
    distortions = [k1, k2, p1, p2, k3]        # 8 for "rational", 4 for "fisheye"
    rotation = [rx, ry, rz]                   # Rodrigues vector of cam_from_world, rad
    translation = [tx, ty, tz]                # cam_from_world, mm
    model = "opencv"                          # jcor key: opencv | rational | fisheye
    rotation_matrix = [[...], [...], [...]]   # jcor key: exact R of cam_from_world

    [metadata]
    units = "mm"
    world_frame = "board"                     # first-camera | board | wand | unknown
    up_axis = "z"                             # y | z | none
    method = "board"
    rms_px = 0.12

    frame_rate_hz = 120.0                     # with time offsets: the rate they refer to

    [metadata.camera_rms_px]
    cam0 = 0.11

    [metadata.time_offset_s]                  # unsynchronised cameras (see jcor sync)
    cam1 = 0.0033                             # cam1's frame n is exposed at n/rate + 0.0033 s

The keys anipose writes are read as anipose means them, so an anipose file loads as is; keys
anipose does not know are ignored by anipose.

caliscope's ``camera_array.toml`` (one ``[cameras.N]`` table per camera, ``rotation`` a 3×3
matrix and ``translation`` in metres, both of ``cam_from_world``) is read too: camera N is
named ``cam_N``, as caliscope names its videos, translations become mm, cameras marked
``ignore = true`` are left out, and the world frame is ``unknown``.

``rotation_matrix`` makes the round trip write → read exact (a Rodrigues vector alone is
not bit-exact); when both are present they must agree. ``rotation`` may also be given as a
3×3 matrix.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from calib.camera import Camera, DistortionModel
from calib.rig import Rig, RigMetadata, UpAxis, WorldFrame
from calib.transform import RigidTransform
from jcor.errors import InputFileError, JcorError, MissingInputError
from jcor.fileio import atomic_path, parse_toml, read_toml, write_text_atomic
from jcor.names import check_path_name

log = logging.getLogger(__name__)

TOML_SUFFIXES = (".toml",)
FILESTORAGE_SUFFIXES = (".yaml", ".yml", ".json", ".xml")
_ORTHO_TOL = 1e-6
_RVEC_AGREE_TOL = 1e-6
_METADATA_FIELDS = (
    "units",
    "world_frame",
    "up_axis",
    "method",
    "rms_px",
    "camera_rms_px",
    "camera_views",
    "wand_length_error_mean_mm",
    "wand_length_error_sd_mm",
    "frame_rate_hz",
    "time_offset_s",
    "time_offset_sd_s",
    "time_base",
)
_CAMERA_TABLES = ("camera_rms_px", "camera_views", "time_offset_s", "time_offset_sd_s")


# ----------------------------------------------------------------------------------------
# public API


def read_rig(path: str | os.PathLike, *, require: Sequence[str] | None = None) -> Rig:
    """Read a rig file (``.toml``, or OpenCV ``.yaml``/``.yml``/``.json``/``.xml``).

    Parameters
    ----------
    path : path-like
    require : sequence of str, optional
        Camera names that must be in the file (e.g. the capture's camera folders).

    Raises
    ------
    InputFileError
        Naming the file and the key: a malformed file, a missing key, a wrong matrix shape,
        a zero focal length, a non-orthonormal rotation, or a required camera not present.
    FileNotFoundError
        When ``path`` does not exist.
    """
    p = Path(path)
    if not p.exists():
        raise MissingInputError(f"rig file not found: {p}")
    suffix = p.suffix.lower()
    if suffix in TOML_SUFFIXES:
        rig = rig_from_dict(read_toml(p, "rig file"), source=str(p))
    elif suffix in FILESTORAGE_SUFFIXES:
        _check_text_file(p)
        rig = _read_filestorage(p)
    else:
        raise InputFileError(
            f"{p}: unknown rig file type {p.suffix!r}; use .toml, .yaml, .yml, .json or .xml"
        )
    if require is not None:
        missing = [n for n in require if n not in rig.names]
        if missing:
            raise InputFileError(
                f"{p}: no camera named {', '.join(map(repr, missing))}; the file has "
                f"{', '.join(rig.names)} (rename the camera table or the capture folder)"
            )
    return rig


def write_rig(path: str | os.PathLike, rig: Rig) -> Path:
    """Write ``rig`` atomically; the format follows the suffix (as in :func:`read_rig`)."""
    p = Path(path)
    if not isinstance(rig, Rig):
        raise ValueError(f"write_rig: expected a Rig, got {type(rig).__name__}")
    suffix = p.suffix.lower()
    if suffix in TOML_SUFFIXES:
        return write_text_atomic(p, rig_to_toml(rig))
    if suffix in FILESTORAGE_SUFFIXES:
        _write_filestorage(p, rig)
        return p
    raise ValueError(f"{p}: unknown rig file type {p.suffix!r}; use .toml, .yaml, .json or .xml")


def rig_to_toml(rig: Rig) -> str:
    """The TOML text of ``rig`` (floats written with ``repr``, so reading it back is exact)."""
    lines = ["# jcor rig file: a superset of anipose's calibration.toml. Lengths in mm.", ""]
    for i, cam in enumerate(rig.cameras):
        lines.append(f"[cam_{i}]")
        for key, value in _camera_table(cam).items():
            lines.append(f"{_toml_key(key)} = {_toml_value(value, f'cam_{i}.{key}')}")
        lines.append("")
    meta = _metadata_table(rig.metadata)
    lines.extend(_toml_table(["metadata"], meta))
    return "\n".join(lines).rstrip("\n") + "\n"


def rig_from_toml(text: str, *, source: str = "<string>") -> Rig:
    """Parse rig TOML text; ``source`` names the file in error messages."""
    return rig_from_dict(parse_toml(text, source), source=source)


def rig_from_dict(doc: Mapping, *, source: str = "<dict>") -> Rig:
    """Build a rig from parsed rig-file tables; ``source`` names the file in error messages."""
    if _is_caliscope(doc):
        return _rig_from_caliscope(doc, source)
    tables = [(k, v) for k, v in doc.items() if k != "metadata"]
    cameras = []
    for key, table in tables:
        if not isinstance(table, Mapping):
            raise InputFileError(
                f"{source}: top-level key {key!r} must be a camera table [{key}] "
                f"(or [metadata]), got a {type(table).__name__}"
            )
        cameras.append(_camera_from_table(table, f"{source}: [{key}]", default_name=key))
    if not cameras:
        raise InputFileError(
            f"{source}: no camera tables; a rig file needs one [cam_N] table per camera"
        )
    meta_doc = doc.get("metadata", {})
    if not isinstance(meta_doc, Mapping):
        raise InputFileError(f"{source}: metadata must be a table [metadata]")
    metadata = _metadata_from_table(meta_doc, f"{source}: [metadata]")
    try:
        return Rig(cameras=tuple(cameras), metadata=metadata)
    except ValueError as exc:
        raise InputFileError(f"{source}: {exc}") from None


def _is_caliscope(doc: Mapping) -> bool:
    """caliscope's layout: only ``[cameras.N]`` tables that carry a ``cam_id``."""
    cams = doc.get("cameras")
    return (
        isinstance(cams, Mapping)
        and bool(cams)
        and all(isinstance(v, Mapping) and "cam_id" in v for v in cams.values())
    )


def _rig_from_caliscope(doc: Mapping, source: str) -> Rig:
    cameras = []
    for key, table in doc["cameras"].items():
        where = f"{source}: [cameras.{key}]"
        cam_id = table["cam_id"]
        if not isinstance(cam_id, int) or isinstance(cam_id, bool) or cam_id < 0:
            raise InputFileError(f"{where}.cam_id: expected a whole number ≥ 0, got {cam_id!r}")
        if table.get("ignore", False) is True:
            log.info("%s: camera %d is marked ignore = true; left out", where, cam_id)
            continue
        if "translation" not in table or "rotation" not in table:
            raise InputFileError(
                f"{where}: no 'rotation'/'translation' (caliscope has not calibrated this "
                "camera's pose); calibrate the extrinsics in caliscope, or set ignore = true"
            )
        t_m = _as_array(table["translation"], f"{where}.translation").ravel()
        if t_m.shape != (3,):
            raise InputFileError(f"{where}.translation: expected 3 values, got {t_m.size}")
        converted = {k: v for k, v in table.items() if k in ("size", "matrix", "distortions")}
        converted.update(
            name=f"cam_{cam_id}",
            rotation=table["rotation"],
            translation=(t_m * 1000.0).tolist(),
            model=DistortionModel.OPENCV.value,
        )
        cameras.append(_camera_from_table(converted, where, default_name=f"cam_{cam_id}"))
    if not cameras:
        raise InputFileError(f"{source}: every camera of this caliscope file is ignored")
    meta = RigMetadata(
        units="mm",
        world_frame=WorldFrame.UNKNOWN,
        method="caliscope camera_array (translations converted from m)",
    )
    try:
        return Rig(cameras=tuple(cameras), metadata=meta)
    except ValueError as exc:
        raise InputFileError(f"{source}: {exc}") from None


# ----------------------------------------------------------------------------------------
# camera tables (shared by TOML and FileStorage)


def _camera_table(cam: Camera) -> dict[str, object]:
    T = cam.cam_from_world
    return {
        "name": cam.name,
        "size": [int(cam.size[0]), int(cam.size[1])],
        "matrix": cam.K.tolist(),
        "distortions": cam.dist.tolist(),
        "rotation": T.rvec.tolist(),
        "translation": T.translation.tolist(),
        "model": cam.model.value,
        "rotation_matrix": T.rotation.tolist(),
    }


def _as_array(value, where: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputFileError(f"{where}: expected numbers, got {value!r}") from None
    if shape is not None and arr.shape != shape:
        raise InputFileError(f"{where}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputFileError(f"{where}: values must be finite, got {arr.tolist()}")
    return arr


def _check_rotation(R: np.ndarray, where: str) -> np.ndarray:
    err = float(np.abs(R @ R.T - np.eye(3)).max())
    det = float(np.linalg.det(R))
    if err > _ORTHO_TOL or det < 0:
        raise InputFileError(
            f"{where}: not an orthonormal rotation (|R Rᵀ − I| = {err:.2e}, det = {det:+.6f})"
        )
    return R


def _camera_from_table(table: Mapping, where: str, *, default_name: str) -> Camera:
    import cv2

    def need(key: str):
        if key not in table:
            raise InputFileError(f"{where}: missing key '{key}'")
        return table[key]

    name = table.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise InputFileError(f"{where}.name: must be a non-empty string, got {name!r}")
    # The name becomes the camera's folder in a capture and coverage_<name>.png in a report.
    check_path_name(name, f"{where}.name")
    size = need("size")
    if (
        not isinstance(size, Sequence)
        or len(size) != 2
        or not all(isinstance(v, int | float) and float(v) == int(v) and v > 0 for v in size)
    ):
        raise InputFileError(f"{where}.size: expected [width, height] in px, got {size!r}")
    K = _as_array(need("matrix"), f"{where}.matrix", (3, 3))
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputFileError(
            f"{where}.matrix: focal length must be > 0, got fx = {K[0, 0]!r}, fy = {K[1, 1]!r}"
        )
    dist = _as_array(table.get("distortions", [0.0] * 5), f"{where}.distortions").ravel()
    if "model" in table:
        try:
            model = DistortionModel(table["model"])
        except ValueError:
            raise InputFileError(
                f"{where}.model: {table['model']!r} is not one of "
                f"{[m.value for m in DistortionModel]}"
            ) from None
    elif table.get("fisheye", False):
        model = DistortionModel.FISHEYE
    else:
        model = DistortionModel.RATIONAL if dist.size == 8 else DistortionModel.OPENCV
    if dist.size > model.n_coeffs or (model is DistortionModel.FISHEYE and dist.size != 4):
        raise InputFileError(
            f"{where}.distortions: the {model.value} model takes {model.n_coeffs} "
            f"coefficients, got {dist.size}"
        )
    rot = _as_array(need("rotation"), f"{where}.rotation")
    if rot.shape == (3, 3):
        R = _check_rotation(rot, f"{where}.rotation")
    elif rot.shape == (3,):
        R = cv2.Rodrigues(rot.reshape(3, 1))[0]
    else:
        raise InputFileError(
            f"{where}.rotation: expected a Rodrigues vector (3,) or a matrix (3, 3), "
            f"got shape {rot.shape}"
        )
    if "rotation_matrix" in table:
        Rm = _check_rotation(
            _as_array(table["rotation_matrix"], f"{where}.rotation_matrix", (3, 3)),
            f"{where}.rotation_matrix",
        )
        if np.abs(Rm - R).max() > _RVEC_AGREE_TOL:
            raise InputFileError(
                f"{where}.rotation_matrix: disagrees with 'rotation' (edited one but not the "
                "other? delete rotation_matrix to use rotation)"
            )
        R = Rm
    t = _as_array(need("translation"), f"{where}.translation").ravel()
    if t.shape != (3,):
        raise InputFileError(f"{where}.translation: expected 3 values, got {t.size}")
    try:
        return Camera(
            name=name,
            size=(int(size[0]), int(size[1])),
            K=K,
            dist=dist,
            cam_from_world=RigidTransform(R, t),
            model=model,
        )
    except ValueError as exc:
        raise InputFileError(f"{where}: {exc}") from None


# ----------------------------------------------------------------------------------------
# metadata


def _metadata_table(meta: RigMetadata) -> dict[str, object]:
    out: dict[str, object] = {
        "units": meta.units,
        "world_frame": meta.world_frame.value,
        "up_axis": meta.up_axis.value,
    }
    if meta.method:
        out["method"] = meta.method
    if meta.time_base is not None:
        out["time_base"] = meta.time_base
    for key in ("rms_px", "wand_length_error_mean_mm", "wand_length_error_sd_mm", "frame_rate_hz"):
        v = getattr(meta, key)
        if v is not None:
            out[key] = v
    for key in _CAMERA_TABLES:
        if getattr(meta, key):
            out[key] = dict(getattr(meta, key))
    for k, v in meta.extra.items():
        if k in out or k in _METADATA_FIELDS:
            continue
        out[k] = v
    return out


def _metadata_from_table(table: Mapping, where: str) -> RigMetadata:
    kwargs: dict[str, object] = {
        k: table[k] for k in _METADATA_FIELDS if k in table and table[k] is not None
    }
    kwargs.setdefault("world_frame", WorldFrame.UNKNOWN)
    kwargs.setdefault("up_axis", UpAxis.NONE)
    if "units" not in table:
        log.info("%s: no 'units' key; assuming mm", where)
    elif kwargs["units"] != "mm":
        log.warning("%s: units are %r, not mm; jcor works in mm", where, kwargs["units"])
    kwargs["extra"] = {k: v for k, v in table.items() if k not in _METADATA_FIELDS}
    for k in ("rms_px", "wand_length_error_mean_mm", "wand_length_error_sd_mm", "frame_rate_hz"):
        if k in kwargs and (isinstance(kwargs[k], bool) or not isinstance(kwargs[k], int | float)):
            raise InputFileError(f"{where}.{k}: expected a number, got {kwargs[k]!r}")
    try:
        return RigMetadata(**kwargs)
    except (TypeError, ValueError) as exc:
        raise InputFileError(f"{where}: {exc}") from None


# ----------------------------------------------------------------------------------------
# a small TOML writer (tomllib reads; the standard library has no writer)

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key, ensure_ascii=False)


def _toml_value(value, where: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        f = float(value)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, _dt.datetime | _dt.date | _dt.time):
        return value.isoformat()
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v, where) for v in value) + "]"
    if isinstance(value, Mapping):
        items = ", ".join(
            f"{_toml_key(str(k))} = {_toml_value(v, where)}" for k, v in value.items()
        )
        return "{" + items + "}"
    raise ValueError(f"{where}: cannot write a {type(value).__name__} to TOML")


def _toml_table(path: list[str], table: Mapping) -> list[str]:
    lines = ["[" + ".".join(_toml_key(p) for p in path) + "]"]
    subs = []
    for k, v in table.items():
        if isinstance(v, Mapping):
            subs.append((k, v))
        else:
            lines.append(f"{_toml_key(str(k))} = {_toml_value(v, '.'.join([*path, str(k)]))}")
    lines.append("")
    for k, v in subs:
        lines.extend(_toml_table([*path, str(k)], v))
    return lines


# ----------------------------------------------------------------------------------------
# OpenCV FileStorage


def _write_filestorage(path: Path, rig: Rig) -> None:
    import cv2

    with atomic_path(path) as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE)
        try:
            fs.write("camera_count", len(rig))
            for i, cam in enumerate(rig.cameras):
                table = _camera_table(cam)
                fs.startWriteStruct(f"cam_{i}", cv2.FileNode_MAP)
                fs.write("name", cam.name)
                fs.write("model", cam.model.value)
                fs.write("size", np.array([table["size"]], dtype=np.int32))
                fs.write("matrix", cam.K)
                fs.write("distortions", cam.dist.reshape(1, -1))
                fs.write("rotation", cam.cam_from_world.rvec.reshape(3, 1))
                fs.write("rotation_matrix", cam.cam_from_world.rotation)
                fs.write("translation", cam.cam_from_world.translation.reshape(3, 1))
                fs.endWriteStruct()
            meta = rig.metadata
            fs.startWriteStruct("metadata", cv2.FileNode_MAP)
            for key, value in _metadata_table(meta).items():
                if key in _CAMERA_TABLES:
                    continue
                _fs_write_metadata(fs, path, key, value)
            for key in _CAMERA_TABLES:
                values = getattr(meta, key)
                if values:
                    fs.startWriteStruct(key, cv2.FileNode_MAP)
                    for name, v in values.items():
                        if not _BARE_KEY.match(name):
                            if key.startswith("time_offset"):  # reconstruction needs them
                                raise JcorError(
                                    f"{path}: the time offset of camera {name!r} cannot be "
                                    "written to OpenCV FileStorage (camera names there are "
                                    "letters, digits, _ and -); write the rig as .toml"
                                )
                            log.warning("%s: %s for camera %r not written", path, key, name)
                            continue
                        fs.write(name, v)
                    fs.endWriteStruct()
            fs.endWriteStruct()
        finally:
            fs.release()


def _fs_write_metadata(fs, path: Path, key: str, value) -> None:
    """One metadata value: a scalar, or a table of them (nested tables too) under bare keys."""
    import cv2

    if isinstance(value, bool):
        fs.write(key, int(value))
    elif isinstance(value, str | int | float):
        fs.write(key, value)
    elif (
        isinstance(value, Mapping)
        and value
        and all(isinstance(k, str) and _BARE_KEY.match(k) for k in value)
        and not {"dt", "data"} & set(value)  # a map with these reads back as a matrix
    ):
        fs.startWriteStruct(key, cv2.FileNode_MAP)
        for k, v in value.items():
            _fs_write_metadata(fs, path, k, v)
        fs.endWriteStruct()
    else:
        log.warning(
            "%s: metadata key %r not written (FileStorage: numbers, text, tables)", path, key
        )


def _node_value(node, where: str):
    import cv2

    t = node.type()
    if t == cv2.FileNode_STRING:
        return node.string()
    if t == cv2.FileNode_INT:
        return int(node.real())
    if t == cv2.FileNode_REAL:
        return node.real()
    if node.isMap():
        if node.getNode("dt").isNone() and node.getNode("data").isNone():
            return {k: _node_value(node.getNode(k), f"{where}.{k}") for k in node.keys()}
        return _node_matrix(node, where)
    if node.isSeq():
        return [_node_value(node.at(i), f"{where}[{i}]") for i in range(node.size())]
    raise InputFileError(f"{where}: an empty value")


_MATRIX_DT = re.compile(r"^([1-4]?)[ucwsifd]$")


def _node_matrix(node, where: str) -> np.ndarray:
    """An ``!!opencv-matrix`` node as an array, checked before any element is read.

    OpenCV's own ``FileNode.mat()`` corrupts memory on a matrix node whose ``rows``, ``cols``
    or ``data`` disagree, so the node is read here, one checked element at a time.
    """
    import cv2

    shape = []
    for key in ("rows", "cols"):
        sub = node.getNode(key)
        if sub.type() != cv2.FileNode_INT or sub.real() < 0:
            raise InputFileError(f"{where}: a matrix needs {key}: a whole number >= 0")
        shape.append(int(sub.real()))
    dt = node.getNode("dt")
    match = _MATRIX_DT.match(dt.string()) if dt.type() == cv2.FileNode_STRING else None
    if match is None:
        raise InputFileError(f"{where}: a matrix needs dt: a type such as d, f or i")
    channels = int(match.group(1) or 1)
    data = node.getNode("data")
    n = shape[0] * shape[1] * channels
    if not data.isSeq() or data.size() != n:
        raise InputFileError(
            f"{where}: a {shape[0]}x{shape[1]} matrix needs data: a list of {n} numbers"
        )
    values = []
    for i in range(n):
        item = data.at(i)
        if item.type() not in (cv2.FileNode_INT, cv2.FileNode_REAL):
            raise InputFileError(f"{where}: data item {i + 1} is not a number")
        values.append(item.real())
    array = np.array(values, dtype=np.float64).reshape(*shape, channels)
    return array[..., 0] if channels == 1 else array


def _check_text_file(path: Path) -> None:
    """Refuse a binary or non-UTF-8 file before OpenCV parses it (it may crash or print junk)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputFileError(f"{path}: cannot be read ({exc.strerror})") from None
    why = None
    if b"\x00" in data:
        why = "a binary file"
    else:
        try:
            data.decode("utf-8")
        except UnicodeDecodeError as exc:
            why = f"not UTF-8 text (byte {exc.start + 1})"
    if why is not None:
        raise InputFileError(
            f"{path}: {why}; a rig file is UTF-8 text: TOML, or OpenCV YAML, JSON or XML"
        )


def _read_filestorage(path: Path) -> Rig:
    import cv2

    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:  # a parse error surfaces as SystemError in 5.x
        raise InputFileError(f"{path}: not a readable OpenCV FileStorage file ({exc})") from None
    try:
        if not fs.isOpened():
            raise InputFileError(f"{path}: not a readable OpenCV FileStorage file")
        root = fs.root()
        keys = [k for k in root.keys() if k.startswith("cam_")]
        if not keys:
            raise InputFileError(f"{path}: no cam_N nodes; a rig file needs one per camera")
        cameras = []
        for key in sorted(keys, key=lambda k: (len(k), k)):
            node = root.getNode(key)
            if not node.isMap():
                raise InputFileError(f"{path}: [{key}] must be a map")
            table = {k: _node_value(node.getNode(k), f"{path}: {key}.{k}") for k in node.keys()}
            if "size" in table:
                try:
                    table["size"] = [int(v) for v in np.asarray(table["size"]).ravel()]
                except (TypeError, ValueError):
                    raise InputFileError(
                        f"{path}: {key}.size must be the image width and height in px"
                    ) from None
            for k in ("distortions", "rotation", "translation"):
                if k in table and isinstance(table[k], np.ndarray):
                    table[k] = table[k].ravel()
            cameras.append(_camera_from_table(table, f"{path}: [{key}]", default_name=key))
        meta_node = root.getNode("metadata")
        meta = {} if meta_node.isNone() else _node_value(meta_node, f"{path}: metadata")
        if not isinstance(meta, Mapping):
            raise InputFileError(f"{path}: metadata must be a map")
        metadata = _metadata_from_table(meta, f"{path}: [metadata]")
    except (cv2.error, UnicodeDecodeError) as exc:  # a node of the wrong kind, or not UTF-8
        message = " ".join(str(exc).split())
        raise InputFileError(f"{path}: not a readable rig file ({message})") from None
    finally:
        fs.release()
    try:
        return Rig(cameras=tuple(cameras), metadata=metadata)
    except ValueError as exc:
        raise InputFileError(f"{path}: {exc}") from None
