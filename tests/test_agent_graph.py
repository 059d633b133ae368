"""Per-scene agent pairs and disjoint graph copies, on hand cases."""

from __future__ import annotations

import torch

from loki_exp.models.agent_graph import disjoint_copies, scene_pairs


def test_scene_pairs_hand_case_in_receiver_then_sender_order() -> None:
    receiver, sender = scene_pairs(torch.tensor([0, 0, 0, 1, 1]), include_self=True)
    expected = [(i, j) for i in range(3) for j in range(3)] + [(i, j) for i in (3, 4) for j in (3, 4)]
    assert list(zip(receiver.tolist(), sender.tolist())) == expected  # sorted scenes: this exact order
    receiver, sender = scene_pairs(torch.tensor([0, 0, 1]))
    assert list(zip(receiver.tolist(), sender.tolist())) == [(0, 1), (1, 0)]  # no self pairs, no cross-scene


def test_scene_pairs_of_unsorted_scenes() -> None:
    receiver, sender = scene_pairs(torch.tensor([1, 0, 1, 0]))
    assert sorted(zip(receiver.tolist(), sender.tolist())) == [(0, 2), (1, 3), (2, 0), (3, 1)]


def test_disjoint_copies_hand_case() -> None:
    edges = torch.tensor([[0, 2], [1, 0]])
    assert disjoint_copies(edges, copies=2, num_nodes=3).tolist() == [[0, 2, 3, 5], [1, 0, 4, 3]]
