"""REP-103: the reflection, the names, and a body pose as world → base_link."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spidercal.rep103 import JOINT_NAMES, body_pose, foot_link, from_ros, joint_name, to_ros


def test_the_reflection_and_its_inverse():
    p = np.array([[1.0, 2.0, 3.0], [-4.0, 0.5, 10.0]])  # x right, y up, z forward, cm
    r = to_ros(p)
    assert r[0].tolist() == [0.03, -0.01, 0.02]  # forward, left, up, in m
    assert np.allclose(from_ros(r), p, atol=1e-12)
    assert np.linalg.det(np.array([to_ros(e) for e in np.eye(3)]) * 100) == pytest.approx(-1.0)  # a reflection


def test_the_names():
    assert joint_name("RF", 2) == "RF_2" and foot_link("LB") == "LB_foot"
    assert JOINT_NAMES[:3] == ("RF_1", "RF_2", "RF_3") and len(set(JOINT_NAMES)) == 12


def test_a_right_turn_is_a_negative_ros_yaw():
    (tx, ty, tz), (qx, qy, qz, qw) = body_pose(x=10.0, z=20.0, yaw=math.radians(90), height=6.0)
    assert (tx, ty, tz) == pytest.approx((0.20, -0.10, 0.06))
    assert math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz)) == pytest.approx(-math.pi / 2)
    assert qx * qx + qy * qy + qz * qz + qw * qw == pytest.approx(1.0)
