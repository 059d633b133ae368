"""PECNet (Mangalam et al., "It is Not the Journey but the Destination", ECCV 2020).

Endpoint-conditioned prediction: a CVAE proposes each pedestrian's endpoint from its past, social
non-local pooling mixes the agents' [past, endpoint] features, and an MLP fills in the way points.
Sizes follow the official ``optimal.yaml`` (``../shared/reference/baselines.md`` §5), with the input
and output widths derived from the window (``obs_len``, ``pred_len``):

* E_past     (2·obs_len) → 512 → 256 → 16                        past features  f_p
* endpoint CVAE (:class:`~loki_exp.models.goal_cvae.GoalCVAE`):
  E_dest 2 → 8 → 16 → 16, E_latent [f_p, E_dest(G)] 32 → 8 → 50 → 32 (μ, logσ², 16 each),
  D_latent [f_p, z] 32 → 1024 → 512 → 1024 → 2                    endpoint Ĝ
* social pooling, ``nonlocal_rounds`` = 3 times on f = [f_p, E_dest(Ĝ), p₀/1000] (34-d), with shared
  θ, φ: 34 → 256 → 128 → 64 → 128 and g: 34 → 256 → 128 → 64 → 34:
      w_ij = softmax_j(θ(f_i)·φ(f_j)) restricted to the social mask,   f_i ← f_i + Σ_j w_ij g(f_j)
  (the original's "row softmax, multiply by the mask, L1-renormalise" is exactly this masked softmax)
* P_future   34 → 1024 → 512 → 256 → 2·(pred_len − 1)             way points; Ĝ is appended last

Coordinates (original preprocessing): each trajectory is shifted so that its first observed point is
the origin and multiplied by ``data_scale``; ``initial_pos`` p₀ is the *absolute* last observed
position divided by ``initial_pos_divisor`` (1000 in the original, where it only feeds the pooling).
Outputs are mapped back to world metres.

Loss (paper Eq. 4, λ₁ = λ₂ = 1): ``MSE(Ĝ, G) + kld_weight·KL + future_weight·MSE(way points)``, the
MSEs in scaled units and averaged as ``nn.MSELoss`` does. The paper's KL is the expectation per
sample: here it is summed over the 16 latent dimensions and **averaged over agents**. The official
code sums it over the whole batch of up to 512 people (so it dominates the loss); ``faithful=True``
restores that sum.

Sampling: z ~ N(0, σ_T² I) with the truncation trick's σ_T = ``sigma_sample`` (1.3 for N = 20, paper
§3.1); N = 1 decodes z = 0, the prior's mode, so ``predict(batch, 1)`` is deterministic. Each of the
K samples is decoded with the social pooling over the *same* sample's endpoints of the neighbours.
The official test script instead picks each agent's best endpoint with the ground truth first and
pools over those; a model cannot see the future in ``predict``, so the endpoint-selected protocol is
applied afterwards by :mod:`loki_exp.metrics` (``system.protocol=endpoint``).

Departures from the official code, all made so that the model runs on any SceneBatch:
* social mask: same scene (``batch.scene``) and a minimum distance over the *observed* frames where
  both agents are valid ≤ ``social_radius`` metres (the original compares whole 20-frame tracks in
  pixels, 100 px on SDD, which looks into the future); agents of different scenes never interact;
* missing observed frames (LOKI context agents) are filled with the nearest earlier valid position
  (the first valid one before it appears), so garbage at invalid frames never reaches the network;
* the loss uses ``has_loss`` agents only; context agents without a future take a prior sample
  z ~ N(0, I) for their endpoint during training, so that they still take part in the pooling;
* time-reversed copies of the fully observed tracks double the training agents in ``loss``
  (``reverse_augment``, the original doubles its training set the same way);
* float32 instead of the original's float64.
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import Tensor
from torch_geometric.utils import scatter, softmax

from loki_exp.data.batch import Forecast, SceneBatch
from loki_exp.models.agent_graph import disjoint_copies, scene_pairs
from loki_exp.models.base import ForecastModel
from loki_exp.models.goal_cvae import GoalCVAE
from loki_exp.models.layers import mlp, rows


def fill_invalid_frames(pos: Tensor, valid: Tensor) -> Tensor:
    """Positions [A, T, 2] with each invalid frame replaced by the last valid one before it.

    Frames before an agent's first valid frame take that first valid position. Every agent has at
    least one valid frame (a SceneBatch invariant, checked where the batch is made).
    """
    steps = torch.arange(pos.shape[1], device=pos.device).expand_as(valid)
    last_valid = torch.where(valid, steps, -1).cummax(dim=1).values
    first_valid = torch.where(valid, steps, pos.shape[1]).min(dim=1, keepdim=True).values
    source = torch.where(last_valid < 0, first_valid, last_valid)
    return pos.gather(1, source[..., None].expand_as(pos))


def social_mask_edges(obs_pos: Tensor, obs_valid: Tensor, scene: Tensor, radius: float) -> Tensor:
    """[2, E] (sender, receiver) edges of PECNet's social mask; every agent keeps its self edge.

    Two agents of the same scene are neighbours when they come within ``radius`` at some observed
    frame where both are valid.
    """
    receiver, sender = scene_pairs(scene, include_self=True)
    both = obs_valid[sender] & obs_valid[receiver]
    dist = (obs_pos[sender] - obs_pos[receiver]).norm(dim=-1).masked_fill(~both, float("inf"))
    keep = (dist.min(dim=1).values <= radius) | (sender == receiver)
    return torch.stack([sender[keep], receiver[keep]])


class PECNet(ForecastModel):
    """Endpoint CVAE + social non-local pooling + way-point MLP; see the module docstring."""

    def __init__(
        self,
        obs_len: int,
        pred_len: int,
        feature_dim: int = 16,
        past_hidden: Sequence[int] = (512, 256),
        destination_sizes: Sequence[int] = (2, 8, 16, 16),
        latent_hidden: Sequence[int] = (8, 50),
        latent_dim: int = 16,
        endpoint_decoder_hidden: Sequence[int] = (1024, 512, 1024),
        nonlocal_hidden: Sequence[int] = (256, 128, 64),
        nonlocal_dim: int = 128,
        nonlocal_rounds: int = 3,
        predictor_hidden: Sequence[int] = (1024, 512, 256),
        social_radius: float = 5.0,
        data_scale: float = 170.0,
        initial_pos_divisor: float = 1000.0,
        sigma_sample: float = 1.3,
        kld_weight: float = 1.0,
        future_weight: float = 1.0,
        reverse_augment: bool = True,
        faithful: bool = False,
    ) -> None:
        super().__init__()
        if obs_len < 1 or pred_len < 2:
            raise ValueError(f"PECNet needs obs_len >= 1 and pred_len >= 2, got {obs_len}, {pred_len}")
        self.obs_len, self.pred_len = obs_len, pred_len
        self.social_radius, self.data_scale = social_radius, data_scale
        self.initial_pos_divisor, self.sigma_sample = initial_pos_divisor, sigma_sample
        self.kld_weight, self.future_weight = kld_weight, future_weight
        self.reverse_augment, self.faithful = reverse_augment, faithful
        self.nonlocal_rounds = nonlocal_rounds
        dest_dim = destination_sizes[-1]
        pool_dim = feature_dim + dest_dim + 2  # [f_p, E_dest(Ĝ), p₀] = 34
        self.encoder_past = mlp([2 * obs_len, *past_hidden, feature_dim])
        self.endpoint_cvae = GoalCVAE(
            destination_sizes=destination_sizes,
            latent_sizes=[feature_dim + dest_dim, *latent_hidden, 2 * latent_dim],
            decoder_sizes=[feature_dim + latent_dim, *endpoint_decoder_hidden, destination_sizes[0]],
        )
        self.nonlocal_theta = mlp([pool_dim, *nonlocal_hidden, nonlocal_dim])
        self.nonlocal_phi = mlp([pool_dim, *nonlocal_hidden, nonlocal_dim])
        self.nonlocal_g = mlp([pool_dim, *nonlocal_hidden, pool_dim])
        self.predictor = mlp([pool_dim, *predictor_hidden, 2 * (pred_len - 1)])

    # ------------------------------------------------------------------------------ geometry
    def _normalise(self, obs_pos: Tensor, obs_valid: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """(flattened scaled past [A, 2·T_obs], origin [A, 2], initial_pos [A, 2])."""
        filled = fill_invalid_frames(obs_pos, obs_valid)
        origin = filled[:, 0]
        past = (filled - origin[:, None]) * self.data_scale
        initial_pos = obs_pos[:, -1] / self.initial_pos_divisor
        return past.flatten(1), origin, initial_pos

    # ------------------------------------------------------------------------------ network
    def _social_pool(self, features: Tensor, edges: Tensor) -> Tensor:
        """``nonlocal_rounds`` rounds of masked non-local attention with a residual."""
        sender, receiver = edges
        for _ in range(self.nonlocal_rounds):
            score = (rows(self.nonlocal_theta(features), receiver) * rows(self.nonlocal_phi(features), sender)).sum(-1)
            weight = softmax(score, receiver, num_nodes=features.shape[0])
            pooled = scatter(weight[:, None] * rows(self.nonlocal_g(features), sender), receiver, 0, features.shape[0])
            features = features + pooled
        return features

    def _way_points(self, past_feat: Tensor, endpoint: Tensor, initial_pos: Tensor, edges: Tensor) -> Tensor:
        """P_future on the pooled [f_p, E_dest(Ĝ), p₀]: the pred_len − 1 way points [A, T_fut − 1, 2]."""
        features = torch.cat([past_feat, self.endpoint_cvae.encode_destination(endpoint), initial_pos], dim=-1)
        return self.predictor(self._social_pool(features, edges)).view(-1, self.pred_len - 1, 2)

    # ------------------------------------------------------------------------------ interface
    def loss(self, batch: SceneBatch) -> dict[str, Tensor]:
        terms = self._loss_terms(batch.obs_pos, batch.obs_valid, batch.fut_pos, batch.scene, batch.has_loss)
        if self.reverse_augment:
            reversed_terms = self._loss_terms(*_time_reversed(batch))
            terms = {k: 0.5 * (terms[k] + reversed_terms[k]) for k in terms}
        terms["total"] = terms["endpoint"] + self.kld_weight * terms["kld"] + self.future_weight * terms["future"]
        return terms

    def _loss_terms(
        self, obs_pos: Tensor, obs_valid: Tensor, fut_pos: Tensor, scene: Tensor, has_loss: Tensor
    ) -> dict[str, Tensor]:
        """Endpoint MSE, KL and way-point MSE of one (possibly time-reversed) set of agents."""
        if not bool(has_loss.any()):
            zero = obs_pos.new_zeros(())
            return {"endpoint": zero, "kld": zero, "future": zero}
        past, origin, initial_pos = self._normalise(obs_pos, obs_valid)
        future = (fut_pos - origin[:, None]) * self.data_scale
        past_feat = self.encoder_past(past)
        mu, logvar = self.endpoint_cvae.posterior(past_feat, future[:, -1])
        noise = torch.randn_like(mu)
        # reparameterised posterior sample; agents without a future take a prior sample for the pooling
        z = torch.where(has_loss[:, None], mu + torch.exp(0.5 * logvar) * noise, noise)
        endpoint = self.endpoint_cvae.decode(past_feat, z)
        edges = social_mask_edges(obs_pos, obs_valid, scene, self.social_radius)
        way_points = self._way_points(past_feat, endpoint, initial_pos, edges)
        kld = GoalCVAE.kl_divergence(mu[has_loss], logvar[has_loss])
        return {
            "endpoint": (endpoint[has_loss] - future[has_loss, -1]).pow(2).mean(),
            "kld": kld.sum() if self.faithful else kld.mean(),
            "future": (way_points[has_loss] - future[has_loss, :-1]).pow(2).mean(),
        }

    @torch.no_grad()
    def predict(self, batch: SceneBatch, num_samples: int) -> Forecast:
        past, origin, initial_pos = self._normalise(batch.obs_pos, batch.obs_valid)
        past_feat = self.encoder_past(past)
        sigma = 0.0 if num_samples == 1 else self.sigma_sample
        endpoints = self.endpoint_cvae.sample(past_feat, num_samples, sigma)  # [K, A, 2]
        num_agents = batch.num_agents
        edges = social_mask_edges(batch.obs_pos, batch.obs_valid, batch.scene, self.social_radius)
        edges_k = disjoint_copies(edges, num_samples, num_agents)  # the K samples decoded in one pass
        way_points = self._way_points(
            past_feat.repeat(num_samples, 1), endpoints.flatten(0, 1), initial_pos.repeat(num_samples, 1), edges_k
        ).view(num_samples, num_agents, self.pred_len - 1, 2)
        scaled = torch.cat([way_points, endpoints[:, :, None]], dim=2)
        return Forecast(traj=scaled / self.data_scale + origin[None, :, None])


def _time_reversed(batch: SceneBatch) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
    """(obs_pos, obs_valid, fut_pos, scene, has_loss) of the time-reversed fully observed targets.

    The whole T_obs + T_fut track is reversed and split again at T_obs, so the reversed past is the
    end of the real future; only agents with every frame valid can be reversed.
    """
    full = batch.has_loss & batch.obs_valid.all(dim=1) & batch.fut_valid.all(dim=1)
    track = torch.cat([batch.obs_pos[full], batch.fut_pos[full]], dim=1).flip(1)
    t_obs = batch.t_obs
    obs_valid = torch.ones(track.shape[0], t_obs, dtype=torch.bool, device=track.device)
    return track[:, :t_obs], obs_valid, track[:, t_obs:], batch.scene[full], full[full]
