"""Text from a file or a device never reaches the terminal raw (issue 18, item 7): a profile
``name: "\\e[2J\\e[31mX"`` would clear the screen of whoever runs ``validate``. Control
characters print as escapes (``\\x1b``), rich markup in a value prints as written."""

from __future__ import annotations

import io
import json
import re

import pytest

from .conftest import edit

# ESC, a C1 CSI, BEL, a carriage return, a bidirectional override: what a terminal acts on
RAW = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")

NAME = r'"\e[2J\e[31mX [red]x[/red]"'
SHOWN_NAME = r"\x1b[2J\x1b[31mX [red]x[/red]"
HISTORY = ('history:\n  - when: "2026-01-01T00:00:00Z\\e[1m"\n    what: "legs.RF.joints[0].offset\\x9b"\n'
           '    old: "a\\rb"\n    new: 0.5\n    note: "\\e]0;pwned\\a [bold]n\\u202e"\n')


def assert_clean(text: str) -> None:
    assert not RAW.search(text), repr(RAW.search(text).group())


@pytest.fixture
def hostile(write_profile, reference_text):
    text = re.sub(r"^name:.*$", lambda m: f"name: {NAME}", reference_text, count=1, flags=re.M)
    text = edit(text, "description: |\n", 'description: "line one\\e[5m\\nline two"\nx_description: |\n')
    text = re.sub(r"^x_description: \|\n(  .*\n|\n)*", "", text, flags=re.M)
    text = edit(text, "model: Savox SH-0255MG", r'model: "Savox\x9b31m"')
    text = re.sub(r"^history: \[\].*$", lambda m: HISTORY.rstrip("\n"), text, count=1, flags=re.M)
    return write_profile(text, "hostile.yaml")


def test_validate_shows_a_hostile_name_escaped(cli, hostile):
    r = cli("validate", str(hostile))
    assert r.returncode == 0, r.stdout + r.stderr
    assert_clean(r.stdout + r.stderr)
    assert r.stdout.startswith(SHOWN_NAME + "  "), r.stdout[:200]


def test_validate_github_annotations_are_escaped(cli, write_profile, reference_text):
    bad = write_profile(edit(reference_text, "    d1: 3.22\n", '    d1: "3\\e[2J"\n    "\\e[2J": 1\n'), "bad.yaml")
    r = cli("validate", "--format", "github", str(bad))
    assert r.returncode == 2
    assert_clean(r.stdout)
    assert r"cannot read '3\x1b[2J' as a length" in r.stdout
    assert r"legs.RF.\x1b[2J: unknown key '\x1b[2J'" in r.stdout


def test_profile_show_shows_every_value_escaped(cli, hostile):
    r = cli("profile", "show", str(hostile))
    assert r.returncode == 0, r.stdout + r.stderr
    assert_clean(r.stdout + r.stderr)
    assert r.stdout.startswith(SHOWN_NAME + "  "), r.stdout[:200]
    assert "line one\\x1b[5m\nline two" in r.stdout  # a description keeps its lines
    assert "servo Savox\\x9b31m:" in r.stdout
    for shown in ("2026-01-01T00:00:00Z\\x1b[1m", "legs.RF.joints[0].offset\\x9b", "a\\rb", "\\x1b]0;pwned\\x07", "[bold]n\\u202e"):
        assert shown in r.stdout, shown


def test_profile_diff_shows_values_escaped(cli, hostile, reference_path):
    r = cli("profile", "diff", str(reference_path), str(hostile))
    assert r.returncode == 1
    assert_clean(r.stdout + r.stderr)
    assert SHOWN_NAME in r.stdout
    r = cli("profile", "diff", "--json", str(reference_path), str(hostile))
    assert_clean(r.stdout)
    doc = json.loads(r.stdout)  # still JSON, the value itself unchanged
    assert doc["b"]["name"] == "\x1b[2J\x1b[31mX [red]x[/red]"
    assert any(d["b"] == "Savox\x9b31m" for d in doc["differences"])


def test_error_lines_quoting_a_file_are_escaped(cli, write_profile, reference_text):
    bad = write_profile(edit(reference_text, "    d1: 3.22\n", '    d1: 3.22\n    "\\e[2J\\rk": 1\n'), "bad.yaml")
    for args in (("profile", "show", str(bad)), ("validate", str(bad)), ("reach", str(bad))):
        r = cli(*args)
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        assert_clean(r.stdout + r.stderr)
        assert r"legs.RF.\x1b[2J\rk: unknown key '\x1b[2J\rk'" in r.stdout + r.stderr, r.stdout + r.stderr


def test_a_drive_command_file_line_is_quoted_escaped(cli, tmp_path):
    commands = tmp_path / "cmds.jsonl"
    commands.write_bytes(b'{"t": 0, "vz": 1}\n\x1b[2J\x1b]0;x\x07 not json\n')
    r = cli("drive", "--input", str(commands), "--backend", "dry-run", "--fast")
    assert r.returncode == 2
    assert_clean(r.stderr)
    assert f"{commands}:2: not a JSON object" in r.stderr and r"\x1b[2J\x1b]0;x\x07 not json" in r.stderr


def test_a_device_identity_is_shown_escaped(cli, tmp_path):
    # the dry-run's identity names its state file: a path is text from outside too
    folder = tmp_path / "st\x1b[2Jate"
    folder.mkdir()
    r = cli("status", "--backend", "dry-run", "--state", str(folder / "dry.json"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert_clean(r.stdout + r.stderr)
    assert "st\\x1b[2Jate" in r.stdout
    r = cli("status", "--json", "--backend", "dry-run", "--state", str(folder / "dry.json"))
    assert_clean(r.stdout)
    assert "st\x1b[2Jate" in json.loads(r.stdout)["identity"]


def test_every_console_escapes_what_it_prints():
    from rich.table import Table
    from rich.text import Text

    from spidercal.cli.common import console

    out = console()
    out.file = io.StringIO()
    table = Table()
    table.add_column("a")
    table.add_row("cell\x1b[2J")
    out.print("plain \x1b[31m [red]x[/red] \x9b")
    out.print(Text("text \x1b]0;t\x07"))
    out.print(table)
    written = out.file.getvalue()
    assert_clean(written)
    assert "plain \\x1b[31m [red]x[/red] \\x9b" in written and "cell\\x1b[2J" in written


def test_joiners_and_the_soft_hyphen_are_writing_not_tricks():
    from spidercal.untrusted import escaped

    persian = "\u0645\u06cc\u200c\u062e\u0648\u0627\u0647\u0645"  # a zero-width non-joiner inside a word
    family = "\U0001f468\u200d\U0001f469\u200d\U0001f467"
    assert escaped(persian) == persian and escaped(family) == family and escaped("co\u00adop") == "co\u00adop"
    assert escaped("a\u202eb") == "a\\u202eb"  # a bidirectional override is still shown as its escape
