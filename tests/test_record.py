"""A record keeps the physical meaning of everything else (issue 9, §6).

The check is on the robot, not in q: the pulse (µs) at which each limit sits. A new zero
must leave every limit's pulse where it was; a flipped direction must leave the pair of
limit pulses the same (they swap sides). Pulses are worked out here from the calibration chain (docs/reference.md):

    σ = direction · (q − assembly_offset),   µs = center_us + us_per_rad · σ
"""

from __future__ import annotations

import copy
import math

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from spidercal.calibration import record_changes
from spidercal.errors import Refused
from spidercal.profile import load

BASE = load()
SERVOS = [(leg, j) for leg in ("RF", "RB", "LF", "LB") for j in (1, 2, 3)]


def pulse(profile, leg, joint, q):
    jt, servo = profile.joint(leg, joint), profile.servo_for(leg, joint)
    return servo.center_us + servo.us_per_rad * jt.direction * (q - float(jt.assembly_offset))


def limit_pulses(profile, leg, joint):
    lo, hi = profile.limits(leg, joint)
    return pulse(profile, leg, joint, lo), pulse(profile, leg, joint, hi)


def applied(profile, changes):
    out = copy.deepcopy(profile)
    for c in changes:
        out.set(c.path, c.value)
    return out


@st.composite
def joints(draw):
    """A copy of the bundled profile with one joint drawn at random: direction, assembly
    offset, and each limit explicit (a value) or implicit (the servo's range)."""
    p = copy.deepcopy(BASE)
    leg, j = draw(st.sampled_from(SERVOS))
    jt = p.joint(leg, j)
    jt.direction = draw(st.sampled_from([-1, 1]))
    jt.assembly_offset = draw(st.floats(-0.3, 0.3))
    rng = p.servo_for(leg, j).range
    jt.negative_limit = draw(st.one_of(st.none(), st.floats(-rng + 0.05, -0.05)))
    jt.positive_limit = draw(st.one_of(st.none(), st.floats(0.05, rng - 0.05)))
    return p, leg, j


@settings(max_examples=300, deadline=None)
@given(joints(), st.floats(-0.6, 0.6))
def test_a_new_zero_leaves_every_limit_where_it_was_on_the_robot(joint, at):
    p, leg, j = joint
    lo, hi = p.limits(leg, j)
    assume(lo + 0.01 < at < hi - 0.01)  # a zero between the limits (else it is refused, below)
    us = pulse(p, leg, j, at)
    before = limit_pulses(p, leg, j)
    after_profile = applied(p, record_changes(p, leg, j, "zero", us))
    assert pulse(after_profile, leg, j, 0.0) == pytest.approx(us, abs=0.1)  # here is q = 0 now (4 decimals)
    after = limit_pulses(after_profile, leg, j)
    assert after == pytest.approx(before, abs=1e-6)  # explicit ones shifted; implicit ones followed


@settings(max_examples=300, deadline=None)
@given(joints())
def test_a_flipped_direction_mirrors_the_limits_onto_the_same_pulses(joint):
    p, leg, j = joint
    before = sorted(limit_pulses(p, leg, j))
    after_profile = applied(p, record_changes(p, leg, j, "direction", None))
    assert after_profile.joint(leg, j).direction == -p.joint(leg, j).direction
    lo, hi = after_profile.limits(leg, j)
    assert lo < 0 < hi or lo < hi  # still a negative and a positive side
    assert sorted(limit_pulses(after_profile, leg, j)) == pytest.approx(before, abs=1e-6)


def test_the_issue_case_lf3_zero_recorded_at_q_plus_0_2():
    # the live view's `z` at q = +0.2 on LF.3: assembly_offset 0.05 → −0.15, and the explicit
    # negative limit −1.0181 moves to −1.2181: the same 0.2 rad, the same pulse
    p = copy.deepcopy(BASE)
    jt = p.joint("LF", 3)
    jt.assembly_offset, jt.negative_limit = 0.05, -1.0181
    changes = record_changes(p, "LF", 3, "zero", pulse(p, "LF", 3, 0.2))
    assert [(c.path, c.value) for c in changes] == [
        ("legs.LF.joints[2].assembly_offset", -0.15),
        ("legs.LF.joints[2].negative_limit", pytest.approx(-1.2181, abs=1e-9)),
    ]
    assert "shifted -0.2000 rad with the zero" in changes[1].why


def test_without_the_shift_the_limit_would_move_on_the_robot():
    # the check above can fail: dropping the consequent change moves the limit 0.2 rad out
    p = copy.deepcopy(BASE)
    jt = p.joint("LF", 3)
    jt.assembly_offset, jt.negative_limit = 0.05, -1.0181
    before = limit_pulses(p, "LF", 3)
    changes = record_changes(p, "LF", 3, "zero", pulse(p, "LF", 3, 0.2))
    only_zero = applied(p, changes[:1])
    moved = abs(limit_pulses(only_zero, "LF", 3)[0] - before[0])
    assert moved == pytest.approx(0.2 * p.servo_for("LF", 3).us_per_rad, rel=1e-6)


def test_a_zero_past_a_limit_is_refused():
    p = copy.deepcopy(BASE)
    lo, hi = p.limits("RF", 1)
    with pytest.raises(Refused, match="the new zero would be past its positive_limit"):
        record_changes(p, "RF", 1, "zero", pulse(p, "RF", 1, hi + 0.01))


def test_record_cli_says_what_moved_with_the_zero(cli, tmp_path, reference_text):
    robot = tmp_path / "robot.yaml"
    robot.write_text(reference_text, encoding="utf-8")
    # RF.1 has explicit limits ±0.25π; zero recorded at q = +0.1 (dry-run --at)
    r = cli("record", "RF.1", "zero", "--at", "0.1", "--profile", str(robot))
    assert r.returncode == 0, r.stderr
    out = " ".join(r.stdout.split())
    assert "RF.1 assembly_offset: 0.0 → -0.1;" in out
    # an expression keeps its text, so the file still says where the number came from
    assert "and negative_limit: -0.25pi → -0.25pi-0.1 (shifted -0.1000 rad with the zero (the same pulse on the robot))" in out
    assert "and positive_limit: 0.25pi → 0.25pi-0.1" in out
    assert "negative_limit: -0.25pi-0.1" in robot.read_text(encoding="utf-8")
    after = load(str(robot))
    assert after.limits("RF", 1) == pytest.approx((-math.pi / 4 - 0.1, math.pi / 4 - 0.1))
    notes = [e.note for e in after.history]
    assert len(notes) == 3 and all(n.startswith("spidercal record RF.1 zero --at 0.1") for n in notes)
