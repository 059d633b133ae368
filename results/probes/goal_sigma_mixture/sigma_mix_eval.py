"""Probe (2026-12-24, left out): the pedestrians' M = 200 candidate goals drawn at a mixture of sigmas.

``python results/probes/goal_sigma_mixture/sigma_mix_eval.py F1,F2,... RUN --stage val ...`` runs
``python -m loki_exp.evaluate RUN ...`` with ``GoalCVAE.sample`` patched so that, for the candidate
draws (num_samples >= 100), candidate m of a pedestrian uses the pedestrians' sigma times
F[m mod len(F)]; vehicles and every other draw are untouched. The z draw has the original's shape,
so the factors ``1`` reproduce the committed model's figures exactly.
Why: the candidates at one wide sigma cover the pedestrians' rare far goals (stops, corners) and
leave k-means few centres near the mode; a mixture of a narrow and a wide draw might cover both.
"""
import sys

import torch

from loki_exp import evaluate
from loki_exp.models import goal_cvae

FACTORS = [float(x) for x in sys.argv[1].split(",")]
PEDESTRIAN_SIGMA = 2.0  # the run's model.pedestrian_sigma_multi (vehicles: 1.5)
original_sample = goal_cvae.GoalCVAE.sample


def mixture_sample(self, condition, num_samples, sigma):
    sigma = torch.as_tensor(sigma, dtype=condition.dtype, device=condition.device)
    if num_samples < 100 or sigma.dim() == 0:
        return original_sample(self, condition, num_samples, sigma)
    factor = torch.tensor(FACTORS, dtype=condition.dtype).repeat(num_samples // len(FACTORS) + 1)[:num_samples]
    pedestrian = sigma == PEDESTRIAN_SIGMA
    per_draw = torch.where(pedestrian[None, :], sigma[None, :] * factor[:, None], sigma[None, :].expand(num_samples, -1))
    z = condition.new_zeros(num_samples, *condition.shape[:-1], self.latent_dim).normal_(0.0, 1.0) * per_draw[..., None]
    return self.decode(condition.expand(num_samples, *condition.shape), z)


goal_cvae.GoalCVAE.sample = mixture_sample
sys.exit(evaluate.main(sys.argv[2:]))
