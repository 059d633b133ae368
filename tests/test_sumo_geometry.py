"""Ego pose, LOKI box convention and the pinhole camera against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from loki_exp.data.loki import rotation_zyx  # the one owner; the generator writes LOKI's convention with it
from loki_exp.data.sumo import camera
from loki_exp.data.sumo.ego import PlaneTransform, box_yaw, to_ego_frame, wrap
from loki_exp.data.sumo.simulate import sumo_heading


def test_sumo_angle_to_heading() -> None:
    # SUMO: degrees clockwise from north; LOKI/world: radians counter-clockwise from +x (east)
    assert sumo_heading(90.0) == pytest.approx(0.0)
    assert sumo_heading(0.0) == pytest.approx(math.pi / 2)
    assert sumo_heading(180.0) == pytest.approx(-math.pi / 2)


def test_rotation_is_rz_ry_rx() -> None:
    roll, pitch, yaw = 0.1, -0.2, 0.7
    rx = np.array([[1, 0, 0], [0, math.cos(roll), -math.sin(roll)], [0, math.sin(roll), math.cos(roll)]])
    ry = np.array([[math.cos(pitch), 0, math.sin(pitch)], [0, 1, 0], [-math.sin(pitch), 0, math.cos(pitch)]])
    rz = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
    r = rotation_zyx(np.array([roll]), np.array([pitch]), np.array([yaw]))[0]
    np.testing.assert_allclose(r, rz @ ry @ rx, atol=1e-12)
    np.testing.assert_allclose(rotation_zyx(np.zeros(1), np.zeros(1), np.array([math.pi / 2]))[0] @ [1, 0, 0],
                               [0, 1, 0], atol=1e-12)


def test_world_to_ego_inverts_the_pose() -> None:
    r = rotation_zyx(np.array([0.01]), np.array([0.02]), np.array([2.0]))
    t = np.array([[5.0, -3.0, 0.2]])
    p_ego = np.array([[12.0, 1.5, 0.7]])
    p_world = np.einsum("nij,nj->ni", r, p_ego) + t  # what the reader computes
    np.testing.assert_allclose(to_ego_frame(p_world, t, r), p_ego, atol=1e-12)
    # yaw-only by hand: ego at (5, -3) facing +y; a point 10 m ahead is world (5, 7)
    r90 = rotation_zyx(np.zeros(1), np.zeros(1), np.array([math.pi / 2]))
    np.testing.assert_allclose(to_ego_frame(np.array([[5.0, 7.0, 0.0]]), np.array([[5.0, -3.0, 0.0]]), r90),
                               [[10.0, 0.0, 0.0]], atol=1e-12)


def test_plane_transform_by_hand() -> None:
    plane = PlaneTransform(np.array([10.0, 0.0]), math.pi / 2)
    np.testing.assert_allclose(plane.points(np.array([[10.0, 5.0]])), [[5.0, 0.0]], atol=1e-12)
    assert plane.headings(np.array([math.pi / 2]))[0] == pytest.approx(0.0)


def test_box_yaw_is_heading_minus_ego_yaw_minus_half_pi() -> None:
    # a car driving along the ego's +x has yaw -pi/2 (its long axis is box-local y), as in the release
    assert box_yaw(np.array([0.0]), np.array([0.0]))[0] == pytest.approx(-math.pi / 2)
    assert box_yaw(np.array([math.pi / 2]), np.array([math.pi / 2]))[0] == pytest.approx(-math.pi / 2)
    assert box_yaw(np.array([math.pi]), np.array([0.0]))[0] == pytest.approx(math.pi / 2)
    assert wrap(np.array([3 * math.pi / 2]))[0] == pytest.approx(-math.pi / 2)


def test_camera_view_is_sixty_degrees() -> None:
    pos = np.array([[10.0, 5.7, 0.0], [10.0, 5.8, 0.0], [-10.0, 0.0, 0.0], [80.0, 0.0, 0.0]])
    assert list(camera.in_view(pos, max_range=60.0)) == [True, False, False, False]


def test_pinhole_box_by_hand() -> None:
    focal = 960 / math.tan(math.radians(30))  # 1662.77 px
    # a 1.8 m wide, 1 m tall box facing the camera, 10 m ahead at camera height (yaw -pi/2: its
    # long axis, dim_y, points along ego x; dim_y tiny so that the box has a single depth)
    box = camera.project_boxes(np.array([[10.0, 0.0, camera.CAMERA_HEIGHT]]), np.array([[1.8, 1e-9, 1.0]]),
                               np.array([-math.pi / 2]))[0]
    top, left, height, width = box
    assert height == pytest.approx(focal * 1.0 / 10, rel=1e-6)
    assert top == pytest.approx(604 - focal * 0.5 / 10, rel=1e-6)
    # yaw -pi/2 turns dim_x onto the ego y axis: the 1.8 m is across the view
    assert width == pytest.approx(focal * 1.8 / 10, rel=1e-6)
    assert left == pytest.approx(960 - focal * 0.9 / 10, rel=1e-6)


def test_pinhole_box_is_clipped_to_the_image() -> None:
    box = camera.project_boxes(np.array([[3.0, 1.5, 0.0]]), np.array([[2.0, 5.0, 2.0]]), np.array([0.0]))[0]
    top, left, height, width = box
    assert left == 0.0 and top >= 0 and top + height <= camera.IMAGE_HEIGHT and width > 0
