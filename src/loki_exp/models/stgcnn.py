"""Social-STGCNN (Mohamed et al., CVPR 2020): a spatio-temporal graph CNN over each window.

Per observed step t the window is a graph G_t = (V_t, A_t): node features are displacements
v_i^t = p_i^t - p_i^{t-1} (0 at the first step) and the kernel is

    a_ij^t = 1 / ||v_i^t - v_j^t||   (0 when the norm is 0),   a_ii^t = 1,

replaced by its normalised Laplacian  L_t = D^-1/2 (D - A_t) D^-1/2  (D = row sums of A_t): this
``velocity_laplacian`` graph is what the official code builds (with networkx) and what the
published numbers come from. ``position_adjacency`` is the paper's text instead: inverse distance of
positions and the normalised adjacency D^-1/2 (A + I) D^-1/2.

Network (paper Fig. 2; n_stgcnn = 1, n_txpcnn = 5, 7,563 parameters as the original):

    ST-GCN block   2 -> 5 channels: Conv 1x1, aggregate x_t <- L_t x_t, BN, PReLU,
                   temporal Conv (3 x 1), BN, Dropout, + residual (Conv 1x1, BN), PReLU
    TXP-CNN        time as channels: Conv (T_obs -> T_fut, 3x3) + PReLU,
                   (n_txpcnn - 1) x [Conv (T_fut -> T_fut, 3x3) + PReLU + skip], output Conv 3x3
    head           5 channels per (t, agent): mu_x, mu_y, log sigma_x, log sigma_y, tanh^-1 rho

The 3x3 TXP kernels span (feature, node) as in the original, whose second axis is the window's
pedestrians in id order: :class:`NodeAxisConv` reproduces that on a batch by taking each agent's
previous and next agent *of the same scene* (zero padding at scene ends).

Loss: the mean bivariate-Gaussian NLL of the future displacements, per window then averaged over
windows. At test K samples are drawn independently per step and agent and summed from the last
observed position; N = 1 returns the mean.

``faithful=True`` reproduces the official code's quirks that change numbers (reference §4):
the channel/time ``view`` where a permute was meant (before and after TXP-CNN), the TXP loop that
skips its last residual layer (it exists but is never called), and the pdf clamp at 1e-20 in the
NLL. ``norm_per_window=True`` reproduces the BatchNorm of the original's one-window forward passes
on a batch (:class:`WindowBatchNorm`: statistics of each window, running statistics updated window
after window). Not reproduced: the zero loss of every 128th window of that loop.

Beyond the paper (pedestrians only): ``vehicle_scale`` / ``pedestrian_scale`` are the metres per
model unit of each agent type's displacements, in and out (the NLL in units differs from the one in
metres by a constant per agent); the graph weights stay in metres. 1 / 1 is the paper; on
LOKI-format data a pedestrian unit of 0.25 m traded vehicles for pedestrians and is left off
(docs/baselines_synth.md). ``cv_base=True`` centres each step's Gaussian on the constant-velocity
displacement (the mean of the last ``cv_k_vehicle`` / ``cv_k_pedestrian`` observed displacements, as
``model=cv`` and EvolveGraph's start): the network predicts the offset from it, in the NLL and in the
samples; false is the paper, which predicts the displacements themselves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from loki_exp.data.batch import Forecast, SceneBatch
from loki_exp.models.base import ForecastModel
from loki_exp.models.layers import rows
from loki_exp.data.kinematics import masked_displacements
from loki_exp.models.agent_frame import type_units
from loki_exp.models.agent_graph import scene_pairs
from loki_exp.models.cv import ConstantVelocity

GRAPHS = ("velocity_laplacian", "position_adjacency")


@dataclass
class WindowGraph:
    """Per-step sparse graph operator of a batch: L_t[i, i] = ``self_weight`` and, for each
    same-scene pair p = (i, j), L_t[i, j] = ``pair_weight[p]``. Shapes [A, T], [P], [P], [P, T]."""

    self_weight: Tensor
    receiver: Tensor
    sender: Tensor
    pair_weight: Tensor

    def aggregate(self, x: Tensor) -> Tensor:
        """x [A, C, T] -> (L_t x_t) for every t, i.e. the einsum ``nctv,tvw->nctw`` of the original."""
        out = self.self_weight[:, None, :] * x
        return out.index_add(0, self.receiver, self.pair_weight[:, None, :] * rows(x, self.sender))


def window_graph(disp: Tensor, pos: Tensor, valid: Tensor, scene: Tensor, graph: str) -> WindowGraph:
    """The normalised graph of every observed step; agents missing at a step have no edges there."""
    if graph not in GRAPHS:
        raise ValueError(f"unknown Social-STGCNN graph {graph!r}; expected one of {GRAPHS}")
    node = disp if graph == "velocity_laplacian" else pos
    receiver, sender = scene_pairs(scene)
    dist = torch.linalg.vector_norm(node[receiver] - node[sender], dim=-1)  # [P, T]
    connected = valid[receiver] & valid[sender] & (dist > 0)
    weight = torch.where(connected, 1.0 / dist.clamp_min(1e-12), torch.zeros_like(dist))
    degree = torch.ones_like(valid, dtype=disp.dtype).index_add(0, receiver, weight)  # self loop a_ii = 1
    norm = torch.rsqrt(degree[receiver] * degree[sender])
    if graph == "velocity_laplacian":  # D^-1/2 (D - A) D^-1/2
        return WindowGraph((degree - 1.0) / degree, receiver, sender, -weight * norm)
    return WindowGraph(1.0 / degree, receiver, sender, weight * norm)  # D^-1/2 (A + I) D^-1/2


class WindowBatchNorm(nn.BatchNorm1d):
    """BatchNorm1d over [A, C, T] whose training statistics are those of each window (scene) alone.

    The original trains on one window per forward pass, so each window is normalised by its own
    mean and variance (over its agents and steps) and the running statistics take one momentum
    update per window. Here the windows of a batch are normalised separately and the running
    statistics get the same sequence of updates, in scene order, in closed form:
    r <- (1 - m)^S r + sum_k m (1 - m)^(S - k) s_k. In eval mode it is a plain BatchNorm1d.
    ``per_window=False`` is plain BatchNorm1d over the whole batch.
    """

    def __init__(self, num_features: int, per_window: bool = False) -> None:
        super().__init__(num_features)
        self.per_window = per_window

    def forward(self, x: Tensor, scene: Tensor | None = None) -> Tensor:
        if not (self.training and self.per_window) or scene is None:
            return super().forward(x)
        num_scenes = int(scene.max()) + 1
        count = torch.bincount(scene, minlength=num_scenes).to(x.dtype) * x.shape[2]  # values per window
        present = count > 0
        count = count.clamp_min(1)[:, None]
        mean = torch.zeros(num_scenes, x.shape[1], dtype=x.dtype, device=x.device).index_add(0, scene, x.sum(2)) / count
        centred = x - rows(mean, scene)[..., None]
        var = torch.zeros_like(mean).index_add(0, scene, (centred**2).sum(2)) / count  # biased, as BatchNorm
        out = centred * torch.rsqrt(rows(var, scene)[..., None] + self.eps)
        out = out * self.weight[None, :, None] + self.bias[None, :, None]
        with torch.no_grad():
            mean, unbiased = mean[present], (var * count / (count - 1).clamp_min(1))[present]
            updates = mean.shape[0]
            weight = self.momentum * (1 - self.momentum) ** torch.arange(
                updates - 1, -1, -1, dtype=x.dtype, device=x.device)[:, None]
            keep = (1 - self.momentum) ** updates
            self.running_mean.mul_(keep).add_((weight * mean).sum(0))
            self.running_var.mul_(keep).add_((weight * unbiased).sum(0))
            self.num_batches_tracked.add_(updates)
        return out


class STGCNBlock(nn.Module):
    """Spatial graph conv then temporal conv, with a residual branch (features [A, C, T])."""

    def __init__(self, c_in: int, c_out: int, kernel_t: int = 3, dropout: float = 0.0,
                 norm_per_window: bool = False) -> None:
        super().__init__()
        self.gcn = nn.Conv1d(c_in, c_out, 1)
        self.norm_in = WindowBatchNorm(c_out, norm_per_window)
        self.act = nn.PReLU()
        self.tcn = nn.Conv1d(c_out, c_out, kernel_t, padding=kernel_t // 2)
        self.norm_out = WindowBatchNorm(c_out, norm_per_window)
        self.dropout = nn.Dropout(dropout)
        self.has_residual_conv = c_in != c_out
        if self.has_residual_conv:
            self.residual = nn.Conv1d(c_in, c_out, 1)
            self.residual_norm = WindowBatchNorm(c_out, norm_per_window)
        self.out = nn.PReLU()

    def forward(self, x: Tensor, graph: WindowGraph, scene: Tensor) -> Tensor:
        h = self.act(self.norm_in(graph.aggregate(self.gcn(x)), scene))
        h = self.dropout(self.norm_out(self.tcn(h), scene))
        skip = self.residual_norm(self.residual(x), scene) if self.has_residual_conv else x
        return self.out(h + skip)


class NodeAxisConv(nn.Module):
    """A k x 3 Conv2d over (feature, node) on [A, C_in, F], with nodes ordered within each scene."""

    def __init__(self, c_in: int, c_out: int, kernel: int = 3) -> None:
        super().__init__()
        self.conv = nn.Conv2d(c_in, c_out, (kernel, 3), padding=(kernel // 2, 0))

    def forward(self, x: Tensor, scene: Tensor) -> Tensor:
        same = scene[1:] == scene[:-1]  # agent k and k+1 are neighbours on the node axis
        zero = torch.zeros_like(x[:1])
        prev = torch.cat([zero, x[:-1] * same[:, None, None]])
        nxt = torch.cat([x[1:] * same[:, None, None], zero])
        return self.conv(torch.stack([prev, x, nxt], dim=-1)).squeeze(-1)


class SocialSTGCNN(ForecastModel):
    """Social-STGCNN over any SceneBatch (every agent of a scene is a node of its graph)."""

    def __init__(
        self,
        obs_len: int = 8,
        pred_len: int = 12,
        hidden: int = 5,
        n_stgcnn: int = 1,
        n_txpcnn: int = 5,
        kernel_t: int = 3,
        graph: str = "velocity_laplacian",
        faithful: bool = False,
        norm_per_window: bool = False,
        vehicle_scale: float = 1.0,
        pedestrian_scale: float = 1.0,
        cv_base: bool = False,
        cv_k_vehicle: int = 1,
        cv_k_pedestrian: int = 5,
    ) -> None:
        super().__init__()
        if graph not in GRAPHS:
            raise ValueError(f"unknown Social-STGCNN graph {graph!r}; expected one of {GRAPHS}")
        self.obs_len, self.pred_len, self.hidden = obs_len, pred_len, hidden
        self.graph, self.faithful = graph, faithful
        self.vehicle_scale, self.pedestrian_scale = vehicle_scale, pedestrian_scale
        self.base_velocity = ConstantVelocity(cv_k_vehicle, cv_k_pedestrian) if cv_base else None
        self.st_gcns = nn.ModuleList(
            [STGCNBlock(2 if k == 0 else hidden, hidden, kernel_t, norm_per_window=norm_per_window)
             for k in range(n_stgcnn)]
        )
        self.tpcnns = nn.ModuleList([NodeAxisConv(obs_len if k == 0 else pred_len, pred_len) for k in range(n_txpcnn)])
        self.prelus = nn.ModuleList([nn.PReLU() for _ in range(n_txpcnn)])
        self.tpcnn_output = NodeAxisConv(pred_len, pred_len)
        # the official loop runs k = 1 .. n_txpcnn - 2, so its last residual layer is never called
        self.num_residual = n_txpcnn - 2 if faithful else n_txpcnn - 1

    def _check_lengths(self, batch: SceneBatch) -> None:
        if (batch.t_obs, batch.t_fut) != (self.obs_len, self.pred_len):
            raise ValueError(
                f"Social-STGCNN built for {self.obs_len} observed / {self.pred_len} future frames got a batch with "
                f"{batch.t_obs} / {batch.t_fut}; set model.obs_len and model.pred_len from the data config"
            )

    def units(self, batch: SceneBatch) -> Tensor:
        """[A, 1, 1] metres per model unit of each agent (its type's scale): displacements in and out."""
        return type_units(batch.agent_type, self.vehicle_scale, self.pedestrian_scale, batch.obs_pos.dtype)[:, None, None]

    def base_displacement(self, batch: SceneBatch) -> Tensor:
        """[A, 1, 2] metres per frame each step's Gaussian is centred on: the constant-velocity
        displacement with ``cv_base``, else 0 (the paper)."""
        if self.base_velocity is None:
            return batch.obs_pos.new_zeros(batch.num_agents, 1, 2)
        return self.base_velocity.displacement(batch)[:, None]

    def forward(self, batch: SceneBatch) -> Tensor:
        """[A, T_fut, 5] raw Gaussian parameters of every agent's future displacements, in its units."""
        self._check_lengths(batch)
        disp, disp_valid = masked_displacements(batch.obs_pos, batch.obs_valid)
        pos = torch.where(batch.obs_valid[..., None], batch.obs_pos, torch.zeros_like(batch.obs_pos))
        graph = window_graph(disp, pos, disp_valid if self.graph == "velocity_laplacian" else batch.obs_valid,
                             batch.scene, self.graph)
        x = (disp / self.units(batch)).transpose(1, 2)  # [A, 2, T_obs]
        for block in self.st_gcns:
            x = block(x, graph, batch.scene)
        num_agents = x.shape[0]
        # TXP-CNN takes time as channels: [A, T_obs, C]
        x = x.reshape(num_agents, self.obs_len, self.hidden) if self.faithful else x.transpose(1, 2)
        x = self.prelus[0](self.tpcnns[0](x, batch.scene))
        for k in range(1, 1 + self.num_residual):
            x = self.prelus[k](self.tpcnns[k](x, batch.scene)) + x
        x = self.tpcnn_output(x, batch.scene)  # [A, T_fut, C]
        return x.reshape(num_agents, self.hidden, self.pred_len).transpose(1, 2) if self.faithful else x

    def loss(self, batch: SceneBatch) -> dict[str, Tensor]:
        """Bivariate-Gaussian NLL of the future displacements: mean per window, then over windows."""
        params = self(batch)
        target, target_valid = masked_displacements(
            batch.fut_pos, batch.fut_valid, batch.last_obs_pos, torch.ones_like(batch.fut_valid[:, 0])
        )
        mask = (target_valid & batch.has_loss[:, None]).to(params.dtype)
        offset = (target - self.base_displacement(batch)) / self.units(batch)
        nll = bivariate_nll(params, offset, clamp_pdf=self.faithful) * mask
        per_scene = torch.zeros(batch.num_scenes, dtype=params.dtype).index_add(0, batch.scene, nll.sum(1))
        count = torch.zeros(batch.num_scenes, dtype=params.dtype).index_add(0, batch.scene, mask.sum(1))
        scored = count > 0
        total = (per_scene[scored] / count[scored]).mean() if scored.any() else params.sum() * 0.0
        return {"total": total, "nll": total.detach()}

    @torch.no_grad()
    def predict(self, batch: SceneBatch, num_samples: int) -> Forecast:
        """K samples per step (independent across steps, as the original); the mean for K = 1."""
        params = self(batch)
        mu = params[..., :2]
        if num_samples == 1:
            disp = mu[None]
        else:
            sx, sy, rho = params[..., 2].exp(), params[..., 3].exp(), params[..., 4].tanh()
            eps = torch.randn((num_samples,) + mu.shape, dtype=mu.dtype, device=mu.device)
            dx = sx * eps[..., 0]
            dy = sy * (rho * eps[..., 0] + torch.sqrt(1 - rho**2) * eps[..., 1])
            disp = mu[None] + torch.stack([dx, dy], dim=-1)
        disp = disp * self.units(batch) + self.base_displacement(batch)
        return Forecast(traj=batch.last_obs_pos[None, :, None] + torch.cumsum(disp, dim=2))


def bivariate_nll(params: Tensor, target: Tensor, clamp_pdf: bool = False) -> Tensor:
    """-log N(target; mu, Sigma) per (agent, step), Sigma from (log sigma_x, log sigma_y, tanh^-1 rho).

    ``clamp_pdf`` evaluates it as the original: pdf in linear space clamped at 1e-20 (its gradient
    vanishes beyond that); otherwise in log space.
    """
    dx, dy = target[..., 0] - params[..., 0], target[..., 1] - params[..., 1]
    log_sx, log_sy = params[..., 2], params[..., 3]
    rho = params[..., 4].tanh()
    one_minus_rho2 = (1 - rho**2).clamp_min(1e-6)
    z = (dx / log_sx.exp()) ** 2 + (dy / log_sy.exp()) ** 2 - 2 * rho * dx * dy / (log_sx + log_sy).exp()
    log_pdf = -z / (2 * one_minus_rho2) - math.log(2 * math.pi) - log_sx - log_sy - 0.5 * torch.log(one_minus_rho2)
    if clamp_pdf:
        return -torch.log(torch.exp(log_pdf).clamp_min(1e-20))
    return -log_pdf
