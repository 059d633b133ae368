"""The shared MLP builder and the endpoint CVAE (LOKI's goal proposal network, PECNet's core)."""

import math

import pytest
import torch
from torch import nn

from loki_exp.models.goal_cvae import GoalCVAE
from loki_exp.models.layers import BernoulliDropout, UniformMaskDropout, cpu_bernoulli_is_uniform_draws, mlp

PECNET_SIZES = dict(destination_sizes=(2, 8, 16, 16), latent_sizes=(32, 8, 50, 32), decoder_sizes=(32, 1024, 512, 1024, 2))
LOKI_SIZES = dict(destination_sizes=(2, 8, 16, 16), latent_sizes=(80, 8, 50, 32), decoder_sizes=(80, 1024, 512, 1024, 2))


def test_mlp_follows_the_supplement_table_rows():
    net = mlp([2, 8, 16, 16])
    kinds = [type(m) for m in net]
    assert kinds == [nn.Linear, nn.ReLU, nn.Linear, nn.ReLU, nn.Linear]
    assert [(m.in_features, m.out_features) for m in net if isinstance(m, nn.Linear)] == [(2, 8), (8, 16), (16, 16)]
    assert isinstance(mlp([3, 4], final_activation=True)[-1], nn.ReLU)
    with pytest.raises(ValueError, match="at least two"):
        mlp([5])



@pytest.mark.parametrize("masks, kind", [("bernoulli", BernoulliDropout), ("uniform", UniformMaskDropout)])
def test_mlp_dropout_follows_hidden_layers_and_is_identity_in_eval(masks, kind):
    net = mlp([4, 64, 64, 3], dropout=0.5, dropout_masks=masks)
    kinds = [type(m) for m in net]
    assert kinds == [nn.Linear, nn.ReLU, kind, nn.Linear, nn.ReLU, kind, nn.Linear]
    x = torch.randn(256, 4)
    net.eval()
    plain = nn.Sequential(*[m for m in net if not isinstance(m, nn.Dropout)])
    torch.testing.assert_close(net(x), plain(x))  # eval: exactly the table's stack
    net.train()
    torch.manual_seed(0)
    hidden = net[:3](x)  # after the first Dropout: about half the units zeroed, the rest scaled by 2
    relu = net[:2](x)
    zeroed = (hidden == 0) & (relu > 0)
    assert 0.4 < zeroed.float().sum() / (relu > 0).float().sum() < 0.6
    kept = hidden != 0
    torch.testing.assert_close(hidden[kept], 2 * relu[kept])
    with pytest.raises(ValueError, match="dropout"):
        mlp([2, 3], dropout=1.0)
    with pytest.raises(ValueError, match="dropout_masks='gauss'"):
        mlp([2, 3, 4], dropout=0.3, dropout_masks="gauss")


@pytest.mark.parametrize("p", [0.3, 0.5, 0.05])
@pytest.mark.parametrize("shape", [(416, 256), (3, 7, 5), (1,)])
def test_bernoulli_dropout_is_torch_dropout_bit_for_bit(p, shape):
    """Same output, same gradient and the global generator left where nn.Dropout leaves it."""
    x = torch.randn(shape, dtype=torch.float32, requires_grad=True)
    upstream = torch.randn(shape)
    results = []
    for layer in (nn.Dropout(p), BernoulliDropout(p)):
        torch.manual_seed(11)
        y = layer.train()(x)
        (grad,) = torch.autograd.grad(y, x, upstream)
        results.append((y, grad, torch.rand(3)))
    for reference, fast in zip(*results):
        assert torch.equal(reference, fast)
    assert (results[0][0] == 0).any() and (results[0][0] != 0).any() or shape == (1,)


def test_bernoulli_dropout_in_eval_at_p_0_and_p_1_is_what_nn_dropout_gives():
    # On a build where the check fails (MKL's generator on Intel), BernoulliDropout is nn.Dropout
    # itself, which the bit-for-bit test above still checks; here it says which path ran.
    print("fast Bernoulli masks:", cpu_bernoulli_is_uniform_draws())
    x = torch.randn(8, 8)
    assert BernoulliDropout(0.3).eval()(x) is x and BernoulliDropout(0.0).train()(x) is x
    torch.testing.assert_close(BernoulliDropout(1.0).train()(x), torch.zeros_like(x))


def test_uniform_mask_dropout_keeps_1_minus_p_and_its_gradient_is_the_mask():
    torch.manual_seed(0)
    layer = UniformMaskDropout(0.3).train()
    x = torch.full((400, 500), 2.0, requires_grad=True)
    y = layer(x)
    kept = y != 0
    assert abs(kept.float().mean().item() - 0.7) < 0.005  # 200,000 draws: sd 0.001
    torch.testing.assert_close(y[kept], torch.full_like(y[kept], 2.0 / 0.7))
    y.sum().backward()
    torch.testing.assert_close(x.grad, kept.float() / 0.7)  # d(x * mask / (1 - p)) / dx
    assert layer.eval()(x) is x and UniformMaskDropout(0.0).train()(x) is x


@pytest.mark.parametrize("sizes, condition, latent", [(PECNET_SIZES, 16, 16), (LOKI_SIZES, 64, 16)])
def test_cvae_widths_for_pecnet_and_loki(sizes, condition, latent):
    cvae = GoalCVAE(**sizes)
    assert (cvae.condition_dim, cvae.latent_dim, cvae.destination_dim) == (condition, latent, 16)
    out = cvae(torch.randn(5, condition), torch.randn(5, 2))
    assert out.goal.shape == (5, 2) and out.mu.shape == out.logvar.shape == out.z.shape == (5, latent)
    assert cvae.sample(torch.randn(5, condition), num_samples=3, sigma=1.3).shape == (3, 5, 2)


def test_cvae_rejects_inconsistent_tables():
    with pytest.raises(ValueError, match="decoder sizes"):
        GoalCVAE((2, 8, 16, 16), (80, 8, 50, 32), (64, 1024, 2))
    with pytest.raises(ValueError, match="even width"):
        GoalCVAE((2, 8, 16, 16), (80, 8, 50, 31), (79, 2))


def test_kl_matches_hand_computed_value():
    # KL = 1/2 sum(mu^2 + s^2 - 1 - log s^2): dim 1 (mu 1, s^2 1) -> 1; dim 2 (mu -2, s^2 4) -> 7 - log 4
    mu = torch.tensor([[1.0, -2.0], [0.0, 0.0]])
    logvar = torch.tensor([[0.0, math.log(4.0)], [0.0, 0.0]])
    kl = GoalCVAE.kl_divergence(mu, logvar)
    assert torch.allclose(kl, torch.tensor([0.5 * (1.0 + 7.0 - math.log(4.0)), 0.0]))


def test_sigma_zero_is_the_mode_and_sigma_positive_is_random():
    torch.manual_seed(0)
    cvae = GoalCVAE(**LOKI_SIZES)
    condition = torch.randn(4, 64)
    mode = cvae.decode(condition, torch.zeros(4, 16))
    assert torch.equal(cvae.sample(condition, 2, sigma=0.0), mode.expand(2, 4, 2))
    goals = cvae.sample(condition, 20, sigma=1.1)
    assert torch.cdist(goals[:, 0], goals[:, 0]).add(torch.eye(20)).min() > 0  # 20 distinct goals


def test_truncation_sigma_sets_the_latent_spread(monkeypatch):
    cvae = GoalCVAE(**PECNET_SIZES)
    seen = {}
    monkeypatch.setattr(cvae, "decode", lambda c, z: seen.setdefault("z", z)[..., :2])
    cvae.sample(torch.zeros(500, 16), num_samples=20, sigma=1.1)
    assert seen["z"].std().item() == pytest.approx(1.1, rel=0.02)
    assert seen["z"].mean().abs().item() < 0.02


def test_one_sigma_per_agent_spreads_each_agents_latents_by_its_own(monkeypatch):
    cvae = GoalCVAE(**PECNET_SIZES)
    seen = {}
    monkeypatch.setattr(cvae, "decode", lambda c, z: seen.setdefault("z", z)[..., :2])
    sigma = torch.tensor([0.0, 0.5, 2.0]).repeat_interleave(200)  # [600] three groups of agents
    cvae.sample(torch.zeros(600, 16), num_samples=20, sigma=sigma)
    z = seen["z"].reshape(20, 3, 200, -1)
    assert torch.all(z[:, 0] == 0)
    assert z[:, 1].std().item() == pytest.approx(0.5, rel=0.02) and z[:, 2].std().item() == pytest.approx(2.0, rel=0.02)


def test_reparameterisation_gives_gradients_and_overfits_goals():
    torch.manual_seed(0)
    cvae = GoalCVAE(**PECNET_SIZES)
    condition, goal = torch.randn(16, 16), torch.randn(16, 2) * 5
    optimiser = torch.optim.Adam(cvae.parameters(), lr=1e-3)
    first = None
    for _ in range(300):
        out = cvae(condition, goal)
        loss = GoalCVAE.kl_divergence(out.mu, out.logvar).mean() + (out.goal - goal).pow(2).sum(-1).mean()
        first = loss.item() if first is None else first
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    assert all(p.grad is not None for p in cvae.parameters())
    reconstruction = (cvae(condition, goal).goal - goal).pow(2).sum(-1).mean().item()
    assert reconstruction < 0.05 * goal.pow(2).sum(-1).mean().item()


def test_test_time_decoding_in_blocks_equals_one_pass_bit_for_bit():
    """D over 3 × 700 rows runs in near-equal blocks without autograd; the goals must be the one-pass ones."""
    torch.manual_seed(0)
    cvae = GoalCVAE(**LOKI_SIZES).eval()
    condition, z = torch.randn(3, 700, 64), torch.randn(3, 700, 16)
    one_pass = cvae.decoder_latent(torch.cat([condition, z], dim=-1))
    rows_per_call: list[int] = []
    cvae.decoder_latent.register_forward_pre_hook(lambda _, args: rows_per_call.append(args[0][..., 0].numel()))
    with torch.no_grad():
        blocked = cvae.decode(condition, z)
    assert rows_per_call == [700, 700, 700]  # 2,100 rows in blocks of at most DECODE_BLOCK_ROWS = 1024
    assert blocked.shape == (3, 700, 2) and torch.equal(blocked, one_pass)
    rows_per_call.clear()
    assert torch.equal(cvae.decode(condition, z), one_pass) and rows_per_call == [2100]  # with autograd: one pass
