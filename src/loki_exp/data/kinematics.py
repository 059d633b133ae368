"""Displacements and velocities of masked tracks: the one place a frame difference is taken.

Batches carry observed velocities (:func:`backward_velocity`, past frames only, so nothing from
the future leaks into inputs) and the baselines work on per-step displacements
(:func:`masked_displacements`); both are the same masked difference.
"""

from __future__ import annotations

import torch
from torch import Tensor


def masked_displacements(
    pos: Tensor, valid: Tensor, first: Tensor | None = None, first_valid: Tensor | None = None
) -> tuple[Tensor, Tensor]:
    """Per-step displacements ``pos[t] - pos[t-1]`` ([A, T, 2]) and where they are defined ([A, T]).

    A displacement is 0 (and undefined) where either end is missing.

    The first step is 0 (as the S-GAN/STGCNN relative tracks) unless the previous position
    ``first`` ([A, 2]) is given, e.g. the last observed position for the future displacements.
    Zeroing by mask is what makes an invalid frame's garbage position invisible to the models.
    """
    prev = torch.cat([pos[:, :1] if first is None else first[:, None], pos[:, :-1]], dim=1)
    prev_valid = torch.cat([valid[:, :1] if first_valid is None else first_valid[:, None], valid[:, :-1]], dim=1)
    both = valid & prev_valid  # a new tensor: zeroing its first step leaves the inputs alone
    if first is None:
        both[:, 0] = False
    return torch.where(both[..., None], pos - prev, torch.zeros_like(pos)), both


def backward_velocity(pos: Tensor, valid: Tensor, dt: float) -> Tensor:
    """Velocity at each frame from that frame and the one before; 0 where either is missing."""
    return masked_displacements(pos, valid)[0] / dt
