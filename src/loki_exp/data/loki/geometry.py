"""LOKI's pose convention: ego -> world with R = Rz(yaw) Ry(pitch) Rx(roll), boxes to world.

The one owner of the rotation: the reader applies it, the SUMO generator writes odometry with it.
An agent's heading is the world direction of its box's long (local y) axis, which is odom yaw +
box yaw + pi/2 on level ground.
"""

from __future__ import annotations

import numpy as np


def rotation_zyx(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """[..., 3, 3] R = Rz(yaw) Ry(pitch) Rx(roll): the ego -> world rotation of LOKI odometry."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.stack(
        [
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
            np.stack([-sp, cp * sr, cp * cr], -1),
        ],
        -2,
    )


def boxes_to_world(pos_ego: np.ndarray, box_yaw: np.ndarray, odom: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions [N, 3] and headings [N] of boxes; ``odom`` [N, 6] is x, y, z, roll, pitch, yaw.

    The heading is the world bird's-eye direction of the box-local +y axis (the long axis), i.e.
    R @ Rz(box_yaw) @ (0, 1, 0).
    """
    rot = rotation_zyx(odom[:, 3], odom[:, 4], odom[:, 5])
    pos_world = np.einsum("nij,nj->ni", rot, pos_ego) + odom[:, :3]
    long_axis_ego = np.stack([-np.sin(box_yaw), np.cos(box_yaw), np.zeros_like(box_yaw)], -1)
    long_axis_world = np.einsum("nij,nj->ni", rot, long_axis_ego)
    return pos_world, np.arctan2(long_axis_world[:, 1], long_axis_world[:, 0])
