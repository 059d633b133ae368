"""Masked frame differences: displacements and backward velocities."""

from __future__ import annotations

import torch

from loki_exp.data.kinematics import backward_velocity, masked_displacements


def test_backward_velocity_uses_past_only():
    pos = torch.tensor([[[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [6.0, 0.0]]])
    valid = torch.tensor([[False, True, True, True]])
    vel = backward_velocity(pos, valid, dt=0.5)
    assert torch.allclose(vel[0, :, 0], torch.tensor([0.0, 0.0, 4.0, 6.0]))


def test_masked_displacements_with_and_without_a_first_position():
    pos = torch.tensor([[[1.0, 0.0], [9.0, 9.0], [4.0, 0.0], [6.0, 1.0]]])
    valid = torch.tensor([[True, False, True, True]])
    disp, defined = masked_displacements(pos, valid)
    assert disp[0].tolist() == [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [2.0, 1.0]]  # the gap hides 9, 9
    assert defined[0].tolist() == [False, False, False, True]
    disp, defined = masked_displacements(pos, valid, first=torch.tensor([[0.0, 0.0]]), first_valid=torch.tensor([True]))
    assert disp[0, 0].tolist() == [1.0, 0.0] and defined[0].tolist() == [True, False, False, True]
