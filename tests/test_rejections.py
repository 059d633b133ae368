"""Every rejection of the readers and configs, each shown with its message: the file (or config
key), the line where the problem sits on one, what was found and what was expected.

Also the physical ranges (issue "absurd magnitudes"): a finite but absurd coordinate or box size is
rejected with path:line, the column, the value and the range, and nothing is cached.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from loki_exp.data import schema
from loki_exp.data.datamodule import SceneDataModule
from loki_exp.data.errors import DataFormatError
from loki_exp.data.ethucy import EthUcySource, read_trajectory_file
from loki_exp.data.loki import LokiSource, load_scenes, read_split_file
from loki_exp.data.loki_format import LABEL3D_HEADER, parse_label2d, parse_label3d, parse_odom
from loki_exp.data.sumo.roadnet import read_roadnet
from loki_exp.data.windows import WindowConfig
from loki_fixtures import marker, straight, write_scenario
from tiny_model import RandomScenes


def rejected(call, path: Path, line: int | None, found: str, expected: str) -> DataFormatError:
    """``call()`` raises a DataFormatError at ``path``:``line`` whose message holds both parts."""
    with pytest.raises(DataFormatError) as info:
        call()
    err = info.value
    where = f"{path}:{line}: " if line is not None else f"{path}: "
    assert (err.path, err.line) == (path, line), str(err)
    assert str(err).startswith(where) and found in err.found and expected in err.expected, str(err)
    assert str(err) == f"{where}{err.found}; expected {err.expected}"
    return err


# -------------------------------------------------------------------------------------- label3d
GOOD = "Car,a,dynamic,1,2,0,1.8,4.5,1.5,0,Stopped,None,None,0.0.1.0.0.0"


def label3d_file(tmp_path: Path, row: str) -> Path:
    """A label3d file with a good row on line 2 and ``row`` on line 3."""
    path = tmp_path / "label3d_0000.txt"
    path.write_text(f"{LABEL3D_HEADER}\n{GOOD}\n{row}\n")
    return path


BAD_ROW = GOOD.replace("Car,a,", "Car,b,")


@pytest.mark.parametrize(("row", "found", "expected"), [
    (BAD_ROW.replace(",1.8,4.5,1.5,", ",0,4.5,1.5,"), "dim_x = 0.0 (box size 0.0, 4.5, 1.5) outside the physical range",
     "dim_x in (0, 50] m"),
    (BAD_ROW.replace(",1.8,4.5,1.5,", ",1.8,-4.5,1.5,"), "dim_y = -4.5", "dim_y in (0, 50] m"),
    (BAD_ROW.replace(",1.8,4.5,1.5,", ",1.8,4.5,60,"), "dim_z = 60.0 (box size 1.8, 4.5, 60.0) outside", "dim_z in (0, 50] m"),
    (BAD_ROW.replace(",dynamic,", ",moving,"), "stationary value 'moving'", "one of ('dynamic', 'stationary')"),
    (BAD_ROW.replace(",b,", ",b c,"), "track_id 'b c'", "a non-empty id without spaces, commas or quotes"),
    (BAD_ROW.replace(",b,", ',"b,c",'), "track_id 'b,c'", "a non-empty id without spaces, commas or quotes"),
    (BAD_ROW.replace(",None,None,", ",None,,"), "potential_destination ''", "None or a destination id"),
    (BAD_ROW.replace(",b,", ",,"), "track_id ''", "a non-empty id"),
])
def test_label3d_row_rejections(tmp_path: Path, row: str, found: str, expected: str) -> None:
    path = label3d_file(tmp_path, row)
    rejected(lambda: parse_label3d(path), path, 3, found, expected)


@pytest.mark.parametrize("column", ["pos_x", "pos_y", "pos_z"])
def test_label3d_coordinate_beyond_the_physical_range_is_rejected_and_nothing_cached(tmp_path: Path, column: str) -> None:
    write_scenario(tmp_path / "root", "scenario_000", 2, [straight("c", "Car", range(2), (0, 0), (5, 0))])
    path = tmp_path / "root" / "scenario_000" / "label3d_0002.txt"
    header, row = path.read_text().splitlines()
    fields = row.split(",")
    fields[3 + ("pos_x", "pos_y", "pos_z").index(column)] = "1e308"  # finite: parses, overflows later
    path.write_text(f"{header}\n{','.join(fields)}\n")
    cache = tmp_path / "cache"
    rejected(lambda: LokiSource(tmp_path / "root", WindowConfig(), cache).load("train"), path, 2,
             f"{column} = 1e+308 outside the physical range", f"|{column}| <= 1e+06 m")
    assert not list(cache.glob("*.pkl"))


# ----------------------------------------------------------------------------------------- odom
@pytest.mark.parametrize(("text", "found", "expected"), [
    ("1e7,0,0,0,0,0", "x = 10000000.0 outside the physical range", "|x| <= 1e+06 m"),
    ("0,-2e6,0,0,0,0", "y = -2000000.0 outside the physical range", "|y| <= 1e+06 m"),
    ("0,0,1e300,0,0,0", "z = 1e+300 outside the physical range", "|z| <= 1e+06 m"),
])
def test_odom_beyond_the_physical_range(tmp_path: Path, text: str, found: str, expected: str) -> None:
    path = tmp_path / "odom_0000.txt"
    path.write_text(text + "\n")
    rejected(lambda: parse_odom(path), path, 1, found, expected)


def test_odom_beyond_the_physical_range_through_the_reader_caches_nothing(tmp_path: Path) -> None:
    write_scenario(tmp_path / "root", "scenario_000", 2, [straight("c", "Car", range(2), (0, 0), (5, 0))])
    path = tmp_path / "root" / "scenario_000" / "odom_0002.txt"
    path.write_text("1e9,0,0,0,0,0\n")
    cache = tmp_path / "cache"
    rejected(lambda: LokiSource(tmp_path / "root", WindowConfig(), cache).load("train"), path, 1,
             "x = 1000000000.0 outside the physical range", "|x| <= 1e+06 m")
    assert not list(cache.glob("*.pkl"))


# -------------------------------------------------------------------------------------- label2d
def label2d_text(records: dict[str, dict], order: tuple[str, ...] = schema.LABEL2D_KEYS) -> str:
    tree = {name: records.get(name, {}) for name in order}
    return json.dumps(tree, indent=6)


CAR = {"box": {"top": 1, "left": 2, "height": 3, "width": 4}, "not_in_lidar": False, "attributes": {}}


def _car(**changes) -> dict:
    return {"Car": {"car-1": {**CAR, **changes}}}


@pytest.mark.parametrize(("text", "line", "found", "expected"), [
    ("[]", 1, "a JSON list", "an object keyed by class"),
    (label2d_text({}, tuple(reversed(schema.LABEL2D_KEYS))), 2,
     "class key 'Road_Entrance_Exit' out of order", "exactly the 12 keys"),
    (label2d_text({"Car": {"car-1": {"box": CAR["box"]}}}), 3, "record ['box']",
     "keys box, not_in_lidar and optionally attributes"),
    (label2d_text({"Car": {"car-1": ["not", "an", "object"]}}), 3, "record ['not', 'an', 'object']",
     "keys box, not_in_lidar and optionally attributes"),
    (label2d_text(_car(box={"top": 1, "left": 2, "height": 3})), 3, "box {'top': 1, 'left': 2, 'height': 3}",
     "an object with keys ('top', 'left', 'height', 'width')"),
    (label2d_text(_car(not_in_lidar="yes")), 3, "not_in_lidar = 'yes'", "true or false"),
    (label2d_text({"Road_Entrance_Exit": {"m-1": {**CAR, "attributes": {"age": "Adult"}}}}), 14,
     "attributes on a Road_Entrance_Exit record", "no attributes"),
])
def test_label2d_rejections(tmp_path: Path, text: str, line: int, found: str, expected: str) -> None:
    path = tmp_path / "label2d_0000.json"
    path.write_text(text)
    rejected(lambda: parse_label2d(path), path, line, found, expected)


def test_label2d_duplicate_keys(tmp_path: Path) -> None:
    text = label2d_text(_car()).replace('"car-1": {', '"car-1": {}, "car-1": {', 1)
    path = tmp_path / "label2d_0000.json"
    path.write_text(text)
    rejected(lambda: parse_label2d(path), path, 3, "key 'car-1' twice in one object", "unique keys")


# ------------------------------------------------------------------------------- non-UTF-8 bytes
def _scenario(tmp_path: Path) -> Path:
    write_scenario(tmp_path, "scenario_000", 3, [straight("c", "Car", range(3), (0, 0), (5, 0)),
                                               marker("m", "Road_Entrance_Exit", range(3), (1, 2, 0))])
    return tmp_path / "scenario_000"


@pytest.mark.parametrize(("name", "line"), [("label3d_0002.txt", 2), ("label2d_0002.json", 2), ("odom_0002.txt", 1)])
def test_non_utf8_bytes_in_a_loki_file_name_the_line(tmp_path: Path, name: str, line: int) -> None:
    path = _scenario(tmp_path) / name
    lines = path.read_bytes().split(b"\n")
    lines[line - 1] = lines[line - 1][:3] + b"\xff\xfe" + lines[line - 1][3:]
    path.write_bytes(b"\n".join(lines))
    rejected(lambda: load_scenes(tmp_path), path, line, "bytes that are not UTF-8", "UTF-8 text")


def test_non_utf8_bytes_in_ethucy_and_split_files(tmp_path: Path) -> None:
    tracks = tmp_path / "tracks.txt"
    tracks.write_bytes(b"0.0\t1.0\t1.0\t2.0\n10.0\t1.0\t1.\xe9\t2.0\n")
    rejected(lambda: read_trajectory_file(tracks), tracks, 2, "bytes that are not UTF-8", "UTF-8 text")
    split = tmp_path / "split.json"
    split.write_bytes(b'{\n"train": ["scenario_\xff"],\n"val": [], "test": []}')
    rejected(lambda: read_split_file(split, ["scenario_000"]), split, 2, "bytes that are not UTF-8", "UTF-8 text")


# ---------------------------------------------------------------------------------- folder layout
def test_label2d_without_its_label3d(tmp_path: Path) -> None:
    folder = _scenario(tmp_path)
    (folder / "label3d_0002.txt").unlink()
    rejected(lambda: load_scenes(tmp_path), folder / "label2d_0002.json", None,
             "a label2d file without label3d_0002.txt", "a label3d file for every frame")


def test_odom_without_its_label3d(tmp_path: Path) -> None:
    folder = _scenario(tmp_path)
    (folder / "label3d_0004.txt").unlink()
    (folder / "label2d_0004.json").unlink()
    rejected(lambda: load_scenes(tmp_path), folder / "odom_0004.txt", None,
             "a odom file without label3d_0004.txt", "a label3d file for every frame")


# ----------------------------------------------------------------------------------- split files
SCENARIOS = ["scenario_000", "scenario_001", "scenario_002"]


@pytest.mark.parametrize(("text", "line", "found", "expected"), [
    ('{"train": ["scenario_000"],\n "val": [}', 2, "invalid JSON", 'JSON {"train": [...], "val": [...], "test": [...]}'),
    ('{"train": [], "validation": [], "test": []}', 1, "keys ['test', 'train', 'validation']",
     "an object with lists under exactly ('train', 'val', 'test')"),
    ('{"train": [], "val": "scenario_001", "test": []}', 1, "val = 'scenario_001' (not a list)",
     "an object with lists under exactly"),
    ('["scenario_000"]', 1, "a JSON list", "an object with lists under exactly"),
    ('{\n "train": ["scenario_000", "scenario_001"],\n "val": ["scenario_001"],\n "test": []\n}', 3,
     "scenario 'scenario_001' in train and val", "disjoint splits, each scenario once"),
    ('{\n "train": ["scenario_000"],\n "val": [],\n "test": ["scenario_009"]\n}', 4,
     "scenario 'scenario_009' in test", "scenarios of the data root"),
])
def test_split_file_rejections(tmp_path: Path, text: str, line: int, found: str, expected: str) -> None:
    path = tmp_path / "split.json"
    path.write_text(text)
    rejected(lambda: read_split_file(path, SCENARIOS), path, line, found, expected)


# ---------------------------------------------------------------------------------------- ETH/UCY
def test_negative_ethucy_frame_id(tmp_path: Path) -> None:
    path = tmp_path / "tracks.txt"
    path.write_text("0.0\t1.0\t1.0\t2.0\n-10.0\t1.0\t1.5\t2.0\n")
    rejected(lambda: read_trajectory_file(path), path, 2, "frame = '-10.0', ped = '1.0'",
             "non-negative integer frame and ped ids")


@pytest.mark.parametrize(("x", "y", "column", "value"), [("1e308", "2.0", "x", "1e+308"), ("1.0", "-12000", "y", "-12000.0")])
def test_ethucy_coordinate_beyond_the_physical_range_caches_nothing(tmp_path: Path, x: str, y: str, column: str,
                                                                     value: str) -> None:
    folder = tmp_path / "root" / "zara1" / "train"
    folder.mkdir(parents=True)
    path = folder / "crowds.txt"
    path.write_text(f"0.0\t1.0\t1.0\t2.0\n10.0\t1.0\t{x}\t{y}\n")
    cache = tmp_path / "cache"
    rejected(lambda: EthUcySource(tmp_path / "root", "zara1", cache_dir=cache).load("train"), path, 2,
             f"{column} = {value} outside the physical range", f"|{column}| <= 10000 m")
    assert not list(cache.glob("*.pkl"))


# ----------------------------------------------------------------------------------- SUMO network
def test_unreadable_sumo_network_names_the_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "net.net.xml"
    path.write_text('<net>\n  <edge id="e1">\n  </lane>\n</net>\n')
    rejected(lambda: read_roadnet(path), path, 3, "XML that does not parse (mismatched tag",
             "a SUMO network (.net.xml) written by netgenerate")


# --------------------------------------------------------------------------------------- configs
@pytest.mark.parametrize(("setting", "message"), [
    ({"obs_len": 0}, "data.windows.obs_len = 0; expected an integer >= 1"),
    ({"pred_len": -3}, "data.windows.pred_len = -3; expected an integer >= 1"),
    ({"stride": 0}, "data.windows.stride = 0; expected an integer >= 1"),
    ({"intent_horizon": -1}, "data.windows.intent_horizon = -1; expected an integer >= 0"),
    ({"val_fraction": 1.5}, "data.windows.val_fraction = 1.5; expected a fraction in [0, 1)"),
    ({"test_fraction": -0.1}, "data.windows.test_fraction = -0.1; expected a fraction in [0, 1)"),
    ({"val_fraction": 0.5, "test_fraction": 0.5}, "data.windows.val_fraction + test_fraction = 1.0; expected a sum below 1"),
    ({"rare_oversample": 0.5}, "data.windows.rare_oversample = 0.5; expected a weight >= 1"),
])
def test_out_of_range_window_settings_name_the_key_and_range(setting: dict, message: str) -> None:
    with pytest.raises(ValueError) as err:
        WindowConfig.from_mapping(setting)
    assert str(err.value).startswith(message)


def test_an_empty_data_split_names_the_split_and_what_to_change() -> None:
    datamodule = SceneDataModule(RandomScenes(num_train=4, num_val=0, num_test=2), batch_size=2)
    with pytest.raises(ValueError) as err:
        datamodule.setup("fit")
    assert str(err.value).startswith("data split 'val' of RandomScenes has no samples; expected at least one window:")
    assert "data.windows.val_fraction" in str(err.value)
