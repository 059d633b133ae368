"""Pieces of the demand and scenario writers: Poisson arrivals and first-use UUIDs."""

from __future__ import annotations

import random

from loki_exp.data.sumo.demand import DemandSpec, _Demand
from loki_exp.data.sumo.roadnet import RoadNet
from loki_exp.data.sumo.scenario import _Uuids


def test_arrivals_are_a_poisson_stream_cut_at_the_duration() -> None:
    spec = DemandSpec(duration=30.0, vehicle_rate=0.5, person_rate=0.0, initial_vehicles=0, initial_persons=0,
                      person_walk_radius=0.0, parked_share=0.0, parking_edge_share=0.0, double_park_rate=0.0,
                      person_stop_share=0.0, bus_stop_edges=0, ego_count=0, ego_start=0.0, ego_interval=1.0)
    edges = [f"e{i}" for i in range(200)]  # scale 2: twice the per-100-edges rate
    demand = _Demand(RoadNet(lefthand=False), spec, random.Random(7), edges, [], edges, edges)
    times = list(demand.arrivals(0.5))
    expected, t, rng = [], 0.0, random.Random(7)
    while (t := t + rng.expovariate(1.0)) < 30.0:
        expected.append(t)
    assert times == expected and len(times) > 10


def test_uuids_are_drawn_on_first_use_and_kept() -> None:
    uuids = _Uuids(random.Random(0))
    first, second = uuids("a"), uuids("b")
    assert uuids("a") == first != second and len(uuids.known) == 2
