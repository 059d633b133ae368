"""A run against the reference split by last observed action (loki_exp.results.by_action)."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import torch
import torch.nn.functional as F

from loki_exp.data import schema
from loki_exp.data.batch import Forecast, SceneBatch, collate_scenes
from loki_exp.models.base import ForecastModel
from loki_exp.evaluate import load_split
from loki_exp.models.cv import ConstantVelocity
from loki_exp.results.by_action import agent_rows, endpoint_error_parts, main, summarise
from predict_support import finish_tiny_run
from scenes import make_scene


class ShiftedTruthAlwaysMoving(ForecastModel):
    """The ground truth moved by (3, 4) m (an ADE of exactly 5 m); intention ``Moving`` everywhere."""

    def loss(self, batch: SceneBatch) -> dict[str, torch.Tensor]:
        return {"total": batch.obs_pos.new_zeros(())}

    def predict(self, batch: SceneBatch, num_samples: int) -> Forecast:
        traj = (batch.fut_pos + torch.tensor([3.0, 4.0]))[None].repeat(num_samples, 1, 1, 1)
        moving = lambda classes: F.one_hot(torch.zeros(batch.num_agents, batch.t_fut, dtype=torch.long), classes)
        return Forecast(traj=traj, vehicle_intent_logits=moving(schema.NUM_VEHICLE_INTENTS)[None].float(),
                        pedestrian_intent_logits=moving(schema.NUM_PEDESTRIAN_INTENTS)[None].float())


def test_groups_by_last_action_with_known_accuracies_and_errors():
    rng = np.random.default_rng(5)
    samples = [make_scene(rng, num_agents=9, scenario=f"s{i}") for i in range(4)]
    collate = lambda chunk: collate_scenes(chunk, agent_radius=20.0, road_radius=35.0)
    rows = agent_rows(ShiftedTruthAlwaysMoving(), ConstantVelocity(1, 5), samples, collate, batch_size=3)
    batch = collate(samples)
    assert len(rows) == batch.num_agents  # every agent of the hand-made scenes is a scored target
    assert np.allclose(rows["model_ade"], 5.0)
    assert not rows["truth_stays"].any() and not rows["reference_stays"].any()  # everyone walks or drives >= 4 m
    assert (rows["model_samples_stay"] == 0.0).all()  # every sample is the truth shifted by 5 m
    # the (3, 4) m shift, split along and across each agent's last step: 3-4-5 in some rotation
    assert np.allclose(rows["model_along_error"] ** 2 + rows["model_across_error"] ** 2, 25.0, rtol=1e-4)
    # the reference extrapolates a vehicle's last step (k = 1): its endpoint lies 25 steps of that
    # length ahead (rows come per batch and type, so compare the sorted values)
    batch = collate(samples)
    last_step = (batch.obs_pos[:, -1] - batch.obs_pos[:, -2]).norm(dim=-1)[batch.agent_type == schema.VEHICLE].numpy()
    reference_ahead = rows.loc[rows["type"] == "vehicle", "reference_ahead"]
    assert np.allclose(np.sort(reference_ahead), np.sort(batch.t_fut * last_step), rtol=1e-5)
    # the scenes' actions never change, so persistence is right on every frame; "Moving" is right
    # exactly on the agents whose action is Moving (the turning vehicles' Turn left / right are not)
    assert (rows["reference_correct"] == rows["frames"]).all()
    moving = rows["last_action"] == "Moving"
    assert (rows.loc[moving, "model_correct"] == rows.loc[moving, "frames"]).all()
    assert (rows.loc[~moving, "model_correct"] == 0).all() and (~moving).any()
    # "Moving" departs from persistence on every frame of the others, and is wrong on each of them
    assert (rows.loc[moving, "model_departs"] == 0).all()
    assert (rows.loc[~moving, "model_departs"] == rows.loc[~moving, "frames"]).all()
    assert (rows["model_departs_right"] == 0).all()
    table = summarise(rows).set_index(["type", "last observed action"])
    assert table.loc[("vehicle", "Moving"), "intent acc model"] == 1.0
    assert table.loc[("vehicle", "all"), "intent acc reference"] == 1.0
    assert table.loc[("vehicle", "Moving"), "departs from reference"] == 0.0
    assert np.isnan(table.loc[("vehicle", "Moving"), "right when departing"])  # no departure to score
    assert table.loc[("vehicle", "Turn left"), ["departs from reference", "right when departing"]].tolist() == [1.0, 0.0]
    vehicles = rows[rows["type"] == "vehicle"]
    assert table.loc[("vehicle", "all"), "intent acc model"] == pytest.approx(
        vehicles["model_correct"].sum() / vehicles["frames"].sum())
    # the turning vehicles hold the whole frame gap
    turning = [a for a in table.loc["vehicle"].index if a.startswith("Turn")]
    assert table.loc[[("vehicle", a) for a in turning], "share of frame gap"].sum() == pytest.approx(1.0)


def test_endpoint_error_splits_along_and_across_the_last_step():
    # agent 0 last stepped along +x, agent 1 along +y, agent 2's last frame is not annotated
    batch = SimpleNamespace(obs_vel=torch.tensor([[[0.0, 0.0], [2.0, 0.0]], [[0.0, 0.0], [0.0, 5.0]],
                                                  [[0.0, 0.0], [1.0, 1.0]]]),
                            fut_pos=torch.tensor([[[0.0, 0.0], [10.0, 0.0]], [[0.0, 0.0], [0.0, 10.0]],
                                                  [[0.0, 0.0], [0.0, 0.0]]]),
                            fut_valid=torch.tensor([[True, True], [True, True], [True, False]]))
    end = torch.tensor([[7.0, 4.0], [3.0, 14.0], [5.0, 5.0]])  # errors (-3, 4), (3, 4), unknown
    along, across = endpoint_error_parts(end, batch)
    assert torch.allclose(along[:2], torch.tensor([3.0, 4.0])) and torch.allclose(across[:2], torch.tensor([4.0, 3.0]))
    assert along[2].isnan() and across[2].isnan()


def test_summary_of_hand_made_rows():
    rows = pd.DataFrame({
        "type": ["vehicle"] * 3, "last_action": ["Stopped", "Stopped", "Moving"],
        "ade_scored": [True, False, True],
        "model_ade": [1.0, 9.0, 2.0], "reference_ade": [2.0, 9.0, 6.0],
        "model_correct": [5, 0, 10], "reference_correct": [10, 10, 10], "frames": [10, 10, 10],
        "model_departs": [6, 10, 0], "model_departs_right": [1, 0, 0],
        "truth_stays": [True, True, False], "model_stays": [False, True, False], "reference_stays": [True, True, True],
        "model_samples_stay": [0.5, 0.1, 0.0],
        "truth_ahead": [0.0, 7.0, 30.0], "model_ahead": [2.0, 7.0, 40.0], "reference_ahead": [1.0, 7.0, 36.0],
        "model_along_error": [2.0, 0.0, 10.0], "model_across_error": [0.5, 0.0, np.nan],
        "reference_along_error": [1.0, 0.0, 6.0], "reference_across_error": [0.0, 0.0, 1.0],
    })
    table = summarise(rows).set_index("last observed action")
    assert table.loc["Stopped", "intent acc model"] == 0.25 and table.loc["Stopped", "intent acc reference"] == 1.0
    assert table.loc["Stopped", "share of frame gap"] == 1.0 and table.loc["Moving", "share of frame gap"] == 0.0
    assert table.loc["Stopped", "departs from reference"] == pytest.approx(16 / 20)
    assert table.loc["Stopped", "right when departing"] == pytest.approx(1 / 16)
    assert table.loc["all", "departs from reference"] == pytest.approx(16 / 30)
    assert table.loc["Stopped", "ADE agents"] == 1 and table.loc["Stopped", "ADE ratio"] == 0.5  # the unscored one left out
    assert table.loc["all", "ADE ratio"] == pytest.approx(3.0 / 8.0)
    assert table.loc["Moving", "share of ADE gap"] == pytest.approx(4.0 / 5.0)
    assert table.loc["Stopped", ["stays truth", "stays model", "stays reference"]].tolist() == [1.0, 0.5, 1.0]
    assert table.loc["Stopped", "stays model samples"] == pytest.approx(0.3)
    assert table.loc["all", "stays model samples"] == pytest.approx(0.2)
    assert table.loc["Stopped", ["ahead truth", "ahead model", "ahead reference"]].tolist() == [0.0, 2.0, 1.0]
    assert table.loc["all", "ahead model"] == pytest.approx(21.0)  # the scored agents only: (2 + 40) / 2
    assert table.loc["all", ["end error along model", "end error along reference"]].tolist() == [6.0, 3.5]
    assert table.loc["all", "end error across model"] == 0.5  # the unannotated endpoint left out
    assert table.loc["Moving", "end error across reference"] == 1.0


def test_the_cli_reproduces_the_runs_own_test_figures(tmp_path: Path):
    run_dir = finish_tiny_run(tmp_path / "tiny")
    assert main([str(run_dir), "--out", str(tmp_path / "by_action.csv")]) == 0
    table = pd.read_csv(tmp_path / "by_action.csv").set_index(["type", "last observed action"])
    metrics = json.loads((run_dir / "metrics.json").read_text())
    for kind in ("vehicle", "pedestrian"):
        assert table.loc[(kind, "all"), "intent acc model"] == pytest.approx(metrics[f"test/N1/intent_acc/{kind}"])
    assert table.loc[("pedestrian", "all"), "ADE model"] == pytest.approx(metrics["test/N1/ADE/pedestrian"], rel=1e-5)


def test_set_changes_the_rebuilt_run_before_it_is_scored(tmp_path: Path):
    run_dir = finish_tiny_run(tmp_path / "tiny")
    run, _ = load_split(run_dir, "best", "test", overrides=["model.noise=0.125"])
    assert run.system.model.noise == 0.125  # the run's own value is 0.25 (tests/conf/experiment/tiny_a.yaml)
    assert load_split(run_dir, "best", "test")[0].system.model.noise == 0.25
    assert main([str(run_dir), "--set", "model.noise=0", "--out", str(tmp_path / "no_noise.csv")]) == 0
    assert main([str(run_dir), "--set", "model.no_such_setting=1"]) == 2  # a typo is refused, not ignored
