"""EvolveGraph (reimplementation): Gumbel edges, scene masks, double-stage switch, sampling, overfitting."""

from __future__ import annotations

import pytest
import torch
from scenes import fit_one_batch, make_batch

from loki_exp.models.evolvegraph import EvolveGraph, gumbel_edge_sample

OBS, FUT = 8, 12


def small_evolvegraph(**overrides: object) -> EvolveGraph:
    kwargs = dict(obs_len=OBS, pred_len=FUT, hidden=32, edge_types=3, modes=3, reencode_every=4, input_scale=2.0)
    kwargs.update(overrides)
    return EvolveGraph(**kwargs)


def batch(seed: int = 0, num_scenes: int = 2, num_agents: int = 4):
    return make_batch(seed, num_scenes=num_scenes, t_obs=OBS, t_fut=FUT, num_agents=num_agents)


def test_gumbel_edge_samples_are_one_hot_in_hard_mode() -> None:
    torch.manual_seed(0)
    logits = torch.randn(50, 4, requires_grad=True)
    hard = gumbel_edge_sample(logits, tau=0.5, hard=True)
    assert set(hard.detach().unique().tolist()) == {0.0, 1.0}
    torch.testing.assert_close(hard.detach().sum(-1), torch.ones(50))
    hard.sum().backward()  # straight-through: the soft sample carries the gradient
    assert logits.grad is not None
    soft = gumbel_edge_sample(logits.detach(), tau=0.5, hard=False)
    assert float(soft.max()) < 1.0 and float((soft.sum(-1) - 1).abs().max()) < 1e-5
    argmax = gumbel_edge_sample(logits.detach(), tau=0.5, hard=True, noise=False)
    assert argmax.argmax(-1).tolist() == logits.argmax(-1).tolist()


def test_samples_distinct_and_n1_deterministic() -> None:
    torch.manual_seed(0)
    model = small_evolvegraph()
    torch.nn.init.normal_(model.head.weight, std=0.3)  # an untrained head is zero (constant velocity)
    b = batch()
    traj = model.predict(b, 20).traj
    assert traj.shape == (20, b.num_agents, FUT, 2)
    end = traj[:, :, -1]
    distinct = ((end[:, None] - end[None]).norm(dim=-1) > 1e-4).float().mean()
    assert float(distinct) > 0.5  # most pairs of the 20 hypotheses differ (modes x graphs)
    torch.testing.assert_close(model.predict(b, 1).traj, model.predict(b, 1).traj)


def test_untrained_decoder_extrapolates_constant_velocity() -> None:
    b = batch()
    traj = small_evolvegraph().predict(b, 1).traj[0]
    step = b.obs_pos[:, -1] - b.obs_pos[:, -2]
    expected = b.obs_pos[:, -1, None] + step[:, None] * torch.arange(1, FUT + 1)[None, :, None]
    torch.testing.assert_close(traj, expected, rtol=1e-4, atol=1e-4)


def test_predictions_ignore_other_scenes_and_invalid_frames() -> None:
    torch.manual_seed(0)
    model = small_evolvegraph()
    torch.nn.init.normal_(model.head.weight, std=0.3)
    b = batch()
    scene0 = b.scene == 0

    def predict(bb):
        torch.manual_seed(3)
        return model.predict(bb, 4).traj[:, scene0]

    reference = predict(b)
    moved = b.obs_pos.clone()
    moved[~scene0] += torch.tensor([3.0, -2.0])
    moved[~scene0, :, 0] *= 1.5
    torch.testing.assert_close(predict(b.replace(obs_pos=moved)), reference)

    valid = b.obs_valid.clone()
    valid[0, :3] = False
    garbage, vel = b.obs_pos.clone(), b.obs_vel.clone()
    garbage[0, :3], vel[0, :3] = 1e3, -1e3
    base = predict(b.replace(obs_valid=valid))
    torch.testing.assert_close(predict(b.replace(obs_valid=valid, obs_pos=garbage, obs_vel=vel)), base)

    # a neighbour joined by the scene graph does influence agent 0 (message passing is live)
    neighbours = b.edge_index_aa[0][b.edge_index_aa[1] == 0]
    assert neighbours.numel() > 0
    shifted = b.obs_pos.clone()
    shifted[neighbours[0]] += 1.0
    assert not torch.allclose(predict(b.replace(obs_pos=shifted))[:, 0], reference[:, 0])


def test_double_stage_switches_from_static_to_dynamic() -> None:
    """Before static_steps the rollout never re-encodes; after, every tau steps it does."""
    model = small_evolvegraph(static_steps=2)
    calls = []
    model.interaction.register_forward_hook(lambda *args: calls.append(1))
    b = batch()
    model.eval()
    model.predict(b, 2)
    assert len(calls) == 1  # evaluated before the dynamic stage: the static graph it was trained with
    calls.clear()
    model.train()
    for expected in (1, 1, 1 + (FUT - 1) // 4):  # steps 1 and 2 static, step 3 dynamic
        calls.clear()
        model.loss(b)
        assert len(calls) == expected
    assert int(model.train_steps) == 3
    model.eval()
    calls.clear()
    model.predict(b, 2)
    assert len(calls) == 1 + (FUT - 1) // 4


def test_overfits_one_batch() -> None:
    """Training drives the best component's ADE far down; the sampled hypotheses follow.

    Hard Gumbel graph samples make single steps noisy, so the training figure is the mean of the
    last 10 steps and the sampled minADE gets a looser bound.
    """
    torch.manual_seed(0)
    model = small_evolvegraph(static_steps=40)
    b = batch(num_scenes=2, num_agents=4)

    def min_ade() -> float:
        err = (model.predict(b, 20).traj - b.fut_pos).norm(dim=-1).mean(-1)
        return float(err.min(0).values.mean())

    before = min_ade()
    history = fit_one_batch(model, b, steps=160, lr=1e-3, clip=1.0)
    train_ade = [terms["best_mode_ade"] * model.input_scale for terms in history]
    first, last = train_ade[0], sum(train_ade[-10:]) / 10
    assert last < 0.4 * first, (first, last)
    assert int(model.train_steps) == 160
    assert min_ade() < 0.75 * before
