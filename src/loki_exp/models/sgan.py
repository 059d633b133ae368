"""Social GAN (Gupta et al., CVPR 2018): an LSTM encoder-decoder GAN with social pooling.

Generator G (paper §3.2-3.4, Fig. 2):

    e_i^t  = phi(p_i^t - p_i^{t-1}; W_ee)                     Linear 2 -> emb, no activation
    h_ei   = LSTM(e_i^1..T_obs; W_encoder)                      final hidden state, h0 = 0
    P_i    = max_j MLP([phi(p_j - p_i; W_pe), h_ej])            pooling module: [emb + h_e, 512, bottleneck]
    c_i    = MLP([h_ei, P_i])                                   context: [h_e + bottleneck, mlp, h_d - noise]
    h_di^0 = [c_i, z],  z ~ N(0, I)                             one z per window ("global") or per agent
    h_di^t = LSTM(phi(Δp_i^{t-1}; W_ed), h_di^{t-1});   Δp_i^t = Linear(h_di^t; W_hd -> 2)

Positions are the last observed one plus the cumulative displacements; the decoder's first input
is the last observed displacement. Discriminator D ("local"): a separate encoder LSTM over the
whole observed + future displacement sequence, then MLP [h_d, mlp, 1] to a real/fake logit.

Losses (§3.3, §3.5): the GAN loss (binary cross-entropy on logits) plus the variety loss

    L_variety = min_k  sum_i ||Y_i - Y_hat_i^(k)||^2 / (n_peds * T_fut)    per window, over k samples

(the k samples share the window's min, as the original: a joint, scene-level best-of-k).
Training alternates ``d_steps`` discriminator batches and ``g_steps`` generator batches, each
consuming its own batch, through :meth:`SocialGAN.manual_training_step`.

``faithful=True`` reproduces the official code where it departs from the paper and changes numbers
(reference §3): a ReLU after the *last* layer of every MLP (so D's score and the context are >= 0),
the variety loss on displacements instead of positions and **summed** over the windows of a batch
(it scales with the batch size), and real-label smoothing U(0.7, 1.2) (the fake label stays 0).
Not reproduced: the 'global' discriminator and the Social-LSTM grid pooling ('spool').

Beyond the paper (pedestrians only): ``vehicle_scale`` / ``pedestrian_scale`` are the metres per
model unit of each agent type's displacements, which G and D read and write and the variety loss
compares (pooling stays in metres); 1 / 1 is the paper. On LOKI-format data a pedestrian unit of
0.25 m traded vehicles for pedestrians and is left off (docs/baselines_synth.md). ``cv_base=True``
adds the constant-velocity displacement (the mean of the last ``cv_k_vehicle`` / ``cv_k_pedestrian``
observed displacements, as ``model=cv`` and EvolveGraph's start) to every step the decoder writes,
so that W_hd predicts the offset from it; the decoder reads back the whole step. False is the paper.
``variety_by_type=True`` takes the variety loss's min per window and agent type, the groups of the
``joint`` protocol (:func:`loki_exp.metrics.joint_groups`), instead of per window. Validation,
seed 42, with the constant-velocity base, pedestrians / vehicles, N = 20 joint: 0.699 / 2.378 m
against the paper's loss's 0.615 / 2.554 m, N = 1 0.677 / 3.161 against 0.619 / 3.486 m: vehicles
better, pedestrians worse, left off (docs/baselines_synth.md).
"""

from __future__ import annotations

from typing import Callable

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.optim import Optimizer

from loki_exp.data.batch import Forecast, SceneBatch
from loki_exp.models.base import ForecastModel
from loki_exp.models.layers import mlp, rows
from loki_exp.data.kinematics import masked_displacements
from loki_exp.models.agent_frame import type_units
from loki_exp.metrics import joint_groups
from loki_exp.models.agent_graph import scene_pairs
from loki_exp.models.cv import ConstantVelocity

NOISE_MIX = ("global", "ped")


class TrajectoryEncoder(nn.Module):
    """Linear(2 -> emb) on displacements, LSTM(emb -> h); returns the final hidden state [A, h]."""

    def __init__(self, embedding_dim: int, h_dim: int) -> None:
        super().__init__()
        self.embed = nn.Linear(2, embedding_dim)
        self.lstm = nn.LSTM(embedding_dim, h_dim, batch_first=True)

    def forward(self, disp: Tensor) -> Tensor:
        _, (h, _) = self.lstm(self.embed(disp))
        return h[0]


class PoolHiddenNet(nn.Module):
    """P_i = max over j in i's scene (j = i included) of MLP([Linear(p_j - p_i), h_j])."""

    def __init__(self, embedding_dim: int, h_dim: int, bottleneck_dim: int, final_relu: bool) -> None:
        super().__init__()
        self.embed = nn.Linear(2, embedding_dim)
        self.mlp = mlp([embedding_dim + h_dim, 512, bottleneck_dim], final_activation=final_relu)

    def forward(self, h: Tensor, last_pos: Tensor, scene: Tensor) -> Tensor:
        receiver, sender = scene_pairs(scene, include_self=True)
        relative = rows(last_pos, sender) - rows(last_pos, receiver)
        feat = self.mlp(torch.cat([self.embed(relative), rows(h, sender)], dim=-1))
        pooled = feat.new_zeros(h.shape[0], feat.shape[-1])
        index = receiver[:, None].expand_as(feat)
        return pooled.scatter_reduce(0, index, feat, reduce="amax", include_self=False)


class Generator(nn.Module):
    """Encoder, optional pooling, context MLP + noise, LSTM decoder of displacements."""

    def __init__(
        self, embedding_dim: int, encoder_h_dim: int, decoder_h_dim: int, mlp_dim: int, bottleneck_dim: int,
        noise_dim: int, pooling: bool, final_relu: bool,
    ) -> None:
        super().__init__()
        if not 0 < noise_dim < decoder_h_dim:
            raise ValueError(f"noise_dim must be in (0, decoder_h_dim={decoder_h_dim}), got {noise_dim}")
        self.noise_dim = noise_dim
        self.encoder = TrajectoryEncoder(embedding_dim, encoder_h_dim)
        self.pool = PoolHiddenNet(embedding_dim, encoder_h_dim, bottleneck_dim, final_relu) if pooling else None
        context_in = encoder_h_dim + (bottleneck_dim if pooling else 0)
        self.context = mlp([context_in, mlp_dim, decoder_h_dim - noise_dim], final_activation=final_relu)
        self.decoder_embed = nn.Linear(2, embedding_dim)
        self.decoder = nn.LSTMCell(embedding_dim, decoder_h_dim)
        self.hidden2pos = nn.Linear(decoder_h_dim, 2)

    def forward(self, obs_disp: Tensor, last_pos: Tensor, scene: Tensor, noise: Tensor, pred_len: int,
                base: Tensor | None = None) -> Tensor:
        """Future displacements [K, A, pred_len, 2]; ``noise`` is [K, A, noise_dim] (one draw per
        sample); ``base`` [A, 2], if given, is added to every step W_hd writes."""
        h = self.encoder(obs_disp)
        if self.pool is not None:
            h = torch.cat([h, self.pool(h, last_pos, scene)], dim=-1)
        context = self.context(h)  # [A, h_d - noise]
        num_samples, num_agents = noise.shape[:2]
        hidden = torch.cat([context.expand(num_samples, -1, -1), noise], dim=-1).flatten(0, 1)
        cell = torch.zeros_like(hidden)
        step = obs_disp[:, -1].repeat(num_samples, 1)
        base = base.repeat(num_samples, 1) if base is not None else None
        out = []
        for _ in range(pred_len):
            hidden, cell = self.decoder(self.decoder_embed(step), (hidden, cell))
            step = self.hidden2pos(hidden)
            if base is not None:
                step = step + base
            out.append(step)
        return torch.stack(out, dim=1).view(num_samples, num_agents, pred_len, 2)


class Discriminator(nn.Module):
    """'local' discriminator: encoder over the full displacement sequence, MLP to one logit."""

    def __init__(self, embedding_dim: int, h_dim: int, mlp_dim: int, final_relu: bool) -> None:
        super().__init__()
        self.encoder = TrajectoryEncoder(embedding_dim, h_dim)
        self.classifier = mlp([h_dim, mlp_dim, 1], final_activation=final_relu)

    def forward(self, disp: Tensor) -> Tensor:
        return self.classifier(self.encoder(disp)).squeeze(-1)


class SocialGAN(ForecastModel):
    """S-GAN ("SGAN-kV-N"): ``pooling`` on is S-GAN-P, off is S-GAN; best-of-``best_k`` variety loss."""

    manual_optimization = True

    def __init__(
        self,
        pooling: bool = True,
        embedding_dim: int = 16,
        encoder_h_dim: int = 16,
        decoder_h_dim: int = 32,
        encoder_h_dim_d: int = 64,
        mlp_dim: int = 64,
        bottleneck_dim: int = 32,
        noise_dim: int = 8,
        noise_mix: str = "global",
        best_k: int = 20,
        l2_weight: float = 1.0,
        d_steps: int = 2,
        g_steps: int = 1,
        clip_g: float = 1.5,
        clip_d: float = 0.0,
        faithful: bool = False,
        vehicle_scale: float = 1.0,
        pedestrian_scale: float = 1.0,
        cv_base: bool = False,
        cv_k_vehicle: int = 1,
        cv_k_pedestrian: int = 5,
        variety_by_type: bool = False,
    ) -> None:
        super().__init__()
        if noise_mix not in NOISE_MIX:
            raise ValueError(f"noise_mix must be one of {NOISE_MIX}, got {noise_mix!r}")
        self.generator = Generator(
            embedding_dim, encoder_h_dim, decoder_h_dim, mlp_dim, bottleneck_dim, noise_dim, pooling, faithful
        )
        self.discriminator = Discriminator(embedding_dim, encoder_h_dim_d, mlp_dim, faithful)
        self.noise_mix, self.best_k, self.l2_weight = noise_mix, best_k, l2_weight
        self.variety_by_type = variety_by_type
        self.d_steps, self.g_steps, self.clip_g, self.clip_d = d_steps, g_steps, clip_g, clip_d
        self.faithful = faithful
        self.vehicle_scale, self.pedestrian_scale = vehicle_scale, pedestrian_scale
        self.base_velocity = ConstantVelocity(cv_k_vehicle, cv_k_pedestrian) if cv_base else None
        self.register_buffer("batches_seen", torch.zeros((), dtype=torch.long))  # D/G phase survives resume
        for module in self.modules():  # the original's init_weights: Kaiming-normal Linear weights
            if isinstance(module, nn.Linear):
                nn.init.kaiming_normal_(module.weight)

    # ------------------------------------------------------------------------------ generation
    def _noise(self, batch: SceneBatch, num_samples: int, zero: bool = False) -> Tensor:
        rows = batch.num_scenes if self.noise_mix == "global" else batch.num_agents
        shape = (num_samples, rows, self.generator.noise_dim)
        z = batch.obs_pos.new_zeros(shape) if zero else torch.randn(shape, device=batch.obs_pos.device)
        return z[:, batch.scene] if self.noise_mix == "global" else z

    def units(self, batch: SceneBatch) -> Tensor:
        """[A, 1, 1] metres per model unit of each agent (its type's scale): the displacements G
        and D read and write, and the variety loss, are in these units (pooling stays in metres)."""
        return type_units(batch.agent_type, self.vehicle_scale, self.pedestrian_scale, batch.obs_pos.dtype)[:, None, None]

    def _observed(self, batch: SceneBatch) -> Tensor:
        """Observed displacements [A, T_obs, 2] in model units."""
        return masked_displacements(batch.obs_pos, batch.obs_valid)[0] / self.units(batch)

    def _generate(self, batch: SceneBatch, noise: Tensor) -> Tensor:
        base = None if self.base_velocity is None else self.base_velocity.displacement(batch) / self.units(batch)[:, 0]
        return self.generator(self._observed(batch), batch.last_obs_pos, batch.scene, noise, batch.t_fut, base)

    def _targets(self, batch: SceneBatch) -> tuple[Tensor, Tensor, Tensor]:
        """(observed displacements, future displacements (model units), future mask of trained agents)."""
        always = torch.ones_like(batch.fut_valid[:, 0])
        fut_disp, fut_disp_valid = masked_displacements(batch.fut_pos, batch.fut_valid, batch.last_obs_pos, always)
        mask = fut_disp_valid & batch.fut_valid & batch.has_loss[:, None]
        return self._observed(batch), fut_disp / self.units(batch), mask

    @torch.no_grad()
    def predict(self, batch: SceneBatch, num_samples: int) -> Forecast:
        """K samples of z; N = 1 uses z = 0, the mode of the noise prior."""
        disp = self._generate(batch, self._noise(batch, num_samples, zero=num_samples == 1)) * self.units(batch)
        return Forecast(traj=batch.last_obs_pos[None, :, None] + torch.cumsum(disp, dim=2))

    # ------------------------------------------------------------------------------ losses
    def variety_loss(self, batch: SceneBatch, pred_disp: Tensor, fut_disp: Tensor, mask: Tensor) -> Tensor:
        """min over the k samples of each window's summed squared error / (its agents x steps);
        with ``variety_by_type`` a window's vehicles and pedestrians are two groups, as the
        ``joint`` protocol scores them."""
        if self.faithful:
            pred, target = pred_disp, fut_disp
        else:  # the paper's loss on positions (offsets from the last observed position)
            pred = torch.cumsum(pred_disp, dim=2)
            target = (batch.fut_pos - batch.last_obs_pos[:, None]) / self.units(batch)
            mask = batch.fut_valid & batch.has_loss[:, None]
        weight = mask.to(pred.dtype)
        err = (((pred - target[None]) ** 2).sum(-1) * weight).sum(-1)  # [K, A]
        group, num_groups = joint_groups(batch) if self.variety_by_type else (batch.scene, batch.num_scenes)
        per_group = err.new_zeros(err.shape[0], num_groups).index_add(1, group, err)
        count = weight.new_zeros(num_groups).index_add(0, group, weight.sum(-1))
        scored = count > 0
        best = per_group.min(dim=0).values[scored] / count[scored]
        if not scored.any():
            return pred.sum() * 0.0
        return best.sum() if self.faithful else best.mean()

    def _real_label(self, like: Tensor) -> Tensor:
        if self.faithful:  # one U(0.7, 1.2) draw per call, as the original
            return torch.full_like(like, float(torch.empty(()).uniform_(0.7, 1.2)))
        return torch.ones_like(like)

    def _scores(self, obs_disp: Tensor, fut_disp: Tensor, scored: Tensor) -> Tensor:
        return self.discriminator(torch.cat([obs_disp[scored], fut_disp[scored]], dim=1))

    def generator_loss(self, batch: SceneBatch) -> dict[str, Tensor]:
        """l2_weight * variety loss over best_k samples + the adversarial loss of the last sample."""
        obs_disp, fut_disp, mask = self._targets(batch)
        pred_disp = self._generate(batch, self._noise(batch, self.best_k))
        variety = self.variety_loss(batch, pred_disp, fut_disp, mask)
        scored = batch.has_loss
        if scored.any():
            fake = self._scores(obs_disp, pred_disp[-1], scored)
            adversarial = F.binary_cross_entropy_with_logits(fake, self._real_label(fake))
        else:
            adversarial = pred_disp.sum() * 0.0
        total = self.l2_weight * variety + adversarial
        return {"total": total, "variety": variety.detach(), "g_adversarial": adversarial.detach()}

    def discriminator_loss(self, batch: SceneBatch) -> dict[str, Tensor]:
        """BCE of D on the real futures (label 1, or smoothed) and one generated sample (label 0)."""
        obs_disp, fut_disp, _ = self._targets(batch)
        scored = batch.has_loss
        if not scored.any():
            zero = sum(p.sum() for p in self.discriminator.parameters()) * 0.0
            return {"total": zero, "d_loss": zero.detach()}
        with torch.no_grad():
            fake_disp = self._generate(batch, self._noise(batch, 1))[0]
        real = self._scores(obs_disp, fut_disp, scored)
        fake = self._scores(obs_disp, fake_disp, scored)
        d_loss = F.binary_cross_entropy_with_logits(real, self._real_label(real)) + F.binary_cross_entropy_with_logits(
            fake, torch.zeros_like(fake)
        )
        return {"total": d_loss, "d_loss": d_loss.detach()}

    def loss(self, batch: SceneBatch) -> dict[str, Tensor]:
        """The generator's objective (what validation tracks)."""
        return self.generator_loss(batch)

    # ------------------------------------------------------------------------------ optimisation
    def optimizer_groups(self) -> dict[str, list[nn.Parameter]]:
        return {"generator": list(self.generator.parameters()), "discriminator": list(self.discriminator.parameters())}

    def manual_training_step(
        self, batch: SceneBatch, optimizers: dict[str, Optimizer], backward: Callable[[Tensor], None]
    ) -> dict[str, Tensor]:
        """Batch n updates D if n mod (d_steps + g_steps) < d_steps, else G (original train.py)."""
        d_phase = int(self.batches_seen) % (self.d_steps + self.g_steps) < self.d_steps
        self.batches_seen += 1
        name, module, clip = (
            ("discriminator", self.discriminator, self.clip_d) if d_phase else ("generator", self.generator, self.clip_g)
        )
        terms = self.discriminator_loss(batch) if d_phase else self.generator_loss(batch)
        optimizer = optimizers[name]
        optimizer.zero_grad()
        backward(terms["total"])
        if clip > 0:
            nn.utils.clip_grad_norm_(module.parameters(), clip)
        optimizer.step()
        return terms
