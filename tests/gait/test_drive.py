"""The drive engine: commands in, checked ticks out — speeds followed, every guarantee kept,
a stop on four feet, clipping; and the checks themselves shown to catch what they are for."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

from spidercal.errors import Refused, TooFast
from spidercal.gait import balance, checks
from spidercal.gait.drive import Drive
from spidercal.gait.following import velocity
from spidercal.kinematics import LEGS


def drive(profile, robot, script, seconds):
    """Run the engine: ``script`` [(t, (vx, vz, wz rad/s))], for ``seconds``; the ticks."""
    d = Drive(profile, robot)
    out = []
    steps = iter(sorted(script))
    nxt = next(steps, None)
    for k in range(int(seconds * robot.rate)):
        t = k / robot.rate
        while nxt is not None and nxt[0] <= t + 1e-9:
            d.command(*nxt[1])
            nxt = next(steps, None)
        out.append(d.next_tick())
    return d, out


def body_velocity(ticks, robot, seconds):
    """Mean (vx, vz cm/s, wz rad/s) in the body frame over the last ``seconds``."""
    return velocity(ticks, -int(seconds * robot.rate) - 1, -1)


def recheck(robot, profile, ticks):
    """Every tick through the checks again, from the neutral stance (as the engine did)."""
    hist = checks.History(robot.neutral.q, ticks[0].com)
    checks.check_ticks(robot, ticks, hist, robot.gate, loads_strict=False)


@pytest.fixture(scope="module")
def forward(profile, robot):
    return drive(profile, robot, [(0.0, (0.0, 10.0, 0.0)), (5.0, (0.0, 0.0, 0.0))], 7.5)


def test_forward_follows_the_command_and_every_tick_holds(forward, profile, robot):
    d, ticks = forward
    upto = [t for t in ticks if t.t <= 5.0]
    v = body_velocity(upto, robot, 2.0)
    assert abs(v[1] - 10.0) < 0.2 * 10.0 and abs(v[0]) < 1.5
    assert min(t.margin for t in ticks if t.planted.sum() == 3) >= robot.margin - 1e-6
    assert min(t.zmp_margin for t in ticks) >= robot.margin - 1e-6
    recheck(robot, profile, ticks)
    assert d.steps >= 12


def test_a_stop_ends_at_rest_on_four_feet_within_a_cycle(forward, robot):
    d, ticks = forward
    gait = d.envelope.gait((0.0, 10.0, 0.0))
    after = [t for t in ticks if t.t > 5.0]
    still = [k for k, t in enumerate(after) if np.abs(after[-1].body - t.body).max() < 0.05 and t.planted.all()]
    assert still, "never came to rest"
    settled = after[still[0]].t - 5.0
    assert settled <= gait.cycle / robot.rate + 1.0  # the cycle, and the time to bring the body to rest
    assert d.at_rest


def test_the_command_is_followed_in_the_ticks(forward):
    _, ticks = forward
    assert ticks[10].cmd == (0.0, 10.0, 0.0)
    assert all(t.cmd == (0.0, 0.0, 0.0) for t in ticks if t.t > 5.3)


def test_turn_on_the_spot(profile, robot):
    d, ticks = drive(profile, robot, [(0.0, (0.0, 0.0, math.radians(25)))], 5.0)
    v = body_velocity(ticks, robot, 2.0)
    assert abs(math.degrees(v[2]) - 25.0) < 5.0 and np.hypot(v[0], v[1]) < 1.5
    recheck(robot, profile, ticks)


def test_a_reversal_goes_through_and_back(profile, robot):
    d, ticks = drive(profile, robot, [(0.0, (0.0, 8.0, 0.0)), (3.0, (0.0, -8.0, 0.0))], 6.5)
    before = body_velocity([t for t in ticks if t.t <= 3.0], robot, 1.0)
    after = body_velocity(ticks, robot, 1.0)
    assert before[1] > 4.0 and after[1] < -3.0
    recheck(robot, profile, ticks)


def test_a_command_beyond_the_crawl_is_clipped_in_size_not_direction(profile, robot):
    d = Drive(profile, robot)
    d.command(30.0, 30.0, 0.0)
    assert d.clipped
    fx, fz, fw = d.followed
    assert fx == pytest.approx(fz) and fw == 0.0
    assert math.hypot(fx, fz) < math.hypot(30.0, 30.0)
    assert math.hypot(fx, fz) <= d.envelope.gait((30.0, 30.0, 0.0)).top_speed + 1e-9
    d.command(0.0, 3.0, 0.0)
    assert not d.clipped and d.followed == (0.0, 3.0, 0.0)


def test_standing_still_the_robot_stays_put(profile, robot):
    d, ticks = drive(profile, robot, [], 1.0)
    assert all(np.allclose(t.q, robot.neutral.q, atol=1e-9) or t.phase == "stand" for t in ticks)
    assert np.abs(ticks[-1].body).max() < 1e-9 and d.at_rest


def test_standing_idle_holds_the_last_tick_and_plans_nothing(profile, robot):
    """At rest with nothing to do, each tick is the last one again, a period later — no programme
    is solved for it, so a command given at any tick is planned from the next."""
    d = Drive(profile, robot)
    first = d.next_tick()  # the stand at tick 0 is planned once (the CoM settles over the feet)
    while d.queue:
        first = d.next_tick()
    plans = d.stats.plans
    held = [d.next_tick() for _ in range(23)]
    assert d.stats.plans == plans and d.idle
    assert all(np.array_equal(t.q, first.q) and t.phase == "stand" for t in held)
    assert [t.k for t in held] == list(range(first.k + 1, first.k + 24))
    assert all(np.allclose(t.zmp, t.com) and t.zmp_margin == t.margin >= robot.margin for t in held)
    recheck(robot, profile, [first] + held)


@pytest.mark.parametrize("cmd", [(10.0, 0.0, 0.0), (0.0, 10.0, 0.0), (0.0, 0.0, 0.7), (0.0, 8.0, 0.35)])
def test_a_command_given_at_rest_moves_from_the_next_tick(profile, robot, cmd):
    """Standing idle, a command is taken up at once: the next tick is the start's first (the
    robot used to stand out its last still window first, up to 10 ticks; and forward, the start's
    later swings, stretched by their lift tick, lost their stretch when an earlier one grew —
    four starts failed before one passed, 0.8 s)."""
    d = Drive(profile, robot)
    for _ in range(37):
        d.next_tick()
    d.command(*cmd)
    tick = d.next_tick()
    assert tick.phase != "stand" and d.stats.fallbacks == 0
    assert tick.cmd == d.followed and d.followed == d.envelope.clip(cmd)[0]


def test_a_diagonal_drive_keeps_its_speed_and_direction(profile, robot):
    """Diagonally the feet standing at a start, or after a sway, can lack room whether or not the
    reference moves on: the engine then leaves the reference be (holding it back stalled the
    walk at 0.4 of the command, 14° off, while the CoM drew ahead of it)."""
    d, ticks = drive(profile, robot, [(0.2, (14.0, 14.0, 0.0))], 8.0)
    want = np.array(d.followed[:2])
    v = body_velocity(ticks, robot, 3.0)[:2]
    assert np.linalg.norm(v) > 0.8 * np.linalg.norm(want)
    off = math.degrees(math.atan2(v[0], v[1]) - math.atan2(want[0], want[1]))
    assert abs(off) < 12.0, off


@pytest.fixture(scope="module")
def reversal(profile, robot):
    return drive(profile, robot, [(0.0, (0.0, 10.0, 0.0)), (5.0, (0.0, -10.0, 0.0))], 9.0)


def test_half_of_a_reversal_is_taken_up_within_a_second_and_a_half(reversal):
    """Issue 17's target for a change of command, on the body's velocity over a cycle."""
    from spidercal.gait.following import half_taken_up

    d, ticks = reversal
    cycle = d.envelope.gait(d.followed).cycle
    half = half_taken_up(ticks, 5.0, (0.0, 10.0, 0.0), d.followed, cycle, d.envelope.rho)
    assert half is not None and half <= 1.5, half


def test_a_reversal_at_speed_stops_first_and_goes_the_other_way(profile, robot, reversal):
    """10 cm/s forward, then backward: a stop first (the feet stepping back under the body), then
    backward at the command (straight into it, the engine brought the robot to rest on feet placed
    for forward, and no start passed from there: it stood, stuck, until the command changed)."""
    d, ticks = reversal
    assert not d.notices, d.notices
    v = body_velocity(ticks, robot, 2.0)
    assert d.followed == (0.0, -10.0, 0.0) and v[1] < -8.0 and abs(v[0]) < 1.5
    stop = [t for t in ticks if 5.0 < t.t < 7.0]
    assert any(t.cmd == (0.0, 0.0, 0.0) for t in stop)  # the ticks say what the gait followed: a stop
    recheck(robot, profile, ticks)


def test_a_command_across_the_way_it_walks_is_followed_after_a_stop(profile, robot):
    """Sideways, then forward (90°): a stop first, then forward at the command within 3 s."""
    d, ticks = drive(profile, robot, [(0.0, (10.0, 0.0, 0.0)), (5.0, (0.0, 10.0, 0.0))], 10.0)
    v = body_velocity(ticks, robot, 2.0)
    assert v[1] > 8.0 and abs(v[0]) < 1.5, v
    assert d.stats.fallbacks <= 3
    recheck(robot, profile, ticks)


def test_the_measure_of_a_change_catches_one_taken_up_late(profile, robot, reversal):
    """The same measure, told the change came 2 s before it did (as a response 2 s late looks):
    it says so; and on ticks that never change, that the change never came."""
    from spidercal.gait.following import half_taken_up

    d, ticks = reversal
    cycle = d.envelope.gait(d.followed).cycle
    late = half_taken_up(ticks, 3.0, (0.0, 10.0, 0.0), d.followed, cycle, d.envelope.rho)
    true = half_taken_up(ticks, 5.0, (0.0, 10.0, 0.0), d.followed, cycle, d.envelope.rho)
    assert late is not None and late == pytest.approx(true + 2.0, abs=0.03) and late > 1.5  # (past the target)
    assert half_taken_up(ticks[:240], 3.0, (0.0, 10.0, 0.0), d.followed, cycle, d.envelope.rho) is None


def test_an_arc_is_followed_without_falling_back_step_after_step(profile, robot):
    """Forward 8 cm/s turning 20 °/s (clipped to the crawl): the body follows within a quarter, and
    the engine seldom falls back — kept footholds the next plan cannot balance on get a second try
    as free as new ones (without it, 25 fallbacks in 10 s and 2 cm/s, 7 °/s)."""
    d, ticks = drive(profile, robot, [(0.0, (0.0, 8.0, math.radians(20.0)))], 10.0)
    want = np.array(d.followed)
    v = body_velocity(ticks, robot, 3.0)
    assert d.stats.fallbacks <= 8 and d.stats.widened > 0
    assert abs(v[1] - want[1]) < 0.25 * want[1] and abs(v[2] - want[2]) < 0.25 * want[2], (v, want)


def test_not_a_number_is_refused(profile, robot):
    d = Drive(profile, robot)
    with pytest.raises(ValueError, match="vz"):
        d.command(0.0, float("nan"), 0.0)


# --- the checks, each shown to catch what it is there for -----------------------------


@pytest.fixture(scope="module")
def sample(forward):
    _, ticks = forward
    return ticks[:40]


def run_checks(robot, ticks, strict=False):
    hist = checks.History(robot.neutral.q, ticks[0].com)
    checks.check_ticks(robot, ticks, hist, robot.gate, loads_strict=strict)


def test_the_checks_pass_the_real_ticks(robot, sample):
    run_checks(robot, sample)


def test_a_zmp_outside_the_margin_is_caught(robot, sample):
    bad = copy.deepcopy(sample)
    bad[25].zmp_margin = robot.margin - 0.2
    with pytest.raises(Refused, match="ZMP"):
        run_checks(robot, bad)


def test_a_com_outside_the_margin_is_caught(robot, sample):
    bad = copy.deepcopy(sample)
    bad[25].margin = 0.3
    with pytest.raises(Refused, match="centre of mass"):
        run_checks(robot, bad)


def test_a_joint_too_fast_is_caught(robot, sample):
    bad = copy.deepcopy(sample)
    bad[20].q = bad[20].q.copy()
    bad[20].q[0, 2] += 0.2  # one tick: 10 rad/s
    with pytest.raises(TooFast, match="RF.3 would turn") as why:
        run_checks(robot, bad)
    assert why.value.servo == ("RF", 3) and why.value.order == 1 and why.value.ratio > 1.2


def quiet_tick(robot, ticks, leg=2, joint=1):
    """A tick (past the first few) around which the joint turns slowly: what a test adds is what is caught."""
    q = np.array([t.q[leg, joint] for t in ticks])
    speed = np.abs(np.diff(q)) * robot.rate
    return next(k for k in range(5, len(ticks) - 2) if speed[k - 3:k + 2].max() < 1.0)


def test_a_joint_accelerating_too_hard_is_caught(robot, sample):
    bad = copy.deepcopy(sample)
    k = quiet_tick(robot, sample)
    bad[k].q = bad[k].q.copy()
    bad[k].q[2, 1] += 0.1  # LF.2 out and back in a tick: 5 rad/s, within its speed, but 500 rad/s² of acceleration
    with pytest.raises(TooFast, match=r"LF\.2 would need (4[5-9]|5\d)\d rad/s² of acceleration, above its 300") as why:
        run_checks(robot, bad)
    assert why.value.servo == ("LF", 2) and why.value.order == 2 and why.value.ratio > 1.6


def test_a_joint_jerking_too_hard_is_caught(robot, sample):
    bad = copy.deepcopy(sample)
    for t in bad[quiet_tick(robot, sample):]:
        t.q = t.q.copy()
        t.q[2, 1] += 0.09  # LF.2 steps 0.09 rad in one tick: 4.5 rad/s, ±225 rad/s², but 22 500 rad/s³
    with pytest.raises(TooFast, match=r"^0\.\d+ s \(.*\): LF\.2 would need 2.*e\+04 rad/s³ of jerk, above its 20000") as why:
        run_checks(robot, bad)
    assert why.value.servo == ("LF", 2) and why.value.order == 3 and why.value.ratio > 1.05


def test_a_joint_past_its_limit_is_caught(robot, sample):
    bad = copy.deepcopy(sample)
    for t in bad[15:]:
        t.q = t.q.copy()
        t.q[1, 0] = robot.cal.upper[1, 0] + 0.01
    with pytest.raises(Refused, match="RB.1"):
        run_checks(robot, bad)


def test_a_planted_foot_outside_its_sector_is_caught(robot, sample):
    bad = copy.deepcopy(sample)
    t = bad[30]
    leg = int(np.argmax(t.planted))
    t.feet = t.feet.copy()
    hip = robot.sector_set.hip[leg]
    out = t.feet[leg, [0, 2]] - hip
    t.feet[leg, [0, 2]] += 8.0 * out / np.linalg.norm(out)  # 8 cm further out: past its sector's outer arc
    with pytest.raises(Refused, match=f"{LEGS[leg]}'s planted foot"):
        run_checks(robot, bad)


def test_a_jerky_body_is_caught(robot, sample):
    bad = copy.deepcopy(sample)
    bad[20].com = bad[20].com + np.array([0.0, 0.5])  # half a centimetre in one tick
    with pytest.raises(Refused, match="the body"):
        run_checks(robot, bad)


def test_a_servo_past_its_load_is_caught_when_loads_are_enforced(robot, sample):
    bad = copy.deepcopy(sample)
    bad[10].load = bad[10].load.copy()
    bad[10].load[0, 1] = 1.2
    run_checks(robot, bad)  # reported only
    with pytest.raises(Refused, match="RF.2 would need 120.0% of its stall torque"):
        run_checks(robot, bad, strict=True)


# --- the balance programme -------------------------------------------------------------


def standing_problem(robot, lift_at=15, margin=None):
    """The programme of a window that lifts LB after ``lift_at`` ticks from a stand."""
    win = balance.Window(60, 5, robot.dt)
    S = win.rows
    feet = np.repeat(robot.centres[None], S, axis=0)
    planted = np.ones((S, 4), dtype=bool)
    planted[lift_at + 2: lift_at + 14, 3] = False  # LB in the air for 12 ticks, back on its own spot
    c0 = robot.com_stance
    return balance.Problem(
        window=win, origin=0, state=np.array([c0, c0, [0.0, 0.0]]), planted=planted, feet=feet,
        foot_var=-np.ones((S, 4), dtype=int), foothold=np.zeros((0, 2)), trust=np.zeros(0), pull=np.zeros((0, 2)),
        yaw=np.zeros(S), com_rel=np.broadcast_to(c0, (S, 2)).copy(), height=np.full(S, robot.com_height),
        c_lin=np.broadcast_to(c0, (S, 2)).copy(), a_lin=np.zeros((S, 2)), c_ref=np.broadcast_to(c0, (S, 2)).copy(),
        w_pos=np.ones(S), w_vel=np.zeros(S), sectors=robot.sector_set, margin=robot.margin if margin is None else margin,
        erosion=0.3, accel=robot.body_accel, jerk=robot.body_jerk,
    )


def test_the_programme_shifts_the_body_over_three_feet_before_a_lift(robot):
    prob = standing_problem(robot)
    path = balance.solve(prob)
    assert path is not None
    rows = slice(2, prob.window.rows)
    cm, zm = balance.exact_margins(prob.feet[rows], prob.planted[rows], path.c[rows], path.a[rows], prob.height[rows])
    assert cm.min() >= robot.margin - 1e-6 and zm.min() >= robot.margin - 1e-6
    lifted = ~prob.planted[rows, 3]
    # the CoM moved toward the three standing feet (away from LB, at x < 0, z < 0)
    c = path.c[rows][lifted]
    assert (c[:, 0] > robot.com_stance[0] + 0.3).all() and (c[:, 1] > robot.com_stance[1] + 0.3).all()
    # and came to rest
    assert np.allclose(path.c[-1], path.c[-2]) and np.allclose(path.a[-1], 0.0, atol=1e-9)


def test_rows_left_out_at_first_are_put_back_when_the_answer_breaks_them(robot, monkeypatch):
    """The jerk's rows are solved without at first (they seldom bind) and the answer checked
    against them: with the jerk bound tight enough to bind, they are put back and the answer is
    the programme's with every row in from the start."""
    def both(prob_of):
        lazy = balance.solve(prob_of())
        monkeypatch.setattr(balance, "LAZY", ())
        full = balance.solve(prob_of())
        monkeypatch.undo()
        return lazy, full

    lazy, full = both(lambda: standing_problem(robot))
    assert lazy.solves == 1 and full.solves == 1  # (not binding: solved once, without them)
    np.testing.assert_allclose(lazy.c, full.c, atol=1e-7)
    tight = 0.8 * float(np.hypot(*lazy.jerk.T).max())  # (the jerk it uses, unbounded by its rows)
    lazy, full = both(lambda: dataclasses.replace(standing_problem(robot), jerk=tight))
    assert lazy.solves > 1  # they bound: put back, solved again
    np.testing.assert_allclose(lazy.c, full.c, atol=1e-7)
    np.testing.assert_allclose(lazy.foothold, full.foothold, atol=1e-7)
    assert np.hypot(*lazy.jerk.T).max() <= tight * (1 + 1e-6)


def test_rows_that_bind_one_after_another_still_give_the_whole_programmes_answer():
    """Each answer breaking the next left-out row (a chain: x1 ≤ 1, then x2 ≤ x1, …): after three
    solves that put one back each, the fourth has every row — the answer is the whole programme's,
    not "none" (it said none after four)."""
    n = 6
    H, f = np.eye(n + 1), -10.0 * np.ones(n + 1)  # towards x = 10 everywhere
    A = np.zeros((n, n + 1))
    A[0, 0] = 1.0
    for i in range(1, n):
        A[i, i], A[i, i - 1] = 1.0, -1.0
    b = np.zeros(n)
    b[0] = 1.0
    Aeq = np.zeros((1, n + 1))
    Aeq[0, n] = 1.0  # (one more variable, held at 3: the programme always has its rest rows)
    x, solves = balance._solve_lazily(H, f, A, b, Aeq, np.array([3.0]), np.ones(n, dtype=bool))
    assert solves == 4 and x is not None
    np.testing.assert_allclose(x, [1.0] * n + [3.0], atol=1e-9)


def test_the_programme_says_when_no_body_path_holds_the_margin(robot):
    assert balance.solve(standing_problem(robot, lift_at=1)) is None  # no time to shift before the lift
    assert balance.solve(standing_problem(robot, margin=20.0)) is None  # no triangle holds 20 cm
    prob = standing_problem(robot, lift_at=1)
    assert balance.solve(prob, diagnose=True) is None
    assert prob.why and prob.why[0][1] in ("CoM margin", "ZMP margin")


def test_a_fast_turn_stops_on_four_feet_with_every_servo_under_its_cap(profile, robot):
    """Turning on the spot at 40 °/s, then told to stop: the stop lifts its feet at the standing pace
    (at the walk's, the foot that had just landed took its share at once and RB.2 would have needed
    96.9 % of its stall torque: no step passed and the drive gave up)."""
    d, ticks = drive(profile, robot, [(0.0, (0.0, 0.0, math.radians(40))), (5.0, (0.0, 0.0, 0.0))], 8.0)
    after = [t for t in ticks if t.t > 5.0]
    assert after[-1].planted.all() and np.abs(after[-1].body - after[-20].body).max() < 0.05  # at rest
    assert max(float(t.load.max()) for t in ticks) <= 0.95
    recheck(robot, profile, ticks)


def _walking(profile, robot, speed=6.0, ticks=70):
    """Walking forward at ``speed``, at the first touchdown after ``ticks`` (the engine plans there).
    At 6 cm/s the body cannot stop over the feet it stands on there, but can stepping them."""
    d = Drive(profile, robot)
    d.command(0.0, speed, 0.0)
    while d.queue or d.origin < ticks:
        d.next_tick()
    return d


def _no_step_passes(d, monkeypatch, stop_on_four_feet_passes=False, stepping_stop_passes=False):
    """Every plan refused except, if told, a stop: on the feet standing, or stepping them."""
    real = d._new_plan

    def new_plan(stretch=None, settle=True):
        stopping = not any(d.followed)
        if stopping and ((settle and stepping_stop_passes) or (not settle and stop_on_four_feet_passes)):
            return real(stretch, settle)
        return None

    monkeypatch.setattr(d, "_new_plan", new_plan)
    monkeypatch.setattr(d, "_part_way", lambda: False)

    def last_step_refused(plan, end):
        raise Refused("1.00 s (step 9 swing RF): RF.2 would need 97.0% of its stall torque; nothing moved")

    real_ticks = d._make_ticks
    monkeypatch.setattr(d, "_make_ticks", lambda plan, end: real_ticks(plan, end) if plan is not d.plan
                        else last_step_refused(plan, end))


def test_a_stop_the_feet_standing_cannot_hold_steps_the_feet(profile, robot, monkeypatch):
    """No step of the walk passes and the body cannot stop over the feet it stands on: the stop
    steps them to where they stand better, rather than giving up (a 9.8 cm/s, 15 °/s arc gave up
    so before)."""
    d = _walking(profile, robot)
    _no_step_passes(d, monkeypatch, stepping_stop_passes=True)
    ticks = [d.next_tick() for _ in range(int(3 * robot.rate))]
    assert d.stats.stops >= 1  # (each step: the walk's plans are all refused here)
    assert not all(t.planted.all() for t in ticks)  # it stepped
    assert ticks[-1].planted.all()


def test_when_not_even_a_stop_passes_the_drive_says_so(profile, robot, monkeypatch):
    """Nothing passes, not even a stop: a refusal that says so, not "nothing moved" (the robot walked)."""
    d = _walking(profile, robot)
    _no_step_passes(d, monkeypatch)
    with pytest.raises(Refused, match="not even a stop") as why:
        for _ in range(int(3 * robot.rate)):
            d.next_tick()
    assert "nothing moved" not in str(why.value)
    assert "RF.2 would need 97.0%" in str(why.value)


def test_a_stop_whose_swing_is_too_fast_is_planned_again_longer(profile, robot, monkeypatch):
    """The walk's steps refused and the stop's first swing found too fast for a knee (as a stop's
    swing 3 % over RB.2's jerk was): the stop is planned again with that swing longer, as a step
    on is, rather than the drive giving up."""
    d = _walking(profile, robot)
    _no_step_passes(d, monkeypatch, stepping_stop_passes=True)
    asked = []
    real_plan, patched_ticks = d._new_plan, d._make_ticks
    monkeypatch.setattr(d, "_new_plan", lambda stretch=None, settle=True: asked.append(dict(stretch or {}))
                        or real_plan(stretch, settle))

    def too_fast_once(plan, end):
        swinging = any(sw.lift >= d.origin for sw in plan.swings)
        if plan is not d.plan and swinging and not asked[-1]:  # a stop's plan that steps, as first timed
            raise TooFast("1.00 s (step 9 swing RB): RB.2 would need 2.07e+04 rad/s³ of jerk, above its 20000",
                          ("RB", 2), 1.035, 3)
        return patched_ticks(plan, end)

    monkeypatch.setattr(d, "_make_ticks", too_fast_once)
    ticks = [d.next_tick() for _ in range(int(3 * robot.rate))]
    assert d.stats.stops >= 1 and ticks[-1].planted.all()
    longer = [s for s in asked if s]
    assert longer and all(extra >= 1 for s in longer for extra in s.values())


@pytest.mark.parametrize("cmd", [(0.0, 10.0, 0.0), (0.0, -10.0, 0.0), (10.0, 0.0, 0.0), (0.0, 0.0, math.radians(35))],
                         ids=["forward", "backward", "sideways", "turning"])
def test_told_to_stop_the_robot_is_at_rest_on_four_feet_within_about_a_cycle(profile, robot, cmd):
    """Issue 17: at rest on four feet about a cycle after a stop (2.2–3.0 cycles before: the body
    crept back to where the stop began and the heading to the one the walk had held, for a second
    or more after the last foot was down) — and, told not to turn, on the heading it walked."""
    d = Drive(profile, robot)
    d.command(*cmd)
    walked = [d.next_tick() for _ in range(300)]
    d.command(0.0, 0.0, 0.0)
    ticks = []
    while not (d.at_rest and not d.queue) and len(ticks) < 300:
        ticks.append(d.next_tick())
    cycle = d.envelope.gait(cmd).cycle
    assert len(ticks) <= 1.2 * cycle, (len(ticks), cycle)
    assert ticks[-1].planted.all()
    if not cmd[2]:
        assert abs(ticks[-1].body[2] - walked[-1].body[2]) < math.radians(0.3)
    recheck(robot, profile, walked + ticks)
