"""Per-agent-type units of the baselines on LOKI-format data (issue 9).

A pedestrian moves ~8x less than a car per frame; S-GAN, Social-STGCNN and EvolveGraph can express
each agent's displacements in its type's unit. The unit must be a pure change of units: a scene
whose coordinates are all multiplied by s, read with a unit of s, gives the same loss and s times
the same forecast as the original scene with a unit of 1.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from scenes import make_scene

from loki_exp.data import schema
from loki_exp.data.batch import SceneBatch, collate_scenes
from loki_exp.models.agent_frame import type_units
from loki_exp.models.cv import ConstantVelocity
from loki_exp.models.evolvegraph import EvolveGraph
from loki_exp.models.sgan import SocialGAN
from loki_exp.models.stgcnn import SocialSTGCNN

OBS, FUT, S = 8, 12, 4.0


def scenes(scale: float, num_agents: int, jitter: float = 0.0) -> SceneBatch:
    """Two random scenes with every coordinate times ``scale``; pedestrians' observed positions
    jittered by ``jitter`` m (so their last velocity differs from their mean velocity)."""
    rng = np.random.default_rng(3)
    samples = []
    for i in range(2):
        sample = make_scene(rng, num_agents=num_agents, t_obs=OBS, t_fut=FUT, scenario=f"s{i}")
        noise = rng.normal(0.0, jitter, sample.obs_pos.shape) * (sample.agent_type == schema.PEDESTRIAN)[:, None, None]
        samples.append(dataclasses.replace(
            sample,
            obs_pos=((sample.obs_pos + noise) * scale).astype(np.float32),
            fut_pos=sample.fut_pos * scale,
            road_pos=sample.road_pos * scale,
        ))
    return collate_scenes(samples, agent_radius=20.0 * scale, road_radius=35.0 * scale)


def test_type_units_follow_the_agent_type() -> None:
    agent_type = torch.tensor([schema.VEHICLE, schema.PEDESTRIAN, schema.VEHICLE])
    assert type_units(agent_type, 1.0, 0.25, torch.float32).tolist() == [1.0, 0.25, 1.0]


def sgan(scale: float) -> SocialGAN:
    torch.manual_seed(0)
    return SocialGAN(pooling=False, best_k=3, vehicle_scale=scale, pedestrian_scale=scale)


def stgcnn(scale: float) -> SocialSTGCNN:
    torch.manual_seed(0)
    return SocialSTGCNN(obs_len=OBS, pred_len=FUT, vehicle_scale=scale, pedestrian_scale=scale)


def evolvegraph(scale: float) -> EvolveGraph:
    torch.manual_seed(0)
    model = EvolveGraph(obs_len=OBS, pred_len=FUT, hidden=16, edge_types=3, modes=2, reencode_every=4,
                        input_scale=2.0 * scale, pedestrian_input_scale=2.0 * scale, cv_k_pedestrian=3)
    torch.nn.init.normal_(model.head.weight, std=0.1)  # a decoder that does more than constant velocity
    return model


# Social-STGCNN's graph weights 1 / |v_i - v_j| are in metres, so its scenes have one agent each.
@pytest.mark.parametrize("build, num_agents", [(sgan, 5), (stgcnn, 1), (evolvegraph, 5)])
def test_a_unit_is_a_change_of_units(build, num_agents: int) -> None:
    original, scaled = scenes(1.0, num_agents), scenes(S, num_agents)
    model_1, model_s = build(1.0), build(S)
    model_s.load_state_dict(model_1.state_dict())
    for model in (model_1, model_s):
        model.train()
    torch.manual_seed(1)
    loss_1 = model_1.loss(original)["total"]
    torch.manual_seed(1)
    loss_s = model_s.loss(scaled)["total"]
    torch.testing.assert_close(loss_s, loss_1, rtol=1e-4, atol=1e-5)
    for model in (model_1, model_s):
        model.eval()
    for n in (1, 3):
        torch.manual_seed(2)
        traj_1 = model_1.predict(original, n).traj
        torch.manual_seed(2)
        traj_s = model_s.predict(scaled, n).traj
        torch.testing.assert_close(traj_s, S * traj_1, rtol=1e-4, atol=1e-3)


def test_pedestrian_units_change_only_pedestrians_inputs() -> None:
    """With a pedestrian unit of 0.25 m, S-GAN's vehicles read the same displacements as before
    and its pedestrians four times theirs."""
    batch = scenes(1.0, 6)
    plain, pedestrian = SocialGAN(pooling=False), SocialGAN(pooling=False, pedestrian_scale=0.25)
    ped = batch.agent_type == schema.PEDESTRIAN
    torch.testing.assert_close(pedestrian._observed(batch)[~ped], plain._observed(batch)[~ped])
    torch.testing.assert_close(pedestrian._observed(batch)[ped], 4.0 * plain._observed(batch)[ped])


def test_untrained_evolvegraph_starts_at_the_constant_velocity_reference() -> None:
    """Its head starts at zero, so its N = 1 rollout is the reference it starts from: the mean of
    the last 5 observed velocities for pedestrians, the last one for vehicles."""
    batch = scenes(1.0, 6, jitter=0.05)
    model = EvolveGraph(obs_len=OBS, pred_len=FUT, hidden=16, input_scale=5.0, pedestrian_input_scale=1.25,
                        cv_k_pedestrian=5).eval()
    reference = ConstantVelocity(k_vehicle=1, k_pedestrian=5).predict(batch, 1).traj
    torch.testing.assert_close(model.predict(batch, 1).traj, reference, rtol=0, atol=1e-4)
    last_velocity = ConstantVelocity(k_vehicle=1, k_pedestrian=1).predict(batch, 1).traj
    ped = batch.agent_type == schema.PEDESTRIAN
    assert float((last_velocity - reference)[:, ped].abs().max()) > 0.1  # the jitter makes k matter
