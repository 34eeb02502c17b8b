"""A leg in the air (spidercal.gait.swing): the lift that clears the ground."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spidercal.gait.swing import LIFT_MIX, lift
from spidercal.kinematics import forward


def _halving(robot, geo, base, height, direction):
    """The lift by halving alone (26 times, to 3e-8 rad): what :func:`lift` must agree with."""
    target = -robot.height + height
    lo, hi = np.full(len(base), -0.6), np.full(len(base), 1.6)
    for _ in range(26):
        mid = 0.5 * (lo + hi)
        up = forward(geo, base + mid[:, None] * direction)[:, 1] < target
        lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
    return base + (0.5 * (lo + hi))[:, None] * direction


@pytest.mark.parametrize("mix", LIFT_MIX)
@pytest.mark.parametrize("knee", [1.0, -1.0])
def test_the_lift_puts_the_foot_at_its_height_where_halving_does(robot, mix, knee):
    """The femur alone is one sine, solved outright; a share of the knee, by Newton's steps after
    halvings — both on the root the halving finds (a height with two roots: the same one), and
    both at the height to round-off where halving stops at 3e-8 rad."""
    rng = np.random.default_rng(7)
    direction = np.array([0.0, -math.cos(mix), knee * math.sin(mix)])
    for leg, geo in enumerate(robot.geometry):
        for spread in (0.05, 0.3):
            base = robot.neutral.theta[leg] + rng.normal(0.0, spread, (40, 3))
            height = rng.uniform(0.0, robot.step_height, 40)
            got = lift(robot, geo, base, height, direction)
            np.testing.assert_allclose(got, _halving(robot, geo, base, height, direction), atol=5e-8)
            reached = np.abs(forward(geo, got)[:, 1] + robot.height - height) < 1e-9
            if spread < 0.1:  # near the stance every height is in reach (far from it some are not: see below)
                assert reached.all()


def test_a_height_out_of_reach_ends_where_halving_ends(robot):
    geo = robot.geometry[0]
    base = np.repeat(robot.neutral.theta[0][None], 3, axis=0)
    height = np.array([0.0, 40.0, 80.0])  # 40 and 80 cm above the ground: no leg reaches there
    direction = np.array([0.0, -1.0, 0.0])
    np.testing.assert_allclose(lift(robot, geo, base, height, direction), _halving(robot, geo, base, height, direction),
                               atol=5e-8)
