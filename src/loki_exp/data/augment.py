"""Training-time augmentation: the left-right mirror image of a scene.

Why: the embedded benchmark's ``small`` preset has 45 training scenarios, and the LOKI model
overfits them (issue 9: validation intention accuracy peaks around epoch 10 while the training
loss keeps falling). Traffic seen in a mirror is still traffic: a left-hand network becomes a
right-hand one, a left turn a right turn. So every training window also exists mirrored, with its
labels mirrored the same way, and the models, which are rotation invariant in their agent frames,
see twice as many distinct scenes. Validation and test are never mirrored.

Mirroring is y → −y in world coordinates (positions, road nodes), heading → −heading, and the
left/right labels swapped: vehicle ``Turn left`` ↔ ``Turn right`` (observed actions and future
intentions; lane changes are one merged class) and the lane flags ``Right turn`` ↔ ``Left turn``.
Pedestrian labels have no side.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from loki_exp.data import schema
from loki_exp.data.batch import SceneSample

_TURN_LEFT = schema.VEHICLE_INTENTS.index("Turn left")
_TURN_RIGHT = schema.VEHICLE_INTENTS.index("Turn right")
_LANE_RIGHT_TURN = schema.LANE_COLUMNS.index("lane_right_turn")
_LANE_LEFT_TURN = schema.LANE_COLUMNS.index("lane_left_turn")


def _swap_turns(labels: np.ndarray) -> np.ndarray:
    """Vehicle labels with Turn left and Turn right exchanged (other values, -1 included, kept)."""
    out = labels.copy()
    out[labels == _TURN_LEFT] = _TURN_RIGHT
    out[labels == _TURN_RIGHT] = _TURN_LEFT
    return out


def _flip_y(points: np.ndarray) -> np.ndarray:
    out = points.copy()
    out[..., 1] = -out[..., 1]
    return out


def mirror_sample(sample: SceneSample) -> SceneSample:
    """The window seen in a mirror along the world x-axis, labels mirrored with it."""
    is_vehicle = sample.agent_type == schema.VEHICLE
    fut_intent = np.where(is_vehicle[:, None], _swap_turns(sample.fut_intent), sample.fut_intent)
    lane = sample.obs_lane.copy()
    lane[..., [_LANE_RIGHT_TURN, _LANE_LEFT_TURN]] = sample.obs_lane[..., [_LANE_LEFT_TURN, _LANE_RIGHT_TURN]]
    return replace(
        sample,
        obs_pos=_flip_y(sample.obs_pos),
        fut_pos=_flip_y(sample.fut_pos),
        road_pos=_flip_y(sample.road_pos),
        obs_vehicle_action=_swap_turns(sample.obs_vehicle_action),
        obs_lane=lane,
        fut_intent=fut_intent,
        last_heading=None if sample.last_heading is None else -sample.last_heading,
    )
