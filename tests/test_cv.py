"""The constant-velocity + action-persistence reference: exact on what it assumes, scored like any model."""

import numpy as np
import pytest
import torch
from scenes import make_scene

from loki_exp.data import schema
from loki_exp.data.batch import collate_scenes
from loki_exp.metrics import ForecastMetrics
from loki_exp.models.cv import ConstantVelocity


def straight_scene(speed: float = 3.0):
    """Agents moving straight at constant speed in random directions (no turn), one with a gap."""
    rng = np.random.default_rng(1)
    scene = make_scene(rng, num_agents=4)
    t = np.arange(40, dtype=np.float32) * scene.dt
    heading = rng.uniform(-np.pi, np.pi, 4)
    start = rng.uniform(-10, 10, (4, 2))
    pos = start[:, None] + speed * t[None, :, None] * np.stack([np.cos(heading), np.sin(heading)], -1)[:, None]
    scene.obs_pos, scene.fut_pos = pos[:, :15].astype(np.float32), pos[:, 15:].astype(np.float32)
    scene.obs_valid[2, 10] = False  # a missing frame: its two differences are left out of the average
    return collate_scenes([scene], 20.0, 35.0)


@pytest.mark.parametrize("k", [1, 3, 5])
def test_a_straight_constant_speed_agent_is_predicted_exactly(k):
    batch = straight_scene()
    forecast = ConstantVelocity(k_vehicle=k, k_pedestrian=k).predict(batch, 3)
    assert forecast.traj.shape == (3, batch.num_agents, 25, 2)
    assert torch.allclose(forecast.traj, batch.fut_pos.expand(3, -1, -1, -1), atol=1e-4)


def test_velocity_is_the_mean_of_the_last_k_differences():
    batch = straight_scene()
    accelerating = batch.obs_pos.clone()
    accelerating[0, -1] += torch.tensor([0.6, 0.0])  # last difference 0.6 m longer along x
    batch = batch.replace(obs_pos=accelerating, obs_vel=torch.diff(accelerating, dim=1, prepend=accelerating[:, :1]) / batch.dt)
    base = straight_scene().obs_vel[0, -1]
    for k in (1, 3):
        vel = ConstantVelocity(k_vehicle=k, k_pedestrian=k).velocity(batch)[0]
        assert torch.allclose(vel, base + torch.tensor([0.6 / batch.dt / k, 0.0]), atol=1e-4)
    with pytest.raises(ValueError, match="k_vehicle=0"):
        ConstantVelocity(k_vehicle=0)


def test_persistence_scores_the_known_accuracy_of_a_hand_made_batch():
    rng = np.random.default_rng(2)
    scene = make_scene(rng, num_agents=3, t_fut=4)  # agent 0 a pedestrian, 1 and 2 vehicles
    scene.obs_vehicle_action[1] = 1  # Stopped throughout
    scene.obs_vehicle_action[2, :-2] = 0
    scene.obs_vehicle_action[2, -2:] = schema.VEHICLE_NONE  # last known: Moving (unknown frames skipped)
    scene.obs_pedestrian_action[0] = 2  # Crossing
    scene.fut_intent[:] = [[2, 2, 0, schema.IGNORE_INTENT], [1, 1, 1, 0], [0, 4, 4, 4]]
    batch = collate_scenes([scene], 20.0, 35.0)
    forecast = ConstantVelocity().predict(batch, 1)
    assert forecast.vehicle_intent_logits[0, 2, 0].argmax() == 0 and forecast.vehicle_intent_logits[0, 1, 0].argmax() == 1
    metrics = ForecastMetrics(1, 4, "per_agent")
    metrics.update(forecast, batch)
    results = metrics.results()
    # vehicles: agent 1 right on 3 of 4 steps, agent 2 on 1 of 4 -> 4 / 8; pedestrian: 2 of 3 labelled steps
    assert results["intent_acc/vehicle"].item() == pytest.approx(4 / 8)
    assert results["intent_acc/pedestrian"].item() == pytest.approx(2 / 3)
