"""The LOKI paper's "Scene Graph + Trajectory Decoder" (§4.2.2; the supplement's "Scene Graph +
Prediction Module" and its sub-network table): the recurrent decoder that, at every future step,
passes messages over the agents and road entrance/exit nodes, predicts each agent's intention and
conditions its next position on it.

It is a module of its own because it is the paper's own block (the model figure, after the goal
network): :class:`~loki_exp.models.loki.LokiModel` builds it next to the observation encoder and
the goal proposal network and calls it once per rollout, over every goal sample at once (K copies
of the scene graph stacked as N = K·A nodes). The choices it carries where the paper is silent
(per-step graph, the residual bases, intention sharing, the persistence prior and bias) are
measured in docs/loki_model_choices.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch_geometric.nn import TransformerConv

from loki_exp.data import schema
from loki_exp.data.batch import SceneBatch
from loki_exp.models.agent_frame import AgentFrame
from loki_exp.models.agent_graph import observed_edges, scene_pairs
from loki_exp.models.cv import ConstantVelocity
from loki_exp.models.layers import mlp, rows
from loki_exp.models.observed_scene import relative_motion

#: ι's width: the vehicle head's 8 classes and the pedestrian head's 5, one of the two one-hot None.
NUM_INTENT_INPUTS = schema.NUM_VEHICLE_INTENTS + schema.NUM_PEDESTRIAN_INTENTS  # 13
#: Logit given to the classes a head is never trained on (None, Cut in): out of every softmax.
UNTRAINED_LOGIT = -1.0e4


def untrained_intent_mask(num_classes: int, scored: Sequence[int]) -> Tensor:
    """[C] bool: the classes of a head that are never trained nor predicted (all but the paper's scored ones)."""
    mask = torch.ones(num_classes, dtype=torch.bool)
    mask[list(scored)] = False
    return mask


@dataclass
class DecoderOutput:
    """Rollout of the scene graph + prediction module over N = K·A agent nodes (agent frames)."""

    velocity: Tensor  # [N, T_fut, 2] per-frame displacement in the agent's frame, model units
    vehicle_logits: Tensor | None  # [N, T_fut, 8]
    pedestrian_logits: Tensor | None  # [N, T_fut, 5]

    def copy(self, index: int, num_agents: int) -> DecoderOutput:
        """The rows of graph copy ``index`` (copies are stacked in blocks of ``num_agents``)."""
        block = slice(index * num_agents, (index + 1) * num_agents)
        pick = lambda x: x[block] if x is not None else None
        return DecoderOutput(self.velocity[block], pick(self.vehicle_logits), pick(self.pedestrian_logits))


@dataclass
class CandidateEdges:
    """Edges a step may use over nodes [K·A agents, R roads]: (sender, receiver) and each one's radius.

    With a per-step graph these are all same-scene pairs, kept at a step when the two nodes are
    within ``radius``; with the fixed graph they are the batch's edges, always kept.
    """

    index: Tensor  # [2, E] (sender, receiver); receivers are agents
    radius: Tensor  # [E] metres (inf: always kept)


@dataclass
class IntentionRows:
    """Which of the N decoder nodes run which intention head: fixed over a rollout, so found once."""

    vehicle: Tensor  # [Nv] node indices
    pedestrian: Tensor  # [Np]
    vehicle_last_action: Tensor  # [Nv] the last observed action, the persistence prior's row
    pedestrian_last_action: Tensor  # [Np]
    vehicle_none: Tensor  # [Np, 8] a pedestrian's vehicle part of ι: one-hot None
    pedestrian_none: Tensor  # [Nv, 5] a vehicle's pedestrian part of ι
    zeros: Tensor  # [N, 13]

    @classmethod
    def of(cls, is_vehicle: Tensor, last_action: Tensor, dtype: torch.dtype) -> IntentionRows:
        vehicle, pedestrian = is_vehicle.nonzero().squeeze(1), (~is_vehicle).nonzero().squeeze(1)
        none = lambda index, num, count: F.one_hot(torch.tensor(index, device=is_vehicle.device), num).to(dtype).expand(count, -1)
        return cls(vehicle, pedestrian, last_action[vehicle], last_action[pedestrian],
                   none(schema.VEHICLE_NONE, schema.NUM_VEHICLE_INTENTS, pedestrian.numel()),
                   none(schema.PEDESTRIAN_NONE, schema.NUM_PEDESTRIAN_INTENTS, vehicle.numel()),
                   torch.zeros(is_vehicle.numel(), NUM_INTENT_INPUTS, dtype=dtype, device=is_vehicle.device))

    @cached_property
    def vehicle_last_one_hot(self) -> Tensor:
        """[Nv, 8] one-hot last observed action: where the persistence bias goes."""
        return F.one_hot(self.vehicle_last_action, schema.NUM_VEHICLE_INTENTS).to(self.zeros.dtype)

    @cached_property
    def pedestrian_last_one_hot(self) -> Tensor:
        """[Np, 5]"""
        return F.one_hot(self.pedestrian_last_action, schema.NUM_PEDESTRIAN_INTENTS).to(self.zeros.dtype)

    def scatter(self, logits: Tensor, index: Tensor) -> Tensor:
        """[rows ``index`` of one type, T, C] logits -> [N, T, C], the other type's rows at :data:`UNTRAINED_LOGIT`."""
        return logits.new_full((self.zeros.shape[0], *logits.shape[1:]), UNTRAINED_LOGIT).index_put((index,), logits)


def _oracle_one_hot(labels: Tensor, probabilities: Tensor) -> Tensor:
    """The oracle's one-hot where its label is known (not :data:`IGNORE_INTENT`), else ``probabilities``."""
    one_hot = F.one_hot(labels.clamp(0, probabilities.shape[-1] - 1), probabilities.shape[-1]).to(probabilities)
    return torch.where((labels != schema.IGNORE_INTENT)[:, None], one_hot, probabilities)


class SceneGraphDecoder(nn.Module):
    """The paper's "scene graph + prediction module": one recurrent step per future frame.

    Per step k, over agent nodes (K goal samples stacked) and road entrance/exit nodes:
    edges (per-step radius graph or the fixed one) → e_ij = MLP(Δp_ij, v_j, v_i, v_j − v_i) in the
    receiver's frame → h̃ = TransformerConv(h, e) → intentions P(I^k) = softmax(MLP_type(h̃)) →
    V̂^k = v_cv + MLP_traj([h̃, ι^k]) → p^{k+1} = p^k + V̂^k →
    h^{k+1} = GRU([V̂^k, p^{k+1}, (G − p^{k+1}), (ι^k)], h̃).
    """

    def __init__(
        self,
        state: int,
        edge_attr_sizes: Sequence[int],
        vehicle_intention_sizes: Sequence[int],
        pedestrian_intention_sizes: Sequence[int],
        trajectory_sizes: Sequence[int],
        use_intention: bool,
        use_scene_graph: bool,
        graph_per_step: bool,
        goal_in_decoder_input: bool,
        intention_in_state: bool,
        residual_velocity: bool,
        residual_base: str,
        intention_persistence: float,
        intention_dropout: float,
        dropout_masks: str,
        agent_radius: float,
        road_radius: float,
        vehicle_persistence_bias: float = 0.0,
        pedestrian_persistence_bias: float = 0.0,
        persistence_bias_in_decoder: bool = False,
        pedestrian_residual_base: str | None = None,
        goal_base_min_speed: float = 0.5,
    ) -> None:
        super().__init__()
        # Persistence prior of each head: logits += W · one-hot(last observed action), W = gain · I at
        # init (the intentions' counterpart of the constant-velocity residual; 0 switches it off).
        self.intention_persistence = intention_persistence
        self.vehicle_persistence = nn.Parameter(intention_persistence * torch.eye(schema.NUM_VEHICLE_INTENTS))
        self.pedestrian_persistence = nn.Parameter(intention_persistence * torch.eye(schema.NUM_PEDESTRIAN_INTENTS))
        # Outside training only: b added to the last observed action's logit, of the predicted
        # intentions and, with persistence_bias_in_decoder, of those the rollout is conditioned on.
        self.vehicle_persistence_bias, self.pedestrian_persistence_bias = vehicle_persistence_bias, pedestrian_persistence_bias
        self.persistence_bias_in_decoder = persistence_bias_in_decoder
        self.use_intention, self.use_scene_graph = use_intention, use_scene_graph
        self.graph_per_step = graph_per_step
        self.goal_in_decoder_input, self.intention_in_state = goal_in_decoder_input, intention_in_state
        pedestrian_residual_base = residual_base if pedestrian_residual_base is None else pedestrian_residual_base
        if residual_base not in ("cv", "goal"):
            raise ValueError(f"residual_base={residual_base!r}; expected 'cv' or 'goal'")
        if pedestrian_residual_base not in ("cv", "goal", "goal_when_moving"):
            raise ValueError(f"pedestrian_residual_base={pedestrian_residual_base!r}; expected 'cv', 'goal' or "
                             "'goal_when_moving'")
        self.goal_base_min_speed = goal_base_min_speed
        self.residual_velocity = residual_velocity
        self.residual_base, self.pedestrian_residual_base = residual_base, pedestrian_residual_base
        self.agent_radius, self.road_radius = agent_radius, road_radius
        self.edge_attr = mlp(edge_attr_sizes)
        self.road_node_embedding = nn.Parameter(0.1 * torch.randn(state))
        self.transformer_conv = TransformerConv(state, state, heads=1, edge_dim=edge_attr_sizes[-1])
        self.vehicle_intention_predictor = mlp(vehicle_intention_sizes, dropout=intention_dropout,
                                               dropout_masks=dropout_masks)
        self.pedestrian_intention_predictor = mlp(pedestrian_intention_sizes, dropout=intention_dropout,
                                                  dropout_masks=dropout_masks)
        self.trajectory_predictor = mlp(trajectory_sizes)
        gru_inputs = 4 + 2 * goal_in_decoder_input + NUM_INTENT_INPUTS * intention_in_state
        self.rnn_future = nn.GRUCell(gru_inputs, state)
        self.register_buffer("vehicle_untrained", untrained_intent_mask(
            schema.NUM_VEHICLE_INTENTS, schema.VEHICLE_SCORED_INTENTS), persistent=False)
        self.register_buffer("pedestrian_untrained", untrained_intent_mask(
            schema.NUM_PEDESTRIAN_INTENTS, schema.PEDESTRIAN_SCORED_INTENTS), persistent=False)

    # ------------------------------------------------------------------------------ the graph
    def candidate_edges(self, batch: SceneBatch, num_samples: int) -> CandidateEdges:
        """Edges over [K·A agents, R roads] for K stacked copies of the batch (no Python loop)."""
        a, k = batch.num_agents, num_samples
        device = batch.obs_pos.device
        if not self.use_scene_graph:
            return CandidateEdges(torch.zeros(2, 0, dtype=torch.long, device=device), torch.zeros(0, device=device))
        if self.graph_per_step:
            nodes_scene = torch.cat([batch.scene, batch.road_scene])
            recv, send = scene_pairs(nodes_scene)
            keep = recv < a  # road nodes never receive
            send, recv = send[keep], recv[keep]
            radius = torch.where(send < a, self.agent_radius, self.road_radius).to(batch.obs_pos.dtype)
        else:
            send, recv = observed_edges(batch)
            radius = torch.full(send.shape, float("inf"), device=device)
        offsets = (torch.arange(k, device=device) * a)[:, None]
        is_road = send >= a
        send_k = torch.where(is_road, send - a + k * a, send + offsets)  # roads shared by the copies
        recv_k = recv + offsets
        return CandidateEdges(torch.stack([send_k.reshape(-1), recv_k.reshape(-1)]), radius.repeat(k))

    # ---------------------------------------------------------------------------- intentions
    def intention_logits(self, h: Tensor, agents: IntentionRows) -> tuple[Tensor, Tensor]:
        """Each agent's own-type head only: [vehicle rows, 8] and [pedestrian rows, 5] logits, the
        untrained classes (None, Cut in) at :data:`UNTRAINED_LOGIT`, never predicted nor fed on."""
        logits_v = self.vehicle_intention_predictor(rows(h, agents.vehicle))
        logits_p = self.pedestrian_intention_predictor(rows(h, agents.pedestrian))
        if self.intention_persistence:
            logits_v = logits_v + rows(self.vehicle_persistence, agents.vehicle_last_action)
            logits_p = logits_p + rows(self.pedestrian_persistence, agents.pedestrian_last_action)
        return (logits_v.masked_fill(self.vehicle_untrained, UNTRAINED_LOGIT),
                logits_p.masked_fill(self.pedestrian_untrained, UNTRAINED_LOGIT))

    def persistence_biased(self, logits_v: Tensor, logits_p: Tensor, agents: IntentionRows) -> tuple[Tensor, Tensor]:
        """Outside training, each head's logits ([rows, C] of one step or [rows, T, C] of a rollout)
        with b on the last observed action's (the untrained classes' stay ~-1e4); in training, as
        they are (a fixed offset would be learnt away)."""
        if self.training:
            return logits_v, logits_p

        def biased(logits: Tensor, bias: float, one_hot: Tensor) -> Tensor:
            return logits + bias * (one_hot if logits.dim() == 2 else one_hot[:, None]) if bias else logits

        return (biased(logits_v, self.vehicle_persistence_bias, agents.vehicle_last_one_hot),
                biased(logits_p, self.pedestrian_persistence_bias, agents.pedestrian_last_one_hot))

    @staticmethod
    def intention_input(agents: IntentionRows, logits_v: Tensor, logits_p: Tensor, oracle: Tensor | None) -> Tensor:
        """ι [N, 13]: own-type probabilities (or the oracle's one-hot), the other type's part one-hot None."""
        vehicle_p, pedestrian_p = logits_v.softmax(-1), logits_p.softmax(-1)
        if oracle is not None:  # labels are in the agent's own vocabulary
            vehicle_p = _oracle_one_hot(rows(oracle, agents.vehicle), vehicle_p)
            pedestrian_p = _oracle_one_hot(rows(oracle, agents.pedestrian), pedestrian_p)
        vehicle_rows = torch.cat([vehicle_p, agents.pedestrian_none], dim=-1)
        pedestrian_rows = torch.cat([agents.vehicle_none, pedestrian_p], dim=-1)
        return agents.zeros.index_put((agents.vehicle,), vehicle_rows).index_put((agents.pedestrian,), pedestrian_rows)

    # ------------------------------------------------------------------------------- rollout
    def goal_base_rows(self, agent_type: Tensor, num_samples: int, frame: AgentFrame, cv_step: Tensor,
                       dt: float) -> Tensor | None:
        """[N, 1] True where a node (agent ``agent_type`` [A], K = ``num_samples`` copies) has a residual
        base that heads for its goal (``goal_when_moving``: pedestrians whose constant-velocity speed,
        ``cv_step`` [N, 2] per frame of ``dt`` s, is at least ``goal_base_min_speed`` m/s), when the
        nodes' bases differ; None when every node has ``residual_base`` (no per-row choice to make)."""
        if self.residual_base == self.pedestrian_residual_base:
            return None
        pedestrian = agent_type.repeat(num_samples) == schema.PEDESTRIAN
        if self.pedestrian_residual_base == "goal_when_moving":
            pedestrian_goal = frame.to_world(cv_step).norm(dim=-1) >= self.goal_base_min_speed * dt
        else:
            pedestrian_goal = torch.full_like(pedestrian, self.pedestrian_residual_base == "goal")
        return torch.where(pedestrian, pedestrian_goal, self.residual_base == "goal")[:, None]

    def residual_step(self, heads_for_goal: Tensor | None, cv_step: Tensor, to_goal: Tensor) -> Tensor:
        """The base the trajectory head's output is added to: the constant-velocity step or the step
        straight for G ((G − p) / steps left), per agent type (``residual_base``, ``pedestrian_residual_base``)."""
        if heads_for_goal is None:
            return cv_step if self.residual_base == "cv" else to_goal
        return torch.where(heads_for_goal, to_goal, cv_step)

    def forward(
        self,
        batch: SceneBatch,
        h: Tensor,
        goal: Tensor,
        cv_step: Tensor,
        frame: AgentFrame,
        num_samples: int,
        oracle: Tensor | None,
    ) -> DecoderOutput:
        """Unroll over T_fut steps for N = K·A agent nodes at once.

        ``h`` [N, state] initial states, ``goal`` [N, 2] and ``cv_step`` [N, 2] (the constant-velocity
        displacement per frame) in each agent's frame and model units, ``frame`` the frames of the N nodes.
        """
        n = h.shape[0]
        candidates = self.candidate_edges(batch, num_samples)
        is_vehicle = (batch.agent_type == schema.VEHICLE).repeat(num_samples)
        last_action = torch.where(
            batch.agent_type == schema.VEHICLE,
            ConstantVelocity.persisted_action(batch.obs_vehicle_action, schema.VEHICLE_NONE),
            ConstantVelocity.persisted_action(batch.obs_pedestrian_action, schema.PEDESTRIAN_NONE),
        ).repeat(num_samples)
        oracle = oracle.repeat(num_samples, 1) if oracle is not None else None
        agents = IntentionRows.of(is_vehicle, last_action, h.dtype)
        road_motion = torch.cat([batch.road_pos, torch.zeros_like(batch.road_pos)], dim=-1)  # static nodes
        road_nodes = self.road_node_embedding.expand(batch.road_pos.shape[0], -1)
        heads_for_goal = self.goal_base_rows(batch.agent_type, num_samples, frame, cv_step, batch.dt)
        pos = torch.zeros_like(goal)  # agent frame, relative to the last observed position
        vel = cv_step  # the observed velocity before the first step
        velocities, vehicle_logits, pedestrian_logits = [], [], []
        for k in range(batch.t_fut):
            world = frame.to_world(torch.stack([pos, vel], dim=1))  # [N, (position, velocity), 2] metres
            motion = torch.cat([torch.cat([frame.origin + world[:, 0], world[:, 1]], dim=-1), road_motion])
            edges = candidates.index
            if self.graph_per_step and edges.shape[1]:
                with torch.no_grad():  # which edges exist is not differentiable
                    send, recv = edges
                    near = (rows(motion, send) - rows(motion, recv))[:, :2].norm(dim=-1) <= candidates.radius
                edges = edges[:, near]
            edge_attr = self.edge_attr(relative_motion(motion, edges, frame))
            h = self.transformer_conv(torch.cat([h, road_nodes]), edges, edge_attr)[:n]
            if self.use_intention:
                logits_v, logits_p = self.intention_logits(h, agents)
                if self.persistence_bias_in_decoder:  # else on the reported intentions only, after the rollout
                    logits_v, logits_p = self.persistence_biased(logits_v, logits_p, agents)
                intention = self.intention_input(agents, logits_v, logits_p, oracle[:, k] if oracle is not None else None)
                vehicle_logits.append(logits_v)
                pedestrian_logits.append(logits_p)
            else:
                intention = h.new_zeros(n, NUM_INTENT_INPUTS)
            vel = self.trajectory_predictor(torch.cat([h, intention], dim=-1))
            if self.residual_velocity:  # the step that keeps constant velocity, or that heads straight for G
                vel = vel + self.residual_step(heads_for_goal, cv_step, (goal - pos) / (batch.t_fut - k))
            pos = pos + vel
            gru_in = [vel, pos]
            if self.goal_in_decoder_input:
                gru_in.append(goal - pos)
            if self.intention_in_state:
                gru_in.append(intention)  # neighbours read it at the next step's message passing
            h = self.rnn_future(torch.cat(gru_in, dim=-1), h)
            velocities.append(vel)
        if not self.use_intention:
            return DecoderOutput(torch.stack(velocities, dim=1), None, None)
        vehicle, pedestrian = torch.stack(vehicle_logits, dim=1), torch.stack(pedestrian_logits, dim=1)
        if not self.persistence_bias_in_decoder:
            vehicle, pedestrian = self.persistence_biased(vehicle, pedestrian, agents)
        return DecoderOutput(
            torch.stack(velocities, dim=1),
            agents.scatter(vehicle, agents.vehicle),
            agents.scatter(pedestrian, agents.pedestrian),
        )
