"""Dataset statistics (paper Table 1 row and label counts) on the standard fixture, by hand count."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from loki_exp.data.__main__ import main
from loki_exp.data.loki import LokiTables
from loki_exp.data.stats import dataset_stats, label_staleness

from loki_fixtures import standard_root


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return standard_root(tmp_path_factory.mktemp("loki"))


def test_table1_row_matches_the_hand_count(root: Path) -> None:
    row = dataset_stats(root).table1.iloc[0].to_dict()
    assert row == {
        "# scenarios": 3,
        "# agents": 8,  # car-a, ped-b, car-c, truck-d, car-e; bike-f, ped-g; bus-h
        "# classes": 5,  # Car, Pedestrian, Truck, Bicyclist, Bus
        "# boxes (3D)": 280,  # 45 + 42 + 40 + 17 + 45, 30 + 20, 41
        "# boxes (2D)": 20,  # car-a 10, car-e 1, ped-2d-only 1, ped-b 5, ped-g 3
        "avg agents per frame": pytest.approx(280 / 116),
        "annotation freq (Hz)": 5.0,
    }


def test_label_counts_match_the_hand_count(root: Path) -> None:
    labels = dataset_stats(root).labels
    count = {(c, l): n for c, l, n in labels.itertuples(index=False)}
    expected = {
        ("vehicle state", "Other moving"): 40 + 41 + 41,  # car-a 0..39, car-e (45 - 3 - 1), bus-h
        ("vehicle state", "Turn left"): 5,
        ("vehicle state", "Parked"): 40,
        ("vehicle state", "Stopped"): 17 + 30,  # truck-d, bike-f
        ("vehicle state", "Lane change to the right"): 3,
        ("vehicle state", "Cut in to the left"): 1,
        ("vehicle state", "Turn right"): 0,
        ("pedestrian action", "Waiting to cross"): 10,
        ("pedestrian action", "Crossing the road"): 32,
        ("pedestrian action", "Moving"): 20,
        ("pedestrian action", "Stopped"): 0,
        ("lane information", "Go forward"): 11,
        ("lane information", "Right turn"): 1,
        ("lane information", "records with lane information"): 11,
        ("traffic light", "Red round"): 5,
        ("traffic light", "Green straight"): 2,
        ("traffic light", "Green left"): 2,
        ("traffic sign", "Other"): 1,
        ("road entrance/exit", "boxes"): 45 + 27,
        ("road entrance/exit", "distinct markers"): 2,
        ("potential destination", "boxes"): 10,
        ("age", "Adult"): 6,
        ("age", "Child"): 3,
        ("gender", "Female"): 5,
        ("gender", "Male"): 4,
    }
    assert {k: count.get(k) for k in expected} == expected


def test_cli_prints_both_tables(root: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["stats", "--root", str(root)]) == 0
    out = capsys.readouterr().out
    assert "Table 1 row" in out and "Label counts" in out and "Crossing the road" in out and " 280 " in out


@pytest.fixture(scope="module")
def bad_root(root: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A copy of scenario_001 with an unknown vehicle state on line 2 of frame 0004."""
    bad = tmp_path_factory.mktemp("bad")
    shutil.copytree(root / "scenario_001", bad / "scenario_001")
    path = bad / "scenario_001" / "label3d_0004.txt"
    path.write_text(path.read_text().replace("Stopped", "Sleeping", 1))
    return bad, path


def test_cli_fails_with_the_error_on_a_malformed_file(bad_root, capsys: pytest.CaptureFixture) -> None:
    bad, path = bad_root
    assert main(["stats", "--root", str(bad)]) == 2
    assert capsys.readouterr().err == f"error: {path}:2: unknown vehicle_state 'Sleeping'; expected one of " \
        "('Stopped', 'Parked', 'Other moving', 'Lane change to the left', 'Lane change to the right', " \
        "'Cut in to the left', 'Cut in to the right', 'Turn left', 'Turn right', 'None')\n"


@pytest.mark.slow
def test_python_m_exits_non_zero_on_a_malformed_file(bad_root) -> None:
    bad, path = bad_root
    result = subprocess.run([sys.executable, "-m", "loki_exp.data", "stats", "--root", str(bad)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    assert f"error: {path}:2: unknown vehicle_state 'Sleeping'" in result.stderr


def test_label_staleness_by_hand() -> None:
    """Vehicle 1: A A B B B B on consecutive annotated frames; vehicle 2: A B C with a gap before C
    (that pair is not compared); a pedestrian that never changes, and one unlabelled row (dropped)."""
    rows = [("s", 2 * i, 0.2 * i, "v1", "vehicle", label) for i, label in enumerate("AABBBB")]
    rows += [("s", 0, 0.0, "v2", "vehicle", "A"), ("s", 2, 0.2, "v2", "vehicle", "B"), ("s", 6, 0.6, "v2", "vehicle", "C")]
    rows += [("s", 2 * i, 0.2 * i, "p1", "pedestrian", "X") for i in range(3)] + [("s", 6, 0.6, "p1", "pedestrian", None)]
    tracks = pd.DataFrame(rows, columns=["scenario", "frame", "t", "track_id", "agent_type", "action"])
    frames = pd.DataFrame({"scenario": "s", "frame": [2 * i for i in range(6)], "t": [0.2 * i for i in range(6)]})
    empty = pd.DataFrame()
    tables = LokiTables(tracks, frames, empty, empty, empty, empty, empty, empty)  # 5 Hz, frame numbers step 2
    table = label_staleness(tables, rates_hz=(5.0, 2.5, 1.67))
    stale = {(a, r): s for a, r, s in table[["agent type", "rate (Hz)", "stale (%)"]].itertuples(index=False)}
    assert stale[("vehicle", 5.0)] == 0.0
    assert stale[("vehicle", 2.5)] == pytest.approx(100 * (2 / 6) / 2, abs=1e-3)  # lag 1: 1 of 5 + 1 of 1 differ
    # lag 1: 2 of 6; lag 2: v1 (B vs A) twice of 4, v2 none comparable (frame 6 - 4 has no row)
    assert stale[("vehicle", 1.67)] == pytest.approx(100 * (2 / 6 + 2 / 4) / 3, abs=1e-3)
    assert all(stale[("pedestrian", r)] == 0.0 for r in (5.0, 2.5, 1.67))
    assert table.set_index("agent type").loc["pedestrian", "labelled frames"].tolist() == [3, 3, 3]
    assert table["stride"].tolist() == [1, 2, 3, 1, 2, 3]


def test_label_staleness_without_comparable_frames_is_nan_not_zero() -> None:
    """Two one-frame tracks: at 2.5 Hz no frame has a labelled frame one step before it."""
    tracks = pd.DataFrame([("s", 0, 0.0, "v1", "vehicle", "A"), ("s", 2, 0.2, "v2", "vehicle", "B")],
                          columns=["scenario", "frame", "t", "track_id", "agent_type", "action"])
    frames = pd.DataFrame({"scenario": "s", "frame": [0, 2], "t": [0.0, 0.2]})
    empty = pd.DataFrame()
    table = label_staleness(LokiTables(tracks, frames, empty, empty, empty, empty, empty, empty), rates_hz=(5.0, 2.5))
    assert table["stale (%)"].iloc[0] == 0.0 and math.isnan(table["stale (%)"].iloc[1])
