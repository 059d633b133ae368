"""What a LOKI run's goals allow (loki_exp.results.goal_bounds): each row decodes the goals it names."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import pytest
import torch

from loki_exp.data import schema
from loki_exp.data.batch import SceneBatch, SceneSample, collate_scenes
from loki_exp.metrics import sample_errors, scored_agents
from loki_exp.models.loki import LokiModel
from loki_exp.results.goal_bounds import goal_rows, main
from predict_support import finish_tiny_run
from scenes import make_scene


def scenes_and_model() -> tuple[list[SceneSample], Callable[[list[SceneSample]], SceneBatch], LokiModel]:
    rng = np.random.default_rng(3)
    samples = [make_scene(rng, num_agents=8, scenario=f"s{i}") for i in range(3)]
    collate = lambda chunk: collate_scenes(chunk, agent_radius=20.0, road_radius=35.0)
    torch.manual_seed(0)
    return samples, collate, LokiModel().eval()


def test_the_z0_row_is_the_models_single_forecast_on_the_rows_agents():
    samples, collate, net = scenes_and_model()
    table = goal_rows(net, samples, collate, batch_size=2, draws=6).set_index("type")
    batch = collate(samples)
    with torch.no_grad():
        ade = sample_errors(net.predict(batch, 1).traj, batch.fut_pos, batch.fut_valid)[0][0]
    for name, code in (("vehicle", schema.VEHICLE), ("pedestrian", schema.PEDESTRIAN)):
        agents = (scored_agents(batch) & (batch.agent_type == code) & batch.fut_valid[:, -1]
                  & batch.category[:, schema.CATEGORIES.index(name)])
        assert table.loc[name, "agents"] == int(agents.sum()) > 0
        assert table.loc[name, "ADE z = 0"] == pytest.approx(ade[agents].mean().item(), rel=1e-5)
        assert 0.0 <= table.loc[name, "intent acc z = 0"] <= 1.0


def test_rows_decode_the_goals_they_name(monkeypatch):
    samples, collate, net = scenes_and_model()
    # With the ground truth and every drawn goal replaced by the z = 0 goal, every row is the z = 0 row.
    draw = net.goal_proposal.sample
    z0 = lambda context, k, sigma=0.0: draw(context, 1, 0.0).expand(k, -1, -1)
    monkeypatch.setattr(net.goal_proposal, "sample", z0)
    monkeypatch.setattr(net, "ground_truth_goal", lambda batch, frame, cv: z0(net.encode(batch, frame, cv)[0], 1)[0])
    table = goal_rows(net, samples, collate, batch_size=3, draws=4, num_samples=5).set_index("type")
    for name in ("vehicle", "pedestrian"):
        z0_ade = table.loc[name, "ADE z = 0"]
        assert table.loc[name, ["ADE ground truth", "minADE best of 5", "minADE best of 4 draws"]].tolist() == \
            pytest.approx([z0_ade] * 3, rel=1e-5)
        assert table.loc[name, "intent acc ground truth"] == pytest.approx(table.loc[name, "intent acc z = 0"])


def test_a_run_of_another_model_is_refused(tmp_path: Path, capsys):
    run_dir = finish_tiny_run(tmp_path / "tiny")
    assert main([str(run_dir), "--draws", "3"]) == 2
    assert "goal_bounds decodes a LOKI model's goals" in capsys.readouterr().err
