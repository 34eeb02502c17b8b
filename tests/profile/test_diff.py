"""`spidercal profile diff A B` and `spidercal profile restore PROFILE`, in-process.

Profiles are edited copies of the reference profile; what must differ is chosen here
from the text, and the expected values are the ones written in it.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import pytest
import yaml

from spidercal.cli import main
from spidercal.errors import Refused
from spidercal.profile import read_profile
from spidercal.profile.restore import plan_restore, restore

from ..conftest import edit


@pytest.fixture(autouse=True)
def own_state(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("SPIDERCAL_STATE", raising=False)


def run(capsys, *args: str, stdin: str | None = None, monkeypatch=None) -> tuple[int, str, str]:
    if stdin is not None:
        monkeypatch.setattr("sys.stdin", io.StringIO(stdin))
    capsys.readouterr()
    rc = main(list(args))
    got = capsys.readouterr()
    return rc, got.out, got.err


def rows(out: str) -> list[list[str]]:
    return [line.split() for line in out.splitlines()]


# --- diff -------------------------------------------------------------------------------------


def test_the_same_profile_written_differently_is_no_difference(capsys, write_profile, reference_text):
    a = write_profile(reference_text, "a.yaml")
    # another spelling of the same values, other comments: the parsed profiles are equal
    text = edit(reference_text, "offset: 0.25pi ", "offset: 45deg  ")
    text = edit(text, "# file-format version", "# a comment of my own")
    assert text != reference_text
    b = write_profile(text, "b.yaml")
    rc, out, err = run(capsys, "profile", "diff", str(a), str(b))
    assert (rc, err) == (0, "")
    assert out.splitlines() == [f"A: komaromi-2022  {a}", f"B: komaromi-2022  {b}", "the same profile (no field differs)"]
    rc, out, _ = run(capsys, "profile", "diff", str(a), "komaromi-2022")  # a bundled profile by name
    assert rc == 0 and "the same profile" in out
    rc, out, _ = run(capsys, "profile", "diff", str(a), str(b), "--json")
    assert rc == 0 and json.loads(out)["equal"] is True and json.loads(out)["differences"] == []


def test_every_kind_of_difference_is_shown_in_the_profiles_units(capsys, write_profile, reference_text):
    a = write_profile(reference_text, "a.yaml")
    text = edit(reference_text, "baud: 115200", "baud: 57600")
    text = edit(text, "step_height: 2.0", "step_height: 2.5")
    text = edit(text, "d2: 7.5", "d2: 7.6")  # the first leg in the file: RF
    text = edit(text, "assembly_offset: 0.02 ", "assembly_offset: 0.05 ")  # RF.2
    text = edit(text, "        positive_limit: 0.34pi-0.2\n", "")  # LB.3: back to the default edge
    b = write_profile(text, "b.yaml")

    rc, out, err = run(capsys, "profile", "diff", str(a), str(b))
    assert (rc, err) == (1, "")
    table = rows(out)
    assert ["controller", "controller.baud", "115200", "57600", "baud"] in table
    assert ["gait", "gait.step_height", "2", "2.5", "cm"] in table
    assert ["geometry", "RF", "d2", "7.5", "7.6", "cm"] in table
    assert ["calibration", "RF.2", "assembly_offset", "0.02", "0.05", "rad"] in table
    # a limit left out is the servo's usable edge: LB.3's is assembly_offset + 0.34π = −0.1 + 1.0681
    lb3 = next(r for r in table if r[:3] == ["calibration", "LB.3", "positive_limit"])
    assert lb3[3:] == ["0.34pi-0.2", f"({0.34 * math.pi - 0.2:.6g})", "(default:", f"{-0.1 + 0.34 * math.pi:+.4f})", "rad"]
    assert out.splitlines()[-1] == "5 fields differ"

    rc, out, _ = run(capsys, "profile", "diff", str(a), str(b), "--json")
    assert rc == 1
    doc = json.loads(out)
    assert doc["equal"] is False and (doc["a"]["path"], doc["b"]["path"]) == (str(a), str(b))
    got = {d["path"]: (d["a"], d["b"], d["unit"], d["servo"]) for d in doc["differences"]}
    assert got == {
        "controller.baud": (115200, 57600, "baud", None),
        "gait.step_height": (2.0, 2.5, "cm", None),
        "legs.RF.d2": (7.5, 7.6, "cm", "RF"),
        "legs.RF.joints[1].assembly_offset": (0.02, 0.05, "rad", "RF.2"),
        "legs.LB.joints[2].positive_limit": (pytest.approx(0.34 * math.pi - 0.2), None, "rad", "LB.3"),
    }


def test_profiles_that_cannot_be_read_are_exit_2_naming_them(capsys, write_profile, reference_text, tmp_path):
    a = write_profile(reference_text, "a.yaml")
    rc, _, err = run(capsys, "profile", "diff", "no-such-profile", str(a))
    assert rc == 2 and err == ("spidercal: error: A: no file 'no-such-profile' and no bundled profile of that name "
                               "(bundled: komaromi-2022)\n")
    broken = write_profile(edit(reference_text, "baud: 115200", "baud: fast"), "broken.yaml")
    rc, _, err = run(capsys, "profile", "diff", str(a), str(broken))
    assert rc == 2 and f"{broken}:" in err and "controller.baud" in err


# --- restore ----------------------------------------------------------------------------------


@pytest.fixture
def saved(tmp_path, reference_text, capsys):
    """A profile saved over once (by `record`), so that its .bak is the reference text."""
    path = tmp_path / "robot.yaml"
    path.write_text(reference_text, encoding="utf-8")
    rc = main(["record", "RF.2", "direction", "--profile", str(path), "--state", str(tmp_path / "dry-run.json")])
    assert rc == 0, capsys.readouterr().err
    assert Path(f"{path}.bak").read_text(encoding="utf-8") == reference_text
    return path


def test_restore_shows_the_change_asks_and_can_be_undone(saved, capsys, monkeypatch, reference_text):
    bak = Path(f"{saved}.bak")
    after_record = saved.read_bytes()
    rc, out, err = run(capsys, "profile", "restore", str(saved), stdin="n\n", monkeypatch=monkeypatch)
    assert (rc, err) == (1, "")
    table = rows(out)
    assert ["calibration", "RF.2", "direction", "1", "-1"] in table  # now → after the restore
    assert out.splitlines()[-2:] == ["restore it? the current file becomes robot.yaml.bak [y/N] n", "nothing restored"]
    assert saved.read_bytes() == after_record and bak.read_text(encoding="utf-8") == reference_text

    rc, out, err = run(capsys, "profile", "restore", str(saved), stdin="y\n", monkeypatch=monkeypatch)
    assert (rc, err) == (0, "")
    assert out.splitlines()[-1] == (f"restored {saved} from its backup; the file it replaced is now robot.yaml.bak "
                                    f"(spidercal profile restore {saved} again undoes this)")
    assert bak.read_bytes() == after_record  # the file it replaced is the new backup
    text = saved.read_text(encoding="utf-8")
    # the backup's own text (its comments), with the restore in its history
    before, _, history = text.partition("history:")
    assert before == reference_text.partition("history:")[0]
    doc = yaml.safe_load(text)
    assert doc["legs"]["RF"]["joints"][1]["direction"] == -1
    (entry,) = doc["history"]
    assert (entry["what"], entry["old"], entry["new"]) == ("restore", None, "robot.yaml.bak")
    assert "spidercal profile restore" in entry["note"]
    assert read_profile(saved).joint("RF", 2).direction == -1

    # again, with --yes: undone (the recorded direction is back), and the history says so
    rc, out, err = run(capsys, "profile", "restore", str(saved), "--yes")
    assert (rc, err) == (0, "")
    assert ["calibration", "RF.2", "direction", "-1", "1"] in rows(out)
    p = read_profile(saved)
    assert p.joint("RF", 2).direction == 1
    assert [e.what for e in p.history][-1] == "restore"
    assert yaml.safe_load(bak.read_text(encoding="utf-8"))["history"][0]["what"] == "restore"


def test_restore_without_a_backup_or_of_a_broken_backup_changes_nothing(tmp_path, capsys, reference_text, saved):
    lonely = tmp_path / "lonely.yaml"
    lonely.write_text(reference_text, encoding="utf-8")
    rc, out, err = run(capsys, "profile", "restore", str(lonely), "--yes")
    assert rc == 1 and out == ""
    assert err == (f"spidercal: error: {lonely}: no backup to restore (lonely.yaml.bak does not exist: a save keeps one, "
                   "so this profile has not been saved over yet); nothing changed\n")

    bak = Path(f"{saved}.bak")
    bak.write_text(edit(reference_text, "baud: 115200", "baud: [115200"), encoding="utf-8")
    current, broken = saved.read_bytes(), bak.read_bytes()
    rc, out, err = run(capsys, "profile", "restore", str(saved), "--yes")
    assert rc == 2 and out == ""
    first, *rest = err.splitlines()
    assert first == (f"spidercal: error: {bak}: the backup does not read as a profile (1 problem(s)), so it is not "
                     "restored; nothing changed")
    assert rest and rest[0].startswith(f"  {bak}:")
    assert (saved.read_bytes(), bak.read_bytes()) == (current, broken)

    rc, _, err = run(capsys, "profile", "restore", "komaromi-2022", "--yes")
    assert rc == 1 and err == "spidercal: error: komaromi-2022 is a bundled profile and is never written; nothing to restore\n"


def test_restore_of_identical_files_and_of_a_file_that_no_longer_parses(saved, capsys, reference_text):
    bak = Path(f"{saved}.bak")
    saved.write_bytes(bak.read_bytes())
    rc, out, _ = run(capsys, "profile", "restore", str(saved), "--yes")
    assert rc == 0 and out.strip() == f"{bak} holds exactly what {saved} holds: nothing to restore"

    saved.write_text("spidercal: 1\nname: [broken\n", encoding="utf-8")  # a file the user broke
    rc, out, err = run(capsys, "profile", "restore", str(saved), "--yes")
    assert (rc, err) == (0, "")
    assert f"{saved} does not read as a profile (1 problem(s)); the backup replaces it whole:" in out
    assert read_profile(saved).name == "komaromi-2022"
    assert bak.read_text(encoding="utf-8") == "spidercal: 1\nname: [broken\n"


def test_restore_refuses_when_a_file_changed_after_it_was_shown(saved):
    plan = plan_restore(saved)
    saved.write_bytes(saved.read_bytes() + b"# edited meanwhile\n")
    with pytest.raises(Refused, match="changed since it was read; nothing restored"):
        restore(plan)
    assert saved.read_bytes().endswith(b"# edited meanwhile\n")
    assert not list(saved.parent.glob(".*.tmp"))
