"""Small hand-made scenes for model, metric and system tests (no reader, no simulator needed).

Agents move with constant velocity plus a gentle turn, so a real model can learn them and a
constant-velocity extrapolation is a meaningful, beatable reference.
"""

from __future__ import annotations

import numpy as np
import torch

from loki_exp.data import schema
from loki_exp.data.batch import SceneBatch, SceneSample, collate_scenes


def make_scene(
    rng: np.random.Generator,
    num_agents: int = 6,
    num_roads: int = 3,
    t_obs: int = 15,
    t_fut: int = 25,
    dt: float = 0.2,
    scenario: str = "scenario_000",
) -> SceneSample:
    """A scene of vehicles and pedestrians within ~30 m; every agent is a target."""
    t = np.arange(t_obs + t_fut) * dt
    types = np.array([schema.VEHICLE if i % 3 else schema.PEDESTRIAN for i in range(num_agents)])
    speed = np.where(types == schema.VEHICLE, rng.uniform(3, 10, num_agents), rng.uniform(0.8, 1.6, num_agents))
    heading0 = rng.uniform(-np.pi, np.pi, num_agents)
    turn_rate = rng.uniform(-0.15, 0.15, num_agents)
    start = rng.uniform(-15, 15, (num_agents, 2))
    heading = heading0[:, None] + turn_rate[:, None] * t[None]
    step = np.stack([np.cos(heading), np.sin(heading)], -1) * (speed[:, None, None] * dt)
    pos = (start[:, None] + np.cumsum(step, axis=1)).astype(np.float32)
    turning = np.abs(turn_rate) > 0.1
    veh_int = np.where(turning[:, None], np.where(turn_rate[:, None] > 0, 4, 5), 0).repeat(t_obs + t_fut, 1)
    ped_int = np.zeros((num_agents, t_obs + t_fut), dtype=np.int64)
    vehicle_action = np.where(types[:, None] == schema.VEHICLE, veh_int, schema.VEHICLE_NONE)
    pedestrian_action = np.where(types[:, None] == schema.PEDESTRIAN, ped_int, schema.PEDESTRIAN_NONE)
    intent = np.where(types[:, None] == schema.VEHICLE, vehicle_action, pedestrian_action)
    category = np.zeros((num_agents, len(schema.CATEGORIES)), dtype=bool)
    category[:, 0] = types == schema.PEDESTRIAN
    category[:, 1] = types == schema.VEHICLE
    category[:, 3] = (types == schema.VEHICLE) & turning
    lane = np.where(types[:, None, None] == schema.VEHICLE, np.array([0, 0, 1, 0, 0, 0]), 0)
    return SceneSample(
        scenario=scenario,
        anchor_frame=t_obs - 1,
        dt=dt,
        obs_pos=pos[:, :t_obs],
        obs_valid=np.ones((num_agents, t_obs), dtype=bool),
        obs_vehicle_action=vehicle_action[:, :t_obs].astype(np.int64),
        obs_pedestrian_action=pedestrian_action[:, :t_obs].astype(np.int64),
        obs_lane=np.broadcast_to(lane, (num_agents, t_obs, 6)).astype(np.float32).copy(),
        fut_pos=pos[:, t_obs:],
        fut_valid=np.ones((num_agents, t_fut), dtype=bool),
        fut_intent=intent[:, t_obs:].astype(np.int64),
        agent_type=types.astype(np.int64),
        agent_class=np.where(types == schema.VEHICLE, 0, schema.AGENT_CLASS_INDEX["Pedestrian"]).astype(np.int64),
        is_target=np.ones(num_agents, dtype=bool),
        has_loss=np.ones(num_agents, dtype=bool),
        category=category,
        road_pos=rng.uniform(-25, 25, (num_roads, 2)).astype(np.float32),
        track_ids=tuple(f"agent-{i}" for i in range(num_agents)),
        # a red light in view for the first half of the history, green after; vehicles on the ego's road
        obs_signal=np.stack(np.broadcast_arrays(
            np.arange(t_obs) < t_obs // 2, 0, np.arange(t_obs) >= t_obs // 2, 0,
            np.where(types == schema.VEHICLE, 1, -1)[:, None]), axis=-1).astype(np.float32),
    )


def make_batch(
    seed: int = 0, num_scenes: int = 2, t_obs: int = 15, t_fut: int = 25, **kwargs: int
) -> SceneBatch:
    """A collated batch of ``num_scenes`` random scenes with the LOKI graph radii."""
    rng = np.random.default_rng(seed)
    samples = [make_scene(rng, t_obs=t_obs, t_fut=t_fut, scenario=f"scenario_{i:03d}", **kwargs) for i in range(num_scenes)]
    return collate_scenes(samples, agent_radius=20.0, road_radius=35.0)


def fit_one_batch(
    model: torch.nn.Module, batch: SceneBatch, steps: int, lr: float, clip: float | None = None
) -> list[dict[str, float]]:
    """Adam on ``model.loss(batch)["total"]`` for ``steps`` steps (overfitting tests); the loss
    terms of every step, as floats."""
    optimiser = torch.optim.Adam(model.parameters(), lr=lr)
    history = []
    for _ in range(steps):
        terms = model.loss(batch)
        optimiser.zero_grad()
        terms["total"].backward()
        if clip is not None:
            torch.nn.utils.clip_grad_norm_(model.parameters(), clip)
        optimiser.step()
        history.append({name: float(value) for name, value in terms.items()})
    return history
