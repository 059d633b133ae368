"""ETH/UCY reader and windowing: strict errors, the S-GAN/STGCNN window rules on hand-made files,
and the published test-set sizes on the real data (skipped when it is absent)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from loki_exp.data import schema
from loki_exp.data.batch import collate_scenes
from loki_exp.data.errors import DataFormatError
from loki_exp.data.ethucy import EthUcySource, EthUcyWindows, WindowStats, read_trajectory_file, scene_windows

ROOT = Path(os.environ.get("LOKI_EXP_ETHUCY", Path(__file__).resolve().parents[2] / "shared" / "data" / "ethucy"))
needs_data = pytest.mark.skipif(not (ROOT / "eth" / "test").is_dir(), reason=f"ETH/UCY data not found at {ROOT}")


def write_tracks(path: Path, rows: list[tuple[int, int, float, float]]) -> Path:
    path.write_text("".join(f"{f:.1f}\t{p:.1f}\t{x:.2f}\t{y:.2f}\n" for f, p, x, y in rows))
    return path


@pytest.mark.parametrize(
    ("line", "why"),
    [
        ("10.0\t1.0\t2.0\n", "3 tab-separated fields"),
        ("10.0\t1.0\tabc\t2.0\n", "x = 'abc'"),
        ("10.5\t1.0\t1.0\t2.0\n", "non-negative integer"),
        ("10.0\t1.0\tnan\t2.0\n", "finite"),
        ("0.0\t1.0\t1.0\t2.0\n", "pedestrian 1 again in frame 0 (first on line 1)"),
    ],
)
def test_malformed_line_names_file_and_line(tmp_path: Path, line: str, why: str) -> None:
    path = tmp_path / "bad.txt"
    path.write_text("0.0\t1.0\t1.0\t2.0\n" + line)
    with pytest.raises(DataFormatError) as err:
        read_trajectory_file(path)
    assert err.value.line == 2 and err.value.path == path
    assert f"{path}:2:" in str(err.value) and why in str(err.value)


def test_empty_file_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "empty.txt"
    path.write_text("")
    with pytest.raises(DataFormatError, match="empty file"):
        read_trajectory_file(path)


def test_tracks_table_has_canonical_columns_and_unique_frame_time(tmp_path: Path) -> None:
    path = write_tracks(tmp_path / "s.txt", [(0, 3, 1.0, 2.0), (10, 3, 1.5, 2.0), (70, 3, 2.0, 2.0)])
    table = read_trajectory_file(path)
    assert tuple(table.columns) == schema.TRACK_COLUMNS
    assert table["t"].tolist() == pytest.approx([0.0, 0.4, 0.8])  # unique-frame ordinal x 0.4 s, gap ignored
    assert set(table["agent_class"]) == {"Pedestrian"} and set(table["track_id"]) == {"3"}


def three_pedestrians(tmp_path: Path) -> Path:
    """21 frames (ids 0, 10, ..., 200). Ped 1: all frames; ped 2: frames 0..19; ped 3: frames 1..20
    without frame 5; ped 4: frames 6..20 only. Positions x = ped + 0.1 * frame ordinal."""
    rows = []
    for k in range(21):
        for ped, present in ((1, True), (2, k <= 19), (3, k >= 1 and k != 5), (4, k >= 6)):
            if present:
                rows.append((10 * k, ped, ped + 0.1 * k, -float(ped)))
    rows.sort(key=lambda r: (r[1], r[0]))  # files may be ordered by pedestrian (biwi_eth is)
    return write_tracks(tmp_path / "toy.txt", rows)


def test_windows_keep_full_pedestrians_and_drop_lone_walkers(tmp_path: Path) -> None:
    stats = WindowStats()
    samples = scene_windows(read_trajectory_file(three_pedestrians(tmp_path)), stats=stats)
    # start 0: peds 1 and 2 are full (ped 3 misses frame 0, ped 4 starts at 6) -> kept;
    # start 1: only ped 1 is full (2 ends at 19, 3 misses frame 5) -> dropped by min_ped = 1.
    assert len(samples) == 1 and stats.windows == 1 and stats.dropped_windows_few_peds == 1
    assert stats.targets == 2 and stats.dropped_partial_peds == 2 + 3  # (3, 4) then (2, 3, 4)
    s = samples[0]
    assert s.track_ids == ("1", "2") and s.anchor_frame == 70 and s.dt == pytest.approx(0.4)
    assert s.obs_pos.shape == (2, 8, 2) and s.fut_pos.shape == (2, 12, 2)
    np.testing.assert_allclose(s.obs_pos[1, :, 0], 2 + 0.1 * np.arange(8), atol=1e-6)
    np.testing.assert_allclose(s.fut_pos[0, :, 0], 1 + 0.1 * np.arange(8, 20), atol=1e-6)
    np.testing.assert_allclose(s.fut_pos[:, :, 1], [[-1.0] * 12, [-2.0] * 12])
    assert s.is_target.all() and s.has_loss.all() and s.obs_valid.all() and s.fut_valid.all()
    assert (s.agent_type == schema.PEDESTRIAN).all() and (s.fut_intent == schema.IGNORE_INTENT).all()
    assert (s.obs_lane == -1).all() and s.road_pos.shape == (0, 2)
    assert (s.obs_vehicle_action == schema.VEHICLE_NONE).all()
    assert s.category[:, schema.CATEGORIES.index("pedestrian")].all() and s.category.sum() == 2


def test_window_filters_are_options(tmp_path: Path) -> None:
    table = read_trajectory_file(three_pedestrians(tmp_path))
    assert len(scene_windows(table, EthUcyWindows(min_ped=0))) == 2  # the lone-walker window comes back
    assert len(scene_windows(table, EthUcyWindows(min_ped=2))) == 0
    short = scene_windows(table, EthUcyWindows(obs_len=3, pred_len=2, min_ped=1, skip=4))  # starts 0, 4, 8, 12, 16
    assert [s.anchor_frame for s in short] == [20, 60, 100, 140, 180]
    stats = WindowStats()
    with_context = scene_windows(table, EthUcyWindows(context_agents=True), stats)
    assert stats.dropped_partial_peds == 3  # window 0 keeps peds 3 and 4 as context; window 1 drops 2, 3, 4
    s = with_context[0]  # ped 3 is present at the last observed frame (ordinal 7), ped 4 is too
    assert s.track_ids == ("1", "2", "3", "4") and s.is_target.tolist() == [True, True, False, False]
    assert s.obs_valid[2].tolist() == [False] + [True] * 4 + [False] + [True] * 2
    assert s.obs_valid[3].tolist() == [False] * 6 + [True] * 2
    assert (s.obs_pos[3, :6] == 0).all() and not s.has_loss[2:].any()


@needs_data
@pytest.mark.parametrize(
    ("split", "windows", "pedestrians"),
    [("eth", 70, 181), ("hotel", 301, 1053), ("univ", 947, 24334), ("zara1", 602, 2253), ("zara2", 921, 5833)],
)
def test_published_test_set_sizes(split: str, windows: int, pedestrians: int) -> None:
    samples = EthUcySource(ROOT, split).load("test")
    assert len(samples) == windows
    assert sum(int(s.is_target.sum()) for s in samples) == pedestrians
    batch = collate_scenes(samples[:5], agent_radius=20.0, road_radius=35.0)
    assert batch.t_obs == 8 and batch.t_fut == 12 and batch.road_pos.shape == (0, 2)
    assert (batch.agent_type == schema.PEDESTRIAN).all() and batch.is_target.all()


def test_unknown_split_and_missing_folder_are_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown ETH/UCY split"):
        EthUcySource(ROOT, "zara3")
    with pytest.raises(FileNotFoundError, match="no ETH/UCY files"):
        EthUcySource(tmp_path, "eth").load("test")
