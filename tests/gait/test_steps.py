"""The planner's geometry: crossings, step limits, turns, step count, order."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spidercal.gait.steps import (
    _rotate,
    boundary_crossings,
    critical_angle,
    leg_of_direction,
    max_rotation,
    max_step,
    rotation_limit,
    step_count,
    step_limits,
    step_order,
)
from spidercal.profile import load
from spidercal.reach import sectors

PROFILE = load()
SECTORS = sectors(PROFILE)


def test_forward_crossings_of_rf_by_hand():
    # RF's centre: r 12.3 at 45°, tip 0.45 cm aside: 8.3792 right and 9.0156 ahead of the hip.
    rf = SECTORS["RF"]
    rel = rf.centre - rf.hip
    assert rel == pytest.approx([12.3 * math.sqrt(0.5) - 0.45 * math.sqrt(0.5), 12.3 * math.sqrt(0.5) + 0.45 * math.sqrt(0.5)])
    # forward it meets the outer arc (radius √(15.8² + 0.45²)); backward the inner arc (radius
    # √(8.8² + 0.45²)), 2.73 cm ahead of the hip, before the +x edge 0.45 cm off the axis
    ahead = math.sqrt(15.8**2 + 0.45**2 - rel[0] ** 2) - rel[1]
    behind = rel[1] - math.sqrt(8.8**2 + 0.45**2 - rel[0] ** 2)
    assert boundary_crossings(rf, rf.centre, (0, 1)) == pytest.approx([-behind, ahead])
    assert step_limits(rf, (0, 1)) == pytest.approx((ahead, behind))


@pytest.mark.parametrize("leg", ["RF", "RB", "LF", "LB"])
@settings(max_examples=60, deadline=None)
@given(heading=st.floats(-math.pi, math.pi))
def test_the_foot_leaves_the_sector_exactly_at_the_step_limits(leg, heading):
    s = SECTORS[leg]
    n = np.array([math.sin(heading), math.cos(heading)])
    ahead, behind = step_limits(s, n)
    for t, sign in ((ahead, 1), (behind, -1)):
        assert bool(s.contains(s.centre + sign * (t - 1e-6) * n))
        assert not bool(s.contains(s.centre + sign * (t + 1e-4) * n))
        # and the whole way to it stays inside
        for f in np.linspace(0, 1, 25)[:-1]:
            assert bool(s.contains(s.centre + sign * f * t * n))


def test_max_step_is_the_smallest_over_the_legs():
    for n in [(0, 1), (1, 0), (1, 1), (0.2, 1), (-1, -0.3)]:
        each = [step_limits(s, n)[0] for s in SECTORS.values()]
        assert max_step(SECTORS, n) == pytest.approx(min(each))
    # the robot is symmetric: forward and backward, right and left, step alike
    assert max_step(SECTORS, (0, 1)) == pytest.approx(max_step(SECTORS, (0, -1)))
    assert max_step(SECTORS, (1, 0)) == pytest.approx(max_step(SECTORS, (-1, 0)))


def test_rotation_limits_end_on_the_boundary():
    for leg, s in SECTORS.items():
        for sign in (1, -1):
            psi = rotation_limit(s, sign)
            assert 0 < psi < math.pi / 2
            assert bool(s.contains(_rotate(s.centre, sign * (psi - 1e-5))))
            assert not bool(s.contains(_rotate(s.centre, sign * (psi + 1e-4))))
    assert max_rotation(SECTORS) == pytest.approx(
        min(rotation_limit(s, g) for s in SECTORS.values() for g in (1, -1))
    )


@pytest.mark.parametrize(
    "distance, turn, k, step, per_turn",
    [
        (0.0, 0.0, 0, 0.0, 0.0),
        (10.0, 0.0, 2, 5.0, 0.0),  # 10 cm, 5.6 cm steps at most
        (11.2, 0.0, 2, 5.6, 0.0),  # exactly two maximum steps
        (11.3, 0.0, 3, 11.3 / 3, 0.0),
        (5.0, 0.0, 1, 5.0, 0.0),
        (5.0, math.radians(60), 3, 5.0 / 3, math.radians(20)),  # the turn needs more steps
        (0.0, math.radians(-45), 2, 0.0, math.radians(-22.5)),
    ],
)
def test_step_count(distance, turn, k, step, per_turn):
    assert step_count(distance, turn, 5.6, math.radians(27.5)) == pytest.approx((k, step, per_turn))


def test_step_count_rejects_nonsense():
    with pytest.raises(ValueError):
        step_count(float("nan"), 0.0, 5.0, 0.5)
    with pytest.raises(ValueError):
        step_count(1.0, 0.0, 0.0, 0.5)


def test_critical_angle_is_the_thesis_formula_for_a_tip_without_offset():
    # eq. (3.4) with C_i relative to the hip at radius C_ir and angle C_iφ (from the x axis)
    s = SECTORS["RF"]
    geo = PROFILE.legs["RF"]
    r = s.r_centre
    phi = math.radians(45)
    thesis = math.atan((geo.mount[0] + r * math.cos(phi)) / (geo.mount[2] + r * math.sin(phi)))
    # spidercal's C_i carries the 0.45 cm tip offset: a fraction of a degree apart
    assert abs(critical_angle(s) - thesis) < math.radians(2)
    assert critical_angle(SECTORS["LB"]) == pytest.approx(critical_angle(s) - math.pi)


def test_the_thesis_step_orders():
    forward_slightly_right = (math.sin(math.radians(10)), math.cos(math.radians(10)))
    right_slightly_forward = (math.sin(math.radians(80)), math.cos(math.radians(80)))
    assert step_order(SECTORS, forward_slightly_right) == ["RF", "LB", "LF", "RB"]  # fig. 19
    assert step_order(SECTORS, right_slightly_forward) == ["RF", "LB", "RB", "LF"]  # fig. 20


@pytest.mark.parametrize(
    "direction, first",
    [((0.3, 1), "RF"), ((0.3, -1), "RB"), ((-0.3, 1), "LF"), ((-0.3, -1), "LB"), ((0, 1), "RF"), ((-1, 0), "LF")],
)
def test_the_first_leg_is_the_one_whose_quadrant_holds_the_motion(direction, first):
    assert leg_of_direction(direction) == first
    order = step_order(SECTORS, direction)
    assert order[0] == first and sorted(order) == sorted(SECTORS)
