"""Reading a profile: every way a file can be unreadable is reported as
``FILE:LINE: key.path: what is wrong`` (a ProfileError, exit 2), all at once.

Malformed profiles are made by editing single lines of the shipped reference
profile; the expected line numbers are computed from the edited text.
"""

from __future__ import annotations

import math
import os
import re

import pytest

from spidercal.errors import Problem, ProfileError
from spidercal.profile import Expr, bundled_dir, parse_profile, read_profile

FILE = "robot.yaml"
REFERENCE = (bundled_dir() / "komaromi-2022.yaml").read_text(encoding="utf-8")
PI = math.pi


# --- helpers -----------------------------------------------------------------


def line_of(text: str, needle: str, occurrence: int = 1) -> int:
    """1-based number of the ``occurrence``-th line containing ``needle``."""
    seen = 0
    for number, line in enumerate(text.split("\n"), start=1):
        if needle in line:
            seen += 1
            if seen == occurrence:
                return number
    raise AssertionError(f"{needle!r} (occurrence {occurrence}) not in the text")


def edit_line(text: str, old: str, new: str, occurrence: int = 1) -> tuple[str, int]:
    """Replace ``old`` by ``new`` on the ``occurrence``-th line containing ``old``.

    Returns the edited text and the (1-based) number of the edited line.
    """
    number = line_of(text, old, occurrence)
    lines = text.split("\n")
    lines[number - 1] = lines[number - 1].replace(old, new, 1)
    return "\n".join(lines), number


def insert_after(text: str, needle: str, new_lines: str, occurrence: int = 1) -> tuple[str, int]:
    """Insert ``new_lines`` after the line containing ``needle``; returns text and first new line's number."""
    number = line_of(text, needle, occurrence)
    lines = text.split("\n")
    lines[number:number] = new_lines.split("\n")
    return "\n".join(lines), number + 1


def replace_block(text: str, head: str, new: str, occurrence: int = 1) -> tuple[str, int]:
    """Replace the line containing ``head`` and everything indented below it by ``new``."""
    number = line_of(text, head, occurrence)
    lines = text.split("\n")
    start = number - 1
    indent = len(lines[start]) - len(lines[start].lstrip(" "))
    if lines[start].lstrip(" ").startswith("- "):
        indent += 2  # a list item: its keys are indented past the dash
        end = start + 1
        while end < len(lines) and (lines[end].strip() == "" or len(lines[end]) - len(lines[end].lstrip(" ")) >= indent):
            end += 1
    else:
        end = start + 1
        while end < len(lines) and (lines[end].strip() == "" or len(lines[end]) - len(lines[end].lstrip(" ")) > indent):
            end += 1
    lines[start:end] = new.split("\n")
    return "\n".join(lines), number


def problems_of(text: str) -> list[Problem]:
    with pytest.raises(ProfileError) as info:
        parse_profile(text, FILE)
    assert info.value.exit_code == 2
    assert info.value.problems, "a ProfileError must say what is wrong"
    for p in info.value.problems:
        assert p.file == FILE
    return info.value.problems


def only_problem(text: str) -> Problem:
    problems = problems_of(text)
    assert len(problems) == 1, "\n".join(map(str, problems))
    return problems[0]


def check(problem: Problem, line: int | None, path: str, *fragments: str) -> None:
    assert (problem.line, problem.path) == (line, path), str(problem)
    for fragment in fragments:
        assert fragment in problem.message, f"{fragment!r} not in {problem.message!r}"


# --- the reference profile and what parsing keeps -----------------------------


def test_reference_profile_parses():
    p = parse_profile(REFERENCE, FILE)
    assert p.version == 1
    assert p.name == "komaromi-2022"
    assert p.description.startswith("The thesis robot: Komáromi Sándor")
    assert p.description.endswith("simulator only).\n")
    assert p.servo.model == "Savox SH-0255MG"
    assert p.servo.spline_teeth == 25
    assert p.servo.range == pytest.approx(0.34 * PI)
    assert p.servo.travel == pytest.approx(math.radians(145))
    assert p.controller.type == "maestro" and p.controller.baud == 115200
    assert (p.controller.min_us, p.controller.max_us, p.controller.channels) == (800.0, 2200.0, 12)
    assert p.body.height == 6.0 and p.body.com == (0.0, 3.0, -1.5)
    assert p.gait.phi_op == pytest.approx(PI / 2)
    assert list(p.legs) == ["RF", "RB", "LF", "LB"]
    assert [j.channel for leg in p.legs.values() for j in leg.joints] == list(range(12))
    assert p.legs["RB"].mount == (5.2462, 1.285, -7.4962)
    assert p.legs["LB"].d3x == -0.45
    rf2 = p.legs["RF"].joints[1]
    assert (rf2.direction, rf2.assembly_offset, rf2.negative_limit) == (-1, 0.02, None)
    assert rf2.servo == {}
    assert p.history == []


def test_expressions_keep_their_text():
    p = parse_profile(REFERENCE, FILE)
    limit = p.legs["RF"].joints[1].positive_limit
    assert isinstance(limit, Expr)
    assert limit.text == "0.34pi+0.02"
    assert limit == pytest.approx(0.34 * PI + 0.02)
    neg = p.legs["RB"].joints[1].negative_limit
    assert (neg.text, float(neg)) == ("-(0.34pi-0.1)", pytest.approx(-(0.34 * PI - 0.1)))
    assert p.legs["RF"].joints[0].offset.text == "0.25pi"
    assert p.servo.travel.text == "145deg"
    # plain numbers stay plain floats
    assert type(p.legs["RF"].d1) is float


def test_anchors_aliases_and_merge_keys_are_refused_with_their_lines():
    # a copy of a leg by reference is a copy nobody sees: refused, nothing expanded
    text, anchor_line = edit_line(REFERENCE, "  RF:", "  RF: &rf")
    text, _ = replace_block(text, "  LB:", "  LB:\n    mount: [-5.2462, 1.285, -7.4962]\n    <<: *rf\n    d3x: 0.3")
    with pytest.raises(ProfileError) as info:
        parse_profile(text, FILE)
    messages = [str(p) for p in info.value.problems]
    alias_line = text.splitlines().index("    <<: *rf") + 1
    assert messages == [
        f"{FILE}:{anchor_line}: legs.RF: the anchor &rf is not allowed in a profile",
        f"{FILE}:{alias_line}: legs.LB.<<: the alias *rf is not allowed in a profile (write the value out)",
    ]


@pytest.mark.parametrize(
    "written, kept",
    [
        ("2026-12-13T22:15:00Z", "2026-12-13T22:15:00Z"),
        ("2026-12-13 22:15:00+01:00", "2026-12-13 22:15:00+01:00"),  # plain text now: no implicit timestamps
        ("2026-12-13", "2026-12-13"),
    ],
)
def test_unquoted_yaml_timestamp_in_history_is_accepted(written, kept):
    text, _ = replace_block(
        REFERENCE,
        "history: []",
        f"history:\n  - when: {written}\n    what: legs.RF.joints[1].assembly_offset\n    old: 0.02\n    new: 0.05\n    note: re-seated",
    )
    p = parse_profile(text, FILE)
    assert len(p.history) == 1
    entry = p.history[0]
    assert entry.when == kept and isinstance(entry.when, str)
    assert (entry.what, entry.old, entry.new, entry.note) == ("legs.RF.joints[1].assembly_offset", 0.02, 0.05, "re-seated")


def test_history_values_that_yaml_reads_as_dates_are_kept_as_text():
    text, _ = replace_block(
        REFERENCE,
        "history: []",
        "history:\n  - when: 2026-12-13T22:15:00Z\n    what: x\n    old: 2026-12-01\n    new: [1, 2026-12-02, {a: 2026-12-03}]",
    )
    (entry,) = parse_profile(text, FILE).history
    assert entry.old == "2026-12-01"
    assert entry.new == [1, "2026-12-02", {"a": "2026-12-03"}]


def test_problem_is_shown_as_file_line_path_message():
    text, line = edit_line(REFERENCE, "offset: -0.16pi", "offset: abc")
    problem = only_problem(text)
    assert str(problem) == f"{FILE}:{line}: legs.RF.joints[1].offset: {problem.message}"
    assert str(Problem(FILE, None, "", "no such file")) == f"{FILE}: no such file"


# --- YAML itself ----------------------------------------------------------------


@pytest.mark.parametrize(
    "old, new, fragments",
    [
        ("mount: [5.2462, 1.285, 7.4962]", "mount: [5.2462, 1.285, 7.4962", ["expected ',' or ']'", "flow sequence"]),
        ("height: 6.0", 'height: "6.0', ["end of stream", "quoted scalar"]),
    ],
    ids=["unclosed-bracket", "unclosed-quote"],
)
def test_yaml_syntax_error_names_where_the_unclosed_thing_starts(old, new, fragments):
    text, start = edit_line(REFERENCE, old, new)
    problem = only_problem(text)
    assert problem.path == ""
    assert problem.message.startswith("YAML syntax error")
    for fragment in fragments:
        assert fragment in problem.message, problem.message
    # YAML notices only later (the next line, or even the end of the file);
    # the report must still lead the reader to the line where it began
    assert problem.line == start or re.search(rf"\bline {start}\b", problem.message), str(problem)


def test_yaml_syntax_error_on_the_offending_line():
    text, line = edit_line(REFERENCE, "offset: 0.25pi", "offset: 0.25pi: oops")
    check(only_problem(text), line, "", "YAML syntax error", "mapping values are not allowed")


def test_yaml_tab_indentation_is_a_syntax_error_at_its_line():
    text, line = edit_line(REFERENCE, "    d2: 7.5", "\td2: 7.5")
    check(only_problem(text), line, "", "YAML syntax error", "tab character")


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n"], ids=["empty", "blank", "comment-only"])
def test_empty_file(text):
    problem = only_problem(text)
    assert problem.path == ""
    assert problem.line in (None, 1)
    assert "empty" in problem.message and "spidercal: 1" in problem.message


def test_top_level_is_a_list():
    check(only_problem("- spidercal: 1\n- name: x\n"), 1, "", "expected a profile", "got a list of 2")


def test_top_level_is_a_scalar():
    check(only_problem("just some words\n"), 1, "", "expected a profile", "the text 'just some words'")


def test_duplicate_key_in_a_joint_names_the_first_line():
    first = line_of(REFERENCE, "offset: -0.16pi")  # legs.RF.joints[1].offset
    text, line = insert_after(REFERENCE, "direction: -1", "        offset: 0.3pi", occurrence=2)
    assert line > first
    check(only_problem(text), line, "legs.RF.joints[1].offset", "duplicate key", f"first at line {first}")


def test_duplicate_leg():
    first = line_of(REFERENCE, "  RF:")
    text, line = edit_line(REFERENCE, "  RB:", "  RF:")
    check(only_problem(text), line, "legs.RF", "duplicate key", f"first at line {first}")


def test_key_that_is_not_a_plain_value():
    text, line = insert_after(REFERENCE, "name: komaromi-2022", "? [a, b]\n: 1")
    check(only_problem(text), line, "", "a key must be a plain value")


@pytest.mark.parametrize("char, code", [("\x0c", "U+000C"), ("\x00", "U+0000"), ("\x1b", "U+001B"), ("\x7f", "U+007F")])
def test_control_character_is_reported_with_its_line(char, code):
    # (PyYAML refuses these before parsing anything; it used to escape as a ReaderError)
    text, line = edit_line(REFERENCE, "type: maestro", f"type: maestro  # {char}")
    check(only_problem(text), line, "", "YAML syntax error", code, "not allowed")


# --- tags: never construct Python objects -------------------------------------


def test_python_tag_on_a_value_is_rejected():
    text, line = edit_line(REFERENCE, "name: komaromi-2022", "name: !!python/name:os.system")
    check(only_problem(text), line, "name", "the tag !!python/name:os.system is not allowed in a profile")


def test_python_apply_tag_is_not_executed(tmp_path):
    victim = tmp_path / "created-by-yaml"
    text, line = edit_line(REFERENCE, "com: [0.0, 3.0, -1.5]", f'com: !!python/object/apply:os.mkdir ["{victim}"]')
    check(only_problem(text), line, "body.com", "python/object/apply:os.mkdir", "not allowed")
    assert not victim.exists()


@pytest.mark.parametrize(
    "old, new, path, tag",
    [
        ("servo:", "servo: !!python/object:spidercal.profile.model.ServoSpec", "servo", "python/object:spidercal"),
        ("com: [0.0, 3.0, -1.5]", "com: !!python/tuple [0.0, 3.0, -1.5]", "body.com", "python/tuple"),
        ("  RF:", "  RF: !!set", "legs.RF", "set"),
    ],
    ids=["mapping", "sequence", "set"],
)
def test_tag_on_a_mapping_or_list_is_rejected(old, new, path, tag):
    # a tagged mapping must not pass as a plain one (it once did, silently)
    text, line = edit_line(REFERENCE, old, new)
    check(only_problem(text), line, path, "the tag", tag, "not allowed")


# --- the version key -------------------------------------------------------------


def test_missing_version_key():
    text = REFERENCE.replace("spidercal: 1                       # file-format version\n", "")
    assert text != REFERENCE
    check(only_problem(text), line_of(text, "name: komaromi-2022"), "", "not a spidercal profile", "'spidercal: 1' is missing")


def test_newer_format_version_asks_to_update_spidercal():
    text, line = edit_line(REFERENCE, "spidercal: 1", "spidercal: 2")
    check(only_problem(text), line, "spidercal", "format 2", "newer", "please update spidercal")


@pytest.mark.parametrize(
    "version, shown",
    [("one", "the text 'one'"), ("1.0", "float 1.0"), ("true", "a boolean (true)"), ("0", "int 0"), ('"1"', "the text '1'")],
)
def test_version_that_is_not_a_whole_number(version, shown):
    text, line = edit_line(REFERENCE, "spidercal: 1", f"spidercal: {version}")
    check(only_problem(text), line, "spidercal", "format version must be a whole number", shown)


# --- unknown keys and leg names --------------------------------------------------


def test_misspelt_key_in_a_joint_hints_the_right_one():
    joint_line = line_of(REFERENCE, "- channel: 1 ")
    text, line = edit_line(REFERENCE, "offset: -0.16pi", "offest: -0.16pi")
    problems = problems_of(text)
    assert len(problems) == 2, "\n".join(map(str, problems))
    missing, unknown = problems  # sorted by line: the joint starts above the key
    check(unknown, line, "legs.RF.joints[1].offest", "unknown key 'offest'", "(did you mean 'offset'?)")
    check(missing, joint_line, "legs.RF.joints[1]", "missing required key 'offset'")


def test_misspelt_section_key_hints_the_right_one():
    gait_line = line_of(REFERENCE, "gait:")
    text, line = edit_line(REFERENCE, "step_height: 2.0", "step_heigth: 2.0")
    missing, unknown = problems_of(text)
    check(unknown, line, "gait.step_heigth", "unknown key 'step_heigth'", "did you mean 'step_height'?")
    check(missing, gait_line, "gait", "missing required key 'step_height'")


def test_key_in_the_wrong_case_hints_the_right_one():
    leg_line = line_of(REFERENCE, "  RF:")
    text, line = edit_line(REFERENCE, "d1: 3.22", "D1: 3.22")
    missing, unknown = problems_of(text)
    check(unknown, line, "legs.RF.D1", "unknown key 'D1'", "(did you mean 'd1'?)")
    check(missing, leg_line, "legs.RF", "missing required key 'd1'")


def test_unknown_top_level_key_lists_the_known_ones():
    text, line = insert_after(REFERENCE, "name: komaromi-2022", "colour: red")
    check(
        only_problem(text),
        line,
        "colour",
        "unknown key 'colour'",
        "known here: spidercal, name, description, servo, controller, body, gait, legs, history",
    )


def test_unknown_leg_name():
    text, line = edit_line(REFERENCE, "  RB:", "  RX:")
    problem = only_problem(text)
    check(problem, line, "legs.RX", "unknown leg 'RX'", "legs are RF, RB, LF, LB")
    assert "did you mean" not in problem.message


def test_lowercase_leg_name_hints_the_uppercase_one():
    text, line = edit_line(REFERENCE, "  RF:", "  rf:")
    check(only_problem(text), line, "legs.rf", "unknown leg 'rf'", "(did you mean 'RF'?)")


def test_unknown_controller_type_hints_the_closest():
    text, line = edit_line(REFERENCE, "type: maestro", "type: maestor")
    check(only_problem(text), line, "controller.type", "expected one of maestro, ssc32", "'maestor'", "did you mean 'maestro'?")


# --- values of the wrong kind -------------------------------------------------------

# (line to edit, occurrence, replacement, key path, message fragments)
RF2_OFFSET = ("offset: -0.16pi", 1)
WRONG_VALUES = [
    pytest.param(*RF2_OFFSET, "offset: abc", "legs.RF.joints[1].offset",
                 ["cannot read 'abc' as an angle", "unknown unit 'abc'"], id="text-not-an-expression"),
    pytest.param("d1: 3.22", 1, "d1: [3, 2]", "legs.RF.d1", ["expected a length", "got a list of 2"], id="list-for-number"),
    pytest.param("d1: 3.22", 1, "d1: {a: 1}", "legs.RF.d1", ["expected a length", "got a mapping"], id="mapping-for-number"),
    # an empty value is never "absent" (an empty limit would widen to the servo's edge)
    pytest.param("d1: 3.22", 1, "d1:", "legs.RF.d1", ["d1 is empty: give it a value (it is required)"], id="empty-number"),
    pytest.param("d1: 3.22", 1, "d1: ~", "legs.RF.d1", ["d1 is empty"], id="null-number"),
    pytest.param("d1: 3.22", 1, "d1: true", "legs.RF.d1", ["expected a length", "a boolean (true)"], id="bool-for-number"),
    # YAML 1.1 forms are text in a profile, and the field says what it cannot read
    pytest.param("d1: 3.22", 1, "d1: yes", "legs.RF.d1", ["cannot read 'yes' as a length"], id="yes-is-text"),
    pytest.param("d1: 3.22", 1, "d1: 25:00", "legs.RF.d1", ["cannot read '25:00' as a length"], id="base-60-is-text"),
    pytest.param("d1: 3.22", 1, "d1: 0x1F", "legs.RF.d1", ["cannot read '0x1F' as a length"], id="hex-is-text"),
    pytest.param("channel: 1 ", 1, "channel: true ", "legs.RF.joints[1].channel",
                 ["expected a whole number", "a boolean (true)"], id="bool-for-channel"),
    pytest.param("channel: 1 ", 1, "channel: '1' ", "legs.RF.joints[1].channel",
                 ["expected a whole number", "the text '1'"], id="text-for-channel"),
    pytest.param("direction: -1", 2, "direction: 2.5", "legs.RF.joints[1].direction",
                 ["expected a whole number", "2.5"], id="fraction-for-direction"),
    pytest.param("direction: -1", 2, "direction: -1.0", "legs.RF.joints[1].direction",
                 ["expected a whole number", "-1.0", "without the decimal point"], id="float-for-direction"),
    pytest.param("direction: -1", 2, "direction: .nan", "legs.RF.joints[1].direction",
                 ["expected a whole number", "nan"], id="nan-for-direction"),
    pytest.param("spline_teeth: 25", 1, "spline_teeth: 25.0", "servo.spline_teeth",
                 ["without the decimal point"], id="float-for-teeth"),
    pytest.param("mount: [5.2462, 1.285, 7.4962]", 1, "mount: [5.2462, 1.285]", "legs.RF.mount",
                 ["expected [x, y, z]", "got a list of 2"], id="mount-two-items"),
    pytest.param("mount: [5.2462, 1.285, 7.4962]", 1, "mount: 5.2462", "legs.RF.mount",
                 ["expected [x, y, z]", "float 5.2462"], id="mount-scalar"),
    pytest.param("mount: [5.2462, 1.285, 7.4962]", 1, "mount: [5.2462, 1.285, 30deg]", "legs.RF.mount[2]",
                 ["'30deg' is an angle, expected a length"], id="mount-item-angle"),
    pytest.param("com: [0.0, 3.0, -1.5]", 1, "com: [0.0, .inf, -1.5]", "body.com[1]",
                 ["got inf", "NaN and infinities are not allowed"], id="com-item-inf"),
    pytest.param("name: komaromi-2022", 1, "name: 42", "name", ["expected text", "int 42"], id="number-for-name"),
    pytest.param("model: Savox SH-0255MG", 1, "model: [a]", "servo.model", ["expected text", "a list of 1"], id="list-for-model"),
    # non-finite numbers
    pytest.param(*RF2_OFFSET, "offset: .nan", "legs.RF.joints[1].offset",
                 ["expected an angle", "got nan", "NaN and infinities are not allowed"], id="nan"),
    pytest.param(*RF2_OFFSET, "offset: .inf", "legs.RF.joints[1].offset",
                 ["got inf", "NaN and infinities are not allowed"], id="inf"),
    pytest.param(*RF2_OFFSET, "offset: -.inf", "legs.RF.joints[1].offset",
                 ["got -inf", "NaN and infinities are not allowed"], id="minus-inf"),
    pytest.param("us_per_rad: 636.62", 1, "us_per_rad: .NaN", "servo.us_per_rad",
                 ["expected a number", "NaN and infinities are not allowed"], id="nan-plain-number"),
    pytest.param(*RF2_OFFSET, "offset: 1e400", "legs.RF.joints[1].offset",
                 ["got 1e400", "NaN and infinities are not allowed"], id="overflowing-float"),
    pytest.param(*RF2_OFFSET, "offset: 1e400pi", "legs.RF.joints[1].offset",
                 ["cannot read '1e400pi'", "not a finite number"], id="overflowing-expression"),
    # units of the wrong dimension
    pytest.param(*RF2_OFFSET, "offset: 20cm", "legs.RF.joints[1].offset",
                 ["'20cm' is a length, expected an angle"], id="length-for-angle"),
    pytest.param("d1: 3.22", 1, "d1: 45deg", "legs.RF.d1", ["'45deg' is an angle, expected a length"], id="angle-for-length"),
    pytest.param("rate_hz: 50.0", 1, "rate_hz: 20cm", "gait.rate_hz", ["'20cm' is a length, expected a number"], id="length-for-plain"),
    pytest.param(*RF2_OFFSET, "offset: 2cm+0.1pi", "legs.RF.joints[1].offset",
                 ["cannot add a length and an angle"], id="mixed-dimensions"),
    # expressions that cannot be evaluated
    pytest.param(*RF2_OFFSET, "offset: 0.34pi-", "legs.RF.joints[1].offset",
                 ["cannot read '0.34pi-' as an angle", "ends too early"], id="expr-ends-early"),
    pytest.param(*RF2_OFFSET, "offset: 1/0", "legs.RF.joints[1].offset",
                 ["cannot read '1/0' as an angle", "division by zero"], id="expr-division-by-zero"),
    pytest.param("d2: 7.5", 1, "d2: 2 parsecs", "legs.RF.d2",
                 ["cannot read '2 parsecs' as a length", "unknown unit 'parsecs'"], id="expr-unknown-unit"),
    pytest.param(*RF2_OFFSET, "offset: (0.34pi", "legs.RF.joints[1].offset",
                 ["cannot read '(0.34pi'"], id="expr-unclosed-paren"),
    pytest.param(*RF2_OFFSET, "offset: 0.3pi $", "legs.RF.joints[1].offset",
                 ["cannot read '0.3pi $'", "unexpected '$'"], id="expr-bad-character"),
]


@pytest.mark.parametrize("old, occurrence, new, path, fragments", WRONG_VALUES)
def test_value_of_the_wrong_kind(old, occurrence, new, path, fragments):
    text, line = edit_line(REFERENCE, old, new, occurrence)
    check(only_problem(text), line, path, *fragments)


def test_wrong_servo_override_in_a_joint():
    text, line = insert_after(REFERENCE, "positive_limit: 0.34pi+0.02", "        max_speed: fast\n        spline_teeth: 2.5")
    first, second = problems_of(text)
    check(first, line, "legs.RF.joints[1].max_speed", "cannot read 'fast' as a number")
    check(second, line + 1, "legs.RF.joints[1].spline_teeth", "expected a whole number", "2.5")


def test_huge_integer_is_reported_not_a_crash():
    # (math.isfinite() on it used to raise OverflowError out of the loader)
    text, line = edit_line(REFERENCE, "d1: 3.22", "d1: 1" + "0" * 400)
    check(only_problem(text), line, "legs.RF.d1", "a number of 401 digits; numbers in a profile have at most 30")


# --- structure ------------------------------------------------------------------


def test_missing_required_key_is_reported_at_the_legs_line():
    text = REFERENCE.replace("    d2: 7.5\n", "", 1)
    check(only_problem(text), line_of(text, "  RF:"), "legs.RF", "missing required key 'd2'")


def test_missing_required_section():
    text, _ = replace_block(REFERENCE, "body:", "")
    check(only_problem(text), line_of(text, "spidercal: 1"), "", "missing required key 'body'")


@pytest.mark.parametrize(
    "head, new, path, fragments",
    [
        ("servo:", "servo: 5", "servo", ["expected a mapping of servo settings", "int 5"]),
        ("legs:", "legs: [RF]", "legs", ["expected a mapping of legs", "a list of 1"]),
        ("  RB:", "  RB: 3.5", "legs.RB", ["expected a mapping of leg settings", "float 3.5"]),
        ("    joints:", "    joints: 5", "legs.RF.joints", ["expected a list of joints", "int 5"]),
        ("- channel: 1 ", "      - 5", "legs.RF.joints[1]", ["expected a mapping of joint settings", "int 5"]),
        ("history: []", "history: 5", "history", ["expected a list of changes", "int 5"]),
    ],
    ids=["servo", "legs", "leg", "joints", "joint", "history"],
)
def test_section_of_the_wrong_shape(head, new, path, fragments):
    text, line = replace_block(REFERENCE, head, new)
    check(only_problem(text), line, path, *fragments)


def test_bad_history_entries():
    text, start = replace_block(
        REFERENCE,
        "history: []",
        "history:\n"
        "  - when: 5\n    what: x\n"  # [0] when is not a time
        "  - what: y\n"  # [1] no when
        "  - 7\n"  # [2] not a mapping
        "  - when: 2026-12-13T22:15:00Z\n    what: [1]\n    colour: red",  # [3]
    )
    problems = problems_of(text)
    assert [(p.line, p.path) for p in problems] == [
        (start + 1, "history[0].when"),
        (start + 3, "history[1]"),
        (start + 4, "history[2]"),
        (start + 6, "history[3].what"),
        (start + 7, "history[3].colour"),
    ]
    assert "expected a time like 2026-12-13T22:15:00Z" in problems[0].message
    assert "missing required key 'when'" in problems[1].message
    assert "expected a mapping of change records" in problems[2].message
    assert "expected text" in problems[3].message
    assert "unknown key 'colour'" in problems[4].message


@pytest.mark.parametrize(
    "written, fragments",
    [(".inf", ["a recorded value must be", "finite number", "inf"]), (".NaN", ["a recorded value must be", "finite number", "nan"]),
     ("!!binary aGk=", ["the tag !!binary is not allowed in a profile"])],
    ids=["inf", "nan", "binary"],
)
def test_history_value_that_cannot_be_written_back(written, fragments):
    text, start = replace_block(
        REFERENCE, "history: []", f"history:\n  - when: 2026-12-13T22:15:00Z\n    what: x\n    old: 1.0\n    new: {written}"
    )
    check(only_problem(text), start + 4, "history[0].new", *fragments)


def test_several_problems_are_reported_at_once_sorted_by_line():
    text, l_servo = edit_line(REFERENCE, "max_speed: 6.54", "max_speed: fast")
    text, l_offset = edit_line(text, "offset: -0.16pi", "offset: 0.34pi-")
    text, l_dup = insert_after(text, "d1: 3.22", "    d1: 3.3", occurrence=4)  # in LB, near the end
    text, l_unknown = insert_after(text, "history: []", "colour: red")
    text, l_channel = edit_line(text, "channel: 4 ", "channel: true ")
    problems = problems_of(text)
    got = [(p.line, p.path) for p in problems]
    assert got == [
        (l_servo, "servo.max_speed"),
        (l_offset, "legs.RF.joints[1].offset"),
        (l_channel, "legs.RB.joints[1].channel"),
        (l_dup, "legs.LB.d1"),
        (l_unknown, "colour"),
    ]
    assert [p.line for p in problems] == sorted(p.line for p in problems)
    message = str(pytest.raises(ProfileError, parse_profile, text, FILE).value)
    assert message.count("\n") == 4  # one line per problem


# --- files ----------------------------------------------------------------------


def test_read_profile_reads_a_file(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(REFERENCE, encoding="utf-8")
    p = read_profile(path)
    assert p == parse_profile(REFERENCE, FILE)
    assert p.source == path and p.digest


def test_read_profile_problems_name_the_file(tmp_path):
    path = tmp_path / "robot.yaml"
    text, line = edit_line(REFERENCE, "d1: 3.22", "d1: 45deg")
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ProfileError) as info:
        read_profile(path)
    assert str(info.value) == f"{path}:{line}: legs.RF.d1: {info.value.problems[0].message}"


def test_non_utf8_file(tmp_path):
    path = tmp_path / "robot.yaml"
    raw = REFERENCE.encode("utf-8").replace("Komáromi".encode("utf-8"), "Komáromi".encode("latin-1"))
    path.write_bytes(raw)
    with pytest.raises(ProfileError) as info:
        read_profile(path)
    (problem,) = info.value.problems
    check(problem, line_of(REFERENCE, "Komáromi"), "", "not UTF-8")
    assert problem.file == str(path)
    assert info.value.exit_code == 2


def test_missing_file(tmp_path):
    path = tmp_path / "nope.yaml"
    with pytest.raises(ProfileError) as info:
        read_profile(path)
    (problem,) = info.value.problems
    assert (problem.file, problem.line, problem.path, problem.message) == (str(path), None, "", "no such file")
    assert str(info.value) == f"{path}: no such file"
    assert info.value.exit_code == 2


def test_folder_instead_of_a_file(tmp_path):
    with pytest.raises(ProfileError) as info:
        read_profile(tmp_path)
    (problem,) = info.value.problems
    assert (problem.file, problem.line, problem.path) == (str(tmp_path), None, "")
    assert "is a folder" in problem.message


@pytest.mark.parametrize(
    "error, expected",
    [
        (PermissionError(13, "Permission denied"), "permission denied"),
        (OSError(5, "Input/output error"), "cannot read: Input/output error"),
    ],
    ids=["permission", "io-error"],
)
def test_unreadable_file(tmp_path, monkeypatch, error, expected):
    # (as root, chmod 000 would not stop the read; simulate the refusal instead)
    path = tmp_path / "robot.yaml"
    path.write_text(REFERENCE, encoding="utf-8")

    real_open = os.open

    def refuse(where, *args, **kwargs):
        if str(where) == str(path):
            raise error
        return real_open(where, *args, **kwargs)

    monkeypatch.setattr(os, "open", refuse)
    with pytest.raises(ProfileError) as info:
        read_profile(path)
    (problem,) = info.value.problems
    assert (problem.file, problem.line, problem.path, problem.message) == (str(path), None, "", expected)


# --- issue 18, item 10: the smaller holes ------------------------------------------------


def test_the_size_bound_counts_bytes_not_characters(tmp_path):
    # 600 000 two-byte letters: 1.2 MB, though fewer than a million characters
    text = REFERENCE + "# " + "é" * 600_000 + "\n"
    assert len(text) < 1_000_000 < len(text.encode("utf-8"))
    size = len(text.encode("utf-8"))
    check(only_problem(text), 1, "", f"the file is {size:,} bytes, more than a profile may be (1,000,000)")
    path = tmp_path / "long.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ProfileError) as info:
        read_profile(path)
    (problem,) = info.value.problems
    assert problem.message == f"the file is {size:,} bytes, more than a profile may be (1,000,000)"


@pytest.mark.parametrize("written", ["'３.22'", "３.22", "'3.2２'", "'٣.22'", "'0.34π'", "'1e٣'"])
def test_digits_other_than_ascii_are_not_numbers(written):
    # Python's float() and \d take full-width and Arabic-Indic digits; a profile does not
    text, line = edit_line(REFERENCE, "d1: 3.22", f"d1: {written}")
    check(only_problem(text), line, "legs.RF.d1", "cannot read", "as a length")


def test_an_expression_of_full_width_digits_is_refused_on_the_command_line():
    from spidercal.units import ExpressionError, evaluate

    with pytest.raises(ExpressionError, match="unexpected '３'"):
        evaluate("３.22")
    assert evaluate("3.22").value == 3.22


@pytest.mark.parametrize("written", ["! komaromi", "!<!> komaromi", "! 3"])
def test_the_non_specific_tag_is_refused_like_any_tag(written):
    text, line = edit_line(REFERENCE, "name: komaromi-2022", f"name: {written}")
    check(only_problem(text), line, "name", "the tag ! is not allowed in a profile")


def test_a_non_specific_tag_on_a_mapping_is_refused():
    text, line = edit_line(REFERENCE, "servo:", "servo: !")
    check(only_problem(text), line, "servo", "the tag ! is not allowed in a profile")


def test_true_and_1_are_two_keys_not_one():
    # to Python True == 1; to YAML they are two keys, each unknown here, neither a duplicate
    text, line = insert_after(REFERENCE, "name: komaromi-2022", "true: a\n1: b\nfalse: c\n0: d")
    problems = problems_of(text)
    assert not any("duplicate" in p.message for p in problems), "\n".join(map(str, problems))
    assert [(p.line, p.path, p.message.split(" (")[0]) for p in problems] == [
        (line, "true", "unknown key true"), (line + 1, "1", "unknown key 1"),
        (line + 2, "false", "unknown key false"), (line + 3, "0", "unknown key 0")]


def test_equal_numbers_as_keys_are_still_duplicates():
    text, line = insert_after(REFERENCE, "name: komaromi-2022", "1: a\n1: b")
    assert any(p.line == line + 1 and "duplicate key (first at line" in p.message for p in problems_of(text))


@pytest.mark.parametrize("key", ["null", "~", "Null"])
def test_a_null_key_is_named_null_not_none(key):
    text, line = insert_after(REFERENCE, "name: komaromi-2022", f"{key}: 1")
    problem = only_problem(text)
    check(problem, line, "null", "unknown key null (")
    assert "None" not in str(problem)
