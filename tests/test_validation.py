"""The validator's verdicts: the reference robot passes; each kind of mistake fails, naming where."""

import math
import re

import pytest

from spidercal.profile import parse_profile
from spidercal.validation import validate_profile

from .conftest import edit, line_of


def check(text):
    return validate_profile(parse_profile(text, "robot.yaml"), "robot.yaml")


def messages(report, severity=None, check_name=None):
    return [
        f.message
        for f in report.findings
        if (severity is None or f.severity == severity) and (check_name is None or f.check == check_name)
    ]


def test_reference_profile_is_valid_with_full_coverage(reference_text):
    report = check(reference_text)
    assert report.status() == "valid"
    assert report.errors == []
    assert set(report.reach) == {"RF", "RB", "LF", "LB"}
    for leg, r in report.reach.items():
        assert r.coverage == 100.0, leg
        assert r.failing_points == 0
        # room left on joints 2 and 3 for drift: at least 5° each way
        for servo, (neg, pos) in r.margins.items():
            if not servo.endswith(".1"):
                assert min(neg, pos) > math.radians(5), servo
    assert report.checks_run == ["structure", "travel", "geometry", "reach", "stance"]


def test_reference_profile_warnings_are_the_real_ones(reference_text):
    report = check(reference_text)
    warnings = {f.check: f for f in report.warnings}
    assert set(warnings) == {"geometry", "stance"}
    # RB.1's horn is 12° off: more than half of a 25-tooth spline (7.2°)
    assert "RB.1 assembly_offset -0.210" in warnings["geometry"].message
    assert warnings["geometry"].line == line_of(reference_text, "assembly_offset: -0.21")
    assert "re-seat the horn" in warnings["geometry"].message
    # a rectangle of feet leaves the CoM on a diagonal: the gait must shift the body
    assert "neutral stance" in warnings["stance"].message
    assert report.status(strict=True) == "invalid"


def test_missing_leg(reference_text):
    start = reference_text.index("  LB:\n")
    end = reference_text.index("history:")
    report = check(reference_text[:start] + reference_text[end:])
    assert report.status() == "invalid"
    assert any("leg LB is missing" in m for m in messages(report, "error", "structure"))
    assert report.checks_run == ["structure"]  # the geometry checks need all four legs


def test_duplicate_channel_names_both_servos(reference_text):
    text = edit(reference_text, "- channel: 5 ", "- channel: 4 ")
    report = check(text)
    (finding,) = report.errors
    assert finding.message == "RB.3 uses channel 4, already used by RB.2"
    assert finding.path == "legs.RB.joints[2].channel"
    assert finding.line == line_of(text, "- channel: 4 ", occurrence=2)


def test_direction_must_be_plus_or_minus_one(reference_text):
    text = reference_text.replace("direction: -1", "direction: 2", 1)
    report = check(text)
    (finding,) = report.errors
    assert finding.message == "RF.1: direction must be +1 or -1, got 2"
    assert finding.line == line_of(text, "direction: 2")


def test_thesis_table_1_with_rows_swapped_fails_naming_the_legs(reference_text):
    # The thesis prints RB at (-5.2462, +7.4962) and LF at (+5.2462, -7.4962).
    text = reference_text
    rb = "    mount: [5.2462, 1.285, -7.4962]"
    lf = "    mount: [-5.2462, 1.285, 7.4962]"
    text = text.replace(rb, "@RB@").replace(lf, rb).replace("@RB@", lf)
    report = check(text)
    geometry = [f for f in report.errors if f.check == "geometry"]
    assert len(geometry) == 2
    rb_msg = next(f for f in geometry if f.path == "legs.RB.mount")
    lf_msg = next(f for f in geometry if f.path == "legs.LF.mount")
    assert "RB mount (x -5.2462, z +7.4962) lies in LF's quadrant" in rb_msg.message
    assert "the RB and LF mounts look swapped" in rb_msg.message
    assert "the LF and RB mounts look swapped" in lf_msg.message
    assert rb_msg.line == line_of(text, lf.strip())  # RB's block now holds LF's numbers
    assert report.status() == "invalid"


def test_hip_zero_pointing_out_of_the_quadrant(reference_text):
    text = edit(reference_text, "offset: 0.25pi ", "offset: -0.25pi ")
    report = check(text)
    msgs = messages(report, "error", "geometry")
    assert len(msgs) == 1 and msgs[0].startswith("RF.1 zero (offset -45.0°) points the leg at (x -0.71, z +0.71)")


def test_limits_must_straddle_the_zero(reference_text):
    text = edit(reference_text, "negative_limit: -0.25pi", "negative_limit: 0.1")
    report = check(text)
    assert messages(report, "error") == ["RF.1: negative_limit +0.1000 rad must be below 0 (the joint's zero)"]


def test_limit_past_usable_range_warns_and_past_nominal_travel_fails(reference_text):
    warn = check(edit(reference_text, "positive_limit: 0.34pi+0.02", "positive_limit: 0.34pi+0.05"))
    (w,) = messages(warn, "warning", "travel")
    assert w == "RF.2 positive_limit +1.1181 rad puts the servo at σ = -62.9°, 1.7° past its usable range ±61.2°"
    assert warn.status() == "valid"
    fail = check(edit(reference_text, "positive_limit: 0.34pi+0.02", "positive_limit: 1.32"))
    errors = messages(fail, "error", "travel")
    assert any("past its nominal travel ±72.5°: it would drive the servo into its stop" in m for m in errors)
    assert fail.status() == "invalid"


def test_pulses_outside_the_controller_range(reference_text):
    # the factory Maestro setting (992–2000 µs) cannot give the thesis's ±0.34π
    text = edit(reference_text, "min_us: 800", "min_us: 992")
    text = edit(text, "max_us: 2200", "max_us: 2000")
    report = check(text)
    errors = messages(report, "error", "travel")
    assert errors and all("outside the controller's 992–2000 µs" in m for m in errors)
    assert any(m.startswith("RF.2 negative_limit -1.0481 rad (default) needs a 2180 µs pulse") for m in errors)


def test_channel_beyond_the_controller(reference_text):
    report = check(edit(reference_text, "- channel: 11 ", "- channel: 12 "))
    assert messages(report, "error") == ["LB.3: channel 12 does not exist on a 12-channel maestro"]


def test_sector_too_large_is_not_reachable(reference_text):
    report = check(edit(reference_text, "r_reach: 7.0", "r_reach: 12.0"))
    assert report.status() == "invalid"
    reach = [f for f in report.errors if f.check == "reach"]
    assert {f.message.split()[0] for f in reach} == {"RF", "RB", "LF", "LB"}
    lf = report.reach["LF"]
    assert lf.coverage < 100.0
    assert lf.worst_joint == "LF.2" and lf.worst_limit == "reach"
    assert "beyond the leg's full extension" in lf.worst_reason


def test_tighter_knee_limit_shows_where_and_which_limit(reference_text):
    text = edit(reference_text, "positive_limit: 0.34pi-0.2", "positive_limit: 0.34pi-0.35")
    report = check(text)
    lb = report.reach["LB"]
    assert 0 < lb.coverage < 100
    assert lb.worst_joint == "LB.3" and lb.worst_limit == "positive_limit"
    assert lb.worst_margin < 0
    assert "is past positive_limit" in lb.worst_reason
    assert all(report.reach[leg].coverage == 100.0 for leg in ("RF", "RB", "LF"))


def test_swing_height_counts(reference_text):
    # a 5 cm lift takes the feet where the knees cannot follow
    report = check(edit(reference_text, "step_height: 2.0", "step_height: 5.0"))
    assert report.status() == "invalid"
    assert any(r.coverage < 100 for r in report.reach.values())


def test_stance_far_outside_cannot_be_fixed_by_a_shift(reference_text):
    report = check(edit(reference_text, "com: [0.0, 3.0, -1.5]", "com: [0.0, 3.0, -14.0]"))
    (w,) = messages(report, "warning", "stance")
    assert "no body shift within the sectors gives it" in w
    assert report.status() == "valid"  # a warning: the gait will refuse later, not the validator


def test_phi_op_wider_than_the_quadrant(reference_text):
    report = check(edit(reference_text, "phi_op: 90deg", "phi_op: 120deg"))
    assert messages(report, "error") == [
        "phi_op 120.0° must be above 0° and at most 90°: a leg's sector stays within its quadrant"
    ]


def test_non_positive_quantities(reference_text):
    report = check(edit(reference_text, "height: 6.0", "height: 0"))
    assert "body height must be positive, got 0" in messages(report, "error", "structure")


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ("d2: 7.5", "d2: -7.5", "legs.RF.d2: -7.5 cm is not a plausible link length: it must be above 0 and at most 100 cm"),
        ("d2: 7.5", "d2: 1.0e300", "legs.RF.d2: 1e+300 cm is not a plausible link length"),
        ("rate_hz: 50", "rate_hz: 0", "gait.rate_hz: 0 Hz is not a plausible tick rate: it must be within 1–1000 Hz"),
        ("rate_hz: 50.0", "rate_hz: 1.0e-300", "gait.rate_hz: 1e-300 Hz is not a plausible tick rate"),
        ("rate_hz: 50.0", "rate_hz: 1.0e300", "gait.rate_hz: 1e+300 Hz is not a plausible tick rate"),
        ("us_per_rad: 636.62", "us_per_rad: -636.62", "servo.us_per_rad: -636.62 µs/rad is not a plausible pulse per radian"),
        ("d3x: -0.45", "d3x: 1500", "legs.RF.d3x: 1500 cm is not a plausible foot tip offset"),
        ("mass: 300", "mass: 0", "body.mass: 0 g is not a plausible trunk mass"),
    ],
)
def test_implausible_numbers_are_refused_with_their_line(reference_text, old, new, expected):
    from spidercal.errors import ProfileError

    text = edit(reference_text, old, new)
    with pytest.raises(ProfileError) as info:
        parse_profile(text, "robot.yaml")
    (problem,) = info.value.problems
    assert f"robot.yaml:{line_of(text, new)}: {expected}" in str(problem)


def test_joint_servo_override_is_checked_and_used(reference_text):
    # a joint with its own, wider servo: its range widens the default limits
    text = edit(reference_text, "        assembly_offset: 0.02     ", "        range: 0.4pi\n        assembly_offset: 0.02     ", 1)
    p = parse_profile(text, "robot.yaml")
    assert p.servo_for("RF", 2).range == pytest.approx(0.4 * math.pi)
    lo, _ = p.limits("RF", 2)
    assert lo == pytest.approx(0.02 - 0.4 * math.pi)
    report = validate_profile(p, "robot.yaml")
    assert any("needs a" in m and "RF.2" in m for m in messages(report, "error", "travel"))


@pytest.mark.parametrize("offset, teeth, toward, leaves", [
    ("-0.21", "one tooth", "positive", +0.041),  # 12.0° off, 25 teeth of 14.4°: one back leaves +2.4°
    ("27.5deg", "2 teeth", "negative", -0.023),  # 27.5°: one tooth would leave 13.1°, still past half
    ("-40deg", "3 teeth", "positive", +0.056),
])
def test_the_reseat_hint_counts_the_teeth_and_leaves_less_than_half_a_tooth(reference_text, offset, teeth, toward, leaves):
    text = edit(reference_text, "assembly_offset: -0.21", f"assembly_offset: {offset}")
    found = [f for f in check(text).warnings + check(text).errors if "re-seat" in f.message]
    assert len(found) == 1
    message = found[0].message
    assert f"re-seat the horn {teeth} toward {toward} q" in message
    left = float(message.split("it would be about ")[1].split(" rad")[0])
    assert left == pytest.approx(leaves, abs=0.001) and abs(left) <= math.pi / 25


def test_a_foot_tip_offset_as_long_as_the_shin_is_caught(reference_text):
    # within the loader's ±20 cm, but no leg's tip sits 12 cm across a 10.8 cm shin
    report = check(edit(reference_text, "d3x: -0.45", "d3x: -12"))
    (message,) = messages(report, "error", "structure")
    assert message.startswith("RF d3x -12 cm is more than half of d3 (10.7593 cm)")


def test_the_stance_reports_what_the_standing_servos_carry(reference_text):
    report = check(reference_text)
    loads = {s.lifted: (s.load, s.load_servo) for s in report.stance}
    # on three feet the femurs beside the lifted leg's diagonal carry the most: about three quarters of stall
    assert all(0.6 < load < 0.9 and servo.endswith(".2") for load, servo in loads.values()), loads
    assert report.status() == "valid"


def test_a_stance_that_needs_more_torque_than_max_load_is_invalid(reference_text):
    text = edit(reference_text, "  max_load: 0.95 ", "  max_load: 0.7  ")
    report = check(text)
    assert report.status() == "invalid"
    [err] = [f for f in report.errors if f.check == "stance"]
    assert err.path == "servo.max_load" and err.line == line_of(text, "max_load: 0.7")
    assert re.search(r"standing on three feet with (RF|RB|LF|LB) lifted .*, (RF|RB|LF|LB)\.2 needs 7\d% of its stall "
                     r"torque, above its servo\.max_load 70%: no walk can lift", err.message), err.message


def test_a_joint_s_own_max_load_is_named_where_it_is_written(reference_text):
    # RB.2 (channel 4) carries the most when RF is lifted: a cap of its own, below what it needs
    text = edit(reference_text, "      - channel: 4 ", "      - max_load: 0.6\n        channel: 4 ")
    report = check(text)
    [err] = [f for f in report.errors if f.check == "stance"]
    assert err.path == "legs.RB.joints[1].max_load" and "RB.2 needs" in err.message and "servo.max_load 60%" in err.message
