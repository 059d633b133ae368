"""The observed scene read before decoding (``scene_context``): by whom, through which edges."""

import pytest
import torch
from scenes import make_batch

from loki_exp.data import schema
from loki_exp.models.agent_frame import AgentFrame
from loki_exp.models.loki import LokiModel
from loki_exp.models.observed_scene import relative_motion


def model(**kwargs) -> LokiModel:
    torch.manual_seed(0)
    return LokiModel(**kwargs).eval()


def test_relative_motion_is_in_the_receivers_axes_and_units():
    """Receiver 0 at (1, 1) heading +90° with 2 m per unit; sender 1 at (1, 5): 4 m straight ahead."""
    pos = torch.tensor([[1.0, 1.0], [1.0, 5.0]])
    vel = torch.tensor([[0.0, 2.0], [-1.0, 0.0]])  # the receiver moves ahead, the sender to its left
    frame = AgentFrame(origin=pos, cos=torch.tensor([0.0, 1.0]), sin=torch.tensor([1.0, 0.0]),
                       scale=torch.tensor([2.0, 1.0]))
    got = relative_motion(torch.cat([pos, vel], dim=-1), torch.tensor([[1], [0]]), frame)
    # Rotating by -90°: world (x, y) -> (y, -x); then halved.
    want = torch.tensor([[2.0, 0.0, 0.0, 0.5, 1.0, 0.0, -1.0, 0.5]])
    assert torch.allclose(got, want, atol=1e-6)


def contexts_and_goal(net: LokiModel, batch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(the goal network's condition, the decoder's c, the z = 0 goal)."""
    with torch.no_grad():
        frame, cv_step = net.frames(batch)
        goal_context, decoder_context = net.encode(batch, frame, cv_step)
        return goal_context, decoder_context, net.goal_proposal.sample(goal_context, 1, sigma=0.0)[0]


@pytest.mark.parametrize("use_scene_graph", [False, True])
@pytest.mark.parametrize("scene_context", ["none", "decoder", "goal"])
def test_a_neighbours_last_position_reaches_who_the_switch_says(scene_context, use_scene_graph):
    batch = make_batch(seed=7)
    send, recv = batch.edge_index_aa[:, 0].tolist()
    obs = batch.obs_pos.clone()
    obs[send, -1] += torch.tensor([1.0, -0.5])  # the neighbour's last observed position
    net = model(scene_context=scene_context, use_scene_graph=use_scene_graph)
    before, after = contexts_and_goal(net, batch), contexts_and_goal(net, batch.replace(obs_pos=obs))
    changed = [not torch.allclose(b[recv], a[recv], atol=1e-7) for b, a in zip(before, after)]
    reads = scene_context != "none" and use_scene_graph
    assert changed == [reads and scene_context == "goal", reads, reads and scene_context == "goal"]


def test_goal_pedestrians_gives_only_the_pedestrians_goals_the_scene():
    batch = make_batch(seed=7)
    pedestrian = batch.agent_type == schema.PEDESTRIAN
    net = model(scene_context="goal_pedestrians")
    goal_context, decoder_context, _ = contexts_and_goal(net, batch)
    with torch.no_grad():
        own_history = net.encode_observation(batch, net.frames(batch)[0])
    assert pedestrian.any() and (~pedestrian).any()
    assert not torch.allclose(decoder_context, own_history, atol=1e-7)  # the scene is read
    assert torch.equal(goal_context[pedestrian], decoder_context[pedestrian])
    assert torch.equal(goal_context[~pedestrian], own_history[~pedestrian])


def test_goal_reads_road_nodes_through_their_edges_only():
    batch = make_batch(seed=8)
    ra = batch.edge_index_ra
    batch = batch.replace(edge_index_ra=ra[:, ra[1] % 2 == 0])  # roads reach the even agents only
    net = model(scene_context="decoder")
    receivers = batch.edge_index_ra[1].unique()
    others = torch.ones(batch.num_agents, dtype=torch.bool)
    others[receivers] = False
    _, c0, _ = contexts_and_goal(net, batch)
    _, c1, _ = contexts_and_goal(net, batch.replace(road_pos=batch.road_pos + torch.tensor([0.5, 0.5])))
    assert receivers.numel() > 0 and others.any()
    assert not torch.allclose(c0[receivers], c1[receivers], atol=1e-7)
    # One message-passing step: an agent no road node reaches reads only its neighbours' own histories.
    assert torch.equal(c0[others], c1[others])


def test_switch_off_has_no_scene_parameters_and_a_typo_is_an_error():
    assert model().observed_scene is None
    names = {n.split(".")[0] for n, _ in model(scene_context="decoder").named_parameters()}
    assert "observed_scene" in names
    with pytest.raises(ValueError, match="scene_context"):
        model(scene_context="decoders")
