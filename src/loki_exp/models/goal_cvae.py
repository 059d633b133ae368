"""The endpoint CVAE of PECNet (Mangalam et al., ECCV 2020), LOKI's long-term goal proposal network.

For each agent, a condition vector c (the encoding of its own observed history) and, in training,
its ground-truth goal G (the endpoint, relative to the last observed position):

* destination encoder   E_d: G -> d
* latent encoder        E_l: [c, d] -> [mu, logvar]          (last width = 2 * latent_dim)
* decoder               D:   [c, z] -> G_hat,  z = mu + exp(logvar / 2) * eps   (training)
                                              z ~ N(0, sigma^2 I)               (test, truncation trick)

and the GPN loss of the paper, L_GPN = alpha_1 * KL(N(mu, sigma) || N(0, I)) + alpha_2 * ||G_hat - G||^2.

The layer widths are the tables' rows, passed in whole so that each model states its own table:
PECNet uses E_d 2→8→16→16, E_l 32→8→50→32, D 32→1024→512→1024→2 (condition 16); LOKI (supplement
Table "goal-proposal network") uses 2→8→16→16, 80→8→50→32, 80→1024→512→1024→2 (condition 64).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import torch
from torch import Tensor, nn

from loki_exp.models.layers import mlp

#: Rows per block of the decoder D at test time. 200 candidate goals of a batch's ~500 agents make
#: 100k rows, whose 1024-wide hidden layers (400 MB each) do not stay in cache; in near-equal
#: blocks of about this many rows D ran 17 % faster with bit-identical outputs (every row count
#: from 1,100 to 100,000 checked, one thread). Only without autograd: blocked weight gradients would
#: be summed in another order.
DECODE_BLOCK_ROWS = 1024


@dataclass
class GoalCVAEOutput:
    """One reparameterised training pass. Shapes: [A, goal_dim] and [A, latent_dim]."""

    goal: Tensor  # reconstructed goal G_hat
    mu: Tensor
    logvar: Tensor
    z: Tensor


class GoalCVAE(nn.Module):
    """Endpoint CVAE parametrised by the three layer tables (input width first, output width last)."""

    def __init__(
        self,
        destination_sizes: Sequence[int] = (2, 8, 16, 16),
        latent_sizes: Sequence[int] = (80, 8, 50, 32),
        decoder_sizes: Sequence[int] = (80, 1024, 512, 1024, 2),
        decoder_dropout: float = 0.0,
        dropout_masks: str = "bernoulli",
    ) -> None:
        super().__init__()
        destination_sizes, latent_sizes, decoder_sizes = map(list, (destination_sizes, latent_sizes, decoder_sizes))
        self.goal_dim = destination_sizes[0]
        self.destination_dim = destination_sizes[-1]
        self.condition_dim = latent_sizes[0] - self.destination_dim
        if latent_sizes[-1] % 2:
            raise ValueError(f"latent encoder must output [mu, logvar] (an even width), got {latent_sizes}")
        self.latent_dim = latent_sizes[-1] // 2
        if self.condition_dim <= 0:
            raise ValueError(
                f"latent encoder input {latent_sizes[0]} must exceed the destination encoding {self.destination_dim}"
            )
        if decoder_sizes[0] != self.condition_dim + self.latent_dim or decoder_sizes[-1] != self.goal_dim:
            raise ValueError(
                f"decoder sizes {decoder_sizes} must map condition {self.condition_dim} + latent {self.latent_dim}"
                f" to the goal ({self.goal_dim})"
            )
        self.encoder_destination = mlp(destination_sizes)
        self.encoder_latent = mlp(latent_sizes)
        self.decoder_latent = mlp(decoder_sizes, dropout=decoder_dropout, dropout_masks=dropout_masks)

    def encode_destination(self, goal: Tensor) -> Tensor:
        """E_d(G): [..., goal_dim] -> [..., destination_dim] (also used on sampled goals)."""
        return self.encoder_destination(goal)

    def posterior(self, condition: Tensor, goal: Tensor) -> tuple[Tensor, Tensor]:
        """(mu, logvar) of q(z | c, G)."""
        stats = self.encoder_latent(torch.cat([condition, self.encode_destination(goal)], dim=-1))
        return stats[..., : self.latent_dim], stats[..., self.latent_dim :]

    def decode(self, condition: Tensor, z: Tensor) -> Tensor:
        """D([c, z]) -> goal; without autograd over the rows in near-equal blocks of about
        :data:`DECODE_BLOCK_ROWS`."""
        inputs = torch.cat([condition, z], dim=-1)
        rows = inputs.reshape(-1, inputs.shape[-1])
        blocks = -(-rows.shape[0] // DECODE_BLOCK_ROWS)
        if blocks <= 1 or torch.is_grad_enabled():
            return self.decoder_latent(inputs)
        goals = torch.cat([self.decoder_latent(block) for block in rows.tensor_split(blocks)])
        return goals.view(*inputs.shape[:-1], goals.shape[-1])

    def forward(self, condition: Tensor, goal: Tensor) -> GoalCVAEOutput:
        """Training pass with the reparameterisation trick: z = mu + sigma * eps."""
        mu, logvar = self.posterior(condition, goal)
        z = mu + torch.exp(0.5 * logvar) * torch.randn_like(mu)
        return GoalCVAEOutput(goal=self.decode(condition, z), mu=mu, logvar=logvar, z=z)

    def sample(self, condition: Tensor, num_samples: int, sigma: float | Tensor) -> Tensor:
        """Test-time goals [K, A, goal_dim] with z ~ N(0, sigma^2 I); sigma = 0 gives z = 0 (the mode).
        ``sigma`` is one value or one per agent ([A], e.g. per agent type)."""
        sigma = torch.as_tensor(sigma, dtype=condition.dtype, device=condition.device)
        if num_samples < 1 or (sigma < 0).any():
            raise ValueError(f"need num_samples >= 1 and sigma >= 0, got {num_samples}, {sigma.tolist()}")
        z = condition.new_zeros(num_samples, *condition.shape[:-1], self.latent_dim)
        if (sigma > 0).any():
            z = z.normal_(0.0, 1.0) * sigma[..., None]
        return self.decode(condition.expand(num_samples, *condition.shape), z)

    @staticmethod
    def kl_divergence(mu: Tensor, logvar: Tensor) -> Tensor:
        """KL(N(mu, diag(exp(logvar))) || N(0, I)) per agent, summed over latent dims: [...]."""
        return 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar).sum(dim=-1)
