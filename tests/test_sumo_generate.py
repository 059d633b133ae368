"""The generated benchmark: LOKI's exact file format, the reader's view equals SUMO's, labels follow
the simulator's state, and the same seed gives the same bytes (preset ``tiny``)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from loki_exp.data import schema
from loki_exp.data.loki import load_scenes
from loki_exp.data.sumo.__main__ import main
from loki_exp.data.sumo.generate import MANIFEST, PreparedNetwork, derived_seed, generate, prepare_network
from loki_exp.data.sumo.networks import NetworkSpec
from loki_exp.data.sumo.presets import get_preset
from loki_exp.data.sumo.scenario import write_scenario
from loki_exp.data.sumo.simulate import STOP_PARKED

HEADER = ("labels, track_id, stationary, pos_x, pos_y, pos_z, dim_x, dim_y, dim_z, yaw, vehicle_state, "
          "intended_actions, potential_destination,right turn/left turn/go forward/u turn/lane change not "
          "possible/none of the above")
FLOAT = r"-?\d+(\.\d+)?(e-?\d+)?"
ODOM_LINE = re.compile(rf"{FLOAT}(,{FLOAT}){{5}}\n")
LANE = re.compile(r"-?\d\.-?\d\.-?\d\.-?\d\.-?\d\.-?\d")
NOISE = get_preset("tiny").ego.position_noise


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("synth") / "tiny"
    assert main(["generate", "--preset", "tiny", "--out", str(out), "--seed", "0"]) == 0
    return out


@pytest.fixture(scope="module")
def network0() -> PreparedNetwork:
    return prepare_network("tiny", 0, 0)


def _scenarios(root: Path) -> list[Path]:
    return sorted(p for p in root.iterdir() if p.is_dir())


def test_layout_is_flat_with_even_contiguous_suffixes(tiny: Path) -> None:
    preset = get_preset("tiny")
    assert [p.name for p in _scenarios(tiny)] == [f"scenario_{i:03d}" for i in range(preset.scenarios)]
    for scenario in _scenarios(tiny):
        names = sorted(p.name for p in scenario.iterdir())
        n = len(names) // 3
        assert 8 / 0.2 <= n <= 10 / 0.2 + 1  # tiny: 8-10 s at 5 Hz
        expected = sorted(f"{kind}_{2 * i:04d}.{ext}" for i in range(n)
                          for kind, ext in (("label3d", "txt"), ("label2d", "json"), ("odom", "txt")))
        assert names == expected


def test_label3d_bytes_follow_the_spec(tiny: Path) -> None:
    rows = 0
    for path in sorted(tiny.glob("scenario_*/label3d_*.txt")):
        data = path.read_bytes()
        assert not data.startswith(b"\xef\xbb\xbf") and b"\r" not in data and data.endswith(b"\n")
        lines = data.decode().split("\n")[:-1]
        assert lines[0] == HEADER
        for line in lines[1:]:
            fields = line.split(",")
            assert len(fields) == 14, (path, line)
            assert fields[0] in schema.AGENT_CLASSES + schema.MARKER_CLASSES
            assert re.fullmatch(r"[0-9a-f]{8}-[0-9a-f]{4}-4[0-9a-f]{3}-[89ab][0-9a-f]{3}-[0-9a-f]{12}", fields[1])
            assert fields[2] == "dynamic"
            assert all(re.fullmatch(FLOAT, f) for f in fields[3:10])
            assert LANE.fullmatch(fields[13])
            if fields[0] in schema.MARKER_CLASSES:
                assert fields[6:9] == ["1", "1", "1"] and fields[10:13] == ["None"] * 3
            elif fields[0] in schema.PEDESTRIAN_CLASSES:
                assert fields[10] == "None" and fields[11] in schema.PEDESTRIAN_ACTIONS
            else:
                assert fields[10] in schema.VEHICLE_STATES and fields[11] == "None" and fields[12] == "None"
                assert float(fields[7]) > float(fields[6])  # dim_y is the length
            rows += 1
    assert rows > 500


def test_odometry_is_one_line_of_six_floats(tiny: Path) -> None:
    for path in sorted(tiny.glob("scenario_*/odom_*.txt")):
        assert ODOM_LINE.fullmatch(path.read_text())


def test_label2d_has_all_keys_and_matches_label3d_lane_column(tiny: Path) -> None:
    visible_rows = hidden_rows = 0
    for path in sorted(tiny.glob("scenario_*/label2d_*.json")):
        text = path.read_text()
        assert text.startswith('{\n      "Car": ') and not text.endswith("\n")
        tree = json.loads(text)
        assert tuple(tree) == schema.LABEL2D_KEYS
        records = {tid: (cls, rec) for cls, recs in tree.items() for tid, rec in recs.items()}
        for cls, rec in records.values():
            box = rec["box"]
            assert list(box) == ["top", "left", "height", "width"]
            assert 0 <= box["left"] and box["left"] + box["width"] <= 1920 + 1e-6
            assert 0 <= box["top"] and box["top"] + box["height"] <= 1208 + 1e-6
            assert ("attributes" in rec) == (cls != "Road_Entrance_Exit")
            if cls in schema.VEHICLE_CLASSES:
                assert set(rec["attributes"]) == {"lane_information", "relative_position"}
            if cls in schema.PEDESTRIAN_CLASSES:
                assert set(rec["attributes"]) == {"age", "gender"}
            if cls == "Traffic_Light":
                assert rec["not_in_lidar"] and rec["attributes"]["traffic_light_state"]
        label3d = path.with_name(path.name.replace("label2d", "label3d").replace(".json", ".txt"))
        for line in label3d.read_text().split("\n")[1:-1]:
            f = line.split(",")
            flags = [int(v) for v in f[13].split(".")]
            if f[1] not in records:  # outside the camera view: lane information unknown
                assert flags == [-1] * 6
                hidden_rows += 1
                continue
            visible_rows += 1
            cls, rec = records[f[1]]
            assert cls == f[0]
            if cls in schema.VEHICLE_CLASSES:  # column 13 equals the 2D lane_information list
                on = [name for name, v in zip(schema.LANE_FLAG_NAMES, flags) if v == 1]
                assert rec["attributes"]["lane_information"] == on
            else:
                assert flags == [0] * 6
    assert visible_rows > 50 and hidden_rows > 50


def test_reader_world_trajectories_equal_sumo_positions(tmp_path: Path, network0: PreparedNetwork) -> None:
    preset = get_preset("tiny")
    written = write_scenario(tmp_path / "scenario_000", network0.recording, network0.windows[0], preset,
                             derived_seed(0, 0, 0))
    tracks = load_scenes(tmp_path).tracks
    truth = written.agents.rename(columns={"x": "sumo_x", "y": "sumo_y", "heading": "sumo_heading"})
    joined = tracks.merge(truth, on=["frame", "track_id"], validate="one_to_one")
    assert len(joined) == len(tracks) == len(truth)
    expected = written.plane.points(joined[["sumo_x", "sumo_y"]].to_numpy())
    error = joined[["x", "y"]].to_numpy() - expected
    # the only difference is the annotation noise (sigma per axis), rotated by the small roll/pitch
    assert np.sqrt((error**2).mean()) == pytest.approx(NOISE, rel=0.25)
    assert np.abs(error).max() < 6 * NOISE
    dh = np.angle(np.exp(1j * (joined["heading"] - written.plane.headings(joined["sumo_heading"].to_numpy()))))
    assert np.abs(dh).max() < 0.08


def test_generated_files_are_deterministic(tmp_path: Path, tiny: Path, network0: PreparedNetwork) -> None:
    # a second, independent simulation of network 0 writes scenario_000 byte for byte
    again = tmp_path / "scenario_000"
    write_scenario(again, network0.recording, network0.windows[0], get_preset("tiny"), derived_seed(0, 0, 0))
    for path in sorted((tiny / "scenario_000").iterdir()):
        assert (again / path.name).read_bytes() == path.read_bytes(), path.name


@pytest.mark.slow
def test_parallel_generation_writes_the_same_bytes_and_seeds_differ(tmp_path: Path, tiny: Path) -> None:
    generate("tiny", tmp_path / "jobs2", seed=0, jobs=2)
    files = sorted(p.relative_to(tiny) for p in tiny.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(tmp_path / "jobs2") for p in (tmp_path / "jobs2").rglob("*") if p.is_file())
    for rel in files:
        assert (tmp_path / "jobs2" / rel).read_bytes() == (tiny / rel).read_bytes(), rel
    generate("tiny", tmp_path / "seed1", seed=1)
    assert (tmp_path / "seed1/scenario_000/odom_0000.txt").read_bytes() != (tiny / "scenario_000/odom_0000.txt").read_bytes()


def test_a_traffic_draw_keeps_the_network_and_draws_its_traffic_anew(tiny: Path, network0: PreparedNetwork) -> None:
    # the manifest records the spec each network was built from: a traffic draw rebuilds it from there
    recorded = json.loads((tiny / MANIFEST).read_text())["networks"][0]["spec"]
    assert NetworkSpec(**recorded) == network0.spec
    redrawn = prepare_network("tiny", 0, 0, traffic_seed=1, spec=NetworkSpec(**recorded))
    net, base = redrawn.recording.net, network0.recording.net
    assert redrawn.spec == network0.spec and net.edge_to == base.edge_to and net.tls_links == base.tls_links
    assert all(np.array_equal(net.lane_shape[lane], base.lane_shape[lane]) for lane in base.lane_shape)
    # ... with other traffic on it: other agents' tracks and other scenario windows
    columns = ["step", "id", "x", "y"]
    assert not redrawn.recording.agents[columns].equals(network0.recording.agents[columns])
    assert [(w.ego, w.first) for w in redrawn.windows] != [(w.ego, w.first) for w in network0.windows]
    with pytest.raises(ValueError, match="needs both traffic_seed and the network's spec"):
        prepare_network("tiny", 0, 0, traffic_seed=1)
    with pytest.raises(ValueError, match="needs the specs of its 2 networks; got None"):
        generate("tiny", tiny.parent / "unused", seed=0, traffic_seed=1)


def test_vehicles_stopped_at_a_red_light_are_labelled_stopped(network0: PreparedNetwork) -> None:
    rec = network0.recording
    a = rec.agents[rec.agents["is_vehicle"]]
    checked = 0
    for row in a.itertuples():
        links = rec.net.tls_links.get((rec.net.edge_to.get(row.edge), row.edge))
        if not links or row.speed >= 0.05 or row.stop_state & STOP_PARKED:
            continue
        state = rec.tls[rec.net.edge_to[row.edge]][row.step - rec.first_step]
        mine = [state[i] for i, _, lane in links if lane == row.lane_index]
        if mine and all(c == "r" for c in mine):
            assert row.vehicle_state == "Stopped", row
            checked += 1
    assert checked >= 5


def test_vehicles_on_turn_connections_and_pedestrians_on_crossings(network0: PreparedNetwork) -> None:
    rec = network0.recording
    a = rec.agents
    moving = a["is_vehicle"] & (a["speed"] >= 0.1) & ~a["vehicle_state"].str.startswith(("Lane change", "Cut in"))
    direction = a["lane"].map(rec.net.internal_direction)
    left, right = moving & direction.isin(["l", "L"]), moving & direction.isin(["r", "R"])
    assert left.sum() > 0 and right.sum() > 0
    assert (a.loc[left, "vehicle_state"] == "Turn left").all()
    assert (a.loc[right, "vehicle_state"] == "Turn right").all()
    straight = moving & (direction == "s")
    assert not a.loc[straight, "vehicle_state"].str.startswith("Turn").any()
    crossing = ~a["is_vehicle"] & (a["edge"].map(rec.net.edge_function) == "crossing")
    assert crossing.sum() > 0 and (a.loc[crossing, "intended_actions"] == "Crossing the road").all()
    # labels change over time with the state: some vehicle goes from Stopped to moving on
    v = a[a["is_vehicle"]].sort_values(["id", "step"])
    prev = v.groupby("id")["vehicle_state"].shift()
    assert ((prev == "Stopped") & (v["vehicle_state"] != "Stopped")).any()


@pytest.mark.slow
def test_small_preset_has_every_vehicle_state_and_pedestrian_action(tmp_path: Path) -> None:
    generate("small", tmp_path / "small", seed=0)
    tracks = load_scenes(tmp_path / "small").tracks
    vehicles = tracks.loc[tracks["agent_type"] == "vehicle", "action"].value_counts()
    pedestrians = tracks.loc[tracks["agent_type"] == "pedestrian", "action"].value_counts()
    assert all(vehicles.get(s, 0) > 0 for s in schema.VEHICLE_STATES), vehicles
    assert all(pedestrians.get(a, 0) > 0 for a in schema.PEDESTRIAN_ACTIONS), pedestrians
    lane_changes = vehicles.filter(like="Lane change").sum()
    turns = vehicles.filter(like="Turn").sum()
    assert lane_changes >= 100 and turns >= 1000
