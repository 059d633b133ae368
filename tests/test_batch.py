"""The batch contract: collation offsets, velocities from the past only, and graph edges."""

import numpy as np
import torch

from loki_exp.data.graph import scene_edges
from scenes import make_batch


def test_scene_edges_by_hand():
    agents = np.array([[0.0, 0.0], [10.0, 0.0], [40.0, 0.0]])
    roads = np.array([[30.0, 0.0]])
    aa, ra = scene_edges(agents, roads, agent_radius=20.0, road_radius=35.0)
    assert sorted(map(tuple, aa.T)) == [(0, 1), (1, 0)]
    # road at x=30 is within 35 m of all three agents (30, 20, 10 m), and never a receiver
    assert sorted(map(tuple, ra.T)) == [(0, 0), (0, 1), (0, 2)]


def test_collate_offsets_edges_per_scene():
    batch = make_batch(seed=1, num_scenes=3, num_agents=5, num_roads=2)
    assert batch.num_agents == 15 and batch.road_pos.shape == (6, 2)
    send, recv = batch.edge_index_aa
    assert torch.equal(batch.scene[send], batch.scene[recv]), "an edge crosses scenes"
    r_send, r_recv = batch.edge_index_ra
    assert torch.equal(batch.road_scene[r_send], batch.scene[r_recv])
    dist = (batch.last_obs_pos[send] - batch.last_obs_pos[recv]).norm(dim=-1)
    assert bool((dist <= 20.0).all())
