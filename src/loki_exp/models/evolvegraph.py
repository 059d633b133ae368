"""EvolveGraph (Li, Yang, Tomizuka, Choi, NeurIPS 2020, arXiv 2003.13924): a reimplementation.

**No official code exists** and no ETH/UCY numbers were published (``reference/baselines.md`` §6), so
this module is a reimplementation from the paper's description; every choice the paper leaves open
is named below with the part of the paper it fills in. There is no reference number to validate it
against. The full PDF was not readable in this environment: the description follows the abstract,
the authors' project page and BAIR blog summary (``reference/baselines.md`` §6), so the section
numbers below are our reading of the paper's layout, not quotations.

Observation graph (§3.1, "observation graph"): one node per agent; its *self attribute* is the
embedded history, a GRU over the observed frames of [position − last observed position,
displacement] (in model units: ``input_scale`` metres, ``pedestrian_input_scale`` for pedestrians, who
move ~8x less per frame; invalid frames leave the state untouched), joined
with an embedding of the agent type (vehicle / pedestrian: the paper's heterogeneous agents). The
paper's context attributes from images or maps are not used: no dataset here has them.

Interaction graph (§3.2, "static interaction graph learning"): candidate edges are the batch's
scene graph ``edge_index_aa`` (agents of different scenes are never joined). Attention-based message
passing, NRI-style node→edge→node→edge:

    e¹_ij = f_e¹([v_i, v_j, r_ij])                 r_ij: relative position and displacement
    α_ij  = softmax_j(LeakyReLU(a·[W v_i ‖ W v_j]))  (attention over the senders j of receiver i)
    v²_i  = f_v([v_i, Σ_j α_ij e¹_ij])
    e²_ij = f_e²([v²_i, v²_j, e¹_ij]),   h_ij = GRU_edge(e²_ij, h_ij^prev),   logits_ij = W_z h_ij

over L = ``edge_types`` types, type 0 meaning "no edge". z_ij is drawn with Gumbel-softmax
(temperature ``gumbel_tau``), hard one-hot at test and the argmax for N = 1. Training uses the
straight-through hard sample too (``hard_train``): a decoder trained on soft samples failed on the
one-hot graphs of test (one batch, 200 steps: N = 20 minADE 0.25 m with soft training, 0.05 m hard).

Dynamic interaction graph (§3.3): every τ = ``reencode_every`` predicted steps the graph is
re-encoded from the *current* histories: the observation GRU keeps consuming the predicted frames,
so its state is the embedded history up to now, and ``GRU_edge`` carries the graph history
h_ij^prev from the previous encoding. Each hypothesis (mode, graph sample) evolves its own graph.

Decoder (§3.2, "decoding"): node states d_i start from v²_i; at every future step

    m_i = mean_j Σ_{l≥1} z_ij,l · f_l([d_i, d_j, r_ij(t)])      (edge-type-specific message MLPs;
                                                                   type 0 sends nothing)
    d_i = GRU_node([Δ_i(t), p_i(t) − p_i(T_obs), m_i, c_m], d_i),  (μ, log σ) = head(d_i)

predicting the displacement as an offset from the constant-velocity one (Δ_i(t+1) = Δ̄_i + μ, Δ̄_i the
mean of the last ``cv_k_vehicle`` / ``cv_k_pedestrian`` observed displacements, as ``model=cv``; the
head starts at zero, so an untrained decoder is that reference; integrating a change of
displacement instead made early errors grow quadratically over LOKI's 25 steps; a pedestrian's last
displacement alone is mostly label noise: docs/baselines_synth.md) and the log σ of the position; the rollout feeds back its own
mean (no teacher forcing). The
mean over incoming edges (not NRI's sum) keeps crowded scenes (UNIV, LOKI) on the same scale.

Multi-modality (§3.4, "uncertainty and multi-modality"): a Gaussian mixture over whole futures,
M = ``modes`` components with per-agent weights π_i = softmax(W_π v²_i) and a learned mode code
c_m fed to the decoder; each component is a diagonal Gaussian around its rollout. Training decodes
M copies in which agent i takes mode (c + o_i) mod M with a random offset o_i, so each agent's
mixture is complete while its neighbours are in random modes, as with the independent per-agent
mode draws at test (a consistency choice: copies with every agent in the same mode are not what
the test draws). The paper trains the mixture by its likelihood; we train it as MTP does
(Cui et al. 2019), because the plain mixture NLL with per-step learned σ on a shared state drove
the gradient norm from 68 to 2900 within 160 steps on one batch and let the rollouts drift, and NLL
responsibilities then picked modes whose means were not the closest (the means are what minADE
scores). Per agent, the copy with the lowest ADE wins (winner-takes-all) and

    L = best_mode_weight · ADE_win − log π_i[mode_win] − log N(p_i | μ_win, σ_win²)/T
        + kl_weight · KL(q(z) ‖ p(z))

where the Gaussian term sees the means detached and σ comes from its own head on the detached
decoder state (it only calibrates σ), and p(z) is the NRI sparsity prior [``no_edge_prior``, the
rest shared equally]. Hypotheses at test: K
samples, each with its own Gumbel graph and per-agent modes drawn from π; the trajectory is the
component's mean. N = 1 takes the most likely mode and the argmax graph (deterministic).

Double-stage training (§3.5): the first ``static_steps`` optimisation steps use the static graph
(inferred once from the observations); afterwards the dynamic re-encoding is switched on, starting
from the static weights. The stage is counted in training steps (a buffer, so checkpoints carry it),
and evaluation uses the stage training has reached (a run shorter than ``static_steps`` is scored
with the static graph it trained); ``static_steps: 0`` trains the dynamic model from the second
step on, ``dynamic: false`` stays static.
Sizes of the unofficial NBA config (edge types 6, gap 5, τ_Gumbel 0.5, 6 modes) are not
authoritative; the defaults here are sized for CPU training and named in the config.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch_geometric.utils import scatter, softmax

from loki_exp.data.batch import Forecast, SceneBatch
from loki_exp.models.agent_frame import type_units
from loki_exp.models.agent_graph import disjoint_copies
from loki_exp.models.base import ForecastModel
from loki_exp.models.cv import ConstantVelocity
from loki_exp.models.layers import mlp, rows

LOG_SIGMA_RANGE = (-3.0, 3.0)  # σ between 0.05 and 20 input_scale units


def gumbel_edge_sample(logits: Tensor, tau: float, hard: bool, noise: bool = True) -> Tensor:
    """Edge-type weights [E, L]: Gumbel-softmax (straight-through one-hot when ``hard``), or the
    plain argmax one-hot without noise."""
    if not noise:
        return F.one_hot(logits.argmax(-1), logits.shape[-1]).to(logits.dtype)
    return F.gumbel_softmax(logits, tau=tau, hard=hard, dim=-1)


class InteractionEncoder(nn.Module):
    """§3.2: attention message passing over the candidate edges → edge-type logits (+ edge state)."""

    def __init__(self, node_dim: int, hidden: int, edge_types: int) -> None:
        super().__init__()
        self.edge_in = mlp([2 * node_dim + 4, hidden, hidden])
        self.attn_proj = nn.Linear(node_dim, hidden, bias=False)
        self.attn_vec = nn.Linear(2 * hidden, 1, bias=False)
        self.node_update = mlp([node_dim + hidden, hidden, hidden])
        self.edge_out = mlp([3 * hidden, hidden, hidden])
        self.edge_gru = nn.GRUCell(hidden, hidden)
        self.to_logits = nn.Linear(hidden, edge_types)

    def forward(
        self, nodes: Tensor, relative: Tensor, edges: Tensor, edge_state: Tensor | None
    ) -> tuple[Tensor, Tensor, Tensor]:
        """(edge-type logits [E, L], new edge state [E, H], updated nodes v² [N, H])."""
        sender, receiver = edges
        num_nodes = nodes.shape[0]
        e1 = self.edge_in(torch.cat([rows(nodes, receiver), rows(nodes, sender), relative], dim=-1))
        proj = self.attn_proj(nodes)
        score = F.leaky_relu(self.attn_vec(torch.cat([rows(proj, receiver), rows(proj, sender)], dim=-1)).squeeze(-1), 0.2)
        alpha = softmax(score, receiver, num_nodes=num_nodes)
        incoming = scatter(alpha[:, None] * e1, receiver, 0, num_nodes, reduce="sum")
        v2 = self.node_update(torch.cat([nodes, incoming], dim=-1))
        e2 = self.edge_out(torch.cat([rows(v2, receiver), rows(v2, sender), e1], dim=-1))
        state = self.edge_gru(e2, edge_state)
        return self.to_logits(state), state, v2


class EvolveGraph(ForecastModel):
    """Latent, evolving interaction graph with L edge types and a multi-modal decoder."""

    def __init__(
        self,
        obs_len: int,
        pred_len: int,
        hidden: int = 64,
        edge_types: int = 4,
        modes: int = 6,
        reencode_every: int = 4,
        gumbel_tau: float = 0.5,
        hard_train: bool = True,
        no_edge_prior: float = 0.5,
        kl_weight: float = 0.1,
        best_mode_weight: float = 1.0,
        input_scale: float = 1.0,
        pedestrian_input_scale: float | None = None,
        cv_k_vehicle: int = 1,
        cv_k_pedestrian: int = 1,
        dynamic: bool = True,
        static_steps: int = 0,
        num_agent_types: int = 2,
    ) -> None:
        super().__init__()
        if edge_types < 2 or modes < 1 or reencode_every < 1 or not 0.0 < no_edge_prior < 1.0:
            raise ValueError(
                f"EvolveGraph needs edge_types >= 2, modes >= 1, reencode_every >= 1 and 0 < no_edge_prior < 1;"
                f" got {edge_types}, {modes}, {reencode_every}, {no_edge_prior}"
            )
        self.obs_len, self.pred_len = obs_len, pred_len
        self.edge_types, self.modes, self.reencode_every = edge_types, modes, reencode_every
        self.gumbel_tau, self.hard_train, self.kl_weight = gumbel_tau, hard_train, kl_weight
        self.best_mode_weight = best_mode_weight
        self.input_scale, self.dynamic, self.static_steps = input_scale, dynamic, static_steps
        self.pedestrian_input_scale = input_scale if pedestrian_input_scale is None else pedestrian_input_scale
        self.base_velocity = ConstantVelocity(cv_k_vehicle, cv_k_pedestrian)
        prior = torch.full((edge_types,), (1.0 - no_edge_prior) / (edge_types - 1))
        prior[0] = no_edge_prior
        self.register_buffer("log_prior", prior.log())
        self.register_buffer("train_steps", torch.zeros((), dtype=torch.long))
        self.history_gru = nn.GRUCell(4, hidden)
        self.type_embedding = nn.Embedding(num_agent_types, hidden)
        self.self_attribute = mlp([2 * hidden, hidden, hidden])
        self.interaction = InteractionEncoder(hidden, hidden, edge_types)
        self.messages = nn.ModuleList(mlp([2 * hidden + 4, hidden, hidden]) for _ in range(edge_types - 1))
        self.mode_code = nn.Embedding(modes, hidden)
        self.mode_logits = nn.Linear(hidden, modes)
        self.node_gru = nn.GRUCell(4 + 2 * hidden, hidden)
        self.head = nn.Linear(hidden, 2)  # displacement offset from the last observed one
        nn.init.zeros_(self.head.weight)  # an untrained decoder extrapolates constant velocity
        nn.init.zeros_(self.head.bias)
        self.scale_head = nn.Linear(hidden, 2)  # log σ, on the detached state (see the loss)

    # -------------------------------------------------------------------------- encoding
    def _units(self, agent_type: Tensor) -> Tensor:
        """[A, 1] metres per model unit of each agent: its type's input scale."""
        dtype = self.head.weight.dtype
        return type_units(agent_type, self.input_scale, self.pedestrian_input_scale, dtype)[:, None]

    def _base_displacement(self, batch: SceneBatch) -> Tensor:
        """[A, 2] metres per frame the rollout starts from: the constant-velocity reference's."""
        return self.base_velocity.displacement(batch)

    def _encode_history(self, batch: SceneBatch) -> Tensor:
        """Observation GRU state [A, H]; invalid frames keep the previous state."""
        pos = batch.obs_pos
        unit = self._units(batch.agent_type)[:, None]
        rel = (pos - pos[:, -1:]) / unit
        disp = batch.obs_vel * batch.dt / unit
        state = pos.new_zeros(batch.num_agents, self.history_gru.hidden_size)
        for t in range(batch.t_obs):
            updated = self.history_gru(torch.cat([rel[:, t], disp[:, t]], dim=-1), state)
            state = torch.where(batch.obs_valid[:, t, None], updated, state)
        return state

    def _nodes(self, history: Tensor, agent_type: Tensor) -> Tensor:
        """Self attributes v_i: the embedded history joined with the agent type."""
        return self.self_attribute(torch.cat([history, self.type_embedding(agent_type)], dim=-1))

    def _relative(self, pos: Tensor, disp: Tensor, edges: Tensor, unit: Tensor) -> Tensor:
        """r_ij: sender minus receiver position and displacement [E, 4], in the receiver's units
        (``unit`` [N, 1] of the nodes)."""
        sender, receiver = edges
        relative = [rows(pos, sender) - rows(pos, receiver), rows(disp, sender) - rows(disp, receiver)]
        return torch.cat(relative, dim=-1) / rows(unit, receiver)

    def _edge_kl(self, logits: Tensor) -> Tensor:
        """KL(q(z_ij) ‖ p(z)) summed over types, averaged over edges (0 without edges)."""
        if logits.shape[0] == 0:
            return logits.new_zeros(())
        log_q = logits.log_softmax(-1)
        return (log_q.exp() * (log_q - self.log_prior)).sum(-1).mean()

    # -------------------------------------------------------------------------- rollout
    def _initial_graph(self, batch: SceneBatch) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Static encoding of the observation graph: (history [A, H], logits [E, L], edge state
        [E, H], node states v² [A, H], mode log-weights log π [A, M])."""
        edges = batch.edge_index_aa
        history = self._encode_history(batch)
        unit = self._units(batch.agent_type)
        relative = self._relative(batch.last_obs_pos, self._base_displacement(batch), edges, unit)
        logits, edge_state, v2 = self.interaction(self._nodes(history, batch.agent_type), relative, edges, None)
        return history, logits, edge_state, v2, self.mode_logits(v2).log_softmax(-1)

    def _rollout(
        self, batch: SceneBatch, initial: tuple[Tensor, ...], mode: Tensor, sample_graph: bool, hard: bool
    ) -> tuple[Tensor, Tensor, Tensor]:
        """Decode C = ``mode.shape[0]`` hypotheses of every agent at once (C disjoint graph copies).

        ``mode`` [C, A] picks each copy's mixture component per agent. Returns mean positions
        [C, A, T, 2] (metres), log σ [C, A, T, 2] (scaled units) and the mean edge KL.
        """
        copies, num_agents = mode.shape
        history, logits, edge_state, node_state, _ = initial
        kls = [self._edge_kl(logits)]
        edges = disjoint_copies(batch.edge_index_aa, copies, num_agents)
        agent_type = batch.agent_type.repeat(copies)
        unit = self._units(agent_type)
        history, node_state = history.repeat(copies, 1), node_state.repeat(copies, 1)
        logits, edge_state = logits.repeat(copies, 1), edge_state.repeat(copies, 1)
        anchor = batch.last_obs_pos.repeat(copies, 1)
        last_disp = self._base_displacement(batch).repeat(copies, 1)
        pos, disp = anchor, last_disp
        z = gumbel_edge_sample(logits, self.gumbel_tau, hard, noise=sample_graph)
        code = self.mode_code(mode.flatten())
        # The stage training has reached, in training and evaluation alike: a model scored with a
        # re-encoding it was never trained with (a run shorter than static_steps) is scored wrongly.
        dynamic = self.dynamic and int(self.train_steps) > self.static_steps
        means, log_sigmas = [], []
        for t in range(self.pred_len):
            if dynamic and t > 0 and t % self.reencode_every == 0:  # §3.3: re-encode every τ steps
                logits, edge_state, _ = self.interaction(
                    self._nodes(history, agent_type), self._relative(pos, disp, edges, unit), edges, edge_state
                )
                kls.append(self._edge_kl(logits))
                z = gumbel_edge_sample(logits, self.gumbel_tau, hard, noise=sample_graph)
            node_state, step = self._decode_step(node_state, pos, disp, anchor, code, z, edges, unit)
            disp = last_disp + step[:, :2] * unit
            pos = pos + disp
            history = self.history_gru(torch.cat([pos - anchor, disp], dim=-1) / unit, history)
            means.append(pos)
            log_sigmas.append(step[:, 2:].clamp(*LOG_SIGMA_RANGE))
        shape = (copies, num_agents, self.pred_len, 2)
        return torch.stack(means, 1).view(shape), torch.stack(log_sigmas, 1).view(shape), torch.stack(kls).mean()

    def _decode_step(
        self, state: Tensor, pos: Tensor, disp: Tensor, anchor: Tensor, code: Tensor, z: Tensor, edges: Tensor,
        unit: Tensor,
    ) -> tuple[Tensor, Tensor]:
        """Edge-type-specific messages, GRU node update, head: (state, [Δ offset, log σ] in ``unit``)."""
        sender, receiver = edges
        pair = torch.cat([rows(state, receiver), rows(state, sender), self._relative(pos, disp, edges, unit)], dim=-1)
        per_type = torch.stack([f(pair) for f in self.messages], dim=1)  # [E, L-1, H]
        message = (z[:, 1:, None] * per_type).sum(1)
        incoming = scatter(message, receiver, 0, state.shape[0], reduce="mean")
        inputs = torch.cat([disp / unit, (pos - anchor) / unit, incoming, code], dim=-1)
        state = self.node_gru(inputs, state)
        return state, torch.cat([self.head(state), self.scale_head(state.detach())], dim=-1)

    # -------------------------------------------------------------------------- interface
    def loss(self, batch: SceneBatch) -> dict[str, Tensor]:
        if self.training:
            self.train_steps += 1
        initial = self._initial_graph(batch)
        log_pi = initial[-1]
        # copy c decodes agent i in mode (c + o_i) mod M with a random offset o_i: every agent meets
        # each of its M modes once, while its neighbours are in random modes, as at test
        offset = torch.randint(self.modes, (batch.num_agents,), device=log_pi.device)
        modes = (torch.arange(self.modes, device=log_pi.device)[:, None] + offset) % self.modes  # [M, A]
        mean, log_sigma, kl = self._rollout(batch, initial, modes, sample_graph=True, hard=self.hard_train)
        scored = batch.has_loss
        if not bool(scored.any()):
            zero = kl.new_zeros(())
            return {"best_mode_ade": zero, "mode_ce": zero, "nll": zero, "kl": kl, "total": self.kl_weight * kl}
        unit = self._units(batch.agent_type[scored])
        target = batch.fut_pos[scored] / unit[:, None]
        mu, ls = mean[:, scored] / unit[:, None], log_sigma[:, scored]
        valid = batch.fut_valid[scored].to(mu.dtype)  # [A', T]
        steps = valid.sum(-1).clamp(min=1)
        ade = ((target - mu).norm(dim=-1) * valid).sum(-1) / steps  # [M, A'] per copy
        best_copy = ade.detach().argmin(0)  # [A']
        columns = torch.arange(best_copy.numel(), device=best_copy.device)
        best_mode = modes[:, scored][best_copy, columns]
        log_normal = -0.5 * ((target - mu.detach()) / ls.exp()).pow(2) - ls - 0.5 * math.log(2 * math.pi)
        nll = -((log_normal.sum(-1) * valid).sum(-1) / steps)[best_copy, columns].mean()
        terms = {
            "best_mode_ade": ade[best_copy, columns].mean(),  # winner-takes-all regression
            "mode_ce": -log_pi[scored].gather(1, best_mode[:, None]).mean(),  # π learns the winner
            "nll": nll,  # σ of the winner (means detached)
            "kl": kl,
        }
        terms["total"] = (
            self.best_mode_weight * terms["best_mode_ade"] + terms["mode_ce"] + nll + self.kl_weight * kl
        )
        return terms

    @torch.no_grad()
    def predict(self, batch: SceneBatch, num_samples: int) -> Forecast:
        initial = self._initial_graph(batch)
        log_pi = initial[-1]
        deterministic = num_samples == 1
        if deterministic:  # the most likely mode and the argmax graph
            mode = log_pi.argmax(-1)[None]
        else:
            mode = torch.distributions.Categorical(logits=log_pi).sample((num_samples,))
        mean, _, _ = self._rollout(batch, initial, mode, sample_graph=not deterministic, hard=True)
        return Forecast(traj=mean)
