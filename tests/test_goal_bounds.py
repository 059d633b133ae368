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
from loki_exp.results.goal_bounds import goal_rows, main, straight_to_endpoint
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
        straight = table.loc[name, "ADE straight to z = 0"]
        assert table.loc[name, ["ADE straight to ground truth", "minADE best of 5, straight"]].tolist() == \
            pytest.approx([straight] * 2, rel=1e-5)


def test_goal_endpoints_invert_the_ground_truth_goal():
    samples, collate, net = scenes_and_model()
    batch = collate(samples)
    frame, cv_step = net.frames(batch)
    goals = net.ground_truth_goal(batch, frame, cv_step)
    endpoints = net.goal_endpoints(batch, torch.stack([goals, torch.zeros_like(goals)]), frame, cv_step)
    assert endpoints.shape == (2, batch.num_agents, 2)
    assert torch.allclose(endpoints[0], batch.fut_pos[:, -1], atol=1e-4)
    # The zero goal is the constant-velocity endpoint (goals are offsets from it): the straight path is cv.
    cv = net.constant_velocity.velocity(batch) * batch.dt * batch.t_fut + batch.last_obs_pos
    assert torch.allclose(endpoints[1], cv, atol=1e-4)


def test_the_straight_row_is_zero_on_futures_that_bend_linearly_from_constant_velocity():
    samples, collate, net = scenes_and_model()
    batch = collate(samples)
    # By hand, one pedestrian: cv path (mean of its last 8 velocities) and endpoint 1 m to the side of it.
    ped = int((batch.agent_type == schema.PEDESTRIAN).nonzero()[0])
    velocity = batch.obs_vel[ped, -8:].mean(0)
    cv_end = batch.last_obs_pos[ped] + velocity * batch.dt * batch.t_fut
    endpoint = batch.fut_pos[:, -1].clone()
    endpoint[ped] = cv_end + torch.tensor([0.0, 1.0])
    path = straight_to_endpoint(net, batch, endpoint)[ped]
    k = batch.t_fut // 2
    assert path[k - 1].tolist() == pytest.approx((batch.last_obs_pos[ped] + velocity * batch.dt * k
                                                  + torch.tensor([0.0, k / batch.t_fut])).tolist(), abs=1e-5)
    assert path[-1].tolist() == pytest.approx(endpoint[ped].tolist(), abs=1e-5)

    # Futures that are such paths (each to its own true endpoint) score 0 on the row; the model does not.
    straighten = lambda b: b.replace(fut_pos=straight_to_endpoint(net, b, b.fut_pos[:, -1]))
    table = goal_rows(net, samples, lambda chunk: straighten(collate(chunk)), batch_size=2, draws=4).set_index("type")
    for name in ("vehicle", "pedestrian"):
        assert table.loc[name, "ADE straight to ground truth"] == pytest.approx(0.0, abs=1e-5)
        assert table.loc[name, "ADE z = 0"] > 0.01


def test_a_run_of_another_model_is_refused(tmp_path: Path, capsys):
    run_dir = finish_tiny_run(tmp_path / "tiny")
    assert main([str(run_dir), "--draws", "3"]) == 2
    assert "goal_bounds decodes a LOKI model's goals" in capsys.readouterr().err
