"""The reader of LOKI-format folders (the real release and the SUMO benchmark): files -> world tables.

``load_scenes(root)`` walks the folder (:mod:`.layout`), parses every frame strictly
(:mod:`loki_exp.data.loki_format`) and returns :class:`LokiTables`: the canonical tracks table of
DESIGN.md plus scenario side tables, with poses in the odometry ("world") frame (:mod:`.geometry`).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import pandas as pd

from loki_exp.data import schema
from loki_exp.data.errors import DataFormatError
from loki_exp.data.loki.geometry import boxes_to_world
from loki_exp.data.loki.layout import scenario_dirs, scenario_frame_files
from loki_exp.data.loki_format import (
    Box3D, Odometry, frame_of_suffix, parse_label2d, parse_label3d, parse_odom, time_of_suffix,
)

log = logging.getLogger(__name__)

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
            first_agent = len(self.agent_rows)
            classes_3d = self._read_label3d(paths["label3d"], frame, t, odom)
            lights, on_ego_road = self._read_label2d(paths["label2d"], frame, classes_3d)
            for row in self.agent_rows[first_agent:]:
                row.update(zip(schema.SIGNAL_COLUMNS, (*lights, on_ego_road.get(row["track_id"], -1))))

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

    def _read_label2d(self, path: Path, frame: int, classes_3d: dict[str, str]
                      ) -> tuple[tuple[int, int, int, int], dict[str, int]]:
        """Records the frame's 2D rows; returns its signal flags (the colours of the lights in view,
        OR-ed) and each agent's ``on_ego_road`` flag (:data:`schema.SIGNAL_COLUMNS`)."""
        lights = [0, 0, 0, 0]
        on_ego_road: dict[str, int] = {}
        for line, obj in parse_label2d(path):
            base = {"scenario": self.name, "frame": frame, "track_id": obj.track_id}
            attributes = obj.attributes or {}
            if obj.class_name == "Traffic_Light":
                states = tuple(attributes.get("traffic_light_state") or ())
                lights = [max(a, b) for a, b in zip(lights, traffic_light_flags(states, path, line))]
                self.light_rows.append({**base, "states": states})
            elif obj.class_name == "Traffic_Sign":
                self.sign_rows.append({**base, "sign_type": attributes.get("traffic_sign_type")})
            elif obj.class_name in schema.AGENT_CLASSES:
                class_3d = classes_3d.get(obj.track_id)
                self.counts["only_2d"] += class_3d is None
                self.counts["class_mismatch_2d_3d"] += class_3d is not None and class_3d != obj.class_name
                lanes = attributes.get("lane_information")
                if attributes.get("relative_position") is not None:  # pedestrians have none
                    on_ego_road[obj.track_id] = on_ego_road_flag(attributes["relative_position"], path, line)
                self.attr_rows.append({
                    **base, "class_2d": obj.class_name, "class_3d": class_3d, "top": obj.top, "left": obj.left,
                    "height": obj.height, "width": obj.width, "not_in_lidar": obj.not_in_lidar,
                    "lane_information": None if lanes is None else tuple(lanes),
                    **{k: attributes.get(k) for k in ("relative_position", "age", "gender")},
                })
            else:  # a 2D box of a marker: the 3D rows give its position
                self.counts["marker_2d"] += 1
        return tuple(lights), on_ego_road


def traffic_light_flags(states: Iterable[str], path: Path, line: int | None) -> tuple[int, int, int, int]:
    """(red, yellow, green round, green arrow) of one light's ``traffic_light_state`` list; a
    state that is not ``Not visible`` nor "<Red|Yellow|Green> <shape>" raises, naming the file."""
    red = yellow = green = arrow = 0
    for state in states:
        if state == schema.TRAFFIC_LIGHT_NOT_VISIBLE:
            continue
        colour, _, shape = str(state).partition(" ")
        if colour not in schema.TRAFFIC_LIGHT_COLOURS or not shape:
            raise DataFormatError(path, line, f"traffic_light_state entry {state!r}",
                                  f"{schema.TRAFFIC_LIGHT_NOT_VISIBLE!r} or '<colour> <shape>' with a colour "
                                  f"in {schema.TRAFFIC_LIGHT_COLOURS} (e.g. 'Red round', 'Green left')")
        red |= colour == "Red"
        yellow |= colour == "Yellow"
        green |= colour == "Green" and shape == "round"
        arrow |= colour == "Green" and shape != "round"
    return int(red), int(yellow), int(green), int(arrow)


def on_ego_road_flag(relative_position: Any, path: Path, line: int | None) -> int:
    """1 for a lane number relative to the ego's (``0``, ``l1``, ``r2``, ...), 0 for
    ``None of the above``; anything else raises, naming the file."""
    text = str(relative_position)
    if text == schema.RELATIVE_POSITION_OFF_ROAD:
        return 0
    if text == "0" or (len(text) > 1 and text[0] in "lr" and text[1:].isdigit()):
        return 1
    raise DataFormatError(path, line, f"relative_position {relative_position!r}",
                          f"'0', 'l<n>', 'r<n>' or {schema.RELATIVE_POSITION_OFF_ROAD!r}")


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
    if column == "frame" or column in schema.LANE_COLUMNS or column in schema.SIGNAL_COLUMNS:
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


def _read_scenario(scenario_dir: Path) -> _ScenarioReader:
    """One scenario's rows (a worker's task: what the tables are built from, nothing else)."""
    reader = _ScenarioReader(scenario_dir)
    reader.read()
    reader.class_of = {}  # the per-track class check is done; not worth sending back
    return reader


def read_scenarios(dirs: list[Path], jobs: int = 1) -> list[_ScenarioReader]:
    """Every scenario's rows, in ``dirs`` order, read by ``jobs`` processes (scenarios are
    independent, so the tables are the same for any ``jobs``); the first bad file raises."""
    if jobs <= 1 or len(dirs) <= 1:
        return [_read_scenario(d) for d in dirs]
    # fork (Linux): the workers parse text in Python only, and a script that reads data needs no
    # ``if __name__ == "__main__"`` guard, as with spawn (which re-imports the caller's script).
    context = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
    with concurrent.futures.ProcessPoolExecutor(min(jobs, len(dirs)), mp_context=context) as pool:
        return list(pool.map(_read_scenario, dirs, chunksize=max(1, len(dirs) // (8 * jobs))))


def load_scenes(root: str | Path, jobs: int = 1) -> LokiTables:
    """Read every scenario under ``root`` into world-frame tables (``jobs`` processes reading
    scenarios in parallel); bad input raises DataFormatError."""
    readers = read_scenarios(scenario_dirs(root), jobs)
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
