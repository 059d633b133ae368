"""The paired ratio to constant velocity and its bootstrap interval over scenarios (loki_exp.results.paired)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from loki_exp.data import schema
from loki_exp.data.batch import Forecast, SceneBatch, collate_scenes
from loki_exp.evaluate import load_trained
from loki_exp.metrics import sample_errors, scored_agents
from loki_exp.models.base import ForecastModel
from loki_exp.models.cv import ConstantVelocity
from loki_exp.results.paired import bootstrap_ratios, check_same_windows, main, scenario_sums
from predict_support import finish_tiny_run
from scenes import make_scene


class GroundTruth(ForecastModel):
    """Its first sample is the ground truth moved by (3, 4) m (an ADE of exactly 5 m), every
    further sample the ground truth itself (a minADE of 0 from N = 2 on)."""

    def loss(self, batch: SceneBatch) -> dict[str, torch.Tensor]:
        return {"total": batch.obs_pos.new_zeros(())}

    def predict(self, batch: SceneBatch, num_samples: int) -> Forecast:
        traj = batch.fut_pos[None].repeat(num_samples, 1, 1, 1)
        traj[0] += torch.tensor([3.0, 4.0])
        return Forecast(traj=traj)


def test_two_scenarios_give_the_three_possible_replicate_ratios():
    """A: model 2 / reference 4 m summed, B: 4 / 4 m. Replicates draw (A, A), (A, B) or (B, B): ratios
    0.5, 0.75, 1 with probabilities 1/4, 1/2, 1/4, so the 95 % interval is [0.5, 1]."""
    sums = pd.DataFrame({"scenario": ["A", "B"], "group": "vehicle", "model": [2.0, 4.0],
                         "reference": [4.0, 4.0], "agents": [2, 2]})
    row = bootstrap_ratios(sums, resamples=4000).iloc[0]
    assert row["ratio"] == pytest.approx(0.75)
    assert (row["model_ade"], row["reference_ade"]) == (pytest.approx(1.5), pytest.approx(2.0))
    assert (row["low"], row["high"]) == (0.5, 1.0)
    assert (row["scenarios"], row["agents"]) == (2, 4)


def test_a_group_missing_from_a_scenario_skips_the_replicates_without_it():
    sums = pd.DataFrame({"scenario": ["A", "B", "A"], "group": ["vehicle", "vehicle", "turn"],
                         "model": [2.0, 4.0, 3.0], "reference": [4.0, 4.0, 6.0], "agents": [2, 2, 1]})
    table = bootstrap_ratios(sums, resamples=500).set_index("group")
    assert list(table.index) == ["vehicle", "turn"]  # in GROUPS order
    assert table.loc["turn", ["ratio", "low", "high"]].tolist() == [0.5, 0.5, 0.5]
    assert table.loc["turn", "scenarios"] == 1


def test_scenario_sums_follow_the_windows_scenarios_across_batches():
    rng = np.random.default_rng(3)
    samples = [make_scene(rng, scenario=name) for name in ("s0", "s1", "s0")]  # the first batch mixes both
    collate = lambda chunk: collate_scenes(chunk, agent_radius=20.0, road_radius=35.0)
    reference = ConstantVelocity(1, 5)
    single = scenario_sums(GroundTruth(), reference, samples, collate, batch_size=2)
    assert np.allclose(single["model"], 5.0 * single["agents"])  # N = 1: the moved ground truth
    sums = scenario_sums(GroundTruth(), reference, samples, collate, batch_size=2, num_samples=3)
    sums = sums.set_index(["scenario", "group"])
    assert (sums["model"] == 0).all()  # N = 3: the best sample is the ground truth
    for name, windows in (("s0", samples[::2]), ("s1", samples[1:2])):
        batch = collate(windows)
        ade = sample_errors(reference.predict(batch, 1).traj, batch.fut_pos, batch.fut_valid)[0][0]
        vehicles = batch.agent_type == schema.VEHICLE
        assert sums.loc[(name, "vehicle"), "reference"] == pytest.approx(float(ade[vehicles].sum()), rel=1e-6)
        assert sums.loc[(name, "vehicle"), "agents"] == int(vehicles.sum())
        assert sums.loc[(name, "all"), "agents"] == batch.num_agents


def test_the_cli_reproduces_the_runs_own_test_ade(tmp_path: Path):
    run_dir = finish_tiny_run(tmp_path / "tiny")
    assert main([str(run_dir), "--resamples", "200", "--out", str(tmp_path / "paired.csv")]) == 0
    table = pd.read_csv(tmp_path / "paired.csv").set_index("group")
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert table.loc["all", "model_ade"] == pytest.approx(metrics["test/N1/ADE/all"], rel=1e-5)
    assert (table["low"] <= table["ratio"]).all() and (table["ratio"] <= table["high"]).all()


def test_a_run_against_itself_is_a_ratio_of_exactly_one(tmp_path: Path):
    run_dir = finish_tiny_run(tmp_path / "tiny")
    out = tmp_path / "self.csv"
    assert main([str(run_dir), "--against", str(run_dir), "--resamples", "100", "--out", str(out)]) == 0
    table = pd.read_csv(out)
    assert (table[["ratio", "low", "high"]] == 1.0).all().all()


def test_the_train_stage_scores_every_training_window(tmp_path: Path):
    """``--stage train`` (the generalisation gap): the training split's scored agents, not the test's."""
    run_dir = finish_tiny_run(tmp_path / "tiny")
    tables = {}
    for stage in ("train", "test"):
        out = tmp_path / f"{stage}.csv"
        assert main([str(run_dir), "--stage", stage, "--resamples", "50", "--out", str(out)]) == 0
        tables[stage] = pd.read_csv(out).set_index("group")
    run = load_trained(run_dir, "best")
    run.datamodule.setup("fit")
    train = run.datamodule.samples["train"]
    scored = sum(int(scored_agents(run.datamodule.collate([s])).sum()) for s in train)
    assert tables["train"].loc["all", "agents"] == scored
    assert tables["train"].loc["all", "scenarios"] == len({s.scenario for s in train})
    assert tables["train"].loc["all", "agents"] != tables["test"].loc["all", "agents"]


def test_runs_on_other_windows_are_refused_naming_both():
    rng = np.random.default_rng(0)
    ours = [make_scene(rng, scenario="s0"), make_scene(rng, scenario="s1")]
    theirs = [ours[0], make_scene(rng, scenario="s2")]
    check_same_windows(ours, list(ours), "A", "B")
    with pytest.raises(ValueError, match=r"A scores 2 windows and B 2, first different at #1"):
        check_same_windows(ours, theirs, "A", "B")
