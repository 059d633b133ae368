"""Facts about a SUMO network that the labels need, read once from its ``.net.xml``.

Lane flags (LOKI column 13) come from each lane's outgoing connections; turn labels from the
direction of the junction connection a vehicle drives on; road entrances/exits from edge shapes;
traffic-light states from the links of the lanes entering a signalised junction.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from loki_exp.data.errors import DataFormatError

#: SUMO connection directions -> LOKI lane-flag positions (Right turn, Left turn, Go forward, U turn).
DIRECTION_FLAG = {"r": 0, "R": 0, "l": 1, "L": 1, "s": 2, "t": 3}
#: Directions that make a vehicle's junction passage a turn label.
TURN_LABEL = {"l": "Turn left", "L": "Turn left", "r": "Turn right", "R": "Turn right"}


@dataclass
class RoadNet:
    """What the generator looks up while labelling; all keys are SUMO ids."""

    lefthand: bool
    edge_function: dict[str, str] = field(default_factory=dict)  # "" for normal edges
    edge_length: dict[str, float] = field(default_factory=dict)
    #: normal edges whose lanes allow passenger cars, with their vehicle-lane indices
    vehicle_lanes: dict[str, list[int]] = field(default_factory=dict)
    sidewalk_lane: dict[str, str] = field(default_factory=dict)  # normal edge -> its sidewalk lane
    lane_shape: dict[str, np.ndarray] = field(default_factory=dict)  # lane -> [n, 2] polyline
    lane_width: dict[str, float] = field(default_factory=dict)
    lane_flags: dict[str, tuple[int, ...]] = field(default_factory=dict)  # lane -> six 0/1 flags
    internal_direction: dict[str, str] = field(default_factory=dict)  # internal lane -> SUMO dir
    #: internal lane -> the normal lane it leaves (lane flags on a junction are the approach lane's)
    internal_from_lane: dict[str, str] = field(default_factory=dict)
    edge_from: dict[str, str] = field(default_factory=dict)  # normal edge -> start junction
    edge_to: dict[str, str] = field(default_factory=dict)  # normal edge -> end junction
    junction_xy: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: (tls id, incoming normal edge) -> [(link index, direction, from-lane index)] of its vehicle links
    tls_links: dict[tuple[str, str], list[tuple[int, str, int]]] = field(default_factory=dict)
    crossing_far_end: dict[str, np.ndarray] = field(default_factory=dict)  # crossing edge -> both ends

    @property
    def fringe_in(self) -> list[str]:
        """Vehicle edges that enter the network (no normal vehicle edge ends at their start)."""
        ends = {self.edge_to[e] for e in self.vehicle_lanes}
        return sorted(e for e in self.vehicle_lanes if self.edge_from[e] not in ends or _dead(self, e))

    @property
    def fringe_out(self) -> list[str]:
        starts = {self.edge_from[e] for e in self.vehicle_lanes}
        return sorted(e for e in self.vehicle_lanes if self.edge_to[e] not in starts or _dead(self, e, out=True))


def _dead(net: RoadNet, edge: str, out: bool = False) -> bool:
    """True for an edge touching a junction that only this edge and its reverse use (network border)."""
    node = net.edge_to[edge] if out else net.edge_from[edge]
    touching = [e for e in net.vehicle_lanes if net.edge_from[e] == node or net.edge_to[e] == node]
    return len(touching) <= 2


def _shape(text: str) -> np.ndarray:
    return np.array([[float(v) for v in point.split(",")[:2]] for point in text.split()], dtype=float)


def read_roadnet(path: Path) -> RoadNet:
    """Parse ``path`` (a ``.net.xml`` written by netgenerate); a malformed file raises
    :class:`~loki_exp.data.errors.DataFormatError` naming it and the line, like every reader."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise DataFormatError(path, err.position[0], f"XML that does not parse ({err.msg})",
                              "a SUMO network (.net.xml) written by netgenerate") from None
    net = RoadNet(lefthand=root.get("lefthand") == "true")
    for edge in root.iter("edge"):
        eid, function = edge.get("id"), edge.get("function", "")
        net.edge_function[eid] = function
        lanes = edge.findall("lane")
        net.edge_length[eid] = float(lanes[0].get("length"))
        for lane in lanes:
            net.lane_shape[lane.get("id")] = _shape(lane.get("shape"))
            net.lane_width[lane.get("id")] = float(lane.get("width", "3.2"))
        if function == "crossing":
            net.crossing_far_end[eid] = net.lane_shape[lanes[0].get("id")][[0, -1]]
        if function:
            continue
        net.edge_from[eid], net.edge_to[eid] = edge.get("from"), edge.get("to")
        for lane in lanes:
            allow, disallow = lane.get("allow", ""), lane.get("disallow", "")
            if allow == "pedestrian":
                net.sidewalk_lane[eid] = lane.get("id")
            elif "passenger" in allow.split() or (not allow and "passenger" not in disallow.split()):
                net.vehicle_lanes.setdefault(eid, []).append(int(lane.get("index")))
    for junction in root.iter("junction"):
        if junction.get("type") != "internal":
            net.junction_xy[junction.get("id")] = (float(junction.get("x")), float(junction.get("y")))
    outgoing: dict[str, set[str]] = {}
    for conn in root.iter("connection"):
        src, direction, via = conn.get("from"), conn.get("dir"), conn.get("via")
        src_lane = f"{src}_{conn.get('fromLane')}"
        if net.edge_function.get(src) == "":
            if src not in net.vehicle_lanes or int(conn.get("fromLane")) not in net.vehicle_lanes[src]:
                continue
            outgoing.setdefault(src_lane, set()).add(direction)
            if via:
                net.internal_direction[via] = direction
                net.internal_from_lane[via] = src_lane
            if conn.get("tl") is not None:
                link = (int(conn.get("linkIndex")), direction, int(conn.get("fromLane")))
                net.tls_links.setdefault((conn.get("tl"), src), []).append(link)
        elif net.edge_function.get(src) == "internal" and via:
            net.internal_direction[via] = direction
    # the second piece of a split internal lane (left turns waiting inside the junction) keeps the approach lane
    for conn in root.iter("connection"):
        src, via = conn.get("from"), conn.get("via")
        if via and net.edge_function.get(src) == "internal":
            first_lane = f"{src}_{conn.get('fromLane')}"
            if first_lane in net.internal_from_lane:
                net.internal_from_lane[via] = net.internal_from_lane[first_lane]
    for edge, lanes in net.vehicle_lanes.items():
        for index in lanes:
            lane = f"{edge}_{index}"
            flags = [0] * 6
            for direction in outgoing.get(lane, ()):
                if direction in DIRECTION_FLAG:
                    flags[DIRECTION_FLAG[direction]] = 1
            flags[4] = int(len(lanes) == 1)
            flags[5] = int(not any(flags[:4]))
            net.lane_flags[lane] = tuple(flags)
    return net
