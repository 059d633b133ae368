"""Named sizes of the benchmark: ``tiny`` (tests, seconds), ``small`` (default ``data=synth``,
a minute or two) and ``loki`` (the paper's scale: 644 scenarios of 8-20 s, mean 12.6 s).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from loki_exp.data.sumo.demand import DemandSpec
from loki_exp.data.sumo.ego import EgoSpec
from loki_exp.data.sumo.labels import LabelSpec
from loki_exp.data.sumo.simulate import SimSpec


@dataclass(frozen=True)
class Preset:
    """Everything that fixes a generated dataset besides the seed."""

    name: str
    networks: int
    scenarios_per_network: int
    demand: DemandSpec
    warmup: float = 100.0  # s simulated before recording starts (network fills up)
    #: scenario length in seconds: triangular(low, high, mode); mode 9.8 gives LOKI's mean 12.6 s
    duration: tuple[float, float, float] = (8.0, 20.0, 9.8)
    lidar_range: float = 75.0  # m around the ego: agents written to label3d
    camera_range: float = 75.0  # m: agents and markers farther away get no 2D box
    scene_radius: float = 25.0  # m: the scene whose border gives Road_Entrance_Exit markers
    ego_separation: float = 100.0  # m: concurrent scenarios' egos stay this far apart
    lefthand_share: float = 0.75  # Tokyo drives on the left; a quarter of the networks do not
    sim: SimSpec = field(default_factory=SimSpec)
    ego: EgoSpec = field(default_factory=EgoSpec)
    labels: LabelSpec = field(default_factory=LabelSpec)

    @property
    def scenarios(self) -> int:
        return self.networks * self.scenarios_per_network


_CITY = DemandSpec(
    duration=460.0, vehicle_rate=0.7, person_rate=1.2, initial_vehicles=110.0, initial_persons=240.0,
    person_walk_radius=100.0, parked_share=0.22, parking_edge_share=0.35, double_park_rate=0.04, person_stop_share=0.1,
    bus_stop_edges=6, ego_count=14, ego_start=80.0, ego_interval=22.0,
)

PRESETS: dict[str, Preset] = {
    "tiny": Preset("tiny", networks=2, scenarios_per_network=2, warmup=50.0,
                   demand=replace(_CITY, duration=110.0, ego_count=5, ego_start=30.0, ego_interval=5.0),
                   duration=(8.0, 10.0, 9.0)),
    "small": Preset("small", networks=4, scenarios_per_network=16,
                    demand=replace(_CITY, duration=340.0, ego_interval=16.0)),
    "medium": Preset("medium", networks=4, scenarios_per_network=32,
                     demand=replace(_CITY, duration=600.0, ego_count=24, ego_interval=20.0)),
    "loki": Preset("loki", networks=14, scenarios_per_network=46, demand=_CITY),
}


def get_preset(name: str) -> Preset:
    """The preset called ``name``; an unknown name raises listing the known ones."""
    if name not in PRESETS:
        raise KeyError(f"unknown benchmark preset {name!r}; expected one of {sorted(PRESETS)}")
    return PRESETS[name]
