"""The continuous crawl (spidercal.gait.crawl): what every plan promises, on every tick, and
the checks that hold it to that — each shown to catch the case it is there for."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from spidercal.errors import BadInput
from spidercal.gait import crawl, support, zmp
from spidercal.gait.ticks import stance_q
from spidercal.gait.walk import plan_walk
from spidercal.kinematics import LEGS, forward
from spidercal.profile import load

PROFILE = load()
CAL = PROFILE.calibration()
NEED = float(PROFILE.gait.stability_margin)
DT = 1.0 / float(PROFILE.gait.rate_hz)

WALKS = {
    "forward": (0.0, 40.0, 0.0),
    "diagonal": (25.0, 25.0, 0.0),
    "turn in place": (0.0, 0.0, math.radians(90)),
    "back, left, turning": (-20.0, -10.0, math.radians(-30)),
}


@pytest.fixture(scope="module", params=list(WALKS), ids=list(WALKS))
def planned(request):
    dx, dz, phi = WALKS[request.param]
    plan = crawl.plan_crawl(PROFILE, dx, dz, phi)
    d = crawl.Designer(PROFILE, crawl.Motion(dx, dz, phi))
    return plan, d


def test_the_zmp_and_the_com_stay_inside_on_every_tick(planned):
    plan, _ = planned
    # the ZMP recomputed from the CoM path (docs/reference.md, What every tick keeps), not taken from the plan
    z = zmp.zmp(plan.com, plan.com_height, DT)
    assert np.allclose(z, plan.zmp)
    assert support.margins(plan.support, z).min() >= NEED - 1e-6
    assert support.margins(plan.support, plan.com).min() >= NEED - 1e-6


def test_the_body_and_every_joint_move_smoothly(planned):
    plan, _ = planned
    a = np.linalg.norm(zmp.accel(plan.com, DT), axis=1)
    j = np.linalg.norm(zmp.jerk(plan.com, DT), axis=1)
    assert a.max() <= PROFILE.gait.max_body_accel * (1 + 1e-9)
    assert j.max() <= PROFILE.gait.max_body_jerk * (1 + 1e-9)
    # what the servos are told, from rest at the neutral stance
    q = (plan.theta - CAL.offset - plan.sag).reshape(len(plan.t), 12)
    seq = np.concatenate([stance_q(PROFILE).reshape(1, 12), q])
    assert (np.abs(np.diff(seq, axis=0)) / DT <= CAL.max_speed.reshape(12) * (1 + 1e-9)).all()
    assert (np.abs(zmp.accel(seq, DT)) <= CAL.max_accel.reshape(12) * (1 + 1e-9)).all()
    assert (np.abs(zmp.jerk(seq, DT)) <= CAL.max_jerk.reshape(12) * (1 + 1e-9)).all()


def test_it_starts_and_stops_at_rest_where_commanded(planned):
    plan, _ = planned
    dx, dz, phi = plan.command
    assert plan.body[-1] == pytest.approx([dx, dz, phi], abs=1e-9)
    assert plan.body[0] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    # at rest: the first and the last tick's motion is what the jerk bound allows from rest, no more
    step = float(PROFILE.gait.max_body_jerk) * DT**3  # cm: a jerk-bounded start covers j·t³/6 < j·t³
    for a, b in ((plan.com[0], plan.com[1]), (plan.com[-2], plan.com[-1])):
        assert np.abs(b - a).max() <= step
    for a, b in ((plan.body[0], plan.body[1]), (plan.body[-2], plan.body[-1])):
        assert np.abs(b - a)[:2].max() <= 2 * step  # (the body, under it, as the feet settle)
    np.testing.assert_allclose(plan.theta[0] - CAL.offset, stance_q(PROFILE), atol=1e-9)


def test_feet_are_the_forward_kinematics_and_stay_in_their_sectors(planned):
    plan, d = planned
    for i, leg in enumerate(LEGS):
        np.testing.assert_allclose(forward(PROFILE.legs[leg].geometry, plan.theta[:, i]), plan.feet[:, i], atol=1e-9)
    room = d.ss.room(plan.feet[..., [0, 2]])
    assert room[plan.planted].min() >= -1e-6
    assert np.all(plan.planted.sum(axis=1) >= 3)  # one leg in the air at most
    assert np.all(plan.feet[~plan.planted][:, 1] >= -PROFILE.body.height - 1e-9)


def test_the_body_keeps_moving_while_a_leg_swings(planned):
    """A continuous crawl: the body does not stop between phases."""
    plan, _ = planned
    speed = np.linalg.norm(np.diff(plan.body[:, :2], axis=0), axis=1) / DT
    turn = np.abs(np.diff(plan.body[:, 2])) / DT
    swinging = ~plan.planted[1:].all(axis=1)
    moving = (speed > 0.5) | (turn > math.radians(1))
    assert moving[swinging].mean() > 0.95


def test_planned_walks_are_fast():
    """The bundled robot, 1 m walks and a full turn (issue 8's targets; the benchmark measures them all)."""
    forward = plan_walk(PROFILE, 0, 100, 0)
    assert forward.speed >= 10.0
    full_turn = plan_walk(PROFILE, 0, 0, 2 * math.pi)
    assert math.degrees(full_turn.turn_rate) >= 45.0


# --- turns: up to a full circle -------------------------------------------------------------


@pytest.mark.parametrize("phi", [2 * math.pi, -2 * math.pi])
def test_a_full_turn_either_way_is_planned(phi):
    plan = crawl.plan_crawl(PROFILE, 0.0, 0.0, phi)
    assert plan.body[-1, 2] == pytest.approx(phi)


@pytest.mark.parametrize("phi", [2 * math.pi + 0.01, -7.0])
def test_more_than_a_full_turn_is_refused_with_a_way_out(phi):
    with pytest.raises(BadInput, match=r"more than one full turn; split it into commands of at most ±360°"):
        crawl.plan_crawl(PROFILE, 0.0, 0.0, phi)


def test_nothing_to_walk():
    with pytest.raises(crawl.Nothing):
        crawl.plan_crawl(PROFILE, 0.0, 0.0, 0.0)
    assert len(plan_walk(PROFILE, 0, 0, 0).ticks.t) == 0


# --- every check, fed the case it must catch --------------------------------------------------


@pytest.fixture(scope="module")
def forward_plan():
    plan = crawl.plan_crawl(PROFILE, 0.0, 40.0, 0.0)
    d = crawl.Designer(PROFILE, crawl.Motion(0.0, 40.0, 0.0))
    assert crawl.check_plan(d, plan) == []
    return plan, d


def kinds(d, plan):
    return {f.kind for f in crawl.check_plan(d, plan)}


def test_a_plan_with_the_body_shift_removed_fails_the_zmp_check(forward_plan):
    """The same footholds and timing, the body carried straight from start to end (no sway
    toward the support triangles): the CoM and the ZMP leave the triangles."""
    plan, d = forward_plan
    u = np.linspace(0.0, 1.0, len(plan.t))
    s = u * u * u * (10 - 15 * u + 6 * u * u)  # at rest at both ends, as smooth as the real one
    straight = plan.com[0] + (plan.com[-1] - plan.com[0]) * s[:, None]
    flat = replace(plan, com=straight, zmp=zmp.zmp(straight, plan.com_height, DT))
    failed = crawl.check_plan(d, flat)
    assert {"zmp", "com"} <= {f.kind for f in failed}
    zmp_failure = next(f for f in failed if f.kind == "zmp")
    assert "the ZMP is" in zmp_failure.message and "inside the support polygon" in zmp_failure.message


def test_a_violent_body_fails_the_acceleration_check(forward_plan):
    plan, d = forward_plan
    wiggle = plan.com.copy()
    wiggle[:, 0] += 0.3 * np.sin(2 * math.pi * 4.0 * plan.t)  # 0.3 cm at 4 Hz: 1.9 m/s²
    assert "body_accel" in kinds(d, replace(plan, com=wiggle, zmp=zmp.zmp(wiggle, plan.com_height, DT)))


def test_a_plan_played_twice_as_fast_fails_the_joint_checks(forward_plan):
    plan, d = forward_plan
    fast = replace(plan, theta=plan.theta[::2], t=plan.t[: len(plan.t[::2])], planted=plan.planted[::2],
                   feet=plan.feet[::2], com=plan.com[::2], com_height=plan.com_height[::2], zmp=plan.zmp[::2],
                   support=plan.support[::2], label=plan.label[::2], loads=None, body=plan.body[::2])
    assert "joint_speed" in kinds(d, fast)


def test_a_joint_past_its_limit_is_caught(forward_plan):
    plan, d = forward_plan
    theta = plan.theta.copy()
    theta[120, 0, 2] = CAL.offset[0, 2] + CAL.upper[0, 2] + 0.01
    failed = crawl.check_plan(d, replace(plan, theta=theta))
    assert any(f.kind == "limit" and "RF.3" in f.message and "positive_limit" in f.message for f in failed)


def test_a_servo_aimed_past_its_limit_is_caught(forward_plan):
    """The limit holds for what the servo is told, not only for where the plan puts the joint."""
    plan, d = forward_plan
    theta = plan.theta.copy()
    theta[:, 0, 2] = CAL.offset[0, 2] + CAL.upper[0, 2] - 0.001  # at the edge, inside
    loads = replace(plan.loads, sag=np.full_like(plan.theta, -0.01))  # told 0.01 rad further
    failed = crawl.check_plan(d, replace(plan, theta=theta, loads=loads))
    assert any(f.kind == "limit" and f.message.count("under its load") == 0 and "RF.3 q" in f.message for f in failed)


def test_a_planted_foot_out_of_its_sector_is_caught(forward_plan):
    plan, d = forward_plan
    feet = plan.feet.copy()
    k = int(np.argmax(plan.planted[:, 0] & (np.arange(len(plan.t)) > 60)))
    feet[k, 0, 0] += 8.0  # RF, far out to the right
    assert "sector" in kinds(d, replace(plan, feet=feet))


# --- the swing: what it is made of ------------------------------------------------------------


def test_swinging_feet_come_down_only_as_they_slow(forward_plan):
    """The arch is taken along the foot's way: near the ground (lifting off or touching down)
    the foot moves slowly along it; at full speed it is high."""
    plan, d = forward_plan
    for sw in plan.swings[4:12]:
        i = LEGS.index(sw.leg)
        k = np.nonzero((plan.t > sw.lift - 1e-9) & (plan.t < sw.land + 1e-9))[0]  # from lift-off to touchdown
        y = plan.feet[k, i, 1] + PROFILE.body.height
        world = crawl.to_world(plan.body[k], plan.feet[k, i][:, [0, 2]])
        speed = np.linalg.norm(np.diff(world, axis=0), axis=1) / DT  # cm/s along the ground, per tick
        low = 0.5 * (y[1:] + y[:-1]) < 0.1 * PROFILE.gait.step_height
        assert y.max() == pytest.approx(PROFILE.gait.step_height, rel=0.05)
        assert y[1:-1].min() > 0
        assert speed[low].max() < 0.5 * speed.max(), sw


def test_the_rolling_of_a_planted_foot():
    """A tibia that tilts by Δ(θ2 + θ3) rolls its tip r·Δ along the leg's radial direction."""
    r = 0.4
    theta = np.zeros((3, 4, 3))
    theta[:, 0, 0] = 0.3  # RF's hip: radial direction (sin 0.3, cos 0.3)
    theta[:, 0, 2] = [1.0, 1.1, 1.3]
    body = np.zeros((3, 3))
    out = crawl._rolling(r, theta, body, [(0, 0, 2)])
    u = np.array([math.sin(0.3), math.cos(0.3)])
    np.testing.assert_allclose(out[:, 0], [0 * u, r * 0.1 * u, r * 0.3 * u], atol=1e-12)
    # the last stance of a walk rolls onto its foothold instead
    out = crawl._rolling(r, theta, body, [(0, 1, 2)])
    np.testing.assert_allclose(out[2, 0], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(out[1, 0], -r * 0.2 * u, atol=1e-12)
