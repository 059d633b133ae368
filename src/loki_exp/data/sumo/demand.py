"""Traffic demand for one network: SUMO vehicle/person types, trips, parked cars, stops, egos.

The mix is chosen to produce every label LOKI annotates: through traffic from the network border
(turns at junctions, queues at red lights, lane changes on multi-lane roads), curbside parked cars
(Parked) and delivery vans double-parked on the lane (Stopped, and lane changes around them),
buses halting at stops, pedestrians and wheelchair users walking along sidewalks, crossing at
zebra crossings (waiting at red) and standing still on the sidewalk for a while (Stopped).
Designated ``ego`` cars drive long routes across the network; their poses become the odometry.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from loki_exp.data.sumo.roadnet import RoadNet

EGO_PREFIX = "ego"


@dataclass(frozen=True)
class AgentType:
    """A SUMO vType and the LOKI class it is written as; sizes in metres (length, width, height)."""

    loki_class: str
    sumo_id: str
    attributes: str  # vType XML attributes besides id/length/width/height
    length: float
    width: float
    height: float
    weight: float  # share among moving vehicles or among persons


VEHICLE_TYPES: tuple[AgentType, ...] = (
    AgentType("Car", "car", 'vClass="passenger" accel="2.6" decel="4.5" sigma="0.5" lcSpeedGain="4" '
              'lcKeepRight="0.5" lcAssertive="1.5"', 4.5, 1.8, 1.5, 0.60),
    AgentType("Van", "van", 'vClass="delivery" accel="2.0" decel="4.0" sigma="0.5" lcSpeedGain="2"', 5.0, 1.9, 2.1, 0.12),
    AgentType("Truck", "truck", 'vClass="truck" accel="1.3" decel="4.0" sigma="0.4"', 8.5, 2.4, 3.2, 0.06),
    AgentType("Bus", "bus", 'vClass="bus" accel="1.2" decel="4.0" sigma="0.3"', 11.0, 2.5, 3.1, 0.04),
    AgentType("Motorcyclist", "motorcycle", 'vClass="motorcycle" accel="3.5" decel="6.0" sigma="0.6" '
              'lcSpeedGain="5" lcAssertive="3"', 2.1, 0.8, 1.5, 0.08),
    AgentType("Bicyclist", "bicycle", 'vClass="bicycle" maxSpeed="6.0" accel="1.2" decel="3.0" sigma="0.5"',
              1.7, 0.6, 1.7, 0.10),
)
EGO_TYPE = AgentType("Car", "ego", 'vClass="passenger" accel="2.6" decel="4.5" sigma="0.3" lcSpeedGain="1.5"',
                     4.7, 1.8, 1.6, 0.0)
PERSON_TYPES: tuple[AgentType, ...] = (
    AgentType("Pedestrian", "pedestrian", 'vClass="pedestrian" speedFactor="normc(1,0.15,0.6,1.4)"',
              0.5, 0.6, 1.7, 0.985),
    AgentType("Wheelchair", "wheelchair", 'vClass="pedestrian" maxSpeed="1.0"', 1.1, 0.7, 1.3, 0.015),
)
ALL_TYPES: dict[str, AgentType] = {t.sumo_id: t for t in VEHICLE_TYPES + PERSON_TYPES + (EGO_TYPE,)}


@dataclass(frozen=True)
class DemandDetails:
    """The fixed numbers of each population, the same in every preset (metres and seconds)."""

    long_edge: float = 40.0  # edges longer than this host parking, bus stops and double-parked vans
    parking_margin: float = 15.0  # free curb at each end of a parking area
    parking_space: float = 6.5  # curb length of one parked vehicle
    parked_type_weights: tuple[float, float, float] = (0.8, 0.15, 0.05)  # Car, Van, Truck
    parked_leave_share: float = 0.15  # parked vehicles that drive off during the simulation
    parked_stay: float = 3600.0  # how long past the end the others stay (never within it)
    bus_stop_half_length: float = 8.0
    bus_dwell: tuple[float, float] = (10.0, 25.0)  # uniform range of a bus's halt
    double_park_margin: float = 20.0  # a van stops at least this far from either end of its edge
    double_park_dwell: tuple[float, float] = (20.0, 90.0)
    person_stop_position: tuple[float, float] = (0.2, 0.8)  # where on the sidewalk, share of its length
    person_stop_dwell: tuple[float, float] = (20.0, 120.0)
    ego_destination_candidates: int = 6  # border exits an ego picks the farthest of


@dataclass(frozen=True)
class DemandSpec:
    """Rates and counts for one simulation (seconds, agents per second).

    Rates and initial counts are per 100 vehicle edges, so that small and large networks get the
    same traffic density (which is what the ego's sensors see).
    """

    duration: float
    vehicle_rate: float  # through vehicles inserted per second from the border entries
    person_rate: float  # persons appearing per second on the sidewalks
    initial_vehicles: float  # vehicles inserted across the network at t = 0 so it starts populated
    initial_persons: float
    person_walk_radius: float  # m: pedestrians walk to a sidewalk within this distance (short trips cross streets)
    parked_share: float  # share of curbside parking spaces occupied
    parking_edge_share: float  # share of vehicle edges with a curbside parking lane
    double_park_rate: float  # delivery vans stopping on the lane (blocking it), per second
    person_stop_share: float  # share of persons who stand still on the sidewalk for a while
    bus_stop_edges: int
    ego_count: int
    ego_start: float  # first ego departure (after warm-up)
    ego_interval: float  # seconds between ego departures
    details: DemandDetails = field(default_factory=DemandDetails)


@dataclass(frozen=True)
class DemandFiles:
    routes: Path
    additional: Path


@dataclass
class _Demand:
    """What the populations write: trips by departure time, and the additional (stops) elements.

    Every population draws from one ``rng`` in a fixed order, so the files depend on the seed alone.
    """

    net: RoadNet
    spec: DemandSpec
    rng: random.Random
    edges: list[str]
    long_edges: list[str]
    entries: list[str]
    exits: list[str]
    items: list[tuple[float, str]] = field(default_factory=list)  # (depart, xml) sorted before writing
    additional: list[str] = field(default_factory=list)
    stop_edges: list[str] = field(default_factory=list)

    @property
    def scale(self) -> float:
        """Rates and initial counts are per 100 vehicle edges."""
        return len(self.edges) / 100.0

    def arrivals(self, rate: float) -> Iterator[float]:
        """Poisson departure times at ``rate`` per second (per 100 edges) until the duration."""
        t = 0.0
        while True:
            t += self.rng.expovariate(rate * self.scale)
            if t >= self.spec.duration:
                return
            yield t


def _pick_type(rng: random.Random, types: tuple[AgentType, ...]) -> AgentType:
    return rng.choices(types, weights=[t.weight for t in types])[0]


def _curb_lane(net: RoadNet, edge: str) -> str:
    return f"{edge}_{min(net.vehicle_lanes[edge])}"


def _far_destination(rng: random.Random, net: RoadNet, origin: str, candidates: list[str], picks: int) -> str:
    """Among ``picks`` random border exits, the one farthest from ``origin``: long ego routes."""
    ox, oy = net.junction_xy[net.edge_from[origin]]
    chosen = rng.sample(candidates, min(picks, len(candidates)))
    return max(chosen, key=lambda e: (net.junction_xy[net.edge_to[e]][0] - ox) ** 2
               + (net.junction_xy[net.edge_to[e]][1] - oy) ** 2)


def _parked_vehicles(d: _Demand) -> None:
    """Curbside parking areas on a share of the long edges, a share of their spaces taken at t = 0;
    a few of the parked vehicles leave during the simulation (Parked, then moving)."""
    net, spec, rng, details = d.net, d.spec, d.rng, d.spec.details
    parking_edges = sorted(rng.sample(d.long_edges, int(len(d.long_edges) * spec.parking_edge_share)))
    parked = 0
    for edge in parking_edges:
        length = net.edge_length[edge]
        capacity = int((length - 2 * details.parking_margin) / details.parking_space)
        if capacity < 1:
            continue
        d.additional.append(f'<parkingArea id="pa_{edge}" lane="{_curb_lane(net, edge)}" '
                            f'startPos="{details.parking_margin:g}" endPos="{length - details.parking_margin:.1f}" '
                            f'roadsideCapacity="{capacity}"/>')
        for _ in range(sum(rng.random() < spec.parked_share for _ in range(capacity))):
            kind = rng.choices(VEHICLE_TYPES[:3], weights=details.parked_type_weights)[0]
            leaves = rng.random() < details.parked_leave_share
            until = rng.uniform(spec.ego_start, spec.duration) if leaves else spec.duration + details.parked_stay
            dest = rng.choice(d.exits)
            d.items.append((0.0, f'<trip id="park{parked}" type="{kind.sumo_id}" depart="0" from="{edge}" '
                                 f'to="{dest}" departPos="random"><stop parkingArea="pa_{edge}" until="{until:.1f}"/>'
                                 f'</trip>'))
            parked += 1


def _bus_stops(d: _Demand) -> None:
    """Bus stops mid-way along a few long edges (buses among the through vehicles halt at one)."""
    d.stop_edges = sorted(d.rng.sample(d.long_edges, min(d.spec.bus_stop_edges, len(d.long_edges))))
    half = d.spec.details.bus_stop_half_length
    for edge in d.stop_edges:
        middle = d.net.edge_length[edge] / 2
        d.additional.append(f'<busStop id="bs_{edge}" lane="{_curb_lane(d.net, edge)}" '
                            f'startPos="{middle - half:.1f}" endPos="{middle + half:.1f}"/>')


def _vehicle_trip(d: _Demand, vehicle_id: str, depart: float, origin: str, kind: AgentType) -> str:
    """A trip to a random border exit; a bus halts at a random bus stop on the way."""
    dest = d.rng.choice([e for e in d.exits if e != origin] or d.exits)
    stop = ""
    if kind.sumo_id == "bus" and d.stop_edges:
        stop_id = d.rng.choice(d.stop_edges)
        stop = f'<stop busStop="bs_{stop_id}" duration="{d.rng.uniform(*d.spec.details.bus_dwell):.1f}"/>'
    return (f'<trip id="{vehicle_id}" type="{kind.sumo_id}" depart="{depart:.1f}" from="{origin}" to="{dest}" '
            f'departLane="best" departSpeed="max">{stop}</trip>')


def _through_vehicles(d: _Demand) -> None:
    """Vehicles anywhere at t = 0 (a populated start), then Poisson arrivals from the border."""
    for i in range(round(d.spec.initial_vehicles * d.scale)):
        origin = d.rng.choice(d.edges)
        d.items.append((0.0, _vehicle_trip(d, f"init{i}", 0.0, origin, _pick_type(d.rng, VEHICLE_TYPES))))
    for i, t in enumerate(d.arrivals(d.spec.vehicle_rate)):
        origin = d.rng.choice(d.entries)
        d.items.append((t, _vehicle_trip(d, f"veh{i}", t, origin, _pick_type(d.rng, VEHICLE_TYPES))))


def _double_parked_vans(d: _Demand) -> None:
    """Delivery vans stopping on a driving lane for a while (Stopped; others change lanes around)."""
    if d.spec.double_park_rate <= 0:
        return
    rng, details = d.rng, d.spec.details
    for i, t in enumerate(d.arrivals(d.spec.double_park_rate)):
        edge = rng.choice(d.long_edges)
        lane = min(d.net.vehicle_lanes[edge])
        pos = rng.uniform(details.double_park_margin, d.net.edge_length[edge] - details.double_park_margin)
        dest = rng.choice(d.exits)
        d.items.append((t, f'<trip id="dpark{i}" type="van" depart="{t:.1f}" from="{edge}" to="{dest}" '
                           f'departLane="{lane}" departPos="0"><stop lane="{edge}_{lane}" endPos="{pos:.1f}" '
                           f'duration="{rng.uniform(*details.double_park_dwell):.1f}"/></trip>'))


def _person(d: _Demand, person_id: str, depart: float, middle: dict[str, np.ndarray], sidewalks: list[str]) -> str:
    """A walk to a sidewalk within the walk radius (short trips cross streets); a share of the
    persons stand still at the goal for a while, then walk on."""
    rng, spec = d.rng, d.spec
    kind = _pick_type(rng, PERSON_TYPES)
    start = rng.choice(sidewalks)
    nearby = [e for e in sidewalks if e != start
              and np.hypot(*(middle[e] - middle[start])) <= spec.person_walk_radius] or sidewalks
    goal = rng.choice(nearby)
    plan = [f'<walk from="{start}" to="{goal}"/>']
    if rng.random() < spec.person_stop_share:
        lane = d.net.sidewalk_lane[goal]
        pos = rng.uniform(*spec.details.person_stop_position) * d.net.edge_length[goal]
        dwell = rng.uniform(*spec.details.person_stop_dwell)
        plan = [f'<walk from="{start}" to="{goal}" arrivalPos="{pos:.1f}"/>',
                f'<stop lane="{lane}" endPos="{pos:.1f}" duration="{dwell:.1f}"/>',
                f'<walk from="{goal}" to="{rng.choice(sidewalks)}"/>']
    return (f'<person id="{person_id}" type="{kind.sumo_id}" depart="{depart:.1f}" departPos="random">'
            f'{"".join(plan)}</person>')


def _persons(d: _Demand) -> None:
    """Persons on the sidewalks at t = 0, then Poisson arrivals."""
    sidewalks = sorted(d.net.sidewalk_lane)
    middle = {e: np.mean(d.net.lane_shape[d.net.sidewalk_lane[e]], axis=0) for e in sidewalks}
    for i in range(round(d.spec.initial_persons * d.scale)):
        d.items.append((0.0, _person(d, f"iped{i}", 0.0, middle, sidewalks)))
    for i, t in enumerate(d.arrivals(d.spec.person_rate)):
        d.items.append((t, _person(d, f"ped{i}", t, middle, sidewalks)))


def _egos(d: _Demand) -> None:
    """The ego cars, one every ``ego_interval`` s, each on a long route across the network."""
    for k in range(d.spec.ego_count):
        depart = d.spec.ego_start + k * d.spec.ego_interval
        origin = d.rng.choice(d.entries)
        dest = _far_destination(d.rng, d.net, origin, d.exits, d.spec.details.ego_destination_candidates)
        d.items.append((depart, f'<trip id="{EGO_PREFIX}{k}" type="ego" depart="{depart:.1f}" from="{origin}" '
                                f'to="{dest}" departLane="best" departSpeed="max"/>'))


#: The populations in the order they draw from the generator (changing it changes every file).
POPULATIONS = (_parked_vehicles, _bus_stops, _through_vehicles, _double_parked_vans, _persons, _egos)


def write_demand(net: RoadNet, spec: DemandSpec, rng: random.Random, folder: Path) -> DemandFiles:
    """Write ``routes.rou.xml`` and ``stops.add.xml`` into ``folder`` (deterministic for ``rng``)."""
    edges = sorted(net.vehicle_lanes)
    long_edges = [e for e in edges if net.edge_length[e] > spec.details.long_edge]
    demand = _Demand(net, spec, rng, edges, long_edges, entries=net.fringe_in or edges, exits=net.fringe_out or edges)
    for population in POPULATIONS:
        population(demand)
    types = [f'<vType id="{t.sumo_id}" length="{t.length}" width="{t.width}" height="{t.height}" {t.attributes}/>'
             for t in ALL_TYPES.values()]
    demand.items.sort(key=lambda item: item[0])  # SUMO reads route files in departure order
    routes = folder / "routes.rou.xml"
    routes.write_text("<routes>\n" + "\n".join(types + [xml for _, xml in demand.items]) + "\n</routes>\n")
    stops = folder / "stops.add.xml"
    stops.write_text("<additional>\n" + "\n".join(demand.additional) + "\n</additional>\n")
    return DemandFiles(routes, stops)
