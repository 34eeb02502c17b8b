"""Writing a profile: one canonical text that reads back as the same profile,
saved atomically with a backup, never over someone else's edits.
"""

from __future__ import annotations

import copy
import hashlib
import math
import os
import subprocess
import sys
import textwrap
from datetime import datetime, timedelta, timezone
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import spidercal.profile.save as save_module
from spidercal.errors import Refused
from spidercal.profile import (
    Expr,
    HistoryEntry,
    backup_path,
    bundled_dir,
    dump_profile,
    parse_profile,
    read_profile,
    save_profile,
)

FILE = "robot.yaml"
REFERENCE_PATH = bundled_dir() / "komaromi-2022.yaml"
REFERENCE = REFERENCE_PATH.read_text(encoding="utf-8")
REFERENCE_PROFILE = parse_profile(REFERENCE, FILE)
WHEN = "2026-12-13T22:15:00Z"


def reference():
    return copy.deepcopy(REFERENCE_PROFILE)


def round_trip(profile):
    """Dump and parse again; assert the same profile comes back. Returns (profile, text)."""
    text = dump_profile(profile)
    again = parse_profile(text, FILE)
    assert again == profile
    return again, text


def entry(old, new, note=None, what="legs.RF.joints[1].assembly_offset"):
    return HistoryEntry(when=WHEN, what=what, old=old, new=new, note=note)


@pytest.fixture
def robot(tmp_path) -> Path:
    """A copy of the reference profile in a fresh folder."""
    path = tmp_path / "robot.yaml"
    path.write_bytes(REFERENCE_PATH.read_bytes())
    return path


def folder_names(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


# --- the canonical text ------------------------------------------------------------


def test_dumping_the_reference_profile_reproduces_the_shipped_file():
    assert dump_profile(REFERENCE_PROFILE) == REFERENCE


def test_reference_round_trip():
    again, _ = round_trip(reference())
    # expressions come back as expressions, with their text
    assert again.legs["RF"].joints[1].positive_limit.text == "0.34pi+0.02"
    assert again.legs["LB"].joints[2].positive_limit.text == "0.34pi-0.2"
    assert again.servo.range.text == "0.34pi"


def test_round_trip_after_edits():
    p = reference()
    p.name = "my robot: v2 # lab copy"  # needs quoting
    p.description = "First line.\n\nThird line, after a blank one:\n  - indented item\n"
    p.legs["RF"].joints[1].assembly_offset = 0.05
    p.legs["RF"].joints[1].positive_limit = Expr(0.34 * math.pi + 0.05, "0.34pi+0.05")
    p.legs["RB"].joints[1].negative_limit = None  # back to the servo's edge
    p.legs["LF"].d3 = 10.8
    p.legs["LB"].mount = (-5.25, 1.3, -7.5)
    p.legs["RF"].joints[1].servo = {"max_speed": 3.0}
    p.legs["LB"].joints[2].servo = {
        "model": "MG996R",
        "range": Expr(0.3 * math.pi, "0.3pi"),
        "spline_teeth": 20,
        "center_us": 1520.0,
    }
    p.servo.max_speed = 5.5
    p.controller.baud = None
    p.controller.channels = None
    p.gait.phi_op = Expr(math.radians(80), "80deg")
    p.body.com = (0.25, 3.0, -1.75)
    p.history = [
        entry(0.02, 0.05, note="re-seated the horn"),
        entry(0.0, 1e-05, note=None),
        entry("0.34pi+0.02", "0.34pi+0.05", what="legs.RF.joints[1].positive_limit"),
        entry("komaromi-2022", "my robot: v2 # lab copy", what="name"),
        entry([5.2462, 1.285, -7.4962], [-5.25, 1.3, -7.5], what="legs.LB.mount"),
        entry(25, 20, what="servo.spline_teeth"),
        entry(None, 3.0, what="legs.RF.joints[1].max_speed"),
        entry(True, False, what="x"),
    ]
    again, text = round_trip(p)
    assert again.legs["RF"].joints[1].servo == {"max_speed": 3.0}
    assert again.legs["LB"].joints[2].servo["range"].text == "0.3pi"
    assert again.legs["RB"].joints[1].negative_limit is None
    assert again.controller.baud is None and again.controller.baudrate == 115200
    assert again.servo_for("RF", 2).max_speed == 3.0 and again.servo_for("RF", 1).max_speed == 5.5
    assert "positive_limit: 0.34pi+0.05" in text
    assert "phi_op: 80deg" in text
    assert [(type(e.old), type(e.new)) for e in again.history] == [(type(e.old), type(e.new)) for e in p.history]
    assert again.history[1].new == 1e-05 and isinstance(again.history[1].new, float)


def test_a_changed_expression_is_written_as_its_number():
    p = reference()
    p.legs["RF"].joints[1].positive_limit = p.legs["RF"].joints[1].positive_limit + 0.01  # a plain float now
    again, text = round_trip(p)
    assert not isinstance(again.legs["RF"].joints[1].positive_limit, Expr)
    written = "positive_limit: 0.34pi+0.02"
    assert text.count(written) == REFERENCE.count(written) - 1  # LB.2 still has it
    assert f"positive_limit: {0.34 * math.pi + 0.03!r}" in text


def test_canonical_text_is_stable():
    p = reference()
    p.legs["RF"].joints[1].servo = {"max_speed": 3.0}
    p.history = [entry(0.02, 0.05, note="n")]
    once = dump_profile(p)
    assert dump_profile(parse_profile(once, FILE)) == once


@pytest.mark.parametrize(
    "description",
    [
        "One line that ends the way a block does.\n",
        "line one\nline two\n",
        "para one\n\npara two\n\n\npara three\n",
        "Ünïcödé: Komáromi Sándor, 45° — π/4\n",
        "items:\n  - an item\n  - another\n",
        "A one-line description",
        "line one\nline two",
        "ends with blank lines\n\n",
        "trailing spaces  \nkept?\n",
        "  indented first line\nthen not\n",
        "\n\nstarts with blank lines\n",
        "many trailing\n\n\n\n",
        "   ",
        "\ttab first\n",
        "ends in a space ",
        "a # not a comment\nb: not a key\n",
    ],
    ids=repr,
)
def test_description_round_trip(description):
    p = reference()
    p.description = description
    again, _ = round_trip(p)
    assert again.description == description


def with_description(line: str) -> str:
    """The reference text with its description block replaced by ``line``."""
    lines = REFERENCE.split("\n")
    start = lines.index("description: |")
    end = next(i for i, row in enumerate(lines) if row.startswith("servo:"))
    return "\n".join(lines[:start] + [line] + lines[end:])


def test_profile_with_a_one_line_description_can_be_saved(robot):
    # it used to read back as 'My robot\n', and save_profile raised RuntimeError
    robot.write_text(with_description("description: My robot"), encoding="utf-8")
    p = read_profile(robot)
    assert p.description == "My robot"
    p.record("legs.RF.joints[1].assembly_offset", 0.05)
    save_profile(p)
    assert read_profile(robot) == p
    assert read_profile(robot).description == "My robot"


def test_profile_with_an_empty_description_can_be_saved(robot):
    robot.write_text(with_description('description: ""'), encoding="utf-8")
    p = read_profile(robot)
    assert p.description == ""
    p.record("legs.RF.joints[1].assembly_offset", 0.05)
    save_profile(p)
    assert read_profile(robot) == p


@pytest.mark.parametrize(
    "value",
    [
        1e-05, 1.5e-300, 5e-324, 1e16, 1.7976931348623157e308, -0.0, 0.1, 123456789.125, 3, -1, 2**70, True, None,
        "1e-05", "0.34pi-0.1", "-(0.34pi-0.005)", "3.0", "yes", "no", "null", "~", "", " padded ",
        "a: b", "#hash", "x # y", "[1]", "{a: 1}", "- item", "*alias", "&anchor", "!tag", "'", '"', "%", "@", "`",
        "2026-12-13", "2026-12-13T22:15:00Z", "0x10", "1_000", "é ü 45°", "two\nlines", "tab\there", "\u2028",
        [1, "a", 0.5], {"a": 1.5, "b": "c"},
    ],
    ids=repr,
)
def test_history_values_keep_their_value_and_type(value):
    p = reference()
    note = value if isinstance(value, str) else None
    p.history = [entry(value, value, note=note)]
    again, _ = round_trip(p)
    e = again.history[0]
    assert type(e.old) is type(value) and type(e.new) is type(value)
    assert e.old == value and e.note == note
    if isinstance(value, float):
        assert math.copysign(1.0, e.old) == math.copysign(1.0, value)


@pytest.mark.parametrize(
    "note", ["rub\x7fout", "next\x85line", "c1\x9a", "not\ufffea char", "ls\u2028ps\u2029", "nul\x00", "cr\rlf"], ids=repr
)
def test_note_with_characters_yaml_cannot_hold_raw(note):
    # (DEL, C1 controls and U+FFFE used to be written raw: an unreadable file)
    p = reference()
    p.history = [entry(0.02, 0.05, note=note)]
    again, _ = round_trip(p)
    assert again.history[0].note == note


def test_history_value_written_as_a_date_can_be_written_back():
    # (the loader used to keep a datetime.date here, which dump_profile could not write)
    text = REFERENCE.replace(
        "history: []",
        f"history:\n  - when: {WHEN}\n    what: x\n    old: 2026-12-01\n    new: [2026-12-02, 1.0]",
    )
    p = parse_profile(text, FILE)
    again, _ = round_trip(p)
    assert (again.history[0].old, again.history[0].new) == ("2026-12-01", ["2026-12-02", 1.0])


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan])
def test_a_non_finite_value_is_refused_not_written(robot, value):
    p = read_profile(robot)
    p.legs["RF"].joints[1].assembly_offset = value
    with pytest.raises(ValueError, match="finite"):
        save_profile(p)
    assert robot.read_bytes() == REFERENCE_PATH.read_bytes()
    assert folder_names(robot.parent) == {"robot.yaml"}


finite = st.floats(allow_nan=False, allow_infinity=False)


def plausible(lo, hi, positive=False):
    """Any float a profile may hold there (the loader refuses implausible ones, with their line)."""
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False).filter(lambda x: x > 0 or not positive)


@settings(max_examples=300, deadline=None)
@given(
    center=plausible(500, 2500),
    speed=plausible(0, 100, positive=True),
    height=plausible(0, 100),
    com=st.tuples(plausible(-50, 50), plausible(-50, 50), plausible(-50, 50)),
    mount=st.tuples(plausible(-100, 100), plausible(-100, 100), plausible(-100, 100)),
    d1=plausible(0, 100, positive=True),
    offset=plausible(-6.28, 6.28),
    assembly=plausible(-3.14, 3.14),
    limit=st.one_of(st.none(), plausible(-3.14, 3.14)),
    override=plausible(51, 100),
    old=finite,
    new=finite,
)
def test_random_numbers_round_trip_exactly(center, speed, height, com, mount, d1, offset, assembly, limit, override, old, new):
    p = reference()
    p.servo.center_us = center
    p.servo.max_speed = speed
    p.body.height = height
    p.body.com = com
    p.gait.r_reach = d1
    p.legs["RB"].mount = mount
    p.legs["RB"].d1 = d1
    joint = p.legs["LF"].joints[2]
    joint.offset = offset
    joint.assembly_offset = assembly
    joint.negative_limit = limit
    joint.servo = {"max_speed": override, "us_per_rad": override}
    p.history = [entry(old, new, note="random")]
    again, _ = round_trip(p)
    got = [again.servo.center_us, again.servo.max_speed, again.body.height, *again.body.com, *again.legs["RB"].mount,
           again.legs["RB"].d1, again.legs["LF"].joints[2].offset, again.legs["LF"].joints[2].assembly_offset,
           again.legs["LF"].joints[2].servo["max_speed"], again.history[0].old, again.history[0].new]
    want = [center, speed, height, *com, *mount, d1, offset, assembly, override, old, new]
    assert [repr(float(v)) for v in got] == [repr(float(v)) for v in want]  # bit for bit, sign of zero too
    assert again.legs["LF"].joints[2].negative_limit == limit


@settings(max_examples=300, deadline=None)
@given(text=st.text(), description=st.text(min_size=1))
def test_random_text_round_trips(text, description):
    p = reference()
    p.name = text
    p.description = description
    p.history = [entry(text, [text, {text: text}], note=text, what=text)]
    again, _ = round_trip(p)
    assert (again.name, again.description) == (text, description)
    assert again.history[0] == p.history[0]


# --- saving -------------------------------------------------------------------------


def test_save_writes_the_file_and_keeps_a_backup(robot):
    original = robot.read_bytes()
    p = read_profile(robot)
    p.legs["RF"].joints[1].assembly_offset = 0.05
    written = save_profile(p)
    assert written == robot
    assert robot.read_bytes() == dump_profile(p).encode("utf-8")
    assert backup_path(robot) == robot.with_name("robot.yaml.bak")
    assert backup_path(robot).read_bytes() == original
    again = read_profile(robot)
    assert again == p
    assert again.legs["RF"].joints[1].assembly_offset == 0.05
    assert again.history == []  # saving records nothing by itself
    assert folder_names(robot.parent) == {"robot.yaml", "robot.yaml.bak"}


def test_saving_an_unchanged_profile_writes_the_same_bytes(robot):
    original = robot.read_bytes()
    save_profile(read_profile(robot))
    assert robot.read_bytes() == original
    assert backup_path(robot).read_bytes() == original


def test_recorded_history_survives_save_and_read(robot):
    p = read_profile(robot)
    when = datetime(2026, 12, 13, 23, 15, 0, 123456, tzinfo=timezone(timedelta(hours=1)))
    p.record("legs.RF.joints[1].assembly_offset", 0.05, note="re-seated the horn", when=when)
    p.record("servo.range", Expr(0.3 * math.pi, "0.3pi"), when=when)
    p.record("legs.LB.joints[2].positive_limit", 0.9)
    assert len(p.history) == 3
    save_profile(p)
    again = read_profile(robot)
    assert again == p
    first, second, third = again.history
    assert first == HistoryEntry(WHEN, "legs.RF.joints[1].assembly_offset", 0.02, 0.05, "re-seated the horn")
    assert (second.old, second.new) == ("0.34pi", "0.3pi")
    assert again.servo.range.text == "0.3pi"
    assert (third.what, third.old, third.new, third.note) == ("legs.LB.joints[2].positive_limit", "0.34pi-0.2", 0.9, None)
    assert len(third.when) == 20 and third.when.endswith("Z")
    # and it is written where a person can read it
    assert 'note: re-seated the horn' in robot.read_text(encoding="utf-8")


def test_saving_twice_backs_up_the_first_save(robot):
    p = read_profile(robot)
    p.record("legs.RF.joints[1].assembly_offset", 0.05, when=datetime(2026, 1, 1, tzinfo=timezone.utc))
    save_profile(p)
    first = robot.read_bytes()
    p.record("legs.RF.joints[1].assembly_offset", 0.06, when=datetime(2026, 1, 2, tzinfo=timezone.utc))
    save_profile(p)  # the digest was updated by the first save: no refusal
    assert backup_path(robot).read_bytes() == first
    assert [e.new for e in read_profile(robot).history] == [0.05, 0.06]


def test_file_mode_is_kept(robot):
    robot.chmod(0o640)
    p = read_profile(robot)
    p.record("legs.RF.joints[1].assembly_offset", 0.05)
    save_profile(p)
    assert robot.stat().st_mode & 0o7777 == 0o640
    assert backup_path(robot).stat().st_mode & 0o7777 == 0o640


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_new_file_gets_the_usual_mode(tmp_path, umask, mode):
    # (it used to keep mkstemp's 0600 whatever the umask)
    old = os.umask(umask)
    try:
        path = save_profile(reference(), tmp_path / "new.yaml")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == mode


def test_saving_through_a_symlink_updates_the_linked_file(tmp_path):
    real = tmp_path / "configs" / "robot.yaml"
    real.parent.mkdir()
    real.write_bytes(REFERENCE_PATH.read_bytes())
    link = tmp_path / "robot.yaml"
    link.symlink_to(real)
    p = read_profile(link)
    p.record("legs.RF.joints[1].assembly_offset", 0.05)
    save_profile(p)
    assert link.is_symlink()
    assert read_profile(real).legs["RF"].joints[1].assembly_offset == 0.05


def test_save_to_a_new_path(tmp_path):
    target = tmp_path / "sub" / "new.yaml"
    target.parent.mkdir()
    p = reference()
    assert save_profile(p, target) == target
    assert target.read_text(encoding="utf-8") == REFERENCE
    assert not backup_path(target).exists()  # nothing to back up
    assert folder_names(target.parent) == {"new.yaml"}
    assert p.source == target and p.digest == hashlib.sha256(target.read_bytes()).hexdigest()


def test_save_needs_a_path_for_a_profile_not_read_from_a_file():
    with pytest.raises(ValueError, match="needs a path"):
        save_profile(reference())


def test_refuses_when_the_file_changed_on_disk(robot):
    p = read_profile(robot)
    p.record("legs.RF.joints[1].assembly_offset", 0.05)
    theirs = robot.read_bytes() + b"# someone else's edit\n"
    robot.write_bytes(theirs)
    with pytest.raises(Refused, match="changed on disk") as info:
        save_profile(p)
    assert info.value.exit_code == 1
    assert robot.read_bytes() == theirs
    assert not backup_path(robot).exists()
    assert folder_names(robot.parent) == {"robot.yaml"}


def test_refusal_leaves_an_existing_backup_alone(robot):
    p = read_profile(robot)
    p.record("legs.RF.joints[1].assembly_offset", 0.05)
    save_profile(p)
    backup = backup_path(robot).read_bytes()
    theirs = robot.read_bytes().replace(b"d1: 3.22", b"d1: 3.25", 1)
    assert theirs != robot.read_bytes()
    robot.write_bytes(theirs)
    p.record("legs.RF.joints[1].assembly_offset", 0.06)
    with pytest.raises(Refused):
        save_profile(p)
    assert robot.read_bytes() == theirs
    assert backup_path(robot).read_bytes() == backup
    assert folder_names(robot.parent) == {"robot.yaml", "robot.yaml.bak"}
    # asked to, it does overwrite
    save_profile(p, overwrite_changed=True)
    assert read_profile(robot) == p
    assert backup_path(robot).read_bytes() == theirs


@pytest.mark.parametrize("failing", ["every", "final"], ids=["every-rename-fails", "final-rename-fails"])
def test_failed_rename_leaves_the_original_and_no_temp_files(robot, monkeypatch, failing):
    from spidercal import fileio

    original = robot.read_bytes()
    p = read_profile(robot)
    p.record("legs.RF.joints[1].assembly_offset", 0.05)
    real_replace, real_exchange = os.replace, fileio.exchange

    def replace(src, dst):
        if failing == "every" or Path(dst) == robot:
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    def exchange(a, b):  # the final step where the filesystem can swap two names
        if failing == "every" or robot in (Path(a), Path(b)):
            raise OSError(28, "No space left on device")
        return real_exchange(a, b)

    monkeypatch.setattr(save_module.os, "replace", replace)
    monkeypatch.setattr(fileio, "exchange", exchange)
    from spidercal.errors import NotWritable

    with pytest.raises(NotWritable, match=r"cannot write here \(No space left on device\); nothing was saved, the file is as it was"):
        save_profile(p)
    monkeypatch.undo()
    assert robot.read_bytes() == original
    assert read_profile(robot) == REFERENCE_PROFILE
    # a save that fails leaves the backup as it was: here, none (issue 18 §4: it used to make one)
    assert folder_names(robot.parent) == {"robot.yaml"}


KILLED_SAVE = textwrap.dedent(
    """
    import os, sys
    from datetime import datetime, timezone
    from spidercal.profile import read_profile, save_profile

    path, kill_at = sys.argv[1], int(sys.argv[2])
    profile = read_profile(path)
    profile.record("legs.RF.joints[1].assembly_offset", 0.05, note="killed mid-save",
                   when=datetime(2026, 12, 13, 22, 15, tzinfo=timezone.utc))
    real_fsync, calls = os.fsync, []

    def fsync(fd):
        calls.append(fd)
        if len(calls) == kill_at:
            os._exit(9)  # killed: no cleanup, no flush, nothing more
        real_fsync(fd)

    os.fsync = fsync
    save_profile(profile)
    os._exit(0)
    """
)


def run_killed_save(path: Path, kill_at: int) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", KILLED_SAVE, str(path), str(kill_at)],
        capture_output=True,
        text=True,
        timeout=120,
    )


def saved_text() -> bytes:
    """What the child's save writes when it is not killed."""
    p = reference()
    p.record("legs.RF.joints[1].assembly_offset", 0.05, note="killed mid-save",
             when=datetime(2026, 12, 13, 22, 15, tzinfo=timezone.utc))
    return dump_profile(p).encode("utf-8")


def test_killed_after_the_first_temp_file_is_written_leaves_the_original(robot):
    original = robot.read_bytes()
    done = run_killed_save(robot, 1)
    assert done.returncode == 9, done.stderr  # it really was killed mid-save
    assert robot.read_bytes() == original
    assert read_profile(robot) == REFERENCE_PROFILE
    if backup_path(robot).exists():
        assert backup_path(robot).read_bytes() == original


@pytest.mark.parametrize("kill_at", [1, 2, 3, 4, 5, 6])
def test_killed_at_any_fsync_leaves_the_old_or_the_new_file_whole(robot, kill_at):
    original, new = robot.read_bytes(), saved_text()
    done = run_killed_save(robot, kill_at)
    assert done.returncode in (0, 9), done.stderr
    if done.returncode == 0:  # the save needed fewer fsyncs and finished
        assert robot.read_bytes() == new
    else:
        assert robot.read_bytes() in (original, new)
    read_profile(robot)  # whichever it is, it reads
    if backup_path(robot).exists():
        assert backup_path(robot).read_bytes() == original


def test_an_unkilled_child_save_writes_the_expected_text(robot):
    # the check that the helper above knows what a finished save writes
    done = run_killed_save(robot, 10**6)
    assert done.returncode == 0, done.stderr
    assert robot.read_bytes() == saved_text()
    assert read_profile(robot).history[-1].note == "killed mid-save"
    assert backup_path(robot).read_bytes() == REFERENCE_PATH.read_bytes()


# --- saves keep the user's file (issue 10 §3) -------------------------------------------------


def test_a_record_changes_only_its_lines_and_the_history(tmp_path, reference_text, cli):
    import difflib

    robot = tmp_path / "robot.yaml"
    mine = (reference_text
            .replace("name: komaromi-2022", "name: c1  # my robot, left knee rebuilt 2026-12")
            .replace("  max_speed: 6.54 ", "\n  # measured at 5 V, see notes.txt\n  max_speed: 6.54 ", 1)
            .replace("        direction: 1\n", "        direction: 1            # flipped when I rebuilt it\n", 1))
    robot.write_text(mine, encoding="utf-8")
    r = cli("record", "RF.2", "zero", "--at", "0.0111", "--profile", str(robot))
    assert r.returncode == 0, r.stderr
    r = cli("record", "RB.2", "negative-limit", "--at", "-0.5", "--profile", str(robot))
    assert r.returncode == 0, r.stderr
    after = robot.read_text(encoding="utf-8")
    changed = [line for line in difflib.unified_diff(mine.splitlines(), after.splitlines(), lineterm="", n=0)
               if line[:1] in "+-" and not line.startswith(("+++", "---"))]
    history_at = after.splitlines().index(next(l for l in after.splitlines() if l.startswith("history:")))
    history_row = ("+  - when: ", "+    what: ", "+    old: ", "+    new: ", "+    note: ")
    body = [line for line in changed if not line.startswith(history_row)]
    assert body == [
        "-        assembly_offset: 0.02      # q at the servo's pulse centre",
        "-        positive_limit: 0.34pi+0.02",
        "+        assembly_offset: 0.0089    # q at the servo's pulse centre",
        "+        positive_limit: 0.34pi+0.0089",
        "-        negative_limit: -(0.34pi-0.1)",
        "+        negative_limit: -0.5",
        "-history: []                        # what recording changed: when, what, old, new",
        "+history:                           # what recording changed: when, what, old, new",
    ]
    # the user's own words, blank line and layout are all still there
    for kept in ("name: c1  # my robot, left knee rebuilt 2026-12", "  # measured at 5 V, see notes.txt",
                 "# flipped when I rebuilt it"):
        assert kept in after
    assert len(read_profile(robot).history) == 3 and history_at > 0
    # and the file means exactly what a canonical save would have written
    from spidercal.profile.load import parse_profile

    assert parse_profile(after, "x.yaml") == parse_profile(dump_profile(read_profile(robot)), "x.yaml")


def test_a_change_the_file_cannot_take_in_place_gets_the_canonical_layout(tmp_path, reference_text):
    robot = tmp_path / "robot.yaml"
    robot.write_text(reference_text.replace("name: komaromi-2022", "name: c1  # mine"), encoding="utf-8")
    p = read_profile(robot)
    p.gait.rate_hz = 100.0  # not something a record changes: written canonically, still exact
    save_profile(p)
    assert robot.read_text(encoding="utf-8") == dump_profile(p)
    assert read_profile(robot) == p
