"""The batch contract: collation offsets, velocities from the past only, and graph edges."""

import dataclasses

import numpy as np
import pytest
import torch

from loki_exp.data.batch import collate_scenes
from loki_exp.data.graph import scene_edges
from scenes import make_batch, make_scene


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


def test_batch_invariants_are_checked_where_the_batch_is_made():
    batch = make_batch(seed=0, num_scenes=2)
    vehicle = int((batch.agent_type == 0).nonzero()[0])
    pedestrian = int((batch.agent_type == 1).nonzero()[0])
    intents = batch.fut_intent.clone()
    intents[vehicle, 0] = 7  # the last vehicle class: allowed
    batch.replace(fut_intent=intents)
    intents[pedestrian, 0] = 5  # one past the pedestrian vocabulary
    with pytest.raises(ValueError, match=r"fut_intent of pedestrians must be in \[-1, 5\), got \[5\]"):
        batch.replace(fut_intent=intents)
    with pytest.raises(ValueError, match=r"agent_class must be in \[0, 8\), got \[8\]"):
        batch.replace(agent_class=torch.full_like(batch.agent_class, 8))
    cross = torch.tensor([[0], [batch.num_agents - 1]])  # agent of scene 0 -> agent of scene 1
    with pytest.raises(ValueError, match="edge_index_aa joins nodes of different scenes"):
        batch.replace(edge_index_aa=cross)
    with pytest.raises(ValueError, match="edge_index_ra has node indices out of range"):
        batch.replace(edge_index_ra=torch.tensor([[batch.road_pos.shape[0]], [0]]))
    valid = batch.obs_valid.clone()
    valid[0] = False
    with pytest.raises(ValueError, match="at least one valid observed frame"):
        batch.replace(obs_valid=valid)


def test_samples_without_signal_labels_collate_as_no_light_and_an_unknown_road():
    labelled = make_scene(np.random.default_rng(1), num_agents=2)
    unlabelled = make_scene(np.random.default_rng(2), num_agents=3)
    labelled = dataclasses.replace(labelled, obs_signal=np.ones((2, labelled.obs_pos.shape[1], 5), np.float32))
    batch = collate_scenes([labelled, dataclasses.replace(unlabelled, obs_signal=None)], 20.0, 35.0)
    assert batch.obs_signal.shape == (5, labelled.obs_pos.shape[1], 5)
    assert (batch.obs_signal[:2] == 1).all()
    assert (batch.obs_signal[2:, :, :4] == 0).all() and (batch.obs_signal[2:, :, 4] == -1).all()
