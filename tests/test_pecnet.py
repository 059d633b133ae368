"""PECNet: geometry helpers against hand-computed answers, masks, sampling, and overfitting one batch."""

from __future__ import annotations

import pytest
import torch
from scenes import fit_one_batch, make_batch

from loki_exp.models.pecnet import PECNet, _time_reversed, fill_invalid_frames, social_mask_edges

OBS, FUT = 8, 12


def small_pecnet(**overrides: object) -> PECNet:
    """The real architecture with narrower hidden layers, so that tests run in seconds."""
    kwargs = dict(
        obs_len=OBS, pred_len=FUT, past_hidden=(64, 32), endpoint_decoder_hidden=(64, 64),
        nonlocal_hidden=(32,), nonlocal_dim=16, predictor_hidden=(64, 64), data_scale=20.0, social_radius=10.0,
    )
    kwargs.update(overrides)
    return PECNet(**kwargs)


def batch(seed: int = 0, num_scenes: int = 2, **kwargs: int):
    return make_batch(seed, num_scenes=num_scenes, t_obs=OBS, t_fut=FUT, **kwargs)


def test_fill_invalid_frames_hand_case() -> None:
    pos = torch.tensor([[[9.0, 9.0], [1.0, 1.0], [7.0, 7.0], [3.0, 3.0]]])
    valid = torch.tensor([[False, True, False, True]])
    filled = fill_invalid_frames(pos, valid)
    assert filled[0, :, 0].tolist() == [1.0, 1.0, 1.0, 3.0]  # leading -> first valid, gap -> last valid


def test_social_mask_hand_case() -> None:
    scene = torch.tensor([0, 0, 0, 1, 1])
    # two frames; agent 1 comes within 1 m of agent 0 only at frame 1; agent 2 is 5 m away throughout;
    # agents 3 and 4 (another scene) sit on top of agents 0 and 1 but must never join them
    pos = torch.tensor(
        [[[0.0, 0.0], [0.0, 0.0]], [[3.0, 0.0], [1.0, 0.0]], [[0.0, 5.0], [0.0, 5.0]],
         [[0.0, 0.0], [0.0, 0.0]], [[3.0, 0.0], [1.0, 0.0]]]
    )
    valid = torch.ones(5, 2, dtype=torch.bool)
    edges = social_mask_edges(pos, valid, scene, radius=1.5)
    expected = {(0, 0), (1, 1), (2, 2), (3, 3), (4, 4), (0, 1), (1, 0), (3, 4), (4, 3)}
    assert set(zip(*edges.tolist())) == expected
    valid[1, 1] = False  # the close frame is invalid for agent 1: no edge any more
    edges = social_mask_edges(pos, valid, scene, radius=1.5)
    assert (0, 1) not in set(zip(*edges.tolist()))


def test_social_pool_is_the_original_masked_row_softmax() -> None:
    """softmax over all agents, times the mask, L1 renormalised rows (the official formulation)."""
    torch.manual_seed(0)
    model = small_pecnet(nonlocal_rounds=1)
    features = torch.randn(4, 34)
    mask = torch.tensor([[1, 1, 0, 0], [1, 1, 1, 0], [0, 1, 1, 0], [0, 0, 0, 1]], dtype=torch.float)
    receiver, sender = mask.nonzero().T
    pooled = model._social_pool(features, torch.stack([sender, receiver]))
    scores = model.nonlocal_theta(features) @ model.nonlocal_phi(features).T
    weights = torch.softmax(scores, dim=1) * mask
    weights = weights / weights.sum(dim=1, keepdim=True)
    expected = features + weights @ model.nonlocal_g(features)
    torch.testing.assert_close(pooled, expected, rtol=1e-5, atol=1e-5)


def test_time_reversal_of_a_track() -> None:
    b = batch(num_scenes=1, num_agents=3)
    obs, valid, fut, scene, has_loss = _time_reversed(b)
    whole = torch.cat([b.obs_pos, b.fut_pos], dim=1)
    torch.testing.assert_close(obs[:, 0], whole[:, -1])  # reversed past starts at the real endpoint
    torch.testing.assert_close(fut[:, -1], whole[:, 0])  # and its endpoint is the first observed point
    assert obs.shape == (3, OBS, 2) and fut.shape == (3, FUT, 2) and bool(valid.all()) and bool(has_loss.all())


def test_kld_sum_behind_faithful_flag() -> None:
    b = batch(num_scenes=1, num_agents=4)
    terms = {}
    for faithful in (False, True):
        torch.manual_seed(1)
        model = small_pecnet(faithful=faithful, reverse_augment=False)
        terms[faithful] = model.loss(b)
    torch.testing.assert_close(terms[True]["kld"], 4 * terms[False]["kld"])
    torch.testing.assert_close(terms[True]["endpoint"], terms[False]["endpoint"])


def test_samples_are_distinct_and_sigma_zero_is_deterministic() -> None:
    torch.manual_seed(0)
    model = small_pecnet()
    b = batch()
    traj = model.predict(b, 20).traj
    assert traj.shape == (20, b.num_agents, FUT, 2)
    endpoints = traj[:, :, -1]
    gaps = (endpoints[:, None] - endpoints[None]).norm(dim=-1) + torch.eye(20)[..., None] * 1e3
    assert float(gaps.min()) > 1e-4  # no two of the 20 samples coincide for any agent
    one = model.predict(b, 1).traj
    torch.testing.assert_close(model.predict(b, 1).traj, one)  # N = 1 decodes z = 0
    model.sigma_sample = 0.0
    five = model.predict(b, 5).traj
    torch.testing.assert_close(five, one.expand_as(five))


def test_predictions_ignore_other_scenes_invalid_frames_and_far_agents() -> None:
    torch.manual_seed(0)
    model = small_pecnet(social_radius=3.0)
    b = batch(num_scenes=2, num_agents=4)
    scene0 = b.scene == 0

    def predict(bb):
        torch.manual_seed(5)
        return model.predict(bb, 3).traj[:, scene0]

    reference = predict(b)
    moved = b.obs_pos.clone()
    moved[~scene0] = moved[scene0][: int((~scene0).sum())] + 0.1  # other scene now overlaps scene 0
    torch.testing.assert_close(predict(b.replace(obs_pos=moved)), reference)

    # garbage at an invalid observed frame changes nothing
    valid = b.obs_valid.clone()
    valid[0, :3] = False
    garbage = b.obs_pos.clone()
    garbage[0, :3] = 1e4
    base = predict(b.replace(obs_valid=valid))
    torch.testing.assert_close(predict(b.replace(obs_valid=valid, obs_pos=garbage)), base)

    # a neighbour within the social radius that changes its motion changes agent 0's prediction (the
    # pooling is live; PECNet's features are translation-invariant apart from p0/1000), beyond the
    # radius it does not
    pos = b.obs_pos.clone()
    pos[1] = pos[0] + 1.0
    near = predict(b.replace(obs_pos=pos))
    turned = pos.clone()
    turned[1] = pos[0] + 1.0 + 0.2 * torch.arange(OBS, dtype=torch.float)[:, None]
    assert not torch.allclose(predict(b.replace(obs_pos=turned))[:, 0], near[:, 0], atol=1e-3)
    far = pos.clone()
    far[1:4] = pos[0] + 100.0 * torch.tensor([[1.0, 0.0], [-1.0, 1.0], [0.0, -1.0]])[:, None]
    far_pred = predict(b.replace(obs_pos=far))
    far[1] += 0.2 * torch.arange(OBS, dtype=torch.float)[:, None]  # the same motion change, 100 m away
    torch.testing.assert_close(predict(b.replace(obs_pos=far))[:, 0], far_pred[:, 0])

def test_overfits_one_batch() -> None:
    torch.manual_seed(0)
    model = small_pecnet(reverse_augment=False)
    b = batch(num_scenes=1, num_agents=4)
    ade = lambda: float((model.predict(b, 1).traj[0] - b.fut_pos).norm(dim=-1).mean())
    before = ade()
    fit_one_batch(model, b, steps=400, lr=2e-3)
    after = ade()
    assert after < 0.25 < before, (before, after)
