"""Walks streamed through the Rig and its safety gate into the simulator.

Short walks at the trace's own timing: a good robot ends where the plan says, with its
planted feet holding (issue 8: slide ≤ 0.5 cm, end within 1 cm + 2 %, tilt under 5°), and
each way a robot or a plan can go wrong — a servo mounted the other way round, a floor
with no grip, servos left to sag under their loads — shows in the metric that should
catch it.
"""

from __future__ import annotations

import math

import pytest

from spidercal.kinematics import LEGS

from .conftest import flipped, tolerance, walk

SIDEWAYS = (10.0, 0.0, 0.0)  # 10 cm to the right: two steps, about 2 s


@pytest.fixture(scope="module")
def good():
    return walk(*SIDEWAYS)


def test_a_short_walk_ends_where_it_was_planned(good):
    r = good.report
    assert r.expected == pytest.approx(good.expected) and good.expected[0] == pytest.approx(10.0)
    assert r.position_error < tolerance(*SIDEWAYS[:2])
    assert abs(r.yaw_error) < 2.0
    assert r.duration == pytest.approx(good.duration + 0.5, abs=0.03)  # the walk, then the settle
    assert r.body_contacts == 0 and r.feet_down == list(LEGS)
    assert 0.0 < max(r.max_roll, r.max_pitch) < 10.0
    assert set(r.slip) == set(LEGS) and all(0.0 <= s < 100.0 for s in r.slip.values())


@pytest.mark.parametrize("servo", [("RF", 1), ("LB", 3)], ids=["RF.1", "LB.3"])
def test_a_servo_mounted_the_other_way_round_walks_the_robot_elsewhere(servo):
    r = walk(*SIDEWAYS, robot=flipped(*servo)).report
    assert r.position_error > 2 * tolerance(*SIDEWAYS[:2]), r.lines()  # misses its end pose
    assert r.max_slip > 0.5, r.lines()  # and its feet slide, fighting the servo


def test_on_a_slippery_floor_the_feet_slide(good):
    icy = walk(*SIDEWAYS, friction=0.05).report
    assert icy.max_slip > 5.0 and icy.max_slip > 2 * good.report.max_slip, icy.lines()
    assert icy.position_error > tolerance(*SIDEWAYS[:2])


@pytest.mark.parametrize("degrees", [30.0, -30.0])
def test_a_positive_turn_is_a_right_turn(degrees):
    """The body frame (docs/reference.md): phi > 0 turns +z toward +x, clockwise seen from above (ROS yaw = −phi)."""
    r = walk(0.0, 0.0, math.radians(degrees)).report
    assert math.degrees(r.pose[2]) == pytest.approx(degrees, abs=3.0)
    assert abs(r.yaw_error) < 3.0


FORWARD = (0.0, 30.0, 0.0)


@pytest.fixture(scope="module")
def forward():
    return walk(*FORWARD)


def test_the_crawl_holds_up_in_physics(forward):
    r = forward.report
    assert r.max_slip <= 0.5, r.lines()
    assert r.position_error <= tolerance(*FORWARD[:2]), r.lines()
    assert abs(r.yaw_error) <= 2.0
    assert max(r.max_roll, r.max_pitch) < 5.0
    assert r.body_contacts == 0 and r.feet_down == list(LEGS)


def test_servos_left_to_sag_let_the_feet_slide(forward):
    """The same walk sent without aiming the loaded servos past their sag: the load moving from
    leg to leg bends them by different amounts, and the planted feet slide."""
    sagging = walk(*FORWARD, sag=False).report
    assert sagging.max_slip > 1.8 * forward.report.max_slip, sagging.lines()
    assert sagging.position_error > forward.report.position_error
