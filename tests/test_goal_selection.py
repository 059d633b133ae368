"""K goals chosen out of M candidates: k-means centres that cover the candidates' clusters."""

import pytest
import torch

from loki_exp.models.goal_selection import farthest_point_seeds, kmeans_goals


def test_two_clusters_get_their_means_per_agent():
    # Agent 0: 3 points around (0, 0) and 2 around (10, 0); agent 1: the same shifted by (0, 5).
    a0 = torch.tensor([[-1.0, 0.0], [1.0, 0.0], [0.0, 3.0], [10.0, 1.0], [10.0, -1.0]])
    points = torch.stack([a0, a0 + torch.tensor([0.0, 5.0])], dim=1)  # [M=5, A=2, 2]
    centres = kmeans_goals(points, 2)
    assert centres.shape == (2, 2, 2)
    for agent, shift in ((0, 0.0), (1, 5.0)):
        got = torch.tensor(sorted(centres[:, agent].tolist()))
        torch.testing.assert_close(got, torch.tensor([[0.0, 1.0 + shift], [10.0, 0.0 + shift]]))


def test_farthest_point_seeds_start_at_the_centre_and_reach_the_outlier():
    points = torch.tensor([[0.0, 0.0], [0.1, 0.0], [-0.1, 0.0], [7.0, 0.0]])[:, None]  # [4, 1, 2]
    seeds = farthest_point_seeds(points, 2)
    # mean (1.75, 0): the nearest candidate is (0.1, 0); the farthest from it is the outlier.
    torch.testing.assert_close(seeds[:, 0], torch.tensor([[0.1, 0.0], [7.0, 0.0]]))


def test_k_equal_to_m_returns_every_candidate_once():
    points = torch.randn(6, 3, 2, generator=torch.Generator().manual_seed(0))
    centres = kmeans_goals(points, 6)
    for agent in range(3):
        order = lambda x: torch.tensor(sorted(x.tolist()))
        torch.testing.assert_close(order(centres[:, agent]), order(points[:, agent]))


def test_more_centres_than_candidates_is_an_error():
    with pytest.raises(ValueError, match="k=4, M=3"):
        kmeans_goals(torch.zeros(3, 1, 2), 4)
