"""Generate a LOKI-format benchmark: networks -> SUMO runs -> labelled recordings -> scenarios.

Network ``i`` of a dataset gets its own seed derived from (seed, i) and writes the scenarios
``i * per_network ... (i + 1) * per_network - 1``, so networks can run in parallel processes and
the bytes written do not depend on the number of processes.

A *traffic draw* (``traffic_seed``) rebuilds another dataset's networks from the specs its manifest
records and draws everything else anew (demand, simulation, labels, scenario windows): new traffic
on the same roads, which is what the ``small`` preset's test split is to its training split (its
scenarios share the four networks), at any size.
"""

from __future__ import annotations

import json
import logging
import random
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from loki_exp.data.cache import interprocess_lock
from loki_exp.data.sumo.demand import ALL_TYPES, write_demand
from loki_exp.data.sumo.labels import pedestrian_actions, vehicle_lane_flags, vehicle_states
from loki_exp.data.sumo.markers import pedestrian_destinations
from loki_exp.data.sumo.networks import NetworkSpec, build_network, draw_network
from loki_exp.data.sumo.presets import Preset, get_preset
from loki_exp.data.sumo.roadnet import RoadNet, read_roadnet
from loki_exp.data.sumo.scenario import LANE_COLUMNS, LabelledRecording, Window, draw_person_attributes, write_scenario
from loki_exp.data.sumo.simulate import Recording, simulate

log = logging.getLogger(__name__)

MANIFEST = "generation.json"
EGO_SKIP_FRAMES = 5  # frames after an ego appears before its first scenario starts
MAX_STEP_JUMP = 10.0  # m per step: a larger jump is a SUMO teleport and splits the ego's drive
MAX_ATTEMPTS = 3  # networks drawn for one slot before giving up
MIN_EGO_TRAVEL = 10.0  # m: windows where the ego barely moves (stuck in a jam) are skipped
TRAFFIC_STREAM = 7919  # seed part that keeps a traffic draw's random streams apart from the dataset's own


@dataclass
class NetworkReport:
    index: int
    network: str
    scenarios: int
    frames: int
    skipped_windows: dict[str, int]
    seconds: float
    spec: dict  # the NetworkSpec drawn: a traffic draw rebuilds the network from it


def derived_seed(*parts: int) -> int:
    """A 32-bit seed from integers, stable across Python versions and processes."""
    return int(np.random.SeedSequence(list(parts)).generate_state(1)[0])


def label_recording(rec: Recording, net: RoadNet, preset: Preset, rng: random.Random, first_step: int) -> LabelledRecording:
    """Attach LOKI labels to every recorded row and index the tables for cutting scenarios."""
    v = rec.vehicles.sort_values(["id", "step"], kind="stable").reset_index(drop=True)
    v["vehicle_state"] = vehicle_states(v, net, preset.labels)
    v[LANE_COLUMNS] = vehicle_lane_flags(v, net)
    v["is_vehicle"] = True
    v["intended_actions"] = "None"
    v["dest_run"], v["dest_x"], v["dest_y"] = -1, np.nan, np.nan
    p = rec.persons.sort_values(["id", "step"], kind="stable").reset_index(drop=True)
    p["intended_actions"] = pedestrian_actions(p, net)
    p[["dest_run", "dest_x", "dest_y"]] = pedestrian_destinations(p, p["intended_actions"], net)
    p["is_vehicle"] = False
    p["vehicle_state"] = "None"
    p[LANE_COLUMNS] = 0
    p["lane_index"], p["lane"], p["stop_state"] = -1, p["edge"], 0
    columns = ["step", "id", "is_vehicle", "type", "x", "y", "heading", "speed", "vehicle_state", "intended_actions",
               *LANE_COLUMNS, "edge", "lane", "lane_index", "stop_state", "dest_run", "dest_x", "dest_y"]
    agents = pd.concat([v[columns], p[columns]], ignore_index=True)
    agents = agents.sort_values(["step", "id"], kind="stable").reset_index(drop=True)
    egos = rec.egos.set_index(["id", "step"]).sort_index()
    people = draw_person_attributes(rng, sorted(set(p["id"])))
    return LabelledRecording(net, agents, egos, rec.tls, first_step, people, rec.step_length)


def cut_windows(egos: pd.DataFrame, preset: Preset, rng: random.Random, quota: int) -> tuple[list[Window], dict]:
    """Scenario windows along each ego's drive, concurrent egos kept ``ego_separation`` apart."""
    low, high, mode = preset.duration
    dt = preset.sim.step_length
    accepted: list[tuple[Window, np.ndarray]] = []
    skipped = {"ego_stuck": 0, "egos_too_close": 0}
    for ego in sorted(egos.index.get_level_values(0).unique()):
        track = egos.loc[ego]
        steps, xy = track.index.to_numpy(), track[["x", "y"]].to_numpy()
        breaks = np.flatnonzero((np.diff(steps) != 1) | (np.hypot(*np.diff(xy, axis=0).T) > MAX_STEP_JUMP)) + 1
        for seg_steps, seg_xy in zip(np.split(steps, breaks), np.split(xy, breaks)):
            i = EGO_SKIP_FRAMES
            while True:
                length = int(round(rng.triangular(low, high, mode) / dt))
                if i + length > len(seg_steps):
                    break
                w_xy = seg_xy[i:i + length]
                window = Window(ego, int(seg_steps[i]), int(seg_steps[i + length - 1]))
                travel = np.hypot(*np.diff(w_xy, axis=0).T).sum()
                if travel < MIN_EGO_TRAVEL:
                    skipped["ego_stuck"] += 1
                    i += length
                    continue
                if any(_too_close(window, w_xy, other, o_xy, preset.ego_separation) for other, o_xy in accepted):
                    skipped["egos_too_close"] += 1
                    i += length
                    continue
                accepted.append((window, w_xy))
                i += length + rng.randint(0, 10)
    windows = sorted((w for w, _ in accepted), key=lambda w: (w.first, w.ego))
    return windows[:quota], skipped


def _too_close(w: Window, xy: np.ndarray, other: Window, other_xy: np.ndarray, separation: float) -> bool:
    lo, hi = max(w.first, other.first), min(w.last, other.last)
    if w.ego == other.ego or lo > hi:
        return False
    a = xy[lo - w.first:hi - w.first + 1]
    b = other_xy[lo - other.first:hi - other.first + 1]
    return bool(np.hypot(*(a - b).T).min() < separation)


@dataclass
class PreparedNetwork:
    """A simulated, labelled network and the scenario windows cut from it."""

    description: str
    recording: LabelledRecording
    windows: list[Window]
    skipped: dict[str, int]
    spec: NetworkSpec


def prepare_network(preset_name: str, seed: int, index: int, traffic_seed: int | None = None,
                    spec: NetworkSpec | None = None) -> PreparedNetwork:
    """Build network ``index``, simulate it, label the recording and cut its scenario windows.

    A network too jammed to give its quota of scenario windows is replaced by a freshly drawn one
    (a deterministic function of seed, index and attempt); each replacement is logged. A traffic
    draw (``traffic_seed``, with the network's recorded ``spec``) keeps the network and draws its
    traffic again instead.
    """
    if (traffic_seed is None) != (spec is None):
        raise ValueError("a traffic draw needs both traffic_seed and the network's spec")
    problems = []
    for attempt in range(MAX_ATTEMPTS):
        if traffic_seed is None:
            rng = random.Random(derived_seed(seed, index) if attempt == 0 else derived_seed(seed, index, 1000 + attempt))
            drawn = draw_network(rng, get_preset(preset_name).lefthand_share)
        else:
            rng, drawn = random.Random(derived_seed(seed, index, TRAFFIC_STREAM, traffic_seed, attempt)), spec
        try:
            return _prepare_once(preset_name, drawn, rng, index, attempt)
        except NotEnoughWindows as err:
            log.warning("%s; drawing %s", err, "another network" if traffic_seed is None else "the traffic again")
            problems.append(str(err))
    raise RuntimeError(f"network {index}: no usable network in {MAX_ATTEMPTS} attempts: {problems}; lengthen "
                       f"demand.duration or add egos in preset {preset_name!r}")


class NotEnoughWindows(RuntimeError):
    """A simulated network gave fewer scenario windows than its quota."""


def _prepare_once(preset_name: str, spec: NetworkSpec, rng: random.Random, index: int, attempt: int) -> PreparedNetwork:
    preset = get_preset(preset_name)
    with tempfile.TemporaryDirectory(prefix="loki-sumo-") as tmp:
        folder = Path(tmp)
        net_path = build_network(spec, folder / "net.net.xml")
        net = read_roadnet(net_path)
        demand = write_demand(net, preset.demand, rng, folder)
        lengths = {name: t.length for name, t in ALL_TYPES.items()}
        rec = simulate(net_path, demand, preset.sim, rng.randrange(1, 2**31 - 1), preset.warmup,
                       preset.demand.duration, lengths, net.lefthand)
    first_step = round(preset.warmup / preset.sim.step_length)
    labelled = label_recording(rec, net, preset, rng, first_step)
    windows, skipped = cut_windows(labelled.egos, preset, rng, preset.scenarios_per_network)
    description = f"{spec.kind} lanes<={spec.max_lanes} {'lefthand' if spec.lefthand else 'righthand'}"
    if len(windows) < preset.scenarios_per_network:
        raise NotEnoughWindows(f"network {index} attempt {attempt} ({spec}) gave {len(windows)} of "
                               f"{preset.scenarios_per_network} scenario windows (skipped {skipped})")
    return PreparedNetwork(description, labelled, windows, skipped, spec)


def generate_network(preset_name: str, seed: int, index: int, out: str, traffic_seed: int | None = None,
                     spec: NetworkSpec | None = None) -> NetworkReport:
    """Simulate network ``index`` (a traffic draw: on ``spec``) and write its scenarios into ``out``."""
    start = time.perf_counter()
    preset = get_preset(preset_name)
    prepared = prepare_network(preset_name, seed, index, traffic_seed, spec)
    traffic = () if traffic_seed is None else (TRAFFIC_STREAM, traffic_seed)
    frames = 0
    for j, window in enumerate(prepared.windows):
        number = index * preset.scenarios_per_network + j
        written = write_scenario(Path(out) / f"scenario_{number:03d}", prepared.recording, window, preset,
                                 derived_seed(seed, index, j, *traffic))
        frames += written.frames
    return NetworkReport(index, prepared.description, len(prepared.windows), frames, prepared.skipped,
                         time.perf_counter() - start, asdict(prepared.spec))


def generate(preset_name: str, out: Path, seed: int, jobs: int = 1, traffic_seed: int | None = None,
             networks: Sequence[Mapping[str, Any]] | None = None) -> list[NetworkReport]:
    """Write the whole preset into ``out`` (created; must not exist or be empty). A traffic draw
    (``traffic_seed``) takes the networks from ``networks``, the ``spec`` entries of seed's manifest.

    The emptiness check and the writing hold an inter-process lock (``.<out name>.lock`` beside
    ``out``): of two processes given the same folder, the second waits and then finds it not empty.
    """
    preset = get_preset(preset_name)
    out = Path(out)
    if traffic_seed is None:
        specs: list[NetworkSpec | None] = [None] * preset.networks
    elif networks is None or len(networks) != preset.networks:
        raise ValueError(f"a traffic draw of preset {preset_name!r} needs the specs of its {preset.networks} "
                         f"networks; got {None if networks is None else len(networks)}")
    else:
        specs = [NetworkSpec(**spec) for spec in networks]
    with interprocess_lock(out.parent / f".{out.name}.lock", f"the SUMO preset {out}"):
        return _generate_into(preset_name, specs, out, seed, jobs, traffic_seed)


def _generate_into(preset_name: str, specs: list[NetworkSpec | None], out: Path, seed: int, jobs: int,
                   traffic_seed: int | None) -> list[NetworkReport]:
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"{out} is not empty; the generator writes into a new folder")
    out.mkdir(parents=True, exist_ok=True)
    args = [(preset_name, seed, i, str(out), traffic_seed, spec) for i, spec in enumerate(specs)]
    if jobs > 1:
        with ProcessPoolExecutor(jobs, mp_context=get_context("spawn")) as pool:
            reports = list(pool.map(generate_network, *zip(*args)))
    else:
        reports = [generate_network(*a) for a in args]
    for r in reports:
        log.info("network %d (%s): %d scenarios, %d frames, skipped %s, %.1f s", r.index, r.network, r.scenarios,
                 r.frames, r.skipped_windows, r.seconds)
    manifest = {"preset": preset_name, "seed": seed, **({} if traffic_seed is None else {"traffic_seed": traffic_seed}),
                "scenarios": sum(r.scenarios for r in reports),
                "frames": sum(r.frames for r in reports),
                "networks": [{k: v for k, v in asdict(r).items() if k != "seconds"} for r in reports]}
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    return reports
