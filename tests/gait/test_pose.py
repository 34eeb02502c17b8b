"""geometry_msgs/Pose → walk command: REP-103 mapping and yaw from the whole quaternion."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from spidercal.errors import BadInput
from spidercal.gait.pose import parse_pose, yaw_from_quaternion


def quaternion(yaw, roll=0.0, pitch=0.0):
    """ZYX Euler → quaternion (x, y, z, w), written out independently."""
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def test_forward_and_left_in_ros_is_forward_and_left_here():
    cmd = parse_pose("position: {x: 0.2, y: 0.1, z: 0.0}\norientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}")
    assert (cmd.dz, cmd.dx, cmd.phi) == pytest.approx((20.0, -10.0, 0.0))


def test_one_line_as_typed_in_a_shell():
    cmd = parse_pose("position: {x: 0.1, y: 0.05, z: 0}, orientation: {x: 0, y: 0, z: 0, w: 1}")
    assert (cmd.dz, cmd.dx, cmd.phi) == pytest.approx((10.0, -5.0, 0.0))


def test_a_left_turn_in_ros_is_a_negative_phi_here():
    # 45° counter-clockwise about ROS z (up): z = sin(22.5°), w = cos(22.5°)
    cmd = parse_pose("{position: {x: 0, y: 0, z: 0}, orientation: {x: 0, y: 0, z: 0.3826834, w: 0.9238795}}")
    assert cmd.phi == pytest.approx(-math.pi / 4, abs=1e-6)


def test_the_thesis_messages_decode_correctly():
    # rostopic pub ... '[2, 0, 0]' '[0.92388, 0, 0, 0]' (thesis fig. 30): 0.92388 = cos 22.5° is the
    # w of a 45° turn, but a Pose lists x, y, z, w: as sent it is a half turn about x (a roll),
    # with no yaw at all; the firmware's 2·acos(orientation.x) read 45° out of it
    cmd = parse_pose("[[2, 0, 0], [0.92388, 0, 0, 0]]")
    assert cmd.dz == pytest.approx(200.0) and cmd.phi == pytest.approx(0.0, abs=1e-9)
    cmd = parse_pose("[[-0.5, -2, 0], [1, 0, 0, 0]]")
    assert (cmd.dz, cmd.dx) == pytest.approx((-50.0, 200.0))


@given(st.floats(-math.pi + 1e-6, math.pi - 1e-6), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))
def test_yaw_is_recovered_with_roll_and_pitch(yaw, roll, pitch):
    assert yaw_from_quaternion(*quaternion(yaw, roll, pitch)) == pytest.approx(yaw, abs=1e-9)


def test_yaw_does_not_need_a_unit_quaternion():
    x, y, z, w = quaternion(1.0)
    assert yaw_from_quaternion(3 * x, 3 * y, 3 * z, 3 * w) == pytest.approx(1.0)


@pytest.mark.parametrize(
    "text, message",
    [
        ("position: {x: .nan, y: 0, z: 0}", "not a finite number"),
        ("position: {x: 1, y: 0}", "position needs x, y, z"),
        ("orientation: {x: 0, y: 0, z: 0, w: 1}", "expected 'position"),
        ("[[1, 0, 0], [0, 0, 0, 0]]", "all zeros"),
        ("position: [1, 0, 0]\norientation: {x: 0, y: 0, z: 0, q: 1}", "unknown: q"),
        ("position: {x: 1, y: 0, z: 0", "cannot read"),
    ],
)
def test_bad_poses_say_why(text, message):
    with pytest.raises(BadInput, match=message):
        parse_pose(text)
