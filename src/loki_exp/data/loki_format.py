"""LOKI's per-frame files, both directions: strict parsers and byte-exact writers.

The format is ``reference/loki_format.md``: ``label3d_XXXX.txt`` (a CSV with a ``", "``-separated
header and bare-``,`` rows, 14 fields, lane flags joined by ``.``), ``odom_XXXX.txt`` (one line of six
floats) and ``label2d_XXXX.json`` (all 12 class keys, 6-space indent, no trailing newline). The
readers of the real release and the SUMO benchmark generator share this module, so a synthetic
scenario is read by exactly the code that reads the real one.

Parsers never guess: anything outside the format raises :class:`DataFormatError` naming the file,
the line and what was expected. Writers refuse values a parser would reject (``ValueError``).
"""

from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, NamedTuple

from loki_exp.data import schema
from loki_exp.data.errors import DataFormatError, read_utf8

# ------------------------------------------------------------------------------------ constants
#: The exact first line of every label3d file (note: no space before the 14th name).
LABEL3D_HEADER = (
    "labels, track_id, stationary, pos_x, pos_y, pos_z, dim_x, dim_y, dim_z, yaw, vehicle_state, "
    "intended_actions, potential_destination,right turn/left turn/go forward/u turn/lane change not "
    "possible/none of the above"
)
LABEL3D_FIELDS: tuple[str, ...] = tuple(name.strip() for name in LABEL3D_HEADER.split(","))
NUM_LABEL3D_FIELDS = 14
assert len(LABEL3D_FIELDS) == NUM_LABEL3D_FIELDS

#: Classes a label3d row may carry: the agents plus the two static marker types.
LABEL3D_CLASSES: tuple[str, ...] = schema.AGENT_CLASSES + schema.MARKER_CLASSES
STATIONARY_VALUES: tuple[str, ...] = ("dynamic", "stationary")
VEHICLE_STATE_VALUES: tuple[str, ...] = schema.VEHICLE_STATES + (schema.NONE_LABEL,)
PEDESTRIAN_ACTION_VALUES: tuple[str, ...] = schema.PEDESTRIAN_ACTIONS + (schema.NONE_LABEL,)
LANE_FLAG_VALUES: tuple[int, ...] = (-1, 0, 1)
NUM_LANE_FLAGS = len(schema.LANE_FLAG_NAMES)
UNKNOWN_LANE: tuple[int, ...] = (-1,) * NUM_LANE_FLAGS

ODOM_FIELDS: tuple[str, ...] = ("x", "y", "z", "roll", "pitch", "yaw")
LABEL2D_INDENT = 6
LABEL2D_BOX_KEYS: tuple[str, ...] = ("top", "left", "height", "width")
#: label2d classes whose records carry no ``attributes`` key in the release.
LABEL2D_NO_ATTRIBUTES: tuple[str, ...] = (schema.ROAD_ENTRANCE_EXIT,)

#: Per-frame file kinds: name prefix -> extension. Suffixes are 4-digit, even, stepping by 2.
FRAME_FILE_KINDS: dict[str, str] = {"label3d": "txt", "label2d": "json", "odom": "txt"}
SUFFIX_DIGITS = 4
SECONDS_PER_SUFFIX = 0.1  # suffix 2 = 0.2 s: annotations at 5 Hz
SUFFIX_PER_FRAME = 2

#: Physical ranges (metres). Finite is not enough: 1e308 parses, then overflows in the first
#: subtraction. Coordinates (box centres in the ego frame, odometry in the world frame) stay within
#: 1000 km; a box (a bus is 12 m) is at most 50 m on each side.
MAX_COORDINATE_M = 1e6
MAX_BOX_SIZE_M = 50.0

_FLOAT_RE = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_INT_RE = re.compile(r"[+-]?\d+")
# Fast paths of the row parser (the release's spelling; anything else takes the full checks, which
# give the same value or the same error): a lane column of canonical flags, a track id's forbidden
# characters (``\s`` is exactly ``str.isspace``), the flags' allowed set.
_FLAG_ALTERNATIVES = "|".join(re.escape(str(v)) for v in LANE_FLAG_VALUES)
_LANE_FLAGS_RE = re.compile(rf"(?:{_FLAG_ALTERNATIVES})(?:\.(?:{_FLAG_ALTERNATIVES})){{{NUM_LANE_FLAGS - 1}}}")
_LANE_FLAG_OF = {str(v): v for v in LANE_FLAG_VALUES}
_LANE_FLAG_SET = frozenset(LANE_FLAG_VALUES)
_BAD_TRACK_ID_RE = re.compile(r'[\s,"]')


# ------------------------------------------------------------------------------------ records
@dataclass(frozen=True, kw_only=True)
class Box3D:
    """One label3d row: a 3D box in the ego/LiDAR frame (x forward, y left, z up; metres, radians).

    ``dim_y`` is the box's long axis (a vehicle's length); ``yaw`` rotates box-local axes about +z.
    String fields keep LOKI's literal ``"None"`` for "not applicable".
    """

    label: str
    track_id: str
    stationary: str = "dynamic"
    pos_x: float
    pos_y: float
    pos_z: float
    dim_x: float
    dim_y: float
    dim_z: float
    yaw: float
    vehicle_state: str = schema.NONE_LABEL
    intended_actions: str = schema.NONE_LABEL
    potential_destination: str = schema.NONE_LABEL
    lane_flags: tuple[int, ...] = UNKNOWN_LANE


class Odometry(NamedTuple):
    """Ego pose in the scenario's odometry (world) frame; the origin is arbitrary."""

    x: float
    y: float
    z: float
    roll: float
    pitch: float
    yaw: float


@dataclass(frozen=True)
class Object2D:
    """One label2d record: a front-camera box (pixels, top-left origin) with its attributes.

    ``attributes`` is None where the file has no ``attributes`` key (Road_Entrance_Exit); values are
    strings, lists of strings (``lane_information``, ``traffic_light_state``) or None (JSON null).
    """

    class_name: str
    track_id: str
    top: float
    left: float
    height: float
    width: float
    not_in_lidar: bool = False
    attributes: dict[str, Any] | None = field(default_factory=dict)


# -------------------------------------------------------------------------------- file names
def frame_file_name(kind: str, suffix: int) -> str:
    """``label3d_0004.txt`` for (``"label3d"``, 4)."""
    if kind not in FRAME_FILE_KINDS:
        raise ValueError(f"unknown frame file kind {kind!r}; expected one of {tuple(FRAME_FILE_KINDS)}")
    if suffix < 0 or suffix % SUFFIX_PER_FRAME or suffix >= 10**SUFFIX_DIGITS:
        raise ValueError(f"frame suffix {suffix} must be even and in [0, {10**SUFFIX_DIGITS})")
    return f"{kind}_{suffix:0{SUFFIX_DIGITS}d}.{FRAME_FILE_KINDS[kind]}"


def parse_frame_suffix(path: Path, kind: str) -> int:
    """The suffix of a per-frame file name; odd or malformed suffixes raise DataFormatError."""
    ext = FRAME_FILE_KINDS[kind]
    match = re.fullmatch(rf"{kind}_(\d+)\.{ext}", path.name)
    if match is None or len(match.group(1)) != SUFFIX_DIGITS:
        raise DataFormatError(path, None, f"file name {path.name!r}", f"{kind}_XXXX.{ext} with a 4-digit suffix")
    suffix = int(match.group(1))
    if suffix % SUFFIX_PER_FRAME:
        raise DataFormatError(path, None, f"odd frame suffix {suffix}", "even suffixes stepping by 2 (5 Hz)")
    return suffix


def frame_of_suffix(suffix: int) -> int:
    """Frame ordinal at 5 Hz (suffix / 2)."""
    return suffix // SUFFIX_PER_FRAME


def time_of_suffix(suffix: int) -> float:
    """Nominal time in seconds (suffix x 0.1 s)."""
    return suffix * SECONDS_PER_SUFFIX


# ---------------------------------------------------------------------------- value formatting
def format_number(value: float) -> str:
    """Shortest text that round-trips the float (``repr``); integral values lose ``.0`` (``1,1,1``)."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"non-finite number {value!r} cannot be written to a LOKI file")
    text = repr(value)
    return text[:-2] if text.endswith(".0") else text


def format_lane_flags(flags: Iterable[int]) -> str:
    """``1.0.0.0.0.0``: the six lane flags joined by ``.``."""
    return ".".join(str(int(f)) for f in flags)


def _parse_float(text: str, path: Path, line: int | None, what: str) -> float:
    if _FLOAT_RE.fullmatch(text):
        value = float(text)
        if math.isfinite(value):
            return value
    if text.strip().lower().lstrip("+-") in ("nan", "inf", "infinity"):
        raise DataFormatError(path, line, f"{what} {text!r} is not finite", f"a finite float for {what}")
    if not _FLOAT_RE.fullmatch(text):
        raise DataFormatError(path, line, f"{what} {text!r} is not a number", f"a decimal float for {what}")
    value = float(text)
    if not math.isfinite(value):  # e.g. 1e999
        raise DataFormatError(path, line, f"{what} {text!r} is not finite", f"a finite float for {what}")
    return value


def _parse_lane_flags(text: str, path: Path, line: int | None) -> tuple[int, ...]:
    if _LANE_FLAGS_RE.fullmatch(text):
        return tuple(_LANE_FLAG_OF[p] for p in text.split("."))
    parts = text.split(".")
    expected = f"{NUM_LANE_FLAGS} flags from {LANE_FLAG_VALUES} joined by '.' (e.g. 1.0.0.0.0.0)"
    if len(parts) != NUM_LANE_FLAGS or not all(_INT_RE.fullmatch(p) for p in parts):
        raise DataFormatError(path, line, f"lane column {text!r}", expected)
    flags = tuple(int(p) for p in parts)
    if any(f not in LANE_FLAG_VALUES for f in flags):
        raise DataFormatError(path, line, f"lane column {text!r}", expected)
    return flags


# -------------------------------------------------------------------------------------- label3d
def box_problem(box: Box3D) -> tuple[str, str] | None:
    """(what is wrong, what was expected) for a box no LOKI file may hold, or None when valid."""
    if box.label not in LABEL3D_CLASSES:
        return f"unknown class {box.label!r}", f"one of {LABEL3D_CLASSES}"
    if not box.track_id or _BAD_TRACK_ID_RE.search(box.track_id):
        return f"track_id {box.track_id!r}", "a non-empty id without spaces, commas or quotes"
    if box.stationary not in STATIONARY_VALUES:
        return f"stationary value {box.stationary!r}", f"one of {STATIONARY_VALUES}"
    geometry_ok = (math.isfinite(box.yaw) and abs(box.pos_x) <= MAX_COORDINATE_M
                   and abs(box.pos_y) <= MAX_COORDINATE_M and abs(box.pos_z) <= MAX_COORDINATE_M
                   and 0 < box.dim_x <= MAX_BOX_SIZE_M and 0 < box.dim_y <= MAX_BOX_SIZE_M
                   and 0 < box.dim_z <= MAX_BOX_SIZE_M)  # NaN fails every comparison
    for name in () if geometry_ok else ("pos_x", "pos_y", "pos_z", "dim_x", "dim_y", "dim_z", "yaw"):
        if not math.isfinite(getattr(box, name)):
            return f"{name} = {getattr(box, name)!r}", f"a finite float for {name}"
    for name in () if geometry_ok else ("pos_x", "pos_y", "pos_z"):
        problem = coordinate_problem(name, getattr(box, name), MAX_COORDINATE_M)
        if problem is not None:
            return problem
    for name in () if geometry_ok else ("dim_x", "dim_y", "dim_z"):
        value = getattr(box, name)
        if not 0 < value <= MAX_BOX_SIZE_M:
            return (f"{name} = {value!r} (box size {box.dim_x}, {box.dim_y}, {box.dim_z}) outside the physical range",
                    f"{name} in (0, {MAX_BOX_SIZE_M:g}] m")
    if box.vehicle_state not in VEHICLE_STATE_VALUES:
        return f"unknown vehicle_state {box.vehicle_state!r}", f"one of {VEHICLE_STATE_VALUES}"
    if box.intended_actions not in PEDESTRIAN_ACTION_VALUES:
        return f"unknown intended_actions {box.intended_actions!r}", f"one of {PEDESTRIAN_ACTION_VALUES}"
    if not box.potential_destination or "," in box.potential_destination:
        return f"potential_destination {box.potential_destination!r}", "None or a destination id"
    if len(box.lane_flags) != NUM_LANE_FLAGS or not _LANE_FLAG_SET.issuperset(box.lane_flags):
        return f"lane flags {box.lane_flags!r}", f"{NUM_LANE_FLAGS} flags from {LANE_FLAG_VALUES}"
    return None


def coordinate_problem(name: str, value: float, limit: float) -> tuple[str, str] | None:
    """(what is wrong, what was expected) for a coordinate beyond +-``limit`` metres, or None."""
    if abs(value) > limit:
        return f"{name} = {value!r} outside the physical range", f"|{name}| <= {limit:g} m"
    return None


def format_label3d_row(box: Box3D) -> str:
    """One data row (bare ``,`` separators, no newline)."""
    problem = box_problem(box)
    if problem is not None:
        raise ValueError(f"cannot write label3d row: {problem[0]}; expected {problem[1]}")
    numbers = (box.pos_x, box.pos_y, box.pos_z, box.dim_x, box.dim_y, box.dim_z, box.yaw)
    return ",".join(
        [box.label, box.track_id, box.stationary, *map(format_number, numbers), box.vehicle_state,
         box.intended_actions, box.potential_destination, format_lane_flags(box.lane_flags)]
    )


def write_label3d(path: str | Path, boxes: Iterable[Box3D]) -> None:
    """Header line plus one row per box, LF endings, trailing newline (as in the release)."""
    boxes = list(boxes)
    seen: set[str] = set()
    for box in boxes:
        if box.track_id in seen:
            raise ValueError(f"cannot write {path}: track_id {box.track_id!r} appears twice in one frame")
        seen.add(box.track_id)
    lines = [LABEL3D_HEADER] + [format_label3d_row(b) for b in boxes]
    Path(path).write_bytes(("\n".join(lines) + "\n").encode("utf-8"))


def _read_text(path: Path) -> str:
    if not path.is_file():
        raise DataFormatError(path, None, "file is missing", "a readable file")
    return read_utf8(path)


def parse_label3d(path: str | Path) -> list[tuple[int, Box3D]]:
    """(1-based line, box) for every data row; a header-only file gives an empty list."""
    path = Path(path)
    lines = _read_text(path).split("\n")
    if lines and lines[-1] == "":
        lines.pop()  # the trailing newline
    if not lines:
        raise DataFormatError(path, 1, "an empty file", f"the header line {LABEL3D_HEADER!r}")
    header = tuple(name.strip() for name in lines[0].rstrip("\r").split(","))
    if header != LABEL3D_FIELDS:
        raise DataFormatError(path, 1, f"header {lines[0]!r}", f"the header {LABEL3D_HEADER!r}")
    out: list[tuple[int, Box3D]] = []
    seen: dict[str, int] = {}
    for number, text in enumerate(lines[1:], start=2):
        box = _parse_label3d_row(text.rstrip("\r"), path, number)
        if box.track_id in seen:
            raise DataFormatError(
                path, number, f"track_id {box.track_id} again (first on line {seen[box.track_id]})",
                "one row per (frame, track_id)",
            )
        seen[box.track_id] = number
        out.append((number, box))
    return out


def _parse_label3d_row(text: str, path: Path, line: int) -> Box3D:
    if not text.strip():
        raise DataFormatError(path, line, "an empty line", f"{NUM_LABEL3D_FIELDS} comma-separated fields")
    fields_ = text.split(",") if '"' not in text else next(csv.reader([text]))  # csv only for quoting
    if len(fields_) != NUM_LABEL3D_FIELDS:
        raise DataFormatError(path, line, f"{len(fields_)} fields", f"{NUM_LABEL3D_FIELDS} comma-separated fields")
    f = [v.strip() for v in fields_]
    numbers = [_parse_float(f[i], path, line, LABEL3D_FIELDS[i]) for i in range(3, 10)]
    box = Box3D(
        label=f[0], track_id=f[1], stationary=f[2],
        pos_x=numbers[0], pos_y=numbers[1], pos_z=numbers[2],
        dim_x=numbers[3], dim_y=numbers[4], dim_z=numbers[5], yaw=numbers[6],
        vehicle_state=f[10], intended_actions=f[11], potential_destination=f[12],
        lane_flags=_parse_lane_flags(f[13], path, line),
    )
    problem = box_problem(box)
    if problem is not None:
        raise DataFormatError(path, line, *problem)
    return box


# ----------------------------------------------------------------------------------------- odom
def write_odom(path: str | Path, x: float, y: float, z: float, roll: float, pitch: float, yaw: float) -> None:
    """One line ``x,y,z,roll,pitch,yaw`` and LF, no header."""
    text = ",".join(format_number(v) for v in (x, y, z, roll, pitch, yaw))
    Path(path).write_bytes((text + "\n").encode("utf-8"))


def parse_odom(path: str | Path) -> Odometry:
    """The six floats of an odometry file; a missing, short or extra-line file raises."""
    path = Path(path)
    lines = _read_text(path).split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    expected = "one line of 6 comma-separated floats x,y,z,roll,pitch,yaw"
    if len(lines) != 1:
        raise DataFormatError(path, None, f"{len(lines)} lines", expected)
    values = lines[0].rstrip("\r").split(",")
    if len(values) != len(ODOM_FIELDS):
        raise DataFormatError(path, 1, f"{len(values)} values", expected)
    odom = Odometry(*(_parse_float(v.strip(), path, 1, name) for v, name in zip(values, ODOM_FIELDS)))
    for name in ("x", "y", "z"):
        problem = coordinate_problem(name, getattr(odom, name), MAX_COORDINATE_M)
        if problem is not None:
            raise DataFormatError(path, 1, *problem)
    return odom


# -------------------------------------------------------------------------------------- label2d
def _attribute_problem(class_name: str, attributes: Any) -> str | None:
    """What is wrong with an attributes value (None = fine)."""
    if class_name in LABEL2D_NO_ATTRIBUTES:
        return None if attributes is None else f"attributes on a {class_name} record"
    if not isinstance(attributes, dict):
        return f"attributes {attributes!r} (not an object)"
    for key, value in attributes.items():
        is_list = isinstance(value, list) and all(isinstance(v, str) for v in value)
        if not (value is None or isinstance(value, str) or is_list):
            return f"attribute {key} = {value!r} (not a string, list of strings or null)"
    lanes = attributes.get("lane_information")
    if lanes is not None and (not isinstance(lanes, list) or any(v not in schema.LANE_FLAG_NAMES for v in lanes)):
        return f"lane_information {lanes!r} (values must come from {schema.LANE_FLAG_NAMES})"
    return None


def object2d_problem(obj: Object2D) -> tuple[str, str] | None:
    """(what is wrong, what was expected) for a record no label2d file may hold, or None."""
    if obj.class_name not in schema.LABEL2D_KEYS:
        return f"unknown class {obj.class_name!r}", f"one of {schema.LABEL2D_KEYS}"
    if not obj.track_id:
        return "an empty track_id", "a non-empty id"
    for key in LABEL2D_BOX_KEYS:
        value = getattr(obj, key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            return f"box {key} = {value!r}", "finite pixel coordinates"
    if not isinstance(obj.not_in_lidar, bool):
        return f"not_in_lidar = {obj.not_in_lidar!r}", "true or false"
    problem = _attribute_problem(obj.class_name, obj.attributes)
    if problem is not None:
        expected = "no attributes" if obj.class_name in LABEL2D_NO_ATTRIBUTES else "an attributes object"
        return problem, expected
    return None


def write_label2d(path: str | Path, objects: Iterable[Object2D]) -> None:
    """All 12 class keys in release order, 6-space indent, no trailing newline."""
    tree: dict[str, dict[str, Any]] = {name: {} for name in schema.LABEL2D_KEYS}
    for obj in objects:
        problem = object2d_problem(obj)
        if problem is not None:
            raise ValueError(f"cannot write label2d record {obj.track_id!r}: {problem[0]}; expected {problem[1]}")
        if obj.track_id in tree[obj.class_name]:
            raise ValueError(f"cannot write {path}: {obj.class_name} track_id {obj.track_id!r} appears twice")
        record: dict[str, Any] = {
            "box": {key: getattr(obj, key) for key in LABEL2D_BOX_KEYS},
            "not_in_lidar": obj.not_in_lidar,
        }
        if obj.attributes is not None:
            record["attributes"] = obj.attributes
        tree[obj.class_name][obj.track_id] = record
    Path(path).write_bytes(json.dumps(tree, indent=LABEL2D_INDENT).encode("utf-8"))


def _line_of(text: str, needle: str) -> int | None:
    """1-based line of the first occurrence of ``needle`` (to point an error at a JSON record)."""
    pos = text.find(needle)
    return None if pos < 0 else text.count("\n", 0, pos) + 1


def _no_duplicate_keys(path: Path, text: str):
    def hook(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in pairs:
            if key in out:
                raise DataFormatError(path, _line_of(text, f'"{key}"'), f"key {key!r} twice in one object", "unique keys")
            out[key] = value
        return out

    return hook


def parse_label2d(path: str | Path) -> list[tuple[int | None, Object2D]]:
    """(line of the record's track_id, record) for every 2D object, classes in file order."""
    path = Path(path)
    text = _read_text(path)
    try:
        tree = json.loads(text, object_pairs_hook=_no_duplicate_keys(path, text))
    except json.JSONDecodeError as err:
        raise DataFormatError(path, err.lineno, f"invalid JSON ({err.msg})", "a label2d JSON object") from None
    if not isinstance(tree, dict):
        raise DataFormatError(path, 1, f"a JSON {type(tree).__name__}", "an object keyed by class")
    if tuple(tree) != schema.LABEL2D_KEYS:
        missing = [k for k in schema.LABEL2D_KEYS if k not in tree]
        extra = [k for k in tree if k not in schema.LABEL2D_KEYS]
        found = f"class keys {list(tree)} (missing {missing}, unknown {extra})"
        if not missing and not extra:  # the 12 keys, out of order: point at the first misplaced one
            first = next(k for k, want in zip(tree, schema.LABEL2D_KEYS) if k != want)
            found, line = f"class key {first!r} out of order in {list(tree)}", _line_of(text, f'"{first}"')
        else:
            line = _line_of(text, f'"{extra[0]}"') if extra else None
        raise DataFormatError(path, line, found, f"exactly the 12 keys {list(schema.LABEL2D_KEYS)} in this order")
    out: list[tuple[int | None, Object2D]] = []
    for class_name, records in tree.items():
        if not isinstance(records, dict):
            raise DataFormatError(path, _line_of(text, f'"{class_name}"'), f"{class_name} is not an object",
                                  "an object keyed by track_id")
        for track_id, record in records.items():
            line = _line_of(text, f'"{track_id}"')
            out.append((line, _parse_record(path, line, class_name, track_id, record)))
    return out


def _parse_record(path: Path, line: int | None, class_name: str, track_id: str, record: Any) -> Object2D:
    allowed = {"box", "not_in_lidar", "attributes"}
    if not isinstance(record, dict) or not {"box", "not_in_lidar"} <= set(record) or set(record) - allowed:
        keys = sorted(record) if isinstance(record, dict) else record
        raise DataFormatError(path, line, f"record {keys!r}", "keys box, not_in_lidar and optionally attributes")
    box = record["box"]
    if not isinstance(box, dict) or set(box) != set(LABEL2D_BOX_KEYS):
        raise DataFormatError(path, line, f"box {box!r}", f"an object with keys {LABEL2D_BOX_KEYS}")
    obj = Object2D(
        class_name=class_name, track_id=track_id, **{k: box[k] for k in LABEL2D_BOX_KEYS},
        not_in_lidar=record["not_in_lidar"], attributes=record.get("attributes"),
    )
    problem = object2d_problem(obj)
    if problem is not None:
        raise DataFormatError(path, line, *problem)
    return obj
