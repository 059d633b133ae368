"""Graphs over a :class:`~loki_exp.data.batch.SceneBatch`'s flat agents, built with tensor ops.

A batch concatenates the agents of its scenes (``batch.scene``), PyG-style, and agents of different
scenes never meet. :func:`scene_pairs` joins every pair of one scene (S-GAN pools over every
pedestrian of its window, Social-STGCNN's and PECNet's graphs join every pair, LOKI's graph per
step); :func:`observed_edges` is LOKI's radius graph of the last observed frame over agents and road
nodes; :func:`disjoint_copies` stacks K copies of a graph so K samples decode in one pass.
"""

from __future__ import annotations

import torch
from torch import Tensor

from loki_exp.data.batch import SceneBatch


def scene_pairs(scene: Tensor, include_self: bool = False) -> tuple[Tensor, Tensor]:
    """Every ordered pair (receiver i, sender j) of agents with ``scene[i] == scene[j]``.

    Returns two [P] long tensors, P = sum over scenes of n_s^2 (minus n_s without self pairs); the
    cost is that, never A^2. ``scene`` need not be sorted; when it is, receivers come in ascending
    order and each receiver's senders in ascending order.
    """
    num_agents = scene.numel()
    order = torch.argsort(scene, stable=True)
    sorted_scene = scene[order]
    counts = torch.bincount(sorted_scene)
    group_start = torch.cumsum(counts, 0) - counts  # first sorted index of every scene
    group_size = counts[sorted_scene]  # [A] size of each agent's scene
    receiver = torch.repeat_interleave(torch.arange(num_agents, device=scene.device), group_size)
    pair_start = torch.cumsum(group_size, 0) - group_size
    offset = torch.arange(receiver.numel(), device=scene.device) - torch.repeat_interleave(pair_start, group_size)
    sender = group_start[sorted_scene][receiver] + offset
    if not include_self:
        keep = receiver != sender
        receiver, sender = receiver[keep], sender[keep]
    return order[receiver], order[sender]


def observed_edges(batch: SceneBatch) -> Tensor:
    """[2, E] (sender, receiver) over nodes [A agents, R roads]: the batch's agent->agent and
    road->agent edges of the last observed frame, road ``r`` as node ``A + r``."""
    roads = torch.stack([batch.edge_index_ra[0] + batch.num_agents, batch.edge_index_ra[1]])
    return torch.cat([batch.edge_index_aa, roads], dim=1)


def disjoint_copies(edges: Tensor, copies: int, num_nodes: int) -> Tensor:
    """The [2, copies·E] edges of ``copies`` disjoint copies of a graph of ``num_nodes`` nodes
    (copy k's nodes are ``k·num_nodes + i``), copy by copy."""
    shift = num_nodes * torch.arange(copies, device=edges.device)
    return (edges[:, None] + shift[:, None]).flatten(1)
