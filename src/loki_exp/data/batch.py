"""The one sample type, the one batch type and the one prediction type of the framework.

A :class:`SceneSample` is one scenario window (numpy, built once and cached); a :class:`SceneBatch`
concatenates the agents of several scenes PyG-style (flat agent axis + ``scene`` index, edge indices
offset by the number of agents before them), so a model runs every scene of a batch through one
graph with no Python loop over scenes or agents. Every model maps a SceneBatch to a
:class:`Forecast`.

Conventions (all datasets):
* positions are world bird's-eye-view metres; time axis ``T_obs`` observed then ``T_fut`` future
  frames at ``dt`` seconds; the last observed frame is index ``T_obs - 1``;
* velocities are *backward* differences (frame k minus frame k-1, divided by dt; 0 at the first
  valid frame), so nothing from the future leaks into an observed feature;
* every agent present at the last observed frame is in the scene; only ``is_target`` agents (present
  in all ``T_obs + T_fut`` frames) have complete futures and are scored; ``has_loss`` further removes
  targets that are never trained on (e.g. cut-in samples, paper supplement §B.1);
* intentions: ``fut_intent[a, k]`` is the class (in the agent's own type vocabulary,
  :mod:`loki_exp.data.schema`) of the action ``q`` frames after future frame k, or
  :data:`~loki_exp.data.schema.IGNORE_INTENT`.

These invariants are checked once, where a batch is made (:meth:`SceneBatch.__post_init__`), so no
model re-checks them on every forward.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Sequence

import numpy as np
import torch
from torch import Tensor

from loki_exp.data import schema
from loki_exp.data.kinematics import backward_velocity


@dataclass
class SceneSample:
    """One scenario window. Shapes: A agents, R road entrance/exit nodes, E edges."""

    scenario: str
    anchor_frame: int  # frame ordinal of the last observed frame
    dt: float
    obs_pos: np.ndarray  # [A, T_obs, 2] float32
    obs_valid: np.ndarray  # [A, T_obs] bool
    obs_vehicle_action: np.ndarray  # [A, T_obs] int64, VEHICLE_INTENTS index (None for pedestrians/unknown)
    obs_pedestrian_action: np.ndarray  # [A, T_obs] int64, PEDESTRIAN_INTENTS index
    obs_lane: np.ndarray  # [A, T_obs, 6] float32, -1 unknown
    fut_pos: np.ndarray  # [A, T_fut, 2] float32 (zeros where invalid)
    fut_valid: np.ndarray  # [A, T_fut] bool
    fut_intent: np.ndarray  # [A, T_fut] int64, IGNORE_INTENT where unknown
    agent_type: np.ndarray  # [A] int64, schema.VEHICLE / schema.PEDESTRIAN
    agent_class: np.ndarray  # [A] int64, schema.AGENT_CLASS_INDEX
    is_target: np.ndarray  # [A] bool
    has_loss: np.ndarray  # [A] bool (subset of is_target)
    category: np.ndarray  # [A, len(schema.CATEGORIES)] bool
    road_pos: np.ndarray  # [R, 2] float32
    track_ids: tuple[str, ...]  # [A], for plots and debugging
    oversample_weight: float = 1.0  # > 1 for windows with rare manoeuvres (training sampler)
    #: [A] float32 world heading (rad) of each agent's box at the last observed frame; NaN where the
    #: dataset has none (ETH/UCY). Models may use it to orient an agent-centric frame.
    last_heading: np.ndarray | None = None
    #: [A, T_obs, 5] float32 :data:`schema.SIGNAL_COLUMNS` (traffic lights in the camera's view, the
    #: agent on the ego's road); None where the dataset has no such labels (ETH/UCY): no light in
    #: view, road unknown.
    obs_signal: np.ndarray | None = None

    @property
    def num_agents(self) -> int:
        return int(self.obs_pos.shape[0])


@dataclass
class SceneBatch:
    """Agents of ``num_scenes`` scenes concatenated; see the module docstring for conventions."""

    obs_pos: Tensor  # [A, T_obs, 2]
    obs_vel: Tensor  # [A, T_obs, 2] backward differences / dt
    obs_valid: Tensor  # [A, T_obs] bool
    obs_vehicle_action: Tensor  # [A, T_obs] long
    obs_pedestrian_action: Tensor  # [A, T_obs] long
    obs_lane: Tensor  # [A, T_obs, 6]
    obs_signal: Tensor  # [A, T_obs, 5] schema.SIGNAL_COLUMNS
    fut_pos: Tensor  # [A, T_fut, 2]
    fut_valid: Tensor  # [A, T_fut] bool
    fut_intent: Tensor  # [A, T_fut] long
    agent_type: Tensor  # [A] long
    agent_class: Tensor  # [A] long
    is_target: Tensor  # [A] bool
    has_loss: Tensor  # [A] bool
    category: Tensor  # [A, C] bool
    scene: Tensor  # [A] long, scene index of each agent
    road_pos: Tensor  # [R, 2]
    road_scene: Tensor  # [R] long
    edge_index_aa: Tensor  # [2, E_aa] long (sender, receiver) agent indices, both directions
    edge_index_ra: Tensor  # [2, E_ra] long (road index, agent index); road nodes never receive
    last_heading: Tensor  # [A] world box heading at the last observed frame (rad), NaN unknown
    num_scenes: int
    dt: float

    def __post_init__(self) -> None:
        problems = batch_problems(self)
        if problems:
            raise ValueError(f"invalid SceneBatch: {'; '.join(problems)}")

    @property
    def num_agents(self) -> int:
        return int(self.obs_pos.shape[0])

    @property
    def t_obs(self) -> int:
        return int(self.obs_pos.shape[1])

    @property
    def t_fut(self) -> int:
        return int(self.fut_pos.shape[1])

    @property
    def last_obs_pos(self) -> Tensor:
        """[A, 2] position at the last observed frame (every scene agent is present there)."""
        return self.obs_pos[:, -1]

    def to(self, device: torch.device | str) -> "SceneBatch":
        """Move every tensor; Lightning calls this through ``transfer_batch_to_device``."""
        moved = {}
        for f in fields(self):
            value = getattr(self, f.name)
            moved[f.name] = value.to(device) if isinstance(value, Tensor) else value
        return SceneBatch(**moved)

    def replace(self, **changes: Tensor) -> "SceneBatch":
        """A copy with some fields swapped (used by leakage and ablation tests)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update(changes)
        return SceneBatch(**values)


def _outside(values: Tensor, low: int, high: int) -> list[int]:
    """The distinct values of ``values`` outside [low, high), for the message."""
    bad = values[(values < low) | (values >= high)]
    return bad.unique().tolist() if bad.numel() else []


def batch_problems(batch: SceneBatch) -> list[str]:
    """What breaks the module docstring's invariants: class indices and intention labels in their
    vocabularies, scene indices in range, edges inside one scene, an observed frame for every agent."""
    problems = []
    ranges = {"agent_type": (batch.agent_type, len(schema.AGENT_TYPES)),
              "agent_class": (batch.agent_class, len(schema.AGENT_CLASSES)),
              "scene": (batch.scene, batch.num_scenes), "road_scene": (batch.road_scene, batch.num_scenes)}
    for name, (values, high) in ranges.items():
        if bad := _outside(values, 0, high):
            problems.append(f"{name} must be in [0, {high}), got {bad}")
    for agent_type, classes in ((schema.VEHICLE, schema.NUM_VEHICLE_INTENTS),
                                (schema.PEDESTRIAN, schema.NUM_PEDESTRIAN_INTENTS)):
        if bad := _outside(batch.fut_intent[batch.agent_type == agent_type], schema.IGNORE_INTENT, classes):
            problems.append(f"fut_intent of {schema.AGENT_TYPES[agent_type]}s must be in "
                            f"[{schema.IGNORE_INTENT}, {classes}), got {bad}")
    num_agents, num_roads = batch.num_agents, int(batch.road_pos.shape[0])
    for name, edges, senders, sender_scene in (("edge_index_aa", batch.edge_index_aa, num_agents, batch.scene),
                                               ("edge_index_ra", batch.edge_index_ra, num_roads, batch.road_scene)):
        if _outside(edges[0], 0, senders) or _outside(edges[1], 0, num_agents):
            problems.append(f"{name} has node indices out of range")
        elif edges.numel() and bool((sender_scene[edges[0]] != batch.scene[edges[1]]).any()):
            problems.append(f"{name} joins nodes of different scenes")
    if num_agents and not bool(batch.obs_valid.any(dim=1).all()):
        problems.append("every agent needs at least one valid observed frame")
    return problems


@dataclass
class Forecast:
    """What every model's ``predict`` returns. K samples, A agents, T_fut steps.

    ``traj`` is in world metres. Intention logits are given for every agent in both vocabularies
    (vehicle 8-way, pedestrian 5-way); metrics read the head matching each agent's type. Models
    without intentions leave them None.
    """

    traj: Tensor  # [K, A, T_fut, 2]
    vehicle_intent_logits: Tensor | None = None  # [K, A, T_fut, 8]
    pedestrian_intent_logits: Tensor | None = None  # [K, A, T_fut, 5]
    sample_prob: Tensor | None = None  # [K, A], sums to 1 over K (Brier-minFDE); None: uniform 1/K

    @property
    def num_samples(self) -> int:
        return int(self.traj.shape[0])


def _signal_or_unknown(sample: SceneSample) -> np.ndarray:
    """The sample's signal flags, or those of "no light in view, road unknown" where it has none."""
    if sample.obs_signal is not None:
        return sample.obs_signal
    return np.broadcast_to(np.asarray(schema.SIGNAL_UNKNOWN, np.float32),
                           (*sample.obs_valid.shape, len(schema.SIGNAL_COLUMNS)))


def collate_scenes(samples: Sequence[SceneSample], agent_radius: float, road_radius: float) -> SceneBatch:
    """Concatenate scenes into one graph batch; edges are built per scene then offset."""
    from loki_exp.data.graph import scene_edges  # local import: graph imports nothing from here

    if not samples:
        raise ValueError("collate_scenes got an empty list of samples")
    cat = lambda name, dtype: torch.as_tensor(np.concatenate([getattr(s, name) for s in samples]), dtype=dtype)
    obs_pos = cat("obs_pos", torch.float32)
    obs_valid = cat("obs_valid", torch.bool)
    dt = samples[0].dt
    aa, ra = [], []
    agent_offset = road_offset = 0
    for s in samples:
        e_aa, e_ra = scene_edges(s.obs_pos[:, -1], s.road_pos, agent_radius, road_radius)
        aa.append(e_aa + agent_offset)
        ra.append(e_ra + np.array([[road_offset], [agent_offset]]))
        agent_offset += s.num_agents
        road_offset += s.road_pos.shape[0]
    counts = [s.num_agents for s in samples]
    road_counts = [s.road_pos.shape[0] for s in samples]
    return SceneBatch(
        obs_pos=obs_pos,
        obs_vel=backward_velocity(obs_pos, obs_valid, dt),
        obs_valid=obs_valid,
        obs_vehicle_action=cat("obs_vehicle_action", torch.long),
        obs_pedestrian_action=cat("obs_pedestrian_action", torch.long),
        obs_lane=cat("obs_lane", torch.float32),
        obs_signal=torch.as_tensor(np.concatenate([_signal_or_unknown(s) for s in samples]), dtype=torch.float32),
        fut_pos=cat("fut_pos", torch.float32),
        fut_valid=cat("fut_valid", torch.bool),
        fut_intent=cat("fut_intent", torch.long),
        agent_type=cat("agent_type", torch.long),
        agent_class=cat("agent_class", torch.long),
        is_target=cat("is_target", torch.bool),
        has_loss=cat("has_loss", torch.bool),
        category=cat("category", torch.bool),
        scene=torch.repeat_interleave(torch.arange(len(samples)), torch.tensor(counts)),
        road_pos=torch.as_tensor(
            np.concatenate([s.road_pos.reshape(-1, 2) for s in samples]), dtype=torch.float32
        ),
        road_scene=torch.repeat_interleave(torch.arange(len(samples)), torch.tensor(road_counts)),
        edge_index_aa=torch.as_tensor(np.concatenate(aa, axis=1), dtype=torch.long),
        edge_index_ra=torch.as_tensor(np.concatenate(ra, axis=1), dtype=torch.long),
        last_heading=torch.as_tensor(np.concatenate([
            s.last_heading if s.last_heading is not None else np.full(s.num_agents, np.nan) for s in samples
        ]), dtype=torch.float32),
        num_scenes=len(samples),
        dt=dt,
    )
