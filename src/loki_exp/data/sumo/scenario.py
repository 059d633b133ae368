"""One scenario: an ego's time window cut from a labelled recording, written as LOKI files.

Per frame: ``odom_XXXX.txt`` (ego pose in the scenario's odometry frame), ``label3d_XXXX.txt``
(agents within LiDAR range in the ego frame, markers, labels) and ``label2d_XXXX.json`` (front-camera
boxes with lane information, relative position, age/gender and traffic-light states), all through
:mod:`loki_exp.data.loki_format`, the module the reader parses with.
"""

from __future__ import annotations

import random
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from loki_exp.data import schema
from loki_exp.data.loki import rotation_zyx
from loki_exp.data.loki_format import Box3D, Object2D, frame_file_name, write_label2d, write_label3d, write_odom
from loki_exp.data.sumo import camera
from loki_exp.data.sumo.demand import ALL_TYPES
from loki_exp.data.sumo.ego import PlaneTransform, body_motion, box_yaw, odometry_origin, to_ego_frame
from loki_exp.data.sumo.markers import road_entrances_exits
from loki_exp.data.sumo.presets import Preset
from loki_exp.data.sumo.roadnet import RoadNet

LANE_COLUMNS = [f"lane{k}" for k in range(6)]
MARKER_SIZE = 1.0  # LOKI markers are unit cubes (1,1,1)
TRAFFIC_LIGHT_SIZE = np.array([0.4, 0.4, 1.2])  # m (dim_x, dim_y, dim_z) of a signal head
TRAFFIC_LIGHT_HEIGHT = 5.0  # m above the road
AGE_GENDER = {"age": (("Adult", 0.75), ("Child", 0.1), ("Senior", 0.15)), "gender": (("Male", 0.5), ("Female", 0.5))}
COLOR = {"G": "Green", "g": "Green", "y": "Yellow", "Y": "Yellow", "r": "Red", "u": "Red", "s": "Red"}
LIGHT_DIRECTION = {"s": "straight", "l": "left", "L": "left", "r": "right", "R": "right"}


@dataclass
class LabelledRecording:
    """A recording with labels: ``agents`` sorted by (step, id); ``egos`` indexed by (id, step)."""

    net: RoadNet
    #: step, id, is_vehicle, type, x, y, heading, speed, vehicle_state, intended_actions, lane0..lane5,
    #: edge, lane, lane_index, stop_state (SUMO's state) and dest_run, dest_x, dest_y (destinations)
    agents: pd.DataFrame
    egos: pd.DataFrame
    tls: dict[str, list[str]]
    first_step: int  # step of the first recorded row (index 0 of the tls lists)
    person_attributes: dict[str, dict[str, str]]
    step_length: float


@dataclass
class WrittenScenario:
    """What a scenario was made from, for checks against the simulator (not part of the LOKI files)."""

    frames: int
    plane: PlaneTransform  # SUMO plane -> this scenario's odometry frame
    #: one row per written agent box: frame, track_id (UUID), id (SUMO), x, y (SUMO box centre), heading
    agents: pd.DataFrame


@dataclass(frozen=True)
class Window:
    ego: str
    first: int  # first step (inclusive)
    last: int  # last step (inclusive)


def draw_person_attributes(rng: random.Random, ids: list[str]) -> dict[str, dict[str, str]]:
    """Age and gender per person, fixed for the whole simulation."""
    out = {}
    for pid in ids:
        out[pid] = {key: rng.choices([v for v, _ in options], weights=[w for _, w in options])[0]
                    for key, options in AGE_GENDER.items()}
    return out


def _uuid(rng: random.Random) -> str:
    return str(uuid.UUID(int=rng.getrandbits(128), version=4))


def _traffic_light_state(state: str, links: list[tuple[int, str, int]]) -> list[str]:
    """LOKI's list of lamp states for the links of one approach, e.g. ["Red round", "Green left"]."""
    colors = {LIGHT_DIRECTION[d]: COLOR.get(state[i], "Red") for i, d, _ in links if d in LIGHT_DIRECTION}
    if not colors:
        return ["Not visible"]
    if len(set(colors.values())) == 1:
        return [f"{next(iter(colors.values()))} round"]
    base = "Yellow round" if "Yellow" in colors.values() else "Red round"
    return [base] + [f"Green {d}" for d in ("straight", "left", "right") if colors.get(d) == "Green"]


def _relative_position(agent_edge: str, agent_lane: int, ego_edge: str, ego_lane: int, lefthand: bool) -> str:
    """``0`` for the ego's lane, ``l1``/``r1``... for lanes beside it on the same road, else None of the above."""
    if agent_edge != ego_edge or ego_edge.startswith(":"):
        return "None of the above"
    delta = agent_lane - ego_lane  # SUMO counts lanes from the kerb towards the road centre
    if delta == 0:
        return "0"
    toward_left = (delta > 0) != lefthand
    return f"{'l' if toward_left else 'r'}{abs(delta)}"


def write_scenario(folder: Path, rec: LabelledRecording, window: Window, preset: Preset,
                   seed: int) -> WrittenScenario:
    """Write one scenario folder (which must not exist yet)."""
    rng = np.random.default_rng(seed)
    ids = random.Random(seed)
    folder.mkdir(parents=True, exist_ok=False)
    steps = np.arange(window.first, window.last + 1)
    n = len(steps)
    ego = rec.egos.loc[window.ego].loc[steps]
    ego_xy = ego[["x", "y"]].to_numpy()
    plane: PlaneTransform = odometry_origin(rng, ego_xy[0], float(ego["heading"].iloc[0]), preset.ego)
    ego_od = plane.points(ego_xy)
    ego_yaw = plane.headings(ego["heading"].to_numpy())
    body = body_motion(rng, n, rec.step_length, preset.ego)
    pose_t = np.column_stack([ego_od, body[:, 0]])
    pose_r = rotation_zyx(body[:, 1], body[:, 2], ego_yaw)

    # agents within LiDAR range of the ego at each frame
    a = rec.agents
    lo, hi = np.searchsorted(a["step"].to_numpy(), [window.first, window.last + 1])
    a = a.iloc[lo:hi]
    a = a[a["id"] != window.ego]
    k = (a["step"].to_numpy() - window.first).astype(int)
    near = np.hypot(a["x"].to_numpy() - ego_xy[k, 0], a["y"].to_numpy() - ego_xy[k, 1]) <= preset.lidar_range
    a, k = a[near], k[near]

    track_ids = {sid: _uuid(ids) for sid in sorted(set(a["id"]))}
    jitter = {sid: 1.0 + rng.normal(0.0, preset.ego.size_jitter, 3) for sid in sorted(track_ids)}
    dims_type = np.array([[ALL_TYPES[t].width, ALL_TYPES[t].length, ALL_TYPES[t].height] for t in a["type"]])
    dims = dims_type.reshape(-1, 3) * np.array([jitter[s] for s in a["id"]]).reshape(-1, 3)
    world = np.column_stack([plane.points(a[["x", "y"]].to_numpy()), 0.5 * dims[:, 2]])
    pos = to_ego_frame(world, pose_t[k], pose_r[k]) + rng.normal(0.0, preset.ego.position_noise, world.shape)
    yaw = box_yaw(plane.headings(a["heading"].to_numpy()), ego_yaw[k]) + rng.normal(0.0, preset.ego.yaw_noise, len(a))
    yaw = np.mod(yaw + np.pi, 2 * np.pi) - np.pi
    visible = camera.in_view(pos, preset.camera_range)
    boxes2d = camera.project_boxes(pos, dims, yaw)
    visible &= (boxes2d[:, 2] > 1.0) & (boxes2d[:, 3] > 1.0)
    is_vehicle = a["is_vehicle"].to_numpy()
    flags = np.where(visible[:, None], np.where(is_vehicle[:, None], a[LANE_COLUMNS].to_numpy(), 0), -1)

    # markers: road entrances/exits of this scene, destinations of waiting/stopped pedestrians
    roads = road_entrances_exits(rec.net, ego_xy, preset.scene_radius)
    road_ids = [_uuid(ids) for _ in range(len(roads))]
    road_od = plane.points(roads) if len(roads) else np.zeros((0, 2))
    dest_ids: dict[tuple[str, int], str] = {}
    light_ids: dict[tuple[str, str], str] = {}
    dest_runs = a["dest_run"].to_numpy()
    dest_od = plane.points(a[["dest_x", "dest_y"]].to_numpy())

    ego_edge, ego_lane = ego["edge"].to_numpy(), ego["lane_index"].to_numpy()
    agent_edge, agent_lane = a["edge"].to_numpy(), a["lane_index"].to_numpy()
    sumo_ids, types = a["id"].to_numpy(), a["type"].to_numpy()
    states, actions = a["vehicle_state"].to_numpy(), a["intended_actions"].to_numpy()
    rows_of_frame = pd.Series(np.arange(len(a))).groupby(k).indices
    for f in range(n):
        suffix = 2 * f
        write_odom(folder / frame_file_name("odom", suffix), *pose_t[f], body[f, 1], body[f, 2], ego_yaw[f])
        boxes: list[Box3D] = []
        objects: list[Object2D] = []

        for i in rows_of_frame.get(f, ()):
            label = ALL_TYPES[types[i]].loki_class
            dest = schema.NONE_LABEL
            if dest_runs[i] >= 0:
                key = (sumo_ids[i], int(dest_runs[i]))
                if key not in dest_ids:
                    dest_ids[key] = _uuid(ids)
                dest = dest_ids[key]
                _add_marker(boxes, objects, schema.POTENTIAL_DESTINATION, dest, dest_od[i], {}, pose_t[f],
                            pose_r[f], preset.camera_range)
            boxes.append(Box3D(
                label=label, track_id=track_ids[sumo_ids[i]], pos_x=pos[i, 0], pos_y=pos[i, 1], pos_z=pos[i, 2],
                dim_x=dims[i, 0], dim_y=dims[i, 1], dim_z=dims[i, 2], yaw=yaw[i],
                vehicle_state=states[i] if is_vehicle[i] else schema.NONE_LABEL,
                intended_actions=schema.NONE_LABEL if is_vehicle[i] else actions[i],
                potential_destination=dest, lane_flags=tuple(int(v) for v in flags[i]),
            ))
            if not visible[i]:
                continue
            if is_vehicle[i]:
                attributes = {
                    "lane_information": [name for name, on in zip(schema.LANE_FLAG_NAMES, flags[i]) if on == 1],
                    "relative_position": _relative_position(agent_edge[i], int(agent_lane[i]), ego_edge[f],
                                                            int(ego_lane[f]), rec.net.lefthand),
                }
            else:
                attributes = dict(rec.person_attributes[sumo_ids[i]])
            objects.append(Object2D(label, track_ids[sumo_ids[i]], *map(float, boxes2d[i]), attributes=attributes))
        for track, xy in zip(road_ids, road_od):
            if np.hypot(*(xy - pose_t[f, :2])) <= preset.lidar_range:
                _add_marker(boxes, objects, schema.ROAD_ENTRANCE_EXIT, track, xy, None, pose_t[f], pose_r[f],
                            preset.camera_range)
        objects.extend(_traffic_lights(rec, steps[f], ego_edge[f], plane, pose_t[f], pose_r[f], preset,
                                       light_ids, ids))
        write_label3d(folder / frame_file_name("label3d", suffix), boxes)
        write_label2d(folder / frame_file_name("label2d", suffix), objects)
    truth = pd.DataFrame({"frame": k, "track_id": [track_ids[s] for s in sumo_ids], "id": sumo_ids,
                          "x": a["x"].to_numpy(), "y": a["y"].to_numpy(), "heading": a["heading"].to_numpy()})
    return WrittenScenario(n, plane, truth)


def _add_marker(boxes: list[Box3D], objects: list[Object2D], label: str, track: str, xy: np.ndarray,
                attributes: dict | None, pose_t: np.ndarray, pose_r: np.ndarray, camera_range: float) -> None:
    """A static unit-cube marker on the ground at odometry-frame ``xy``: its 3D row, and 2D box if seen."""
    p = to_ego_frame(np.array([[xy[0], xy[1], 0.5 * MARKER_SIZE]]), pose_t[None], pose_r[None])
    seen = bool(camera.in_view(p, camera_range)[0])
    boxes.append(Box3D(label=label, track_id=track, pos_x=p[0, 0], pos_y=p[0, 1], pos_z=p[0, 2], dim_x=MARKER_SIZE,
                       dim_y=MARKER_SIZE, dim_z=MARKER_SIZE, yaw=0.0, lane_flags=(0,) * 6 if seen else (-1,) * 6))
    if seen:
        box = camera.project_boxes(p, np.full((1, 3), MARKER_SIZE), np.zeros(1))[0]
        objects.append(Object2D(label, track, *map(float, box), not_in_lidar=False, attributes=attributes))


def _traffic_lights(rec: LabelledRecording, step: int, ego_edge: str, plane: PlaneTransform, pose_t: np.ndarray,
                    pose_r: np.ndarray, preset: Preset, light_ids: dict[tuple[str, str], str],
                    ids: random.Random) -> list[Object2D]:
    """The signal the ego faces at the end of its road, if that junction is signalised and in view."""
    net = rec.net
    if ego_edge not in net.edge_to:
        return []
    tl = net.edge_to[ego_edge]
    links = net.tls_links.get((tl, ego_edge))
    if not links or tl not in rec.tls:
        return []
    lanes = net.vehicle_lanes[ego_edge]
    end = net.lane_shape[f"{ego_edge}_{max(lanes)}"][-1]  # over the lane nearest the road centre
    p = to_ego_frame(np.array([[*plane.points(end), TRAFFIC_LIGHT_HEIGHT]]), pose_t[None], pose_r[None])
    if not camera.in_view(p, preset.camera_range)[0]:
        return []
    box = camera.project_boxes(p, TRAFFIC_LIGHT_SIZE[None], np.zeros(1))[0]
    if box[2] <= 1.0 or box[3] <= 1.0:
        return []
    state = rec.tls[tl][step - rec.first_step]
    if (tl, ego_edge) not in light_ids:
        light_ids[(tl, ego_edge)] = _uuid(ids)
    return [Object2D("Traffic_Light", light_ids[(tl, ego_edge)], *map(float, box), not_in_lidar=True,
                     attributes={"traffic_light_state": _traffic_light_state(state, links)})]
