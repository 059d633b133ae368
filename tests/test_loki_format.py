"""LOKI per-frame files: writers are byte-exact to reference/loki_format.md, parsers are strict."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from loki_exp.data.errors import DataFormatError
from loki_exp.data.loki_format import (
    LABEL3D_HEADER,
    Box3D,
    Object2D,
    box_problem,
    frame_file_name,
    parse_frame_suffix,
    parse_label2d,
    parse_label3d,
    parse_odom,
    write_label2d,
    write_label3d,
    write_odom,
)

UUID = "9abd7efb-f4b6-4a67-b269-188213a22d79"
CAR = Box3D(
    label="Car", track_id=UUID, pos_x=62.77012050552055, pos_y=-3.25, pos_z=0.5, dim_x=1.8,
    dim_y=4.5, dim_z=1.5, yaw=-1.5707963267948966, vehicle_state="Other moving", lane_flags=(1, 0, 0, 0, 0, 0),
)
MARKER = Box3D(label="Road_Entrance_Exit", track_id="m-1", pos_x=10.0, pos_y=2.0, pos_z=0.0,
               dim_x=1.0, dim_y=1.0, dim_z=1.0, yaw=0.0)


def test_header_has_14_fields_and_the_release_separators() -> None:
    assert LABEL3D_HEADER.count(", ") == 12 and LABEL3D_HEADER.count(",") == 13
    assert LABEL3D_HEADER.endswith("potential_destination,right turn/left turn/go forward/u turn/"
                                   "lane change not possible/none of the above")


def test_label3d_bytes_match_the_spec(tmp_path: Path) -> None:
    path = tmp_path / "label3d_0000.txt"
    write_label3d(path, [CAR, MARKER])
    expected = (
        LABEL3D_HEADER + "\n"
        f"Car,{UUID},dynamic,62.77012050552055,-3.25,0.5,1.8,4.5,1.5,-1.5707963267948966,"
        "Other moving,None,None,1.0.0.0.0.0\n"
        "Road_Entrance_Exit,m-1,dynamic,10,2,0,1,1,1,0,None,None,None,-1.-1.-1.-1.-1.-1\n"
    )
    assert path.read_bytes() == expected.encode()
    assert [box for _, box in parse_label3d(path)] == [CAR, MARKER]
    assert [line for line, _ in parse_label3d(path)] == [2, 3]


def test_odom_bytes_and_scientific_notation(tmp_path: Path) -> None:
    path = tmp_path / "odom_0000.txt"
    write_odom(path, 24.32735824584961, 0.361362487077713, 0.189919576048851, 0.0050830722539106,
               -0.0350405159795611, -0.0059972746118805)
    assert path.read_bytes() == (b"24.32735824584961,0.361362487077713,0.189919576048851,"
                                 b"0.0050830722539106,-0.0350405159795611,-0.0059972746118805\n")
    path.write_text("1,2,3,5.90212473813e-05,0,-1e-3\n")
    assert parse_odom(path) == (1.0, 2.0, 3.0, 5.90212473813e-05, 0.0, -0.001)


def test_label2d_layout_and_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "label2d_0000.json"
    objects = [
        Object2D("Car", UUID, 10.5, 0, 40.0, 80.25, False,
                 {"lane_information": ["Right turn", "Go forward"], "relative_position": "r1"}),
        Object2D("Pedestrian", "p-1", 1.0, 2.0, 3.0, 4.0, True, {"age": "Adult", "gender": "Male"}),
        Object2D("Road_Entrance_Exit", "m-1", 5.0, 6.0, 7.0, 8.0, False, None),
    ]
    write_label2d(path, objects)
    text = path.read_text()
    assert not text.endswith("\n")
    assert text.startswith('{\n      "Car": {\n            "' + UUID + '": {\n                  "box": {\n'
                           '                        "top": 10.5,\n                        "left": 0,')
    assert list(json.loads(text)) == ["Car", "Bus", "Truck", "Van", "Motorcyclist", "Bicyclist", "Pedestrian",
                                      "Wheelchair", "Traffic_Sign", "Traffic_Light", "Potential_Destination",
                                      "Road_Entrance_Exit"]
    assert "attributes" not in json.loads(text)["Road_Entrance_Exit"]["m-1"]
    parsed = parse_label2d(path)
    assert [obj for _, obj in parsed] == objects
    assert parsed[0][0] == 3  # the line of the Car's track_id


def test_frame_names() -> None:
    assert frame_file_name("label3d", 4) == "label3d_0004.txt"
    assert parse_frame_suffix(Path("odom_0012.txt"), "odom") == 12
    with pytest.raises(DataFormatError, match="odd frame suffix 7"):
        parse_frame_suffix(Path("odom_0007.txt"), "odom")
    with pytest.raises(DataFormatError, match="4-digit suffix"):
        parse_frame_suffix(Path("odom_12.txt"), "odom")


def _label3d_with_row(tmp_path: Path, row: str) -> Path:
    path = tmp_path / "label3d_0000.txt"
    path.write_text(LABEL3D_HEADER + "\nCar,a,dynamic,1,2,0,1.8,4.5,1.5,0,Stopped,None,None,0.0.1.0.0.0\n" + row + "\n")
    return path


GOOD = "Car,b,dynamic,1,2,0,1.8,4.5,1.5,0,Stopped,None,None,0.0.1.0.0.0"


@pytest.mark.parametrize(
    ("row", "message"),
    [
        (GOOD + ",extra", "15 fields; expected 14 comma-separated fields"),
        (GOOD.replace(",1,2,", ",1,2x,"), "pos_y '2x' is not a number"),
        (GOOD.replace(",1,2,", ",1,nan,"), "pos_y 'nan' is not finite"),
        (GOOD.replace(",1,2,", ",1,inf,"), "pos_y 'inf' is not finite"),
        (GOOD.replace(",1,2,", ",1,1e999,"), "pos_y '1e999' is not finite"),
        (GOOD.replace("Car,", "Tram,"), "unknown class 'Tram'"),
        (GOOD.replace("Stopped", "Reversing"), "unknown vehicle_state 'Reversing'"),
        (GOOD.replace("Stopped,None", "None,Jogging"), "unknown intended_actions 'Jogging'"),
        (GOOD.replace("0.0.1.0.0.0", "0.0.1.0.0"), "lane column '0.0.1.0.0'"),
        (GOOD.replace("0.0.1.0.0.0", "0.0.1.0.0.2"), "lane column '0.0.1.0.0.2'"),
        (GOOD.replace(",b,", ",a,"), "track_id a again .first on line 2.; expected one row per .frame, track_id."),
        ("", "an empty line"),
    ],
)
def test_bad_label3d_rows_name_file_and_line(tmp_path: Path, row: str, message: str) -> None:
    path = _label3d_with_row(tmp_path, row)
    with pytest.raises(DataFormatError, match=message) as info:
        parse_label3d(path)
    assert info.value.path == path and info.value.line == 3
    assert str(info.value).startswith(f"{path}:3: ")


def test_bad_header_and_empty_label3d(tmp_path: Path) -> None:
    path = tmp_path / "label3d_0000.txt"
    path.write_text("labels,track_id\n")
    with pytest.raises(DataFormatError, match=":1: header") as info:
        parse_label3d(path)
    assert info.value.line == 1
    path.write_text("")
    with pytest.raises(DataFormatError, match="an empty file"):
        parse_label3d(path)
    path.write_text(LABEL3D_HEADER + "\n")  # header only: a frame with no boxes is valid
    assert parse_label3d(path) == []


@pytest.mark.parametrize(
    ("text", "message"),
    [("1,2,3,4,5\n", "5 values"), ("", "0 lines"), ("1,2,3,4,5,6\n1,2,3,4,5,6\n", "2 lines"),
     ("1,2,3,4,5,x\n", "yaw 'x' is not a number")],
)
def test_bad_odom(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "odom_0000.txt"
    path.write_text(text)
    with pytest.raises(DataFormatError, match=message):
        parse_odom(path)


def test_missing_odom(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="file is missing"):
        parse_odom(tmp_path / "odom_0000.txt")


def test_bad_label2d(tmp_path: Path) -> None:
    path = tmp_path / "label2d_0000.json"
    write_label2d(path, [Object2D("Car", "c", 1, 2, 3, 4, False, {"lane_information": ["Go forward"]})])
    tree = json.loads(path.read_text())
    tree["Car"]["c"]["attributes"]["lane_information"] = ["Fly"]
    path.write_text(json.dumps(tree, indent=6))
    with pytest.raises(DataFormatError, match="lane_information") as info:
        parse_label2d(path)
    assert info.value.line == 3
    del tree["Bus"]
    path.write_text(json.dumps(tree, indent=6))
    with pytest.raises(DataFormatError, match="missing \\['Bus'\\]"):
        parse_label2d(path)
    path.write_text('{\n  "Car": [\n')
    with pytest.raises(DataFormatError, match="invalid JSON"):
        parse_label2d(path)


def test_writers_refuse_what_parsers_reject(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown class"):
        write_label3d(tmp_path / "x.txt", [dataclasses.replace(CAR, label="Tram")])
    with pytest.raises(ValueError, match="non-finite"):
        write_odom(tmp_path / "o.txt", math.nan, 0, 0, 0, 0, 0)
    with pytest.raises(ValueError, match="appears twice"):
        write_label3d(tmp_path / "x.txt", [CAR, CAR])


@pytest.mark.parametrize("field,value,found", [
    ("pos_y", float("nan"), "pos_y = nan"),
    ("pos_z", float("inf"), "pos_z = inf"),
    ("dim_z", float("nan"), "dim_z = nan"),
    ("yaw", float("-inf"), "yaw = -inf"),
    ("pos_y", 2e6, "pos_y = 2000000.0 outside the physical range"),
    ("dim_y", 0.0, "dim_y = 0.0 (box size"),
])
def test_box_problem_names_the_first_bad_number_past_the_fast_check(field, value, found) -> None:
    """A single bad value among valid ones (not only in the first field checked) is found and named."""
    assert box_problem(CAR) is None
    box = dataclasses.replace(CAR, **{field: value})
    problem = box_problem(box)
    assert problem is not None and problem[0].startswith(found)

