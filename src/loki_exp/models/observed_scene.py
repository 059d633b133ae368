"""The observed scene around each agent, for LOKI's goal network (beyond the paper; issue 9).

The paper's goal proposal network, like PECNet's, conditions on the agent's own history only. On
the embedded benchmark the goal is what limits the N = 1 forecast (decoding the ground-truth goal
halves the vehicles' ADE), and where a car will be in 5 s depends on what is around it at the last
observed frame: the car ahead braking, the queue at a stop line, the intersection's entrances and
exits. :class:`ObservedSceneContext` lets the history encoding c_i read that before the goal is
proposed, with one message-passing step of the same form as the decoder's:

    c'_i = c_i + TransformerConv([c, r], e)_i,   e_ij = MLP(Δp_ij, v_j, v_i, v_j − v_i)

over the last observed frame's radius graph (agents within 20 m, road entrance/exit nodes within
35 m), every edge vector in the receiver's frame and units. ``LokiModel(scene_context=...)`` says who
reads c': the decoder's h0 only (``decoder``), every goal too (``goal``), or the pedestrians' goals
too (``goal_pedestrians``); ``none`` is the paper. With the scene graph off (the SG ablation) it has
no edges.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch_geometric.nn import TransformerConv

from loki_exp.data.batch import SceneBatch
from loki_exp.models.agent_frame import AgentFrame
from loki_exp.models.agent_graph import observed_edges
from loki_exp.models.layers import mlp, rows


def relative_motion(motion: Tensor, edges: Tensor, frame: AgentFrame) -> Tensor:
    """[E, 8]: (Δp_ij, v_j, v_i, v_j − v_i) of each edge (sender j, receiver i) from the nodes' world
    ``motion`` [nodes, 4] (position, velocity; metres), every vector in the receiver's axes and units
    (the supplement's edge-attribute input)."""
    send, recv = edges
    m_j, m_i = rows(motion, send), rows(motion, recv)
    delta = m_j - m_i  # (Δp, v_j − v_i)
    vectors = torch.cat([delta[:, :2], m_j[:, 2:], m_i[:, 2:], delta[:, 2:]], dim=-1).view(-1, 4, 2)
    return frame.to_local_at(vectors, recv).flatten(1)


class ObservedSceneContext(nn.Module):
    """c' = c + TransformerConv over agents and road nodes at the last observed frame."""

    def __init__(self, hidden: int, edge_attr_sizes: tuple[int, ...] | list[int]) -> None:
        super().__init__()
        self.edge_attr = mlp(edge_attr_sizes)
        self.road_node_embedding = nn.Parameter(0.1 * torch.randn(hidden))
        self.transformer_conv = TransformerConv(hidden, hidden, heads=1, edge_dim=edge_attr_sizes[-1])

    def forward(self, batch: SceneBatch, context: Tensor, step: Tensor, frame: AgentFrame,
                use_scene_graph: bool) -> Tensor:
        """``context`` [A, hidden] the history encodings, ``step`` [A, 2] each agent's constant-velocity
        displacement per frame in world metres (the decoder's first-step velocity) -> c' [A, hidden]."""
        edges = observed_edges(batch) if use_scene_graph else batch.edge_index_aa.new_zeros(2, 0)
        motion = torch.cat([torch.cat([batch.last_obs_pos, step], dim=-1),
                            torch.cat([batch.road_pos, torch.zeros_like(batch.road_pos)], dim=-1)])
        edge_attr = self.edge_attr(relative_motion(motion, edges, frame))
        roads = self.road_node_embedding.expand(batch.road_pos.shape[0], -1)
        return context + self.transformer_conv(torch.cat([context, roads]), edges, edge_attr)[:batch.num_agents]
