"""Agent frames: rotations checked by hand, and equal, float for float, to the textbook formula."""

from __future__ import annotations

import math

import torch

from loki_exp.models.agent_frame import AgentFrame


def frame_of(headings: list[float], scales: list[float]) -> AgentFrame:
    h = torch.tensor(headings)
    return AgentFrame(origin=torch.zeros(len(headings), 2), cos=h.cos(), sin=h.sin(), scale=torch.tensor(scales))


def test_a_quarter_turn_and_a_unit_by_hand():
    # agent 0 heads along world +y (90°), metres; agent 1 heads along world −x (180°), quarter metres
    frame = frame_of([math.pi / 2, math.pi], [1.0, 0.25])
    ahead = torch.tensor([[1.0, 0.0], [1.0, 0.0]])  # one unit along each agent's heading
    assert torch.allclose(frame.to_world(ahead), torch.tensor([[0.0, 1.0], [-0.25, 0.0]]), atol=1e-6)
    world = torch.tensor([[0.0, 2.0], [0.0, 0.5]])  # 2 m north; 0.5 m north
    # north is agent 0's "ahead" and agent 1's right-hand side (−y in its axes), 2 units of 0.25 m
    assert torch.allclose(frame.to_local(world), torch.tensor([[2.0, 0.0], [0.0, -2.0]]), atol=1e-6)
    assert torch.allclose(frame.rotate_to_world(ahead), torch.tensor([[0.0, 1.0], [-1.0, 0.0]]), atol=1e-6)


def test_rotations_are_the_textbook_floats_with_their_gradients():
    torch.manual_seed(0)
    n = 257
    heading, scale = torch.rand(n) * 2 * math.pi, torch.where(torch.rand(n) < 0.5, 1.0, 0.25)
    frame = AgentFrame(torch.zeros(n, 2), heading.cos(), heading.sin(), scale)
    c, s = frame.cos[:, None], frame.sin[:, None]
    vec = (10 * torch.randn(n, 25, 2)).requires_grad_()
    x, y = vec[..., 0], vec[..., 1]
    textbook_world = torch.stack([c * x - s * y, s * x + c * y], dim=-1) * scale[:, None, None]
    textbook_local = torch.stack([c * x + s * y, -s * x + c * y], dim=-1) / scale[:, None, None]
    for ours, textbook in ((frame.to_world(vec), textbook_world), (frame.to_local(vec), textbook_local)):
        assert torch.equal(ours, textbook)
        grad = torch.randn_like(ours)
        (ours_grad,) = torch.autograd.grad(ours, vec, grad)
        (textbook_grad,) = torch.autograd.grad(textbook, vec, grad)
        assert torch.equal(ours_grad, textbook_grad)
    index = torch.randint(0, n, (1000,))
    edges = 30 * torch.randn(1000, 4, 2)
    ci, si, ki = c[index], s[index], scale[index][:, None, None]
    ex, ey = edges[..., 0], edges[..., 1]
    assert torch.equal(frame.to_local_at(edges, index), torch.stack([ci * ex + si * ey, -si * ex + ci * ey], -1) / ki)
    back = frame.to_local(frame.to_world(vec.detach()))
    assert torch.allclose(back, vec.detach(), atol=1e-4)
