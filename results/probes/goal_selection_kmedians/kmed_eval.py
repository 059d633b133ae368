"""Score a run with the free N = 20 goals chosen by k-medians (Weiszfeld centre updates) instead of
k-means: ``SELECT=kmedians|kmeans python results/probes/goal_selection_kmedians/kmed_eval.py RUN
[python -m loki_exp.evaluate arguments]`` (``INNER``: Weiszfeld steps per update, 3)."""

import os
import sys

import torch

import loki_exp.models.goal_selection as gs
import loki_exp.models.loki as lk
from loki_exp import evaluate

mode = os.environ.get("SELECT", "kmedians")
inner = int(os.environ.get("INNER", "3"))


def kmedians_goals(points: torch.Tensor, k: int, iterations: int = 10) -> torch.Tensor:
    """K centres [K, A, D] of the candidates ``points`` [M, A, D], as ``goal_selection.kmeans_goals``,
    each the geometric median of its cluster."""
    centres = gs.farthest_point_seeds(points, k)
    for _ in range(iterations):
        assign = torch.cdist(points.transpose(0, 1), centres.transpose(0, 1)).argmin(-1)  # [A, M]
        one_hot = torch.nn.functional.one_hot(assign, k).to(points.dtype)  # [A, M, K]
        counts = one_hot.sum(1)
        c = centres
        for _ in range(inner):
            # distance of each point to its own centre
            own = torch.einsum("amk,kad->mad", one_hot, c)  # [M, A, D]
            w = 1.0 / (points - own).norm(dim=-1).clamp(min=1e-3)  # [M, A]
            wsum = torch.einsum("amk,ma->ka", one_hot, w)  # [K, A]
            sums = torch.einsum("amk,ma,mad->kad", one_hot, w, points)
            upd = sums / wsum[..., None].clamp(min=1e-12)
            c = torch.where(counts.T[..., None] > 0, upd, c)
        centres = c
    return centres


if mode == "kmedians":
    lk.kmeans_goals = kmedians_goals
sys.exit(evaluate.main())
