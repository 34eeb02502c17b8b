"""What the servos carry (spidercal.gait.loads), and the swing's time law (timelaw.cruise)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from spidercal.gait import loads
from spidercal.gait.timelaw import cruise, cruise_ramp
from spidercal.kinematics import LEGS, forward
from spidercal.mass import total_mass
from spidercal.profile import load

PROFILE = load()
W = total_mass(PROFILE) / 1000.0 * loads.G  # N

SQUARE = np.array([[10.0, 10.0], [10.0, -10.0], [-10.0, 10.0], [-10.0, -10.0]])  # RF, RB, LF, LB (x, z)


def forces(planted, zmp_point, t=None, accel=(0.0, 0.0)):
    n = len(planted)
    t = np.arange(n) * 0.02 if t is None else t
    feet = np.broadcast_to(SQUARE, (n, 4, 2))
    return loads.foot_forces(PROFILE, feet, np.asarray(planted), np.broadcast_to(zmp_point, (n, 2)),
                             np.broadcast_to(np.asarray(accel, dtype=float), (n, 2)), t)


def test_the_weight_stands_on_the_feet_with_its_centre_at_the_zmp():
    planted = np.ones((3, 4), dtype=bool)
    f = forces(planted, [2.0, -3.0])[1]
    assert f[:, 1].sum() == pytest.approx(W)
    centre = (f[:, 1:2] * SQUARE).sum(axis=0) / f[:, 1].sum()
    np.testing.assert_allclose(centre, [2.0, -3.0], atol=1e-9)
    assert (f[:, 1] > 0).all()


def test_three_feet_carry_a_unique_share():
    planted = np.array([[True, True, True, False]] * 3)  # LB up
    f = forces(planted, [2.0, 1.0])[1]
    assert f[3] == pytest.approx([0.0, 0.0, 0.0])
    # the three vertical forces are the barycentric coordinates of the ZMP in the triangle, times W
    A = np.vstack([SQUARE[:3].T, np.ones(3)])
    bary = np.linalg.solve(A, [2.0, 1.0, 1.0])
    np.testing.assert_allclose(f[:3, 1], W * bary, atol=1e-9)


def test_a_foot_takes_its_load_gradually():
    """Landing at tick 5, a foot's share grows over LOAD_RAMP instead of jumping."""
    n = 20
    planted = np.ones((n, 4), dtype=bool)
    planted[:5, 3] = False
    f = forces(planted, [0.0, 0.0])
    lb = f[:, 3, 1]
    assert lb[:5] == pytest.approx(0.0) and lb[5] < 0.01 * W
    ramp_ticks = int(round(loads.LOAD_RAMP / 0.02))
    assert np.all(np.diff(lb[5 : 5 + ramp_ticks + 1]) > 0)
    assert lb[-1] == pytest.approx(W / 4, rel=1e-6)  # centred ZMP, four equal shares in the end


def test_horizontal_forces_push_the_robot_at_m_a():
    f = forces(np.ones((2, 4), dtype=bool), [0.0, 0.0], accel=(120.0, -50.0))[0]
    m = total_mass(PROFILE) / 1000.0
    assert f[:, 0].sum() == pytest.approx(m * 1.2) and f[:, 2].sum() == pytest.approx(m * -0.5)


def test_joint_torques_are_the_jacobian_transpose():
    """Compare τ = Jᵀ·F with the virtual work of a small joint motion."""
    theta = (PROFILE.calibration().offset + np.array([0.1, 0.2, -0.3]))[None]  # (1, 4, 3)
    F = np.zeros((1, 4, 3))
    F[0, :, 1] = 1.5  # 1.5 N up on every foot
    tau = loads.joint_torques(PROFILE, theta, F)
    massless = load()
    massless.body.mass = None  # the ground's force alone: no link weight
    tau_ground = loads.joint_torques(massless, theta, F)
    for i, leg in enumerate(LEGS):
        geo = PROFILE.legs[leg].geometry
        for j in range(3):
            d = np.zeros(3)
            d[j] = 1e-6
            work = (forward(geo, theta[0, i] + d) - forward(geo, theta[0, i] - d)) / 2e-6 / 100.0 @ F[0, i]
            assert tau_ground[0, i, j] == pytest.approx(work, rel=1e-4, abs=1e-9)
    # the links' own weight pulls the other way on the hip pitch of a leg held out
    assert not np.allclose(tau, tau_ground)


def test_sag_is_torque_over_stiffness():
    tau = np.full((2, 4, 3), 0.16)
    np.testing.assert_allclose(loads.sag(PROFILE, tau), 0.16 / PROFILE.servo.stiffness)


def test_a_walks_sag_fades_in_and_out():
    from spidercal.gait.walk import plan_walk

    w = plan_walk(PROFILE, 0, 15, 0)
    sag = w.ticks.sag
    assert np.abs(sag[0]).max() == pytest.approx(0.0, abs=1e-12)
    assert np.abs(sag[-1]).max() == pytest.approx(0.0, abs=1e-12)
    assert 0.005 < np.abs(sag).max() < 0.06
    assert w.ticks.max_torque_share > 0.3
    cal = PROFILE.calibration()
    np.testing.assert_allclose(w.ticks.theta, cal.offset + w.ticks.q + sag, atol=1e-12)
    plain = plan_walk(PROFILE, 0, 15, 0, sag=False)
    np.testing.assert_allclose(plain.ticks.q, plain.ticks.theta - cal.offset, atol=1e-12)


# --- the cruise law -------------------------------------------------------------------------


def test_cruise_meets_both_ends_and_keeps_its_bounds():
    T, a_max, j_max = 0.25, 210.0, 14000.0
    tau = np.linspace(0.0, 1.0, 20001)
    dt = T / 20000
    p = cruise(tau, 0.0, 0.5, 1.2, 0.3, T, a_max, j_max, a0=15.0, a1=-20.0)
    v = np.gradient(p, dt)
    a = np.gradient(v, dt)
    assert p[0] == pytest.approx(0.0) and p[-1] == pytest.approx(1.2)
    assert v[1] == pytest.approx(0.5, abs=0.01) and v[-2] == pytest.approx(0.3, abs=0.01)
    assert a[5] == pytest.approx(15.0, abs=1.0) and a[-6] == pytest.approx(-20.0, abs=1.0)
    rho, vc = cruise_ramp(1.2, 0.5, 0.3, T, a_max, j_max)
    assert np.abs(v).max() == pytest.approx(max(abs(vc), 0.5), rel=0.02)
    assert np.abs(v).max() < 1.875 * 1.2 / T  # below a quintic's peak for the same move
    assert np.abs(a).max() <= a_max * 1.1  # (plus the small end terms)


def test_cruise_falls_back_to_the_gentlest_ramp():
    rho, vc = cruise_ramp(3.0, 0.0, 0.0, 0.1, 1.0, 1.0)  # nothing fits: half the time each way
    assert rho == 0.5 and vc == pytest.approx(3.0 / 0.1 / 0.5)


@pytest.mark.parametrize("turn", [0.0, math.pi])
def test_cruise_broadcasts(turn):
    p = cruise(np.linspace(0, 1, 5), np.zeros((2, 3)) + turn, np.zeros((2, 3)), np.ones((2, 3)), np.zeros((2, 3)),
               np.array([[0.3], [0.4]]), 300.0, 20000.0)
    assert p.shape == (5, 2, 3)
    np.testing.assert_allclose(p[0], turn) and np.testing.assert_allclose(p[-1], 1.0)


# --- servo.max_load: read, checked, per joint ----------------------------------------------


def test_max_load_is_read_and_checked_with_its_line(reference_text):
    from spidercal.errors import ProfileError
    from spidercal.profile import parse_profile

    from ..conftest import edit, line_of

    text = edit(reference_text, "  max_load: 0.95 ", "  max_load: 1.5  ")
    with pytest.raises(ProfileError) as exc:
        parse_profile(text, "robot.yaml")
    prob = exc.value.problems[0]
    assert prob.path == "servo.max_load" and prob.line == line_of(text, "max_load: 1.5")
    assert "1.5 is not a plausible share of the stall torque a plan may ask" in prob.message
    bare = parse_profile(edit(reference_text, "  max_load: 0.95 ", "  # max_load "), "robot.yaml")
    assert bare.servo.max_load == 0.95  # absent: the default


def test_a_joint_may_have_its_own_max_load_and_the_drive_holds_it(reference_text):
    from spidercal.errors import Overloaded, Refused
    from spidercal.gait import checks
    from spidercal.gait.drive import Drive
    from spidercal.profile import parse_profile
    from spidercal.robot import Robot

    from ..conftest import edit

    text = edit(reference_text, "        positive_limit: 0.34pi-0.2\n",
                "        positive_limit: 0.34pi-0.2\n        max_load: 0.1\n")
    p = parse_profile(text, "robot.yaml")
    robot = Robot(p)
    cap = robot.max_load
    assert cap.shape == (4, 3) and cap[3, 2] == 0.1 and (cap == 0.95).sum() == 11
    # standing, LB's knee already carries more than 10 % of its stall: the drive refuses its first tick
    d = Drive(p, robot)
    with pytest.raises(Overloaded, match=r"\(stand\): LB\.3 would need 1\d\.\d% of its stall torque \(servo.max_load 10%\)") as why:
        d.next_tick()
    assert why.value.servo == ("LB", 3) and 0.1 < why.value.share < 0.2 and isinstance(why.value, Refused)
    # and the check itself, on the same ticks made without it
    d = Drive(p, robot)
    d.strict_loads = False
    ticks = [d.next_tick() for _ in range(5)]
    assert max(t.load[3, 2] for t in ticks) > 0.1
    hist = checks.History(robot.neutral.q, ticks[0].com)
    with pytest.raises(Refused, match=r"LB\.3 would need 1\d\.\d% of its stall torque \(servo.max_load 10%\)"):
        checks.check_ticks(robot, ticks, hist, robot.gate, loads_strict=True)


def test_a_walk_plans_under_max_load_with_its_spare():
    from spidercal.gait.crawl import plan_crawl
    from spidercal.gait.tuning import CRAWL

    plan = plan_crawl(PROFILE, 0.0, 20.0, 0.0)
    assert plan.loads.need.max() <= 0.95 - CRAWL.checks.load_spare


def test_a_walk_that_needs_more_torque_than_max_load_is_refused_naming_the_servo_and_the_phase(reference_text):
    """The same walk passes with the cap at 100 %, asking some servo for more than 60 %; at 60 % it is refused."""
    from spidercal.errors import Refused
    from spidercal.gait.crawl import plan_crawl
    from spidercal.profile import parse_profile

    from ..conftest import edit

    loose = parse_profile(edit(reference_text, "  max_load: 0.95 ", "  max_load: 1.0  "), "robot.yaml")
    assert plan_crawl(loose, 0.0, 20.0, 0.0).loads.need.max() > 0.6
    tight = parse_profile(edit(reference_text, "  max_load: 0.95 ", "  max_load: 0.6  "), "robot.yaml")
    with pytest.raises(Refused) as exc:
        plan_crawl(tight, 0.0, 20.0, 0.0)
    msg = str(exc.value)
    assert re.search(r"(walk|step \d+ swing [RL][FB]): [RL][FB]\.[123] would need \d+\.\d% of its stall torque", msg), msg
    assert "servo.max_load 60%" in msg and msg.endswith("nothing moved")
