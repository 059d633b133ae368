"""The mirror augmentation: geometry and labels mirrored together, training epochs keep their length."""

from __future__ import annotations

import numpy as np
import torch

from loki_exp.data import schema
from loki_exp.data.augment import mirror_sample
from loki_exp.data.datamodule import EpochSeededSampler
from loki_exp.models.cv import ConstantVelocity
from loki_exp.data.batch import collate_scenes
from scenes import make_scene

TURN_LEFT, TURN_RIGHT = schema.VEHICLE_INTENTS.index("Turn left"), schema.VEHICLE_INTENTS.index("Turn right")


def test_mirror_flips_y_and_swaps_left_right_labels() -> None:
    sample = make_scene(np.random.default_rng(3), num_agents=6)
    sample.fut_intent[1, :3] = [TURN_LEFT, TURN_RIGHT, schema.IGNORE_INTENT]  # agent 1 is a vehicle
    sample.obs_vehicle_action[2, -2:] = [TURN_RIGHT, TURN_LEFT]
    sample.obs_lane[1, :, :2] = [1.0, 0.0]  # right-turn lane
    sample.last_heading = np.array([0.5, -1.0, np.nan, 3.0, 0.0, 2.0], dtype=np.float32)
    mirrored = mirror_sample(sample)

    np.testing.assert_array_equal(mirrored.obs_pos[..., 0], sample.obs_pos[..., 0])
    np.testing.assert_array_equal(mirrored.obs_pos[..., 1], -sample.obs_pos[..., 1])
    np.testing.assert_array_equal(mirrored.fut_pos[..., 1], -sample.fut_pos[..., 1])
    np.testing.assert_array_equal(mirrored.road_pos * [1, -1], sample.road_pos)
    np.testing.assert_array_equal(mirrored.last_heading[[0, 1, 3]], [-0.5, 1.0, -3.0])
    assert np.isnan(mirrored.last_heading[2])
    assert mirrored.fut_intent[1, :3].tolist() == [TURN_RIGHT, TURN_LEFT, schema.IGNORE_INTENT]
    assert mirrored.obs_vehicle_action[2, -2:].tolist() == [TURN_LEFT, TURN_RIGHT]
    assert mirrored.obs_lane[1, 0, :2].tolist() == [0.0, 1.0]
    # pedestrian labels (agent 0) have no side; the input sample is untouched
    np.testing.assert_array_equal(mirrored.fut_intent[0], sample.fut_intent[0])
    assert sample.fut_intent[1, 0] == TURN_LEFT and sample.obs_pos[0, 0, 1] != mirrored.obs_pos[0, 0, 1]
    # mirroring twice gives the window back
    twice = mirror_sample(mirrored)
    for name in ("obs_pos", "fut_pos", "road_pos", "fut_intent", "obs_vehicle_action", "obs_lane"):
        np.testing.assert_array_equal(getattr(twice, name), getattr(sample, name))


def test_mirrored_constant_velocity_forecast_is_the_mirror_image() -> None:
    sample = make_scene(np.random.default_rng(4))
    cv = ConstantVelocity()
    plain = cv.predict(collate_scenes([sample], 20.0, 35.0), 1).traj
    mirrored = cv.predict(collate_scenes([mirror_sample(sample)], 20.0, 35.0), 1).traj
    torch.testing.assert_close(mirrored, plain * torch.tensor([1.0, -1.0]))


def test_sampler_draws_a_fixed_count_from_the_doubled_pool() -> None:
    sampler = EpochSeededSampler(20, seed=1, draws=10)
    order = list(sampler)
    assert len(sampler) == 10 and len(order) == 10 and len(set(order)) == 10 and max(order) < 20
    sampler.set_epoch(1)
    assert list(sampler) != order
    weighted = EpochSeededSampler(4, seed=1, weights=torch.tensor([0.0, 0.0, 1.0, 1.0], dtype=torch.double), draws=6)
    assert len(list(weighted)) == 6 and set(weighted) <= {2, 3}
