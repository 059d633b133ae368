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
from loki_exp.data.loki.geometry import rotation_zyx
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


@dataclass
class EgoPoses:
    """The ego at each frame of a window: SUMO-plane position, and its pose in the odometry frame."""

    plane: PlaneTransform  # SUMO plane -> this scenario's odometry frame
    xy: np.ndarray  # [n, 2] SUMO plane
    translation: np.ndarray  # [n, 3] odometry x, y, z
    roll: np.ndarray  # [n]
    pitch: np.ndarray  # [n]
    yaw: np.ndarray  # [n]
    rotation: np.ndarray  # [n, 3, 3] ego -> odometry
    edge: np.ndarray  # [n] SUMO edge (for relative positions and the signal ahead)
    lane_index: np.ndarray  # [n]


@dataclass
class AgentBoxes:
    """Every agent within LiDAR range of the ego, one entry per (frame, agent), as its sensors see it:
    noisy ego-frame boxes, the camera's 2D boxes and visibility, and the lane flags it annotates."""

    rows: pd.DataFrame  # the recording's rows (LabelledRecording.agents columns)
    frame: np.ndarray  # [m] frame index in the window
    track_ids: dict[str, str]  # SUMO id -> UUID
    dims: np.ndarray  # [m, 3] dim_x (width), dim_y (length), dim_z (height), jittered per track
    pos: np.ndarray  # [m, 3] ego frame, with position noise
    yaw: np.ndarray  # [m] box yaw in the ego frame, with noise, wrapped to [-pi, pi)
    visible: np.ndarray  # [m] in the camera's view with a 2D box of more than a pixel
    boxes2d: np.ndarray  # [m, 4]
    lane_flags: np.ndarray  # [m, 6] 1/0 for visible vehicles, 0 for visible persons, -1 unseen


@dataclass
class Observation:
    """What the ego's sensors record of a window, before anything is written."""

    ego: EgoPoses
    agents: AgentBoxes
    road_ids: list[str]  # UUID of each road entrance/exit marker
    road_xy: np.ndarray  # [r, 2] odometry frame
    destination_xy: np.ndarray  # [m, 2] odometry frame, per agent entry (used where dest_run >= 0)


def _ego_poses(rec: LabelledRecording, window: Window, preset: Preset, rng: np.random.Generator) -> EgoPoses:
    """The ego's track in a random odometry frame, with the body's height, roll and pitch motion."""
    steps = np.arange(window.first, window.last + 1)
    ego = rec.egos.loc[window.ego].loc[steps]
    xy = ego[["x", "y"]].to_numpy()
    plane: PlaneTransform = odometry_origin(rng, xy[0], float(ego["heading"].iloc[0]), preset.ego)
    yaw = plane.headings(ego["heading"].to_numpy())
    body = body_motion(rng, len(steps), rec.step_length, preset.ego)  # z, roll, pitch
    return EgoPoses(plane=plane, xy=xy, translation=np.column_stack([plane.points(xy), body[:, 0]]),
                    roll=body[:, 1], pitch=body[:, 2], yaw=yaw, rotation=rotation_zyx(body[:, 1], body[:, 2], yaw),
                    edge=ego["edge"].to_numpy(), lane_index=ego["lane_index"].to_numpy())


def _agent_boxes(rec: LabelledRecording, window: Window, preset: Preset, ego: EgoPoses,
                 rng: np.random.Generator, ids: random.Random) -> AgentBoxes:
    """The other agents within LiDAR range at each frame, boxed and seen as the ego's sensors do."""
    agents = rec.agents
    lo, hi = np.searchsorted(agents["step"].to_numpy(), [window.first, window.last + 1])
    agents = agents.iloc[lo:hi]
    agents = agents[agents["id"] != window.ego]
    frame = (agents["step"].to_numpy() - window.first).astype(int)
    near = np.hypot(agents["x"].to_numpy() - ego.xy[frame, 0],
                    agents["y"].to_numpy() - ego.xy[frame, 1]) <= preset.lidar_range
    agents, frame = agents[near], frame[near]

    track_ids = {sid: _uuid(ids) for sid in sorted(set(agents["id"]))}
    jitter = {sid: 1.0 + rng.normal(0.0, preset.ego.size_jitter, 3) for sid in sorted(track_ids)}
    type_dims = np.array([[ALL_TYPES[t].width, ALL_TYPES[t].length, ALL_TYPES[t].height] for t in agents["type"]])
    dims = type_dims.reshape(-1, 3) * np.array([jitter[s] for s in agents["id"]]).reshape(-1, 3)
    world = np.column_stack([ego.plane.points(agents[["x", "y"]].to_numpy()), 0.5 * dims[:, 2]])
    pos = (to_ego_frame(world, ego.translation[frame], ego.rotation[frame])
           + rng.normal(0.0, preset.ego.position_noise, world.shape))
    yaw = (box_yaw(ego.plane.headings(agents["heading"].to_numpy()), ego.yaw[frame])
           + rng.normal(0.0, preset.ego.yaw_noise, len(agents)))
    yaw = np.mod(yaw + np.pi, 2 * np.pi) - np.pi
    visible = camera.in_view(pos, preset.camera_range)
    boxes2d = camera.project_boxes(pos, dims, yaw)
    visible &= (boxes2d[:, 2] > 1.0) & (boxes2d[:, 3] > 1.0)
    is_vehicle = agents["is_vehicle"].to_numpy()
    flags = np.where(visible[:, None], np.where(is_vehicle[:, None], agents[LANE_COLUMNS].to_numpy(), 0), -1)
    return AgentBoxes(rows=agents, frame=frame, track_ids=track_ids, dims=dims, pos=pos, yaw=yaw, visible=visible,
                      boxes2d=boxes2d, lane_flags=flags)


def observe(rec: LabelledRecording, window: Window, preset: Preset, seed: int) -> tuple[Observation, random.Random]:
    """Everything the files of one window hold, drawn from ``seed``; the second value is the UUID
    generator, whose later draws (destinations, traffic lights) :func:`write_scenario` makes in frame order."""
    rng = np.random.default_rng(seed)
    ids = random.Random(seed)
    ego = _ego_poses(rec, window, preset, rng)
    agents = _agent_boxes(rec, window, preset, ego, rng, ids)
    roads = road_entrances_exits(rec.net, ego.xy, preset.scene_radius)  # the scene's road entrances/exits
    road_ids = [_uuid(ids) for _ in range(len(roads))]
    observation = Observation(
        ego=ego, agents=agents, road_ids=road_ids,
        road_xy=ego.plane.points(roads) if len(roads) else np.zeros((0, 2)),
        destination_xy=ego.plane.points(agents.rows[["dest_x", "dest_y"]].to_numpy()),
    )
    return observation, ids


class _Uuids:
    """UUIDs drawn on first use of a key, so a marker keeps its id across the frames it is seen in."""

    def __init__(self, ids: random.Random) -> None:
        self.ids = ids
        self.known: dict[object, str] = {}

    def __call__(self, key: object) -> str:
        if key not in self.known:
            self.known[key] = _uuid(self.ids)
        return self.known[key]


def write_scenario(folder: Path, rec: LabelledRecording, window: Window, preset: Preset,
                   seed: int) -> WrittenScenario:
    """Write one scenario folder (which must not exist yet): :func:`observe`, then the files of
    every frame."""
    folder.mkdir(parents=True, exist_ok=False)
    obs, ids = observe(rec, window, preset, seed)
    ego, agents = obs.ego, obs.agents
    rows = agents.rows
    columns = {name: rows[name].to_numpy() for name in
               ("id", "type", "is_vehicle", "vehicle_state", "intended_actions", "edge", "lane_index", "dest_run")}
    destination_ids, light_ids = _Uuids(ids), _Uuids(ids)
    entries_of_frame = pd.Series(np.arange(len(rows))).groupby(agents.frame).indices
    frames = len(ego.xy)
    for frame in range(frames):
        suffix = 2 * frame
        write_odom(folder / frame_file_name("odom", suffix), *ego.translation[frame], ego.roll[frame],
                   ego.pitch[frame], ego.yaw[frame])
        boxes: list[Box3D] = []
        objects: list[Object2D] = []
        for entry in entries_of_frame.get(frame, ()):
            _add_agent(boxes, objects, obs, columns, entry, frame, rec, preset, destination_ids)
        for track, xy in zip(obs.road_ids, obs.road_xy):
            if np.hypot(*(xy - ego.translation[frame, :2])) <= preset.lidar_range:
                _add_marker(boxes, objects, schema.ROAD_ENTRANCE_EXIT, track, xy, None, ego.translation[frame],
                            ego.rotation[frame], preset.camera_range)
        objects.extend(_traffic_lights(rec, window.first + frame, ego.edge[frame], ego.plane, ego.translation[frame],
                                       ego.rotation[frame], preset, light_ids))
        write_label3d(folder / frame_file_name("label3d", suffix), boxes)
        write_label2d(folder / frame_file_name("label2d", suffix), objects)
    sumo_ids = columns["id"]
    truth = pd.DataFrame({"frame": agents.frame, "track_id": [agents.track_ids[s] for s in sumo_ids], "id": sumo_ids,
                          "x": rows["x"].to_numpy(), "y": rows["y"].to_numpy(), "heading": rows["heading"].to_numpy()})
    return WrittenScenario(frames, ego.plane, truth)


def _add_agent(boxes: list[Box3D], objects: list[Object2D], obs: Observation, columns: dict[str, np.ndarray],
               entry: int, frame: int, rec: LabelledRecording, preset: Preset, destination_ids: _Uuids) -> None:
    """One agent entry of a frame: its potential-destination marker (a waiting or stopped
    pedestrian's), its 3D box, and its 2D box with attributes if the camera sees it."""
    agents, ego = obs.agents, obs.ego
    sumo_id, is_vehicle = columns["id"][entry], columns["is_vehicle"][entry]
    label = ALL_TYPES[columns["type"][entry]].loki_class
    destination = schema.NONE_LABEL
    if columns["dest_run"][entry] >= 0:
        destination = destination_ids((sumo_id, int(columns["dest_run"][entry])))
        _add_marker(boxes, objects, schema.POTENTIAL_DESTINATION, destination, obs.destination_xy[entry], {},
                    ego.translation[frame], ego.rotation[frame], preset.camera_range)
    pos, dims, flags = agents.pos[entry], agents.dims[entry], agents.lane_flags[entry]
    boxes.append(Box3D(
        label=label, track_id=agents.track_ids[sumo_id], pos_x=pos[0], pos_y=pos[1], pos_z=pos[2],
        dim_x=dims[0], dim_y=dims[1], dim_z=dims[2], yaw=agents.yaw[entry],
        vehicle_state=columns["vehicle_state"][entry] if is_vehicle else schema.NONE_LABEL,
        intended_actions=schema.NONE_LABEL if is_vehicle else columns["intended_actions"][entry],
        potential_destination=destination, lane_flags=tuple(int(v) for v in flags),
    ))
    if not agents.visible[entry]:
        return
    if is_vehicle:
        attributes = {
            "lane_information": [name for name, on in zip(schema.LANE_FLAG_NAMES, flags) if on == 1],
            "relative_position": _relative_position(columns["edge"][entry], int(columns["lane_index"][entry]),
                                                    ego.edge[frame], int(ego.lane_index[frame]), rec.net.lefthand),
        }
    else:
        attributes = dict(rec.person_attributes[sumo_id])
    box = map(float, agents.boxes2d[entry])
    objects.append(Object2D(label, agents.track_ids[sumo_id], *box, attributes=attributes))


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
                    pose_r: np.ndarray, preset: Preset, light_ids: _Uuids) -> list[Object2D]:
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
    return [Object2D("Traffic_Light", light_ids((tl, ego_edge)), *map(float, box), not_in_lidar=True,
                     attributes={"traffic_light_state": _traffic_light_state(state, links)})]
