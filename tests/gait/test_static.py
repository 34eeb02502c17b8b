"""Walk plans: checked against what must hold, not against the planner's own claims."""

import math

import numpy as np
import pytest

from spidercal.errors import BadInput, Refused
from spidercal.gait.static import plan_walk
from spidercal.gait.stability import support_margin
from spidercal.kinematics import LEGS
from spidercal.profile import load
from spidercal.reach import sectors

PROFILE = load()
SECTORS = sectors(PROFILE)
from spidercal.gait.static import stance_com  # noqa: E402

COM = stance_com(PROFILE)  # the whole robot's, with the bundled robot's masses
NEED = float(PROFILE.gait.stability_margin)

COMMANDS = [
    (0.0, 20.0, 0.0),
    (20.0, 10.0, math.radians(30)),
    (-15.0, 0.0, 0.0),
    (0.0, 0.0, math.pi),
    (0.0, 0.0, -2 * math.pi),
    (0.0, 60.0, math.pi),
    (35.0, -25.0, math.radians(-100)),
    (0.0, 1.0, 0.0),
]


@pytest.fixture(scope="module", params=COMMANDS, ids=lambda c: f"dx{c[0]:g}-dz{c[1]:g}-phi{math.degrees(c[2]):.0f}")
def plan(request):
    return plan_walk(PROFILE, *request.param)


def test_the_walk_ends_at_the_commanded_pose(plan):
    dx, dz, phi = plan.command
    end = plan.final_pose
    assert (end.x, end.z, end.yaw) == pytest.approx((dx, dz, phi), abs=1e-9)
    # ... in the neutral stance: every foot at its sector centre
    last = plan.phases[-1]
    for leg in LEGS:
        assert end.to_body(last.feet_end[leg]) == pytest.approx(SECTORS[leg].centre, abs=1e-9)


def test_every_lift_leaves_the_centre_of_mass_inside_by_the_margin(plan):
    for phase in plan.phases:
        if phase.kind != "swing":
            continue
        standing = [leg for leg in LEGS if leg != phase.leg]
        tri = np.array([phase.feet_start[leg] for leg in standing])
        margin = float(support_margin(tri, phase.body_start.to_world(COM)))
        assert margin >= NEED - 1e-9, phase.label
        assert phase.margin == pytest.approx(margin)


def test_every_foot_stays_in_its_sector(plan):
    for phase in plan.phases:
        for pose in (phase.body_start, phase.body_end):
            for leg in LEGS:
                for feet in (phase.feet_start, phase.feet_end):
                    if phase.kind == "swing" and leg == phase.leg:
                        continue  # checked below, against the body it swings under
                    assert bool(SECTORS[leg].contains(pose.to_body(feet[leg]))), (phase.label, leg)
        if phase.kind == "swing":
            s = SECTORS[phase.leg]
            assert bool(s.contains(phase.body_start.to_body(phase.feet_start[phase.leg])))
            assert bool(s.contains(phase.body_start.to_body(phase.feet_end[phase.leg])))


def test_standing_feet_do_not_move_and_shifts_keep_all_four_down(plan):
    for phase in plan.phases:
        moved = [leg for leg in LEGS if not np.allclose(phase.feet_start[leg], phase.feet_end[leg])]
        if phase.kind == "shift":
            assert moved == []
        else:
            assert moved in ([], [phase.leg])  # a swing moves only its own foot
            assert phase.body_start == phase.body_end


def test_every_leg_steps_once_per_step_in_the_same_order(plan):
    swings = [p.leg for p in plan.phases if p.kind == "swing"]
    assert len(swings) == 4 * plan.steps
    for j in range(plan.steps):
        assert swings[4 * j : 4 * j + 4] == plan.order


def test_nothing_to_do_is_no_steps():
    plan = plan_walk(PROFILE, 0.0, 0.0, 0.0)
    assert plan.steps == 0 and plan.phases == []


def test_bad_numbers_are_bad_input():
    with pytest.raises(BadInput, match="--dz: nan is not a number"):
        plan_walk(PROFILE, 0.0, float("nan"), 0.0)


def test_a_centre_of_mass_far_behind_refuses_naming_the_step():
    p = load()
    p.body.com = (0.0, 3.0, -12.0)
    with pytest.raises(Refused, match=r"step 1 of \d+, lifting \w\w: no body shift keeps the centre of mass 1 cm inside"):
        plan_walk(p, 0.0, 20.0, 0.0)
