"""Reader of LOKI-format folders (the real release and the SUMO benchmark): files -> world-frame tables.

``load_scenes(root)`` walks ``root/scenario_NNN`` (flat release layout or the ``label/ odometry/``
sub-folders of the official page), parses every frame strictly (:mod:`loki_format`) and returns
:class:`LokiTables`: the canonical tracks table of DESIGN.md plus scenario side tables. Poses go to
the odometry ("world") frame with R = Rz(yaw) Ry(pitch) Rx(roll); an agent's heading is the world
direction of its box's long (local y) axis, which is odom yaw + box yaw + pi/2 on level ground.

:class:`LokiSource` turns a folder into cached :class:`~loki_exp.data.batch.SceneSample` splits;
:func:`loki_datamodule` builds the data module of ``data=loki``.
"""

from __future__ import annotations

import hashlib
import json
import logging
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Mapping

import numpy as np
import pandas as pd

from loki_exp.data import schema
from loki_exp.data.batch import SceneSample
from loki_exp.data.cache import cached, file_fingerprints
from loki_exp.data.errors import DataFormatError, read_utf8
from loki_exp.data.loki_format import (
    Box3D,
    Odometry,
    parse_frame_suffix,
    parse_label2d,
    parse_label3d,
    parse_odom,
    SUFFIX_PER_FRAME,
    frame_of_suffix,
    time_of_suffix,
)
from loki_exp.data.windows import WindowConfig, build_samples, split_scenarios

if TYPE_CHECKING:  # the data module pulls in Lightning, which `python -m loki_exp.data stats` never needs
    from loki_exp.data.datamodule import SceneDataModule

log = logging.getLogger(__name__)
SPLITS = ("train", "val", "test")  # = datamodule.SPLITS (a test checks), kept here to avoid importing Lightning

SCENARIO_RE = re.compile(r"scenario_\d{3,}")
#: Where each per-frame file kind may sit inside a scenario folder: flat, or the page's sub-folder.
SUBFOLDERS: dict[str, tuple[str, ...]] = {"label3d": ("", "label"), "label2d": ("", "label"), "odom": ("", "odometry")}
FILE_PATTERNS: dict[str, str] = {"label3d": "label3d_*.txt", "label2d": "label2d_*.json", "odom": "odom_*.txt"}

FRAME_COLUMNS = ("scenario", "frame", "t", "suffix", "odom_x", "odom_y", "odom_z", "odom_roll", "odom_pitch", "odom_yaw")
MARKER_COLUMNS = ("scenario", "frame", "t", "track_id", "x", "y", "z")
ATTRIBUTE_COLUMNS = (
    "scenario", "frame", "track_id", "class_2d", "class_3d", "top", "left", "height", "width", "not_in_lidar",
    "lane_information", "relative_position", "age", "gender",
)
TRAFFIC_LIGHT_COLUMNS = ("scenario", "frame", "track_id", "states")
TRAFFIC_SIGN_COLUMNS = ("scenario", "frame", "track_id", "sign_type")
DESTINATION_REF_COLUMNS = ("scenario", "frame", "track_id", "destination")


@dataclass
class LokiTables:
    """Everything a LOKI-format folder holds that the experiments use, in the world (odometry) frame.

    ``tracks`` has exactly :data:`schema.TRACK_COLUMNS` (one row per scenario, frame, agent).
    ``frames``: ego pose per frame. ``road_points`` / ``destinations``: Road_Entrance_Exit and
    Potential_Destination 3D rows. ``attributes_2d``: every 2D agent record joined to its 3D class on
    (scenario, frame, track_id) (``class_3d`` missing when the frame has no 3D box). ``traffic_lights``
    (``states`` a tuple of strings) and ``traffic_signs``: 2D-only objects. ``destination_refs``:
    agent rows whose ``potential_destination`` column names a destination (not ``None``).
    """

    tracks: pd.DataFrame
    frames: pd.DataFrame
    road_points: pd.DataFrame
    destinations: pd.DataFrame
    attributes_2d: pd.DataFrame
    traffic_lights: pd.DataFrame
    traffic_signs: pd.DataFrame
    destination_refs: pd.DataFrame


# --------------------------------------------------------------------------------- geometry
def rotation_zyx(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """[..., 3, 3] R = Rz(yaw) Ry(pitch) Rx(roll): the ego -> world rotation of LOKI odometry."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.stack(
        [
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
            np.stack([-sp, cp * sr, cp * cr], -1),
        ],
        -2,
    )


def boxes_to_world(pos_ego: np.ndarray, box_yaw: np.ndarray, odom: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions [N, 3] and headings [N] of boxes; ``odom`` [N, 6] is x, y, z, roll, pitch, yaw.

    The heading is the world bird's-eye direction of the box-local +y axis (the long axis), i.e.
    R @ Rz(box_yaw) @ (0, 1, 0).
    """
    rot = rotation_zyx(odom[:, 3], odom[:, 4], odom[:, 5])
    pos_world = np.einsum("nij,nj->ni", rot, pos_ego) + odom[:, :3]
    long_axis_ego = np.stack([-np.sin(box_yaw), np.cos(box_yaw), np.zeros_like(box_yaw)], -1)
    long_axis_world = np.einsum("nij,nj->ni", rot, long_axis_ego)
    return pos_world, np.arctan2(long_axis_world[:, 1], long_axis_world[:, 0])


# ------------------------------------------------------------------------------ file discovery
def scenario_dirs(root: str | Path) -> list[Path]:
    """The ``scenario_NNN`` folders of a root, sorted; a missing root or none found raises."""
    root = Path(root)
    if not root.is_dir():
        raise DataFormatError(root, None, "no such folder", "a folder of scenario_NNN sub-folders")
    found = sorted(p for p in root.iterdir() if p.is_dir() and SCENARIO_RE.fullmatch(p.name))
    if not found:
        raise DataFormatError(root, None, "no scenario_NNN folders", "a folder of scenario_NNN sub-folders")
    others = [p.name for p in root.iterdir() if p not in found]
    if others:
        log.info("%s: %d entries that are not scenario_NNN folders ignored (e.g. %s)", root, len(others), others[0])
    return found


def scenario_frame_files(scenario_dir: Path) -> dict[int, dict[str, Path]]:
    """suffix -> {kind: path} for label3d, label2d and odom; every kind must exist for every frame.

    Suffixes must be even, 4-digit and step by 2 with no gap (the release has none; a gap would
    silently break the 8 s windows).
    """
    files: dict[str, dict[int, Path]] = {kind: {} for kind in FILE_PATTERNS}
    for kind, pattern in FILE_PATTERNS.items():
        for sub in SUBFOLDERS[kind]:
            folder = scenario_dir / sub if sub else scenario_dir
            for path in sorted(folder.glob(pattern)) if folder.is_dir() else ():
                suffix = parse_frame_suffix(path, kind)
                if suffix in files[kind]:
                    raise DataFormatError(path, None, f"a second {kind} file for frame {suffix:04d} "
                                          f"(also {files[kind][suffix]})", "one file per frame (flat or sub-folder layout)")
                files[kind][suffix] = path
    suffixes = sorted(files["label3d"])
    if not suffixes:
        raise DataFormatError(scenario_dir, None, "no label3d_XXXX.txt files",
                              "a scenario folder with label3d, label2d and odom files per frame")
    for kind in ("label2d", "odom"):
        for suffix in suffixes:
            if suffix not in files[kind]:
                name = f"{kind}_{suffix:04d}.{'json' if kind == 'label2d' else 'txt'}"
                raise DataFormatError(scenario_dir / name, None, "file is missing",
                                      f"a {kind} file for every label3d frame")
        orphans = sorted(set(files[kind]) - set(suffixes))
        if orphans:
            raise DataFormatError(files[kind][orphans[0]], None, f"a {kind} file without label3d_{orphans[0]:04d}.txt",
                                  "a label3d file for every frame")
    for before, after in zip(suffixes, suffixes[1:]):
        if after - before != SUFFIX_PER_FRAME:
            raise DataFormatError(files["label3d"][after], None, f"frame suffix {after:04d} right after {before:04d}",
                                  "suffixes stepping by 2 with no gap")
    return {s: {kind: files[kind][s] for kind in FILE_PATTERNS} for s in suffixes}


def source_files(root: str | Path) -> list[Path]:
    """Every per-frame file the reader would parse (for cache keys); validates the layout."""
    return [p for d in scenario_dirs(root) for frame in scenario_frame_files(d).values() for p in frame.values()]


# --------------------------------------------------------------------------------- the reader
def _action_of(box: Box3D) -> str | None:
    """The raw current-frame action in the agent's own vocabulary; LOKI's literal None -> missing."""
    label = box.intended_actions if schema.agent_type_of(box.label) == "pedestrian" else box.vehicle_state
    return None if label == schema.NONE_LABEL else label


def _other_type_action(box: Box3D) -> bool:
    """True when the column of the *other* agent type holds a label (ignored; counted and logged)."""
    other = box.vehicle_state if schema.agent_type_of(box.label) == "pedestrian" else box.intended_actions
    return other != schema.NONE_LABEL


class _ScenarioReader:
    """Accumulates the rows of one scenario; checks that a track keeps its 3D class."""

    def __init__(self, scenario_dir: Path) -> None:
        self.name = scenario_dir.name
        self.dir = scenario_dir
        self.agent_rows: list[dict[str, Any]] = []
        self.agent_odom: list[Odometry] = []
        self.agent_pos: list[tuple[float, float, float]] = []
        self.agent_yaw: list[float] = []
        self.marker_rows: dict[str, list[dict[str, Any]]] = {c: [] for c in schema.MARKER_CLASSES}
        self.frame_rows: list[dict[str, Any]] = []
        self.attr_rows: list[dict[str, Any]] = []
        self.light_rows: list[dict[str, Any]] = []
        self.sign_rows: list[dict[str, Any]] = []
        self.destination_ref_rows: list[dict[str, Any]] = []
        self.class_of: dict[str, tuple[str, Path, int]] = {}
        self.counts = {"class_mismatch_2d_3d": 0, "only_2d": 0, "other_type_action": 0, "marker_2d": 0}

    def read(self) -> None:
        for suffix, paths in scenario_frame_files(self.dir).items():
            odom = parse_odom(paths["odom"])
            frame, t = frame_of_suffix(suffix), time_of_suffix(suffix)
            self.frame_rows.append({"scenario": self.name, "frame": frame, "t": t, "suffix": suffix,
                                    **{f"odom_{k}": v for k, v in odom._asdict().items()}})
            classes_3d = self._read_label3d(paths["label3d"], frame, t, odom)
            self._read_label2d(paths["label2d"], frame, classes_3d)

    def _read_label3d(self, path: Path, frame: int, t: float, odom: Odometry) -> dict[str, str]:
        classes: dict[str, str] = {}
        for line, box in parse_label3d(path):
            first = self.class_of.setdefault(box.track_id, (box.label, path, line))
            if first[0] != box.label:
                raise DataFormatError(path, line, f"track {box.track_id} as {box.label}",
                                      f"its class from {first[1].name}:{first[2]} ({first[0]})")
            classes[box.track_id] = box.label
            base = {"scenario": self.name, "frame": frame, "t": t, "track_id": box.track_id}
            if box.label in schema.MARKER_CLASSES:
                self.marker_rows[box.label].append({**base, "odom": odom, "pos": (box.pos_x, box.pos_y, box.pos_z)})
                continue
            self.counts["other_type_action"] += _other_type_action(box)
            if box.potential_destination != schema.NONE_LABEL:
                self.destination_ref_rows.append({**base, "destination": box.potential_destination})
            self.agent_rows.append({
                **base, "agent_class": box.label, "agent_type": schema.agent_type_of(box.label),
                "length": box.dim_y, "width": box.dim_x, "action": _action_of(box),
                **dict(zip(schema.LANE_COLUMNS, box.lane_flags)),
            })
            self.agent_odom.append(odom)
            self.agent_pos.append((box.pos_x, box.pos_y, box.pos_z))
            self.agent_yaw.append(box.yaw)
        return classes

    def _read_label2d(self, path: Path, frame: int, classes_3d: dict[str, str]) -> None:
        for _, obj in parse_label2d(path):
            base = {"scenario": self.name, "frame": frame, "track_id": obj.track_id}
            attributes = obj.attributes or {}
            if obj.class_name == "Traffic_Light":
                self.light_rows.append({**base, "states": tuple(attributes.get("traffic_light_state") or ())})
            elif obj.class_name == "Traffic_Sign":
                self.sign_rows.append({**base, "sign_type": attributes.get("traffic_sign_type")})
            elif obj.class_name in schema.AGENT_CLASSES:
                class_3d = classes_3d.get(obj.track_id)
                self.counts["only_2d"] += class_3d is None
                self.counts["class_mismatch_2d_3d"] += class_3d is not None and class_3d != obj.class_name
                lanes = attributes.get("lane_information")
                self.attr_rows.append({
                    **base, "class_2d": obj.class_name, "class_3d": class_3d, "top": obj.top, "left": obj.left,
                    "height": obj.height, "width": obj.width, "not_in_lidar": obj.not_in_lidar,
                    "lane_information": None if lanes is None else tuple(lanes),
                    **{k: attributes.get(k) for k in ("relative_position", "age", "gender")},
                })
            else:  # a 2D box of a marker: the 3D rows give its position
                self.counts["marker_2d"] += 1


def _agents_frame(readers: list[_ScenarioReader]) -> pd.DataFrame:
    rows = [r for reader in readers for r in reader.agent_rows]
    if not rows:
        return pd.DataFrame({c: pd.Series(dtype=_track_dtype(c)) for c in schema.TRACK_COLUMNS})
    odom = np.array([o for reader in readers for o in reader.agent_odom], dtype=np.float64)
    pos = np.array([p for reader in readers for p in reader.agent_pos], dtype=np.float64)
    yaw = np.array([y for reader in readers for y in reader.agent_yaw], dtype=np.float64)
    world, heading = boxes_to_world(pos, yaw, odom)
    table = pd.DataFrame(rows)
    table["x"], table["y"], table["heading"] = world[:, 0], world[:, 1], heading
    table = table[list(schema.TRACK_COLUMNS)].astype({c: _track_dtype(c) for c in schema.TRACK_COLUMNS})
    return table.sort_values(["scenario", "frame", "track_id"], ignore_index=True)


def _track_dtype(column: str) -> str:
    if column == "frame" or column in schema.LANE_COLUMNS:
        return "int64"
    if column in ("t", "x", "y", "heading", "length", "width"):
        return "float64"
    return "object"


def _markers_frame(readers: list[_ScenarioReader], marker: str) -> pd.DataFrame:
    rows = [r for reader in readers for r in reader.marker_rows[marker]]
    if not rows:
        dtypes = {"frame": "int64", "t": "float64", "x": "float64", "y": "float64", "z": "float64"}
        return pd.DataFrame({c: pd.Series(dtype=dtypes.get(c, "object")) for c in MARKER_COLUMNS})
    world, _ = boxes_to_world(np.array([r["pos"] for r in rows]), np.zeros(len(rows)),
                              np.array([r["odom"] for r in rows], dtype=np.float64))
    table = pd.DataFrame([{k: r[k] for k in ("scenario", "frame", "t", "track_id")} for r in rows])
    table["x"], table["y"], table["z"] = world[:, 0], world[:, 1], world[:, 2]
    return table[list(MARKER_COLUMNS)]


def _rows_frame(rows: list[dict[str, Any]], columns: Iterable[str]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=list(columns))


def load_scenes(root: str | Path) -> LokiTables:
    """Read every scenario under ``root`` into world-frame tables; bad input raises DataFormatError."""
    readers = [_ScenarioReader(d) for d in scenario_dirs(root)]
    for reader in readers:
        reader.read()
    totals = {k: sum(r.counts[k] for r in readers) for k in readers[0].counts}
    log.info("%s: %d scenarios, %d frames, %d agent boxes", root, len(readers),
             sum(len(r.frame_rows) for r in readers), sum(len(r.agent_rows) for r in readers))
    log.info("2D agent records whose 2D class differs from the 3D class (joined on track_id): %d",
             totals["class_mismatch_2d_3d"])
    log.info("2D agent records with no 3D box in the same frame (kept in attributes_2d only): %d", totals["only_2d"])
    log.info("2D boxes of Road_Entrance_Exit / Potential_Destination markers (not kept, 3D rows are): %d",
             totals["marker_2d"])
    if totals["other_type_action"]:
        log.warning("agent boxes with an action in the other agent type's column (ignored): %d",
                    totals["other_type_action"])
    return LokiTables(
        tracks=_agents_frame(readers),
        frames=_rows_frame([r for x in readers for r in x.frame_rows], FRAME_COLUMNS),
        road_points=_markers_frame(readers, schema.ROAD_ENTRANCE_EXIT),
        destinations=_markers_frame(readers, schema.POTENTIAL_DESTINATION),
        attributes_2d=_rows_frame([r for x in readers for r in x.attr_rows], ATTRIBUTE_COLUMNS),
        traffic_lights=_rows_frame([r for x in readers for r in x.light_rows], TRAFFIC_LIGHT_COLUMNS),
        traffic_signs=_rows_frame([r for x in readers for r in x.sign_rows], TRAFFIC_SIGN_COLUMNS),
        destination_refs=_rows_frame([r for x in readers for r in x.destination_ref_rows], DESTINATION_REF_COLUMNS),
    )


def load_tracks(root: str | Path) -> pd.DataFrame:
    """The canonical tracks table (world frame) of a LOKI-format folder."""
    return load_scenes(root).tracks


# ------------------------------------------------------------------------------- sample source
def _line_of_name(text: str, name: str, occurrence: int = 1) -> int | None:
    """1-based line of the ``occurrence``-th ``"name"`` in a JSON text (to point at a split entry)."""
    pos = -1
    for _ in range(occurrence):
        pos = text.find(json.dumps(name), pos + 1)
        if pos < 0:
            return None
    return text.count("\n", 0, pos) + 1


def read_split_file(path: Path, scenarios: list[str]) -> dict[str, list[str]]:
    """A JSON ``{"train": [...], "val": [...], "test": [...]}`` of scenario names, checked against the root."""
    expected = 'JSON {"train": [...], "val": [...], "test": [...]}'
    if not path.is_file():
        raise DataFormatError(path, None, "file is missing", f"a split file, {expected}")
    text = read_utf8(path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise DataFormatError(path, err.lineno, f"invalid JSON ({err.msg})", expected) from None
    if not isinstance(data, dict) or set(data) != set(SPLITS) or not all(isinstance(v, list) for v in data.values()):
        found = f"keys {sorted(data)}" if isinstance(data, dict) else f"a JSON {type(data).__name__}"
        if isinstance(data, dict) and set(data) == set(SPLITS):
            bad = next(k for k in SPLITS if not isinstance(data[k], list))
            found = f"{bad} = {data[bad]!r} (not a list)"
        raise DataFormatError(path, 1, found, f"an object with lists under exactly {SPLITS}")
    known, seen = set(scenarios), {}
    for split in SPLITS:
        for name in data[split]:
            if name not in known:
                raise DataFormatError(path, _line_of_name(text, str(name)), f"scenario {name!r} in {split}",
                                      "scenarios of the data root")
            if name in seen:
                raise DataFormatError(path, _line_of_name(text, name, 2), f"scenario {name!r} in {seen[name]} and "
                                      f"{split}" if seen[name] != split else f"scenario {name!r} twice in {split}",
                                      "disjoint splits, each scenario once")
            seen[name] = split
    unused = known - set(seen)
    if unused:
        log.info("split file %s leaves %d scenarios of the root unused", path, len(unused))
    return {split: list(data[split]) for split in SPLITS}


class LokiSource:
    """SampleSource of a LOKI-format folder: read, split by scenario, window, cache (all splits at once)."""

    def __init__(
        self,
        root: str | Path,
        windows: WindowConfig | Mapping[str, Any],
        cache_dir: str | Path | None,
        split_file: str | Path | None = None,
    ) -> None:
        self.root = Path(root)
        self.windows = windows if isinstance(windows, WindowConfig) else WindowConfig.from_mapping(windows)
        self.cache_dir = None if cache_dir is None else Path(cache_dir)
        self.split_file = None if split_file is None else Path(split_file)
        self._samples: dict[str, list[SceneSample]] | None = None

    def load(self, split: str) -> list[SceneSample]:
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; expected one of {SPLITS}")
        if self._samples is None:
            self._samples = self._load_all()
        return self._samples[split]

    def _load_all(self) -> dict[str, list[SceneSample]]:
        extra = [self.split_file] if self.split_file is not None else []
        key = {
            "source": "loki",
            "root": str(self.root.resolve()),
            "files": file_fingerprints(source_files(self.root) + extra),
            "windows": asdict(self.windows),
            "split_file": None if self.split_file is None else str(self.split_file.resolve()),
        }
        if self.cache_dir is None:
            return self._build()
        root = self.root.resolve()
        name = f"loki-{root.name}-{hashlib.sha256(str(root).encode()).hexdigest()[:8]}"
        return cached(key, self._build, self.cache_dir, name=name)

    def _build(self) -> dict[str, list[SceneSample]]:
        tables = load_scenes(self.root)
        names = sorted(tables.frames["scenario"].unique())
        if self.split_file is not None:
            splits = read_split_file(self.split_file, names)
        else:
            splits = split_scenarios(names, self.windows)
        return {
            split: build_samples(tables.tracks, tables.road_points, self.windows, scenarios=members, label=split)
            for split, members in splits.items()
        }


def loki_datamodule(
    root: str | Path,
    windows: WindowConfig | Mapping[str, Any],
    cache_dir: str | Path | None = None,
    split_file: str | Path | None = None,
    **loader_options: Any,
) -> "SceneDataModule":
    """The data module of ``data=loki``: a :class:`LokiSource` from flat config keys, so that
    ``data.root=...`` is top-level and ``data.windows.*`` stays readable by the model configs."""
    from loki_exp.data.datamodule import SceneDataModule

    return SceneDataModule(LokiSource(root, windows, cache_dir, split_file), **loader_options)
