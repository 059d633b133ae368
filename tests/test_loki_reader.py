"""The LOKI reader: world transform, headings, layouts, the 2D join and every bad-input error."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from loki_exp.data import schema
from loki_exp.data.errors import DataFormatError
from loki_exp.data.datamodule import SPLITS, SceneDataModule
from loki_exp.data.loki import SPLITS as LOKI_SPLITS, LokiSource, load_scenes, load_tracks, rotation_zyx
from loki_exp.data.loki.reader import on_ego_road_flag, traffic_light_flags
from loki_exp.data.loki_format import LABEL3D_HEADER, Box3D, Object2D, write_label2d, write_label3d, write_odom
from loki_exp.data.windows import WindowConfig

from loki_fixtures import marker, rotation, standard_root, straight, write_scenario

CONF = Path(__file__).resolve().parents[1] / "conf" / "data" / "loki.yaml"


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return standard_root(tmp_path_factory.mktemp("loki"))


@pytest.fixture(scope="module")
def tables(root: Path):
    return load_scenes(root)


def test_rotation_is_zyx_by_hand() -> None:
    # roll 90 deg takes +y to +z, then yaw 90 deg leaves +z alone; +z goes to -y, then to +x.
    r = rotation_zyx(np.array(math.pi / 2), np.array(0.0), np.array(math.pi / 2))
    np.testing.assert_allclose(r @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(r @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    # pitch 90 deg takes +x to -z (R[2, 0] = -sin pitch)
    np.testing.assert_allclose(rotation_zyx(np.array(0.0), np.array(math.pi / 2), np.array(0.0)) @ [1, 0, 0],
                               [0, 0, -1], atol=1e-12)
    angles = (0.3, -0.2, 1.1)
    np.testing.assert_allclose(rotation_zyx(*map(np.array, angles)), rotation(*angles), atol=1e-12)


def test_static_marker_maps_to_one_world_point(tables) -> None:
    ree = tables.road_points[tables.road_points["track_id"] == "ree-1"]
    assert len(ree) == 45  # one sighting per frame of a moving, turning, rolling, pitching ego
    spread = np.linalg.norm(ree[["x", "y", "z"]].to_numpy() - [30.0, 10.0, 0.2], axis=1)
    assert spread.max() < 1e-6


def test_straight_car_heading_is_its_direction_of_motion(tables) -> None:
    car = tables.tracks[(tables.tracks["scenario"] == "scenario_002")]  # bus-h: world velocity (6, 2) m/s
    motion = np.diff(car[["x", "y"]].to_numpy(), axis=0)
    np.testing.assert_allclose(motion / 0.2, np.tile([6.0, 2.0], (len(motion), 1)), atol=1e-9)
    np.testing.assert_allclose(car["heading"].to_numpy()[1:], np.arctan2(motion[:, 1], motion[:, 0]), atol=1e-9)


def test_level_ego_heading_is_odom_yaw_plus_box_yaw_plus_half_pi(tmp_path: Path) -> None:
    # The spec's example: cars driving along ego +x have box yaw -pi/2, i.e. heading = odom yaw.
    folder = tmp_path / "scenario_000"
    folder.mkdir()
    for suffix, x in ((0, 0.0), (2, 2.0)):
        write_odom(folder / f"odom_{suffix:04d}.txt", 10.0 + x, 5.0, 0.0, 0.0, 0.0, 0.4)
        write_label3d(folder / f"label3d_{suffix:04d}.txt", [Box3D(
            label="Car", track_id="c", pos_x=7.0, pos_y=1.0, pos_z=0.0, dim_x=1.8, dim_y=4.6, dim_z=1.5,
            yaw=-math.pi / 2 + 0.25, vehicle_state="Other moving")])
        write_label2d(folder / f"label2d_{suffix:04d}.json", [])
    tracks = load_tracks(tmp_path)
    np.testing.assert_allclose(tracks["heading"], 0.4 + 0.25, atol=1e-12)
    np.testing.assert_allclose(tracks[["length", "width"]].to_numpy(), [[4.6, 1.8]] * 2)
    # p_world = Rz(0.4) (7, 1) + (10, 5)
    c, s = math.cos(0.4), math.sin(0.4)
    np.testing.assert_allclose(tracks[["x", "y"]].to_numpy()[0], [10 + 7 * c - s, 5 + 7 * s + c], atol=1e-12)
    assert tracks["frame"].tolist() == [0, 1] and tracks["t"].tolist() == [0.0, 0.2]


def test_tracks_table_contract(tables) -> None:
    tracks = tables.tracks
    assert tuple(tracks.columns) == schema.TRACK_COLUMNS
    assert len(tracks) == 280 and tracks.duplicated(["scenario", "frame", "track_id"]).sum() == 0
    car_a = tracks[tracks["track_id"] == "car-a"].set_index("frame")
    assert car_a.loc[3, "action"] == "Other moving" and car_a.loc[41, "action"] == "Turn left"
    assert (car_a.loc[:9, "lane_go_forward"] == 1).all() and (car_a.loc[10:, list(schema.LANE_COLUMNS)] == -1).all().all()
    ped = tracks[tracks["track_id"] == "ped-b"].set_index("frame")
    assert ped.loc[0, "action"] == "Waiting to cross" and ped.loc[0, "agent_type"] == "pedestrian"
    assert ped.loc[0, ["length", "width"]].tolist() == [0.6, 0.6]
    assert set(tracks["agent_class"]) == {"Car", "Pedestrian", "Truck", "Bicyclist", "Bus"}
    assert not tracks["track_id"].isin(["ree-1", "ree-2", "dest-1"]).any()  # markers live in side tables
    assert len(tables.destinations) == 10 and len(tables.frames) == 116
    refs = tables.destination_refs
    assert refs["track_id"].unique().tolist() == ["ped-b"] and refs["frame"].tolist() == list(range(10))
    assert (refs["destination"] == "dest-1").all()


def test_frame_is_half_the_suffix_and_t_a_tenth(tmp_path: Path) -> None:
    write_scenario(tmp_path, "scenario_007", 3, [straight("c", "Car", range(4, 7), (0, 0), (5, 0))], first_frame=4)
    tracks = load_tracks(tmp_path)
    assert sorted(p.name for p in (tmp_path / "scenario_007").glob("odom_*")) == [
        "odom_0008.txt", "odom_0010.txt", "odom_0012.txt"]
    assert tracks["frame"].tolist() == [4, 5, 6]
    np.testing.assert_allclose(tracks["t"], [0.8, 1.0, 1.2])


def test_flat_and_subfolder_layouts_read_the_same(tmp_path: Path, tables) -> None:
    from loki_fixtures import scenario_002_tracks

    write_scenario(tmp_path, "scenario_002", 41, scenario_002_tracks(), layout="flat")
    flat = load_tracks(tmp_path)
    sub = tables.tracks[tables.tracks["scenario"] == "scenario_002"].reset_index(drop=True)
    pd.testing.assert_frame_equal(flat, sub)


def test_2d_records_join_on_track_id_not_class(tables) -> None:
    attrs = tables.attributes_2d.set_index(["frame", "track_id"])
    assert attrs.loc[(0, "car-e"), "class_2d"] == "Van" and attrs.loc[(0, "car-e"), "class_3d"] == "Car"
    assert attrs.loc[(0, "car-e"), "lane_information"] == ("Right turn", "Go forward")
    assert attrs.loc[(0, "car-a"), "relative_position"] == "0"
    assert attrs.loc[(0, "ped-b"), ["age", "gender"]].tolist() == ["Adult", "Female"]
    assert pd.isna(attrs.loc[(0, "ped-2d-only"), "class_3d"])
    assert tables.traffic_lights.set_index("frame").loc[5, "states"] == ("Green straight", "Green left")
    assert tables.traffic_signs["sign_type"].tolist() == ["Other"]


def test_signal_columns_carry_the_lights_in_view_and_the_ego_road(tables) -> None:
    # scenario_000 by hand: a red light at frames 0..4, green straight + green left at 5..6, none later;
    # car-a has a 2D relative_position "0" at 0..9, car-e "r1" at frame 0 only, pedestrians none.
    tracks = tables.tracks[tables.tracks["scenario"] == "scenario_000"]
    car_a = tracks[tracks["track_id"] == "car-a"].set_index("frame")[list(schema.SIGNAL_COLUMNS)]
    assert car_a.loc[0].tolist() == [1, 0, 0, 0, 1]
    assert car_a.loc[5].tolist() == [0, 0, 0, 1, 1]  # arrows only: no round green
    assert car_a.loc[9].tolist() == [0, 0, 0, 0, 1] and car_a.loc[10].tolist() == [0, 0, 0, 0, -1]
    ped = tracks[tracks["track_id"] == "ped-b"].set_index("frame")
    assert ped.loc[0, list(schema.SIGNAL_COLUMNS)].tolist() == [1, 0, 0, 0, -1]
    other = tables.tracks[tables.tracks["scenario"] == "scenario_002"]  # no light, no 2D record
    assert (other[list(schema.SIGNAL_COLUMNS[:-1])] == 0).all().all() and (other["on_ego_road"] == -1).all()


def test_light_states_and_relative_positions_by_hand() -> None:
    where = Path("label2d_0000.json")
    assert traffic_light_flags(["Red round", "Green straight", "Green left"], where, 3) == (1, 0, 0, 1)
    assert traffic_light_flags(["Yellow round"], where, 3) == (0, 1, 0, 0)
    assert traffic_light_flags(["Green round"], where, 3) == (0, 0, 1, 0)
    assert traffic_light_flags(["Not visible"], where, 3) == (0, 0, 0, 0)
    assert [on_ego_road_flag(r, where, 1) for r in ("0", "l1", "r2", "None of the above")] == [1, 1, 1, 0]


@pytest.mark.parametrize("states, relative, found", [
    (["Blue round"], "0", "traffic_light_state entry 'Blue round'"),
    (["Red"], "0", "traffic_light_state entry 'Red'"),
    (["Red round"], "x3", "relative_position 'x3'"),
])
def test_unknown_light_state_or_relative_position_names_file_and_line(tmp_path: Path, states, relative, found) -> None:
    objects = lambda frame: [
        Object2D("Car", "c", 1.0, 2.0, 3.0, 4.0, False, {"lane_information": ["Go forward"], "relative_position": relative}),
        Object2D("Traffic_Light", "light-1", 1.0, 2.0, 3.0, 4.0, True, {"traffic_light_state": states}),
    ]
    write_scenario(tmp_path, "scenario_000", 2, [straight("c", "Car", range(2), (0, 0), (5, 0))], objects2d=objects)
    path = tmp_path / "scenario_000" / "label2d_0000.json"
    key = '"light-1"' if "light" in found else '"c"'
    with pytest.raises(DataFormatError, match=found) as info:
        load_scenes(tmp_path)
    text = path.read_text()
    assert (info.value.path, info.value.line) == (path, text[:text.index(key)].count("\n") + 1)


def test_literal_none_is_a_missing_action(tmp_path: Path) -> None:
    write_scenario(tmp_path, "scenario_000", 1, [straight("c", "Car", range(1), (0, 0), (1, 0))])
    assert "None" in (tmp_path / "scenario_000" / "label3d_0000.txt").read_text()
    assert load_tracks(tmp_path)["action"].isna().all()


# --------------------------------------------------------------------------------- bad input
def _small(tmp_path: Path, frames: int = 3) -> Path:
    write_scenario(tmp_path, "scenario_000", frames, [straight("c", "Car", range(frames), (0, 0), (5, 0)),
                                                     marker("m", "Road_Entrance_Exit", range(frames), (1, 2, 0))])
    return tmp_path / "scenario_000"


def _replace(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def test_bad_row_in_a_scenario_names_file_and_line(tmp_path: Path) -> None:
    folder = _small(tmp_path)
    path = folder / "label3d_0002.txt"
    lines = path.read_text().splitlines()
    fields = lines[1].split(",")
    fields[4] = "nan"
    path.write_text("\n".join([lines[0], ",".join(fields), lines[2]]) + "\n")
    with pytest.raises(DataFormatError, match="pos_y 'nan' is not finite") as info:
        load_scenes(tmp_path)
    assert (info.value.path, info.value.line) == (path, 2)


def test_duplicate_frame_track_rows(tmp_path: Path) -> None:
    folder = _small(tmp_path)
    path = folder / "label3d_0000.txt"
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines + [lines[1]]) + "\n")
    with pytest.raises(DataFormatError, match="track_id c again") as info:
        load_scenes(tmp_path)
    assert info.value.line == 4


def test_odd_suffix(tmp_path: Path) -> None:
    folder = _small(tmp_path)
    (folder / "label3d_0002.txt").rename(folder / "label3d_0003.txt")
    with pytest.raises(DataFormatError, match="odd frame suffix 3"):
        load_scenes(tmp_path)


def test_gap_in_suffixes(tmp_path: Path) -> None:
    folder = _small(tmp_path, frames=3)
    for kind, ext in (("label3d", "txt"), ("label2d", "json"), ("odom", "txt")):
        (folder / f"{kind}_0002.{ext}").unlink()
    with pytest.raises(DataFormatError, match="frame suffix 0004 right after 0000"):
        load_scenes(tmp_path)


def test_missing_and_short_odometry(tmp_path: Path) -> None:
    folder = _small(tmp_path)
    (folder / "odom_0002.txt").unlink()
    with pytest.raises(DataFormatError, match="odom_0002.txt: file is missing; expected a odom file for every"):
        load_scenes(tmp_path)
    (folder / "odom_0002.txt").write_text("1.0,2.0,3.0\n")
    with pytest.raises(DataFormatError, match="odom_0002.txt:1: 3 values; expected one line of 6"):
        load_scenes(tmp_path)


def test_missing_label2d(tmp_path: Path) -> None:
    folder = _small(tmp_path)
    (folder / "label2d_0000.json").unlink()
    with pytest.raises(DataFormatError, match="label2d_0000.json: file is missing"):
        load_scenes(tmp_path)


def test_empty_scenario_and_empty_root(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="no scenario_NNN folders"):
        load_scenes(tmp_path)
    with pytest.raises(DataFormatError, match="no such folder"):
        load_scenes(tmp_path / "absent")
    (tmp_path / "scenario_000").mkdir()
    with pytest.raises(DataFormatError, match="scenario_000: no label3d_XXXX.txt files"):
        load_scenes(tmp_path)


def test_unknown_class_and_action_strings(tmp_path: Path) -> None:
    folder = _small(tmp_path)
    _replace(folder / "label3d_0002.txt", "Car,c,", "Tram,c,")
    with pytest.raises(DataFormatError, match="label3d_0002.txt:2: unknown class 'Tram'"):
        load_scenes(tmp_path)
    _replace(folder / "label3d_0002.txt", "Tram,c,", "Car,c,")
    _replace(folder / "label3d_0002.txt", "None,None,None,-1", "Flying,None,None,-1")
    with pytest.raises(DataFormatError, match="label3d_0002.txt:2: unknown vehicle_state 'Flying'"):
        load_scenes(tmp_path)


def test_lane_column_must_be_six_flags(tmp_path: Path) -> None:
    folder = _small(tmp_path)
    _replace(folder / "label3d_0000.txt", "-1.-1.-1.-1.-1.-1", "0.25")
    with pytest.raises(DataFormatError, match=r"label3d_0000.txt:2: lane column '0.25'"):
        load_scenes(tmp_path)


def test_wrong_column_count_and_header(tmp_path: Path) -> None:
    folder = _small(tmp_path)
    _replace(folder / "label3d_0000.txt", ",-1.-1.-1.-1.-1.-1\n", "\n")
    with pytest.raises(DataFormatError, match="label3d_0000.txt:2: 13 fields; expected 14"):
        load_scenes(tmp_path)
    (folder / "label3d_0000.txt").write_text(LABEL3D_HEADER.replace(", ", ",").replace("labels", "label") + "\n")
    with pytest.raises(DataFormatError, match="label3d_0000.txt:1: header"):
        load_scenes(tmp_path)


def test_track_changing_class(tmp_path: Path) -> None:
    folder = _small(tmp_path)
    _replace(folder / "label3d_0004.txt", "Car,c,", "Van,c,")
    with pytest.raises(DataFormatError, match="label3d_0004.txt:2: track c as Van; expected its class from "
                                              "label3d_0000.txt:2 .Car."):
        load_scenes(tmp_path)


def test_files_in_both_layouts_are_ambiguous(tmp_path: Path) -> None:
    folder = _small(tmp_path)
    (folder / "label").mkdir()
    shutil.copy(folder / "label3d_0000.txt", folder / "label" / "label3d_0000.txt")
    with pytest.raises(DataFormatError, match="a second label3d file for frame 0000"):
        load_scenes(tmp_path)


# ------------------------------------------------------------------------------- the source
WINDOWS = WindowConfig(val_fraction=0.1, test_fraction=0.2, split_seed=0)


def test_source_splits_by_scenario(root: Path, tmp_path: Path) -> None:
    source = LokiSource(root, WINDOWS, tmp_path / "cache")
    splits = {s: source.load(s) for s in ("train", "val", "test")}
    scenarios = {s: {x.scenario for x in v} for s, v in splits.items()}
    assert sum(len(v) for v in splits.values()) == 8  # 6 windows of scenario_000 + 2 of scenario_002
    assert not (scenarios["train"] & scenarios["val"]) and not (scenarios["val"] & scenarios["test"])
    with pytest.raises(ValueError, match="unknown split"):
        source.load("dev")


def test_source_with_split_file(root: Path, tmp_path: Path) -> None:
    split_file = tmp_path / "split.json"
    split_file.write_text(json.dumps({"train": ["scenario_000"], "val": ["scenario_001"], "test": ["scenario_002"]}))
    source = LokiSource(root, WINDOWS, None, split_file=split_file)
    assert [s.anchor_frame for s in source.load("train")] == [14, 15, 16, 17, 18, 19]
    assert source.load("val") == [] and len(source.load("test")) == 2
    split_file.write_text(json.dumps({"train": ["scenario_000"], "val": ["scenario_009"], "test": []}))
    with pytest.raises(DataFormatError, match="scenario 'scenario_009' in val; expected scenarios of the data root"):
        LokiSource(root, WINDOWS, None, split_file=split_file).load("train")


def test_data_config_builds_the_loki_data_module(root: Path, tmp_path: Path) -> None:
    cfg = OmegaConf.create({"data": OmegaConf.load(CONF), "paths": {"cache_dir": str(tmp_path / "cache")}})
    with pytest.raises(Exception, match="Missing mandatory value"):
        _ = cfg.data.source.root
    cfg.data.root = str(root)
    module = instantiate(cfg.data)
    assert isinstance(module, SceneDataModule) and module.batch_size == 32 and LOKI_SPLITS == SPLITS
    assert isinstance(module.source, LokiSource) and module.source.root == root
    assert module.source.windows == WindowConfig(**OmegaConf.to_container(cfg.data.windows))
    assert len(module.source.load("test")) + len(module.source.load("val")) + len(module.source.load("train")) == 8


def test_two_reading_processes_give_the_same_tables(root: Path) -> None:
    one, two = load_scenes(root, jobs=1), load_scenes(root, jobs=2)
    for name in ("tracks", "frames", "road_points", "destinations", "attributes_2d", "traffic_lights",
                 "traffic_signs", "destination_refs"):
        a, b = getattr(one, name), getattr(two, name)
        assert a.equals(b) and list(a.dtypes) == list(b.dtypes), name
    assert len(one.tracks) == 280  # the hand count of standard_root


def test_a_bad_file_read_by_a_worker_process_is_named(tmp_path: Path) -> None:
    standard_root(tmp_path)
    path = tmp_path / "scenario_001" / "odom_0004.txt"
    path.write_text("1,2,3\n")
    with pytest.raises(DataFormatError) as info:
        load_scenes(tmp_path, jobs=2)
    assert info.value.path == path and "6 comma-separated floats" in str(info.value)
