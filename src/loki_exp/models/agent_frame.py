"""Agent-centric coordinate frames: each agent's world motion seen from its own position and heading.

Trajectories are rotation- and translation-equivariant, but a network fed world coordinates has to
learn that from data; 64 simulated scenarios are not enough (the world-frame LOKI model stayed
behind constant velocity). Expressing every agent's history, goal and velocities in a frame at its
last observed position, x axis along its heading, gives the network one canonical problem per agent.
The paper does not say which frame it uses; this is the usual choice of trajectory forecasters.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from loki_exp.data import schema


def type_units(agent_type: Tensor, vehicle_scale: float, pedestrian_scale: float, dtype: torch.dtype) -> Tensor:
    """[A] metres per model unit of each agent, by its type: a pedestrian moves ~8x less than a
    car per frame, so in shared units its inputs and errors hardly count (issue 9)."""
    return torch.where(agent_type == schema.VEHICLE, vehicle_scale, pedestrian_scale).to(dtype)


@dataclass
class AgentFrame:
    """Per-agent frames: origin [A, 2] (world metres), heading as cos/sin [A], and the unit [A]
    (metres per model unit: the agent type's typical motion, so that a pedestrian's 0.3 m per
    frame weighs in the loss and the inputs as much as a car's 2 m)."""

    origin: Tensor
    cos: Tensor
    sin: Tensor
    scale: Tensor

    @classmethod
    def from_motion(
        cls, origin: Tensor, velocity: Tensor, box_heading: Tensor, min_speed: float, scale: Tensor
    ) -> "AgentFrame":
        """x axis along ``velocity`` where the agent moves at ``min_speed`` m/s or more; else along
        its box heading where known (a stopped car still faces its lane); else the world x axis."""
        motion = torch.atan2(velocity[:, 1], velocity[:, 0])
        heading = torch.where(torch.isfinite(box_heading), box_heading, torch.zeros_like(box_heading))
        heading = torch.where(velocity.norm(dim=-1) >= min_speed, motion, heading)
        return cls(origin=origin, cos=heading.cos(), sin=heading.sin(), scale=scale)

    def repeat(self, k: int) -> "AgentFrame":
        """The frames of K stacked copies of the agents ([K·A])."""
        return AgentFrame(self.origin.repeat(k, 1), self.cos.repeat(k), self.sin.repeat(k), self.scale.repeat(k))

    def to_local(self, vec: Tensor) -> Tensor:
        """World metres [A, ..., 2] -> the agents' axes and units."""
        return self.rotate_to_local(vec) / self._broadcast(vec, self.scale)[..., None]

    def to_world(self, vec: Tensor) -> Tensor:
        """Agent axes and units [A, ..., 2] -> world-axis metres (no translation)."""
        return self.rotate_to_world(vec) * self._broadcast(vec, self.scale)[..., None]

    def rotate_to_local(self, vec: Tensor) -> Tensor:
        """World-axis vectors [A, ..., 2] -> the agents' axes (no translation)."""
        return _rotate(vec, self._broadcast(vec, self.cos), -self._broadcast(vec, self.sin))

    def to_local_at(self, vec: Tensor, index: Tensor) -> Tensor:
        """World metres [E, ..., 2] into the axes and units of agent ``index`` [E] each (the receiver's)."""
        shape = (-1,) + (1,) * (vec.dim() - 2)
        cos, sin, scale = (t.index_select(0, index).reshape(shape) for t in (self.cos, self.sin, self.scale))
        return _rotate(vec, cos, -sin) / scale[..., None]

    def rotate_to_world(self, vec: Tensor) -> Tensor:
        """Agent-axis vectors [A, ..., 2] -> world axes (no translation)."""
        return _rotate(vec, self._broadcast(vec, self.cos), self._broadcast(vec, self.sin))

    @staticmethod
    def _broadcast(vec: Tensor, per_agent: Tensor) -> Tensor:
        """[A] -> [A, 1, ..., 1] against one coordinate ``vec[..., i]`` of ``vec`` [A, ..., 2]."""
        return per_agent.reshape((-1,) + (1,) * (vec.dim() - 2))


def _rotate(vec: Tensor, c: Tensor, s: Tensor) -> Tensor:
    """Vectors [..., 2] rotated by the angle whose cosine and sine are ``c``, ``s`` (broadcast to vec[..., 0])."""
    x, y = vec[..., 0], vec[..., 1]
    return torch.stack([c * x - s * y, s * x + c * y], dim=-1)
