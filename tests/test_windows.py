"""Windows, targets, intentions and categories on the standard fixture, against hand counts."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from loki_exp.data import schema
from loki_exp.data.errors import DataFormatError
from loki_exp.data.loki import load_scenes
from loki_exp.data.windows import WindowConfig, build_samples, split_scenarios

from loki_fixtures import standard_root

CONFIG = WindowConfig()
IGN = schema.IGNORE_INTENT


@pytest.fixture(scope="module")
def tables(tmp_path_factory: pytest.TempPathFactory):
    return load_scenes(standard_root(tmp_path_factory.mktemp("loki")))


@pytest.fixture(scope="module")
def samples(tables):
    return build_samples(tables.tracks, tables.road_points, CONFIG)


def _by_anchor(samples, scenario="scenario_000"):
    return {s.anchor_frame: s for s in samples if s.scenario == scenario}


def _agent(sample, track_id: str) -> int:
    return sample.track_ids.index(track_id)


def test_window_and_target_counts_match_the_hand_count(samples) -> None:
    s0 = _by_anchor(samples)
    assert sorted(s0) == [14, 15, 16, 17, 18, 19]
    targets = {a: sorted(np.array(s.track_ids)[s.is_target].tolist()) for a, s in s0.items()}
    assert targets == {
        14: ["car-a", "car-e", "ped-b"], 15: ["car-a", "car-e", "ped-b"], 16: ["car-a", "car-e", "ped-b"],
        17: ["car-a", "car-e"], 18: ["car-a", "car-e"], 19: ["car-a", "car-c", "car-e"],
    }
    context = {a: sorted(np.array(s.track_ids)[~s.is_target].tolist()) for a, s in s0.items()}
    assert context == {14: ["car-c", "truck-d"], 15: ["car-c", "truck-d"], 16: ["car-c", "truck-d"],
                       17: ["car-c", "ped-b"], 18: ["car-c", "ped-b"], 19: ["ped-b"]}
    assert sorted(_by_anchor(samples, "scenario_002")) == [14, 15]
    assert len(samples) == 8 and sum(int(s.is_target.sum()) for s in samples) == 18


def test_every_filter_is_counted_in_the_log(tables, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO, logger="loki_exp.data.windows"):
        build_samples(tables.tracks, tables.road_points, CONFIG, label="all")
    text = caplog.text
    for line in (
        "[all] 3 scenarios -> 8 candidate windows -> 8 windows, 18 targets",
        "[all] scenarios shorter than 40 frames (no window): 1",
        "[all] windows dropped, no agent present in all 40 frames: 0",
        "[all] agent-windows left out, in the window but absent at the last observed frame: 3",
        "[all] agent-windows kept as context only (not in all 40 frames, not scored): 11",
        "[all] targets with no loss (cut-in within their window): 5",
    ):
        assert line in text


def test_intentions_are_the_actions_four_frames_later(samples) -> None:
    s = _by_anchor(samples)[14]
    # car-a: future frames m = 15..39; action at m + 4 is Other moving up to 39, Turn left from 40.
    expected_car = [0 if m + 4 < 40 else 4 for m in range(15, 40)]
    assert s.fut_intent[_agent(s, "car-a")].tolist() == expected_car
    # ped-b: Crossing the road (2) until its last frame 41; frames 42, 43 are beyond the track.
    expected_ped = [2 if m + 4 <= 41 else IGN for m in range(15, 40)]
    assert s.fut_intent[_agent(s, "ped-b")].tolist() == expected_ped
    # inputs carry the *current* actions: Waiting to cross (1) at 0..9, Crossing the road (2) at 10..14
    ped = _agent(s, "ped-b")
    assert s.obs_pedestrian_action[ped].tolist() == [1] * 10 + [2] * 5
    assert (s.obs_vehicle_action[ped] == schema.VEHICLE_NONE).all()
    car = _agent(s, "car-a")
    assert (s.obs_vehicle_action[car] == 0).all() and (s.obs_pedestrian_action[car] == schema.PEDESTRIAN_NONE).all()


def test_future_actions_do_not_leak_into_inputs(tables) -> None:
    tracks = tables.tracks.copy()
    future = (tracks["scenario"] == "scenario_000") & (tracks["frame"] > 14) & (tracks["agent_type"] == "vehicle")
    tracks.loc[future, "action"] = "Stopped"
    before = _by_anchor(build_samples(tables.tracks, tables.road_points, CONFIG))[14]
    after = _by_anchor(build_samples(tracks, tables.road_points, CONFIG))[14]
    for name in ("obs_pos", "obs_valid", "obs_vehicle_action", "obs_pedestrian_action", "obs_lane", "obs_signal"):
        np.testing.assert_array_equal(getattr(before, name), getattr(after, name))
    assert not np.array_equal(before.fut_intent, after.fut_intent)


def test_positions_lanes_and_validity(samples) -> None:
    s = _by_anchor(samples)[14]
    car = _agent(s, "car-a")  # world (0 + 1.6 f, 3.5)
    np.testing.assert_allclose(s.obs_pos[car], np.stack([1.6 * np.arange(15), np.full(15, 3.5)], 1), atol=1e-5)
    np.testing.assert_allclose(s.fut_pos[car, -1], [1.6 * 39, 3.5], atol=1e-5)
    np.testing.assert_array_equal(s.obs_lane[car, :10], np.tile([0, 0, 1, 0, 0, 0], (10, 1)))
    assert (s.obs_lane[car, 10:] == -1).all()
    # the red light of frames 0..4, the arrows of 5..6, then none; car-a on the ego's lane in 2D until 9
    red, arrow, road = (schema.SIGNAL_COLUMNS.index(c) for c in ("light_red", "light_green_arrow", "on_ego_road"))
    assert s.obs_signal[car, :, red].tolist() == [1] * 5 + [0] * 10
    assert s.obs_signal[car, :, arrow].tolist() == [0] * 5 + [1] * 2 + [0] * 8
    assert s.obs_signal[car, :, road].tolist() == [1] * 10 + [-1] * 5
    truck = _agent(s, "truck-d")  # frames 0..16: valid in every observed frame, future frames 15, 16 only
    assert s.obs_valid[truck].all() and s.fut_valid[truck].tolist() == [True, True] + [False] * 23
    assert s.dt == pytest.approx(0.2)


def test_cut_in_targets_get_no_loss(samples) -> None:
    s0 = _by_anchor(samples)
    loss = {a: bool(s.has_loss[_agent(s, "car-e")]) for a, s in s0.items()}
    assert loss == {14: True, 15: False, 16: False, 17: False, 18: False, 19: False}
    assert all(s.has_loss[_agent(s, "car-a")] for s in s0.values())
    assert all(not (s.has_loss & ~s.is_target).any() for s in samples)


def test_categories_and_oversampling(samples) -> None:
    s0 = _by_anchor(samples)
    col = {name: i for i, name in enumerate(schema.CATEGORIES)}
    turn = {a: bool(s.category[_agent(s, "car-a"), col["turn"]]) for a, s in s0.items()}
    assert turn == {14: False, 15: True, 16: True, 17: True, 18: True, 19: True}
    lane = {a: bool(s.category[_agent(s, "car-e"), col["lane_change"]]) for a, s in s0.items()}
    assert lane == {14: True, 15: True, 16: True, 17: True, 18: True, 19: False}
    s19 = s0[19]
    assert not s19.category[_agent(s19, "car-c")].any()  # parked: a static vehicle target
    assert s19.category[_agent(s19, "car-a"), col["vehicle"]]
    s14 = s0[14]
    assert s14.category[_agent(s14, "ped-b")].tolist() == [True, False, False, False]
    assert not s14.category[~s14.is_target].any()
    assert [s.oversample_weight for s in samples] == [3.0] * 6 + [1.0] * 2


def test_road_nodes_seen_up_to_the_anchor(samples) -> None:
    s0 = _by_anchor(samples)
    assert [len(s0[a].road_pos) for a in range(14, 20)] == [1, 1, 1, 1, 2, 2]
    np.testing.assert_allclose(s0[14].road_pos, [[30.0, 10.0]], atol=1e-5)
    np.testing.assert_allclose(s0[18].road_pos, [[30.0, 10.0], [60.0, -5.0]], atol=1e-5)


def test_stride_and_other_lengths(tables) -> None:
    config = WindowConfig(obs_len=8, pred_len=12, stride=5)
    s0 = [s for s in build_samples(tables.tracks, tables.road_points, config) if s.scenario == "scenario_000"]
    assert [s.anchor_frame for s in s0] == [7, 12, 17, 22, 27, 32]  # last anchor <= 44 - 12
    assert s0[0].obs_pos.shape[1:] == (8, 2) and s0[0].fut_pos.shape[1:] == (12, 2)


def test_unknown_action_in_a_tracks_table(tables) -> None:
    tracks = tables.tracks.copy()
    tracks.loc[tracks.index[0], "action"] = "Hovering"
    with pytest.raises(DataFormatError, match="unknown vehicle action 'Hovering'"):
        build_samples(tracks, tables.road_points, CONFIG)


def test_unknown_class_in_a_tracks_table(tables) -> None:
    tracks = tables.tracks.copy()
    tracks.loc[tracks.index[0], "agent_class"] = "Tram"
    with pytest.raises(DataFormatError, match="unknown agent class 'Tram'"):
        build_samples(tracks, tables.road_points, CONFIG)


def test_seeded_scenario_split() -> None:
    names = [f"scenario_{i:03d}" for i in range(10)]
    split = split_scenarios(names, WindowConfig(val_fraction=0.1, test_fraction=0.2, split_seed=3))
    assert [len(split[k]) for k in ("train", "val", "test")] == [7, 1, 2]
    assert sorted(sum(split.values(), [])) == names
    assert split == split_scenarios(list(reversed(names)), WindowConfig(split_seed=3))
    assert split != split_scenarios(names, WindowConfig(split_seed=4))
    assert [len(v) for v in split_scenarios(names[:3], WindowConfig()).values()] == [1, 1, 1]
    with pytest.raises(ValueError, match="cannot fill train"):
        split_scenarios(names[:2], WindowConfig())


def test_window_config_from_hydra_block() -> None:
    assert WindowConfig.from_mapping({"obs_len": 8, "pred_len": 12}) == WindowConfig(obs_len=8, pred_len=12)
    with pytest.raises(ValueError, match="unknown window settings \\['obs_length'\\]"):
        WindowConfig.from_mapping({"obs_length": 8})
