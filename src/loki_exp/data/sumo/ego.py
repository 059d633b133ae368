"""Ego pose -> LOKI odometry, and world agents -> ego-frame boxes with LOKI's conventions.

The odometry ("world") frame of a scenario is SUMO's plane moved to an arbitrary origin: the ego's
pose some metres before the scenario starts, as in the real release whose odometry does not start
at zero. Roll and pitch are small (a car body on a flat road); the pose matrix is LOKI's
R = Rz(yaw) Ry(pitch) Rx(roll). Boxes are written in the ego frame with heading = yaw + pi/2
(the long axis is box-local y, so ``dim_y`` is the length) and a few centimetres of annotation noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EgoSpec:
    origin_back: tuple[float, float] = (5.0, 40.0)  # m behind the first pose where odometry starts
    roll_pitch_amplitude: float = 0.01  # rad
    ego_height: float = 0.2  # m, z of the ego frame origin above the road in the odometry frame
    position_noise: float = 0.03  # m (annotation noise, per coordinate)
    yaw_noise: float = 0.01  # rad
    size_jitter: float = 0.03  # relative, drawn once per track


@dataclass(frozen=True)
class PlaneTransform:
    """SUMO plane -> odometry frame: p_odom = Rz(-theta) (p - origin)."""

    origin: np.ndarray  # [2]
    theta: float

    def points(self, xy: np.ndarray) -> np.ndarray:
        c, s = np.cos(self.theta), np.sin(self.theta)
        d = np.asarray(xy, dtype=float) - self.origin
        return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)

    def headings(self, heading: np.ndarray) -> np.ndarray:
        return wrap(np.asarray(heading) - self.theta)


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angles in (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2 * np.pi)


def odometry_origin(rng: np.random.Generator, xy0: np.ndarray, heading0: float, spec: EgoSpec) -> PlaneTransform:
    """An origin behind the first ego pose, roughly aligned with its heading."""
    back = rng.uniform(*spec.origin_back)
    lateral = rng.normal(0.0, 1.0)
    c, s = np.cos(heading0), np.sin(heading0)
    origin = np.asarray(xy0, dtype=float) - back * np.array([c, s]) + lateral * np.array([-s, c])
    return PlaneTransform(origin, float(heading0 + rng.normal(0.0, 0.03)))


def body_motion(rng: np.random.Generator, n: int, dt: float, spec: EgoSpec) -> np.ndarray:
    """[n, 3] (z, roll, pitch): slow smooth oscillations of the body on its suspension."""
    t = np.arange(n) * dt
    out = np.empty((n, 3))
    for k, (base, amp) in enumerate(((spec.ego_height, 0.02), (0.0, spec.roll_pitch_amplitude),
                                      (0.0, spec.roll_pitch_amplitude))):
        freq, phase = rng.uniform(0.1, 0.5), rng.uniform(0, 2 * np.pi)
        out[:, k] = base + amp * rng.uniform(0.3, 1.0) * np.sin(2 * np.pi * freq * t + phase)
    return out


def to_ego_frame(points: np.ndarray, pose_t: np.ndarray, pose_r: np.ndarray) -> np.ndarray:
    """World points [n, 3] -> ego frame with each row's pose (t [n, 3], R [n, 3, 3]): R^T (p - t)."""
    return np.einsum("nji,nj->ni", pose_r, points - pose_t)


def box_yaw(world_heading: np.ndarray, ego_yaw: np.ndarray) -> np.ndarray:
    """LOKI box yaw in the ego frame: the heading is yaw + pi/2 (long axis = box-local y)."""
    return wrap(world_heading - ego_yaw - np.pi / 2)
