"""Choosing K goals out of M > K samples of a goal distribution, so that the K cover it.

K independent draws of a 2-D goal distribution leave gaps and duplicates: where two draws fall
close together one of them is wasted for a best-of-K metric, while another mode goes uncovered.
Drawing M candidates and summarising them by K cluster centres (Lloyd's k-means, started from a
farthest-point seeding) spends the K forecasts evenly over the distribution's mass. This is a
test-time choice beyond the paper (which draws K goals), used by ``LokiModel.goal_candidates``.
"""

from __future__ import annotations

import torch
from torch import Tensor


def farthest_point_seeds(points: Tensor, k: int) -> Tensor:
    """[K, A, D] seeds per agent: the candidate nearest the candidates' mean, then repeatedly the
    candidate farthest from the seeds chosen so far (deterministic, so a fixed draw gives fixed goals).

    ``points`` [M, A, D], M >= k.
    """
    m, a, _ = points.shape
    agents = torch.arange(a, device=points.device)
    first = (points - points.mean(0, keepdim=True)).norm(dim=-1).argmin(0)  # [A]
    chosen = [points[first, agents]]
    nearest = (points - chosen[0]).norm(dim=-1)  # [M, A] distance to the closest seed
    for _ in range(1, k):
        nxt = nearest.argmax(0)
        chosen.append(points[nxt, agents])
        nearest = torch.minimum(nearest, (points - chosen[-1]).norm(dim=-1))
    return torch.stack(chosen)


def kmeans_goals(points: Tensor, k: int, iterations: int = 10) -> Tensor:
    """K cluster centres [K, A, D] of each agent's M candidate goals ``points`` [M, A, D].

    Every agent is clustered independently, all at once. A centre that loses all its candidates
    keeps its previous position (it is a seed, so it lies on a candidate).
    """
    m = points.shape[0]
    if not 1 <= k <= m:
        raise ValueError(f"kmeans_goals needs 1 <= k <= number of candidates, got k={k}, M={m}")
    centres = farthest_point_seeds(points, k)
    for _ in range(iterations):
        assign = torch.cdist(points.transpose(0, 1), centres.transpose(0, 1)).argmin(-1)  # [A, M]
        one_hot = torch.nn.functional.one_hot(assign, k).to(points.dtype)  # [A, M, K]
        counts = one_hot.sum(1)  # [A, K]
        sums = torch.einsum("amk,mad->kad", one_hot, points)
        updated = sums / counts.T[..., None].clamp(min=1.0)
        centres = torch.where(counts.T[..., None] > 0, updated, centres)
    return centres
