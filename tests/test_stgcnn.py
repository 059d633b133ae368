"""Social-STGCNN: the window graph against a hand-computed Laplacian, the Gaussian head against
torch.distributions, overfitting, sampling, masks and scene isolation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scenes import fit_one_batch, make_batch, make_scene

from loki_exp.data.batch import SceneBatch, collate_scenes
from loki_exp.metrics import sample_errors
from loki_exp.models.stgcnn import SocialSTGCNN, bivariate_nll, window_graph


def walking(b: SceneBatch, scale: float = 0.25) -> SceneBatch:
    """A batch shrunk to walking speeds (ETH/UCY-like displacements)."""
    return b.replace(obs_pos=b.obs_pos * scale, fut_pos=b.fut_pos * scale, obs_vel=b.obs_vel * scale)


def pedestrian_batch(seed: int = 0, num_scenes: int = 4, scale: float = 0.25) -> SceneBatch:
    """make_batch at 8 -> 12 frames at walking speeds."""
    return walking(make_batch(seed, num_scenes=num_scenes, t_obs=8, t_fut=12, num_agents=4), scale)


def dense(graph, num_agents: int) -> torch.Tensor:
    """[T, A, A] matrix of a WindowGraph."""
    steps = graph.self_weight.shape[1]
    out = torch.zeros(steps, num_agents, num_agents)
    idx = torch.arange(num_agents)
    out[:, idx, idx] = graph.self_weight.T
    out[:, graph.receiver, graph.sender] = graph.pair_weight.T
    return out


def test_velocity_laplacian_of_a_three_agent_window_matches_hand_computation() -> None:
    # step 0: velocities (0, 0), (3, 4), (3, 0): |v1-v2| = 5, |v1-v3| = 3, |v2-v3| = 4
    # step 1: agents 1 and 2 move alike (norm 0 -> no edge), agent 3 is missing
    disp = torch.tensor([[[0.0, 0.0], [1.0, 1.0]], [[3.0, 4.0], [1.0, 1.0]], [[3.0, 0.0], [9.0, 9.0]]])
    valid = torch.tensor([[True, True], [True, True], [True, False]])
    # a fourth agent in another scene must not appear in scene 0's rows
    disp = torch.cat([disp, torch.tensor([[[0.5, 0.0], [0.0, 0.0]]])])
    valid = torch.cat([valid, torch.tensor([[True, True]])])
    scene = torch.tensor([0, 0, 0, 1])
    L = dense(window_graph(disp, disp, valid, scene, "velocity_laplacian"), 4)
    a12, a13, a23 = 1 / 5, 1 / 3, 1 / 4
    d1, d2, d3 = 1 + a12 + a13, 1 + a12 + a23, 1 + a13 + a23  # the diagonal a_ii = 1 counts
    expected0 = torch.tensor([
        [(d1 - 1) / d1, -a12 / math.sqrt(d1 * d2), -a13 / math.sqrt(d1 * d3)],
        [-a12 / math.sqrt(d1 * d2), (d2 - 1) / d2, -a23 / math.sqrt(d2 * d3)],
        [-a13 / math.sqrt(d1 * d3), -a23 / math.sqrt(d2 * d3), (d3 - 1) / d3],
    ])
    torch.testing.assert_close(L[0, :3, :3], expected0)
    torch.testing.assert_close(L[1], torch.zeros(4, 4))  # every node alone: I - D^-1/2 I D^-1/2 = 0
    assert (L[:, :3, 3] == 0).all() and (L[:, 3, :3] == 0).all()
    assert L[0, 3, 3] == 0  # a lone node's Laplacian is 0, as networkx gives


def test_position_adjacency_is_the_normalised_adjacency_with_self_loops() -> None:
    pos = torch.tensor([[[0.0, 0.0]], [[0.0, 2.0]]])
    valid = torch.ones(2, 1, dtype=torch.bool)
    A = dense(window_graph(pos, pos, valid, torch.tensor([0, 0]), "position_adjacency"), 2)
    d = 1 + 0.5
    torch.testing.assert_close(A[0], torch.tensor([[1 / d, 0.5 / d], [0.5 / d, 1 / d]]))


def test_bivariate_nll_is_the_gaussian_log_density() -> None:
    gen = torch.Generator().manual_seed(0)
    params = torch.randn(64, 5, generator=gen)
    target = torch.randn(64, 2, generator=gen)
    sx, sy, rho = params[:, 2].exp(), params[:, 3].exp(), params[:, 4].tanh()
    cov = torch.stack([torch.stack([sx**2, rho * sx * sy], -1), torch.stack([rho * sx * sy, sy**2], -1)], -2)
    reference = -torch.distributions.MultivariateNormal(params[:, :2], cov).log_prob(target)
    torch.testing.assert_close(bivariate_nll(params, target), reference, atol=2e-3, rtol=1e-4)
    far = torch.tensor([[0.0, 0.0, -3.0, -3.0, 0.0]]), torch.tensor([[5.0, 5.0]])
    assert bivariate_nll(*far, clamp_pdf=True).item() == pytest.approx(-math.log(1e-20), rel=1e-6)


def test_parameter_count_is_the_papers_7563() -> None:
    assert sum(p.numel() for p in SocialSTGCNN().parameters()) == 7563
    assert sum(p.numel() for p in SocialSTGCNN(faithful=True).parameters()) == 7563


def test_samples_follow_the_predicted_gaussian() -> None:
    batch = pedestrian_batch(num_scenes=1)
    model = SocialSTGCNN().eval()
    params = torch.zeros(batch.num_agents, 12, 5)
    params[..., 0], params[..., 2], params[..., 3], params[..., 4] = 0.3, math.log(0.5), math.log(0.2), math.atanh(0.6)
    model.forward = lambda b: params  # a fixed head: check the sampler alone
    traj = model.predict(batch, 4000).traj
    first = traj[:, :, 0] - batch.last_obs_pos  # the first step's displacement
    flat = first.reshape(-1, 2)
    torch.testing.assert_close(flat.mean(0), torch.tensor([0.3, 0.0]), atol=0.01, rtol=0)
    cov = torch.cov(flat.T)
    expected = torch.tensor([[0.25, 0.6 * 0.5 * 0.2], [0.6 * 0.5 * 0.2, 0.04]])
    torch.testing.assert_close(cov, expected, atol=0.006, rtol=0)
    mode = model.predict(batch, 1).traj[0]
    torch.testing.assert_close(mode[:, -1] - batch.last_obs_pos, torch.tensor([3.6, 0.0]).expand(batch.num_agents, 2))


@pytest.mark.parametrize("faithful", [False, True])
def test_overfits_one_batch(faithful: bool) -> None:
    torch.manual_seed(0)
    batch = pedestrian_batch(num_scenes=8)
    model = SocialSTGCNN(faithful=faithful)

    def ade() -> float:
        return sample_errors(model.predict(batch, 1).traj, batch.fut_pos, batch.fut_valid)[0].mean().item()

    start = ade()
    fit_one_batch(model, batch, steps=250, lr=3e-3, clip=1.0)
    assert ade() < 0.3 * start
    assert model.loss(batch)["nll"].item() < -2.0


def test_samples_are_distinct_and_the_mode_is_deterministic() -> None:
    batch = pedestrian_batch()
    model = SocialSTGCNN().eval()
    traj = model.predict(batch, 20).traj
    assert traj.shape == (20, batch.num_agents, 12, 2)
    flat = traj.reshape(20, -1)
    assert torch.cdist(flat, flat).add(torch.eye(20)).min() > 1e-3
    torch.testing.assert_close(model.predict(batch, 1).traj, model.predict(batch, 1).traj)


def test_invalid_frames_and_other_scenes_change_nothing() -> None:
    batch = pedestrian_batch(num_scenes=3)
    model = SocialSTGCNN(faithful=True).eval()
    base = model.predict(batch, 1).traj
    # agent 1 unseen in its first 5 frames; garbage there must not matter to anyone
    obs_valid = batch.obs_valid.clone()
    obs_valid[1, :5] = False
    masked = batch.replace(obs_valid=obs_valid)
    garbage = batch.obs_pos.clone()
    garbage[1, :5] = torch.tensor([1e4, -3e3])
    ref = model.predict(masked, 1).traj
    torch.testing.assert_close(model.predict(masked.replace(obs_pos=garbage), 1).traj, ref)
    assert not torch.allclose(ref[:, 0], base[:, 0])  # agent 1 is a neighbour of agent 0 (it did matter)
    # future garbage where fut_valid is False changes no loss
    fut_valid = batch.fut_valid.clone()
    fut_valid[2, 6:] = False
    fut = batch.fut_pos.clone()
    fut[2, 6:] = 77.0
    lossy = batch.replace(fut_valid=fut_valid)
    assert model.loss(lossy)["total"].item() == pytest.approx(model.loss(lossy.replace(fut_pos=fut))["total"].item())
    # moving every agent of scene 0 changes nothing in scenes 1 and 2
    other = batch.scene != 0
    moved = batch.obs_pos.clone()
    moved[~other] += torch.linspace(0, 1, batch.t_obs)[None, :, None] * torch.tensor([0.7, -0.4])
    torch.testing.assert_close(model.predict(batch.replace(obs_pos=moved), 1).traj[:, other], base[:, other])


def test_wrong_lengths_are_reported() -> None:
    with pytest.raises(ValueError, match="set model.obs_len"):
        SocialSTGCNN(obs_len=8, pred_len=12).loss(make_batch(0, num_scenes=1))


def test_window_batch_norm_equals_one_window_at_a_time() -> None:
    """Each window normalised by its own statistics, running statistics updated window by window,
    exactly as nn.BatchNorm1d fed the windows one after the other (the original's loop)."""
    from loki_exp.models.stgcnn import WindowBatchNorm

    gen = torch.Generator().manual_seed(3)
    scene = torch.tensor([0, 0, 0, 1, 2, 2])
    x = torch.randn(6, 5, 8, generator=gen) * torch.tensor([1.0, 2.0, 0.5, 3.0, 1.0, 1.0])[:, None, None]
    batched = WindowBatchNorm(5, per_window=True)
    reference = torch.nn.BatchNorm1d(5)
    with torch.no_grad():
        batched.weight.copy_(torch.linspace(0.5, 1.5, 5))
        batched.bias.copy_(torch.linspace(-1, 1, 5))
    reference.load_state_dict(batched.state_dict())
    out = batched(x, scene)
    expected = torch.cat([reference(x[scene == s]) for s in range(3)])
    torch.testing.assert_close(out, expected)
    torch.testing.assert_close(batched.running_mean, reference.running_mean)
    torch.testing.assert_close(batched.running_var, reference.running_var)
    assert int(batched.num_batches_tracked) == 3
    # whole-batch statistics differ (the point of the option); eval mode is plain BatchNorm
    assert not torch.allclose(WindowBatchNorm(5)(x, scene), out, atol=1e-3)
    batched.eval(), reference.eval()
    torch.testing.assert_close(batched(x, scene), reference(x))


def test_norm_per_window_makes_a_batch_the_mean_of_its_windows() -> None:
    """With per-window BatchNorm the loss and gradient of a batch are the mean over its windows,
    as the original's 128 single-window passes; with batch statistics they are not."""
    rng = np.random.default_rng(5)
    windows = [make_scene(rng, t_obs=8, t_fut=12, scenario=f"s{i}", num_agents=3 + i) for i in range(3)]
    batch = walking(collate_scenes(windows, agent_radius=20.0, road_radius=35.0))
    alone = [walking(collate_scenes([w], agent_radius=20.0, road_radius=35.0)) for w in windows]
    for per_window, should_match in ((True, True), (False, False)):
        torch.manual_seed(0)
        model = SocialSTGCNN(norm_per_window=per_window).train()
        model.zero_grad()
        model.loss(batch)["total"].backward()
        batch_grad = [p.grad.clone() for p in model.parameters()]
        model.zero_grad()
        singles = [model.loss(window)["total"] / 3 for window in alone]
        sum(singles).backward()
        matched = all(torch.allclose(a, p.grad, atol=1e-5, rtol=1e-4) for a, p in zip(batch_grad, model.parameters()))
        assert matched is should_match


def test_cv_base_centres_the_gaussian_on_constant_velocity() -> None:
    """With a zero head the mean is the reference's forecast exactly, and the NLL's target is the
    offset from it: a batch that moves at constant velocity has zero offset everywhere."""
    from loki_exp.models.cv import ConstantVelocity

    batch = make_batch(3, num_scenes=2, t_obs=15, t_fut=25, num_agents=4)
    model = SocialSTGCNN(obs_len=15, pred_len=25, cv_base=True, cv_k_vehicle=1, cv_k_pedestrian=5).eval()
    model.forward = lambda b: torch.zeros(b.num_agents, 25, 5)
    torch.testing.assert_close(model.predict(batch, 1).traj, ConstantVelocity(1, 5).predict(batch, 1).traj)
    plain = SocialSTGCNN(obs_len=15, pred_len=25).eval()
    plain.forward = model.forward
    torch.testing.assert_close(plain.predict(batch, 1).traj, batch.last_obs_pos[None, :, None].expand(1, -1, 25, 2))
