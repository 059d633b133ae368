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


@dataclass
class AgentFrame:
    """Per-agent frames: origin [A, 2] (world metres) and heading as cos/sin [A]."""

    origin: Tensor
    cos: Tensor
    sin: Tensor

    @classmethod
    def from_motion(cls, origin: Tensor, velocity: Tensor, box_heading: Tensor, min_speed: float) -> "AgentFrame":
        """x axis along ``velocity`` where the agent moves at ``min_speed`` m/s or more; else along
        its box heading where known (a stopped car still faces its lane); else the world x axis."""
        motion = torch.atan2(velocity[:, 1], velocity[:, 0])
        heading = torch.where(torch.isfinite(box_heading), box_heading, torch.zeros_like(box_heading))
        heading = torch.where(velocity.norm(dim=-1) >= min_speed, motion, heading)
        return cls(origin=origin, cos=heading.cos(), sin=heading.sin())

    def repeat(self, k: int) -> "AgentFrame":
        """The frames of K stacked copies of the agents ([K·A])."""
        return AgentFrame(self.origin.repeat(k, 1), self.cos.repeat(k), self.sin.repeat(k))

    def rotate_to_local(self, vec: Tensor) -> Tensor:
        """World-axis vectors [A, ..., 2] -> the agents' axes (no translation)."""
        c, s = self._broadcast(vec)
        x, y = vec[..., 0], vec[..., 1]
        return torch.stack([c * x + s * y, -s * x + c * y], dim=-1)

    def rotate_to_local_at(self, vec: Tensor, index: Tensor) -> Tensor:
        """Vectors [E, 2] into the axes of agent ``index`` [E] each (edge features, receiver's frame)."""
        c, s = self.cos[index], self.sin[index]
        x, y = vec[:, 0], vec[:, 1]
        return torch.stack([c * x + s * y, -s * x + c * y], dim=-1)

    def rotate_to_world(self, vec: Tensor) -> Tensor:
        """Agent-axis vectors [A, ..., 2] -> world axes (no translation)."""
        c, s = self._broadcast(vec)
        x, y = vec[..., 0], vec[..., 1]
        return torch.stack([c * x - s * y, s * x + c * y], dim=-1)

    def _broadcast(self, vec: Tensor) -> tuple[Tensor, Tensor]:
        shape = (-1,) + (1,) * (vec.dim() - 2)
        return self.cos.reshape(shape), self.sin.reshape(shape)
