"""The safety gate: nothing past a limit, nothing faster than allowed, refused before it moves."""

import math

import numpy as np
import pytest

from spidercal.errors import Refused
from spidercal.profile import load
from spidercal.safety import SafetyGate

PROFILE = load()
GATE = SafetyGate(PROFILE)


def test_targets_within_limits_give_the_calibration_chain_pulse():
    # RF.2: direction −1, assembly 0.02 → q = 0.12 is σ = −0.1, 1500 − 63.662 µs
    assert GATE.check_target(("RF", 2), 0.12) == pytest.approx(1500 - 63.662)


@pytest.mark.parametrize(
    "servo, q, message",
    [
        (("RF", 1), 0.25 * math.pi + 0.01, "RF.1: q +0.7954 rad is past its positive_limit +0.7854 rad; nothing moved"),
        (("LB", 3), -1.2, "LB.3: q -1.2000 rad is past its negative_limit -1.1681 rad; nothing moved"),
        (("RB", 2), float("nan"), "RB.2: target nan is not a number; nothing moved"),
    ],
)
def test_refusals_name_the_servo_and_the_limit(servo, q, message):
    with pytest.raises(Refused) as exc:
        GATE.check_target(servo, q)
    assert str(exc.value) == message


def test_recording_limits_allows_past_the_limits_up_to_the_servo_travel():
    q = PROFILE.limits("RF", 2)[1] + 0.05  # past the positive limit ...
    with pytest.raises(Refused):
        GATE.check_target(("RF", 2), q)
    # ... is allowed while recording limits, but the controller's pulse range still holds
    with pytest.raises(Refused, match="needs a 788 µs pulse, outside the controller.s 800–2200 µs"):
        GATE.check_target(("RF", 2), q, recording_limits=True)
    wide = SafetyGate(_with_pulse_range(500, 2500))
    assert wide.check_target(("RF", 2), q, recording_limits=True) < 800
    half = math.radians(72.5)
    with pytest.raises(Refused, match="past its nominal travel ±72.5° \\(the mechanical stop\\)"):
        wide.check_target(("RF", 2), 0.02 + half + 0.01, recording_limits=True)


def _with_pulse_range(lo, hi):
    p = load()
    p.controller.min_us, p.controller.max_us = float(lo), float(hi)
    return p


def test_a_move_never_turns_faster_than_allowed():
    start = {("RF", 2): 0.0, ("RF", 3): 0.0}
    target = {("RF", 2): 0.8, ("RF", 3): -0.4}
    frames = GATE.plan(start, target, speed_limit=1.0)
    q = np.array([[start[s] for s in start]] + [[f[s] for s in start] for f in frames])
    per_tick = np.abs(np.diff(q, axis=0)).max(axis=0)
    assert per_tick.max() <= 1.0 / 50 + 1e-12  # 1 rad/s at 50 Hz
    assert len(frames) == 40  # 0.8 rad at 1 rad/s, 50 ticks a second
    assert frames[-1] == target
    # both arrive together: the slower joint sets the pace
    assert frames[19][("RF", 3)] == pytest.approx(-0.2)


def test_servo_max_speed_caps_any_limit_asked_for():
    frames = GATE.plan({("LF", 1): 0.0}, {("LF", 1): 0.654}, speed_limit=100.0)
    assert len(frames) == 5  # 6.54 rad/s → 0.1308 rad per tick


def test_check_frames_refuses_a_fast_or_out_of_range_sequence():
    with pytest.raises(Refused, match="RF.1: a planned frame turns 10.00 rad/s, faster than the 6.54 rad/s allowed"):
        GATE.check_frames([{("RF", 1): 0.0}, {("RF", 1): 0.2}])
    with pytest.raises(Refused, match="RF.1: a planned frame passes its limits"):
        GATE.check_frames([{("RF", 1): 0.78}, {("RF", 1): 0.80}])


def test_a_ramp_never_starts_past_a_limit():
    # a reading past a limit is data, not truth: the gate plans no ramp from it (the rig
    # sends such a servo one target and lets the controller's speed limit pace it)
    lo, hi = PROFILE.limits("RF", 1)
    with pytest.raises(Refused, match="RF.1: a planned frame passes its limits"):
        GATE.plan({("RF", 1): hi + 0.05}, {("RF", 1): hi - 0.1}, speed_limit=1.0)
    with pytest.raises(Refused):
        GATE.check_frames([{("RF", 1): hi - 0.01}], start={("RF", 1): hi + 0.05})


def test_whole_robot_frames_are_checked_and_named_by_frame():
    """check_q, the drive's per-tick gate: limits, the controller's pulse range, and speed —
    from the start given, or between the frames themselves — each refusal naming the frame."""
    q = np.zeros((3, 4, 3))
    assert GATE.check_q(q, start=np.zeros((4, 3))).shape == (3, 4, 3)
    fast = q.copy()
    fast[1:, 0, 2] = 0.2  # RF.3: 0.2 rad in the tick into the second frame, 10 rad/s
    with pytest.raises(Refused, match=r"^frame 2: RF\.3 would turn 10\.00 rad/s"):
        GATE.check_q(fast)
    with pytest.raises(Refused, match=r"^frame 2: RF\.3 would turn 10\.00 rad/s"):
        GATE.check_q(fast, start=np.zeros((4, 3)))
    with pytest.raises(Refused, match=r"^tick 7: RF\.3 would turn 10\.00 rad/s"):
        GATE.check_q(fast[1:], start=np.zeros((4, 3)), labels=["tick 7", "tick 8"])
    past = q.copy()
    past[2, 1, 0] = PROFILE.limits("RB", 1)[1] + 0.01
    with pytest.raises(Refused, match=r"^frame 3: RB\.1 q .* past its positive_limit"):
        GATE.check_q(past)
    narrow = SafetyGate(_with_pulse_range(1300, 1600))  # every servo's pulse at q = 0 lies within it
    narrow.check_q(q)
    off = q.copy()
    off[0, 2, 1] = 0.3  # LF.2: about 190 µs further, within its limits
    with pytest.raises(Refused, match=r"^frame 1: LF\.2 needs \d+ µs, outside the controller's 1300–1600 µs"):
        narrow.check_q(off)
    nan = q.copy()
    nan[1, 3, 2] = float("nan")
    with pytest.raises(Refused, match="^frame 2: a planned frame holds a value that is not a number"):
        GATE.check_q(nan)


def test_the_dict_frames_and_the_robot_frames_are_judged_by_the_same_rules():
    """check_frames (some servos, dict frames) and check_q ((T, 4, 3) arrays) share one
    implementation of the limit and speed rules: on random sequences, some inside every rule and
    some breaking one, both refuse the same ones and name the same servo."""
    import re

    from spidercal.gait.ticks import stance_q
    from spidercal.kinematics import JOINTS, LEGS

    rng = np.random.default_rng(7)
    q0 = np.asarray(stance_q(GATE.profile), dtype=float)
    verdicts = set()
    for trial in range(200):
        steps = rng.normal(0.0, rng.choice([0.02, 0.08, 0.3]), size=(5, 4, 3))
        q = q0 + np.cumsum(steps, axis=0)
        frames = [{(leg, j): float(q[t, i, j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS} for t in range(len(q))]
        start = {(leg, j): float(q0[i, j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS}
        try:
            GATE.check_frames(frames, start)
            a = None
        except Refused as exc:
            a = re.match(r"([RL][FB]\.\d)", str(exc)).group(1)
        try:
            GATE.check_q(q, start=q0)
            b = None
        except Refused as exc:
            b = re.search(r"([RL][FB]\.\d) (q|would turn|needs)", str(exc))
            b = None if b is None else b.group(1)
            if "needs" in str(exc):  # a pulse outside the controller's range: check_q's rule alone
                continue
        assert a == b, (trial, a, b)
        verdicts.add(a is None)
    assert verdicts == {True, False}  # both kinds were seen
