"""What a person reads: every --help, misspelled options, the profile named one way everywhere."""

from __future__ import annotations

import re

import pytest
import typer

from spidercal.cli import app, main


def _commands():
    """Every command path of the CLI, walked from the click tree (new commands are included)."""
    root = typer.main.get_command(app)
    paths = []

    def walk(group, prefix):
        ctx = group.make_context("spidercal", ["--help"], resilient_parsing=True)
        for name in group.list_commands(ctx):
            cmd = group.get_command(ctx, name)
            paths.append(prefix + [name])
            if hasattr(cmd, "list_commands"):
                walk(cmd, prefix + [name])

    walk(root, [])
    return paths


COMMANDS = _commands()


def test_the_walk_over_the_tree_finds_the_commands():
    names = {" ".join(p) for p in COMMANDS}
    assert {"walk", "jog", "validate", "profile show", "profile new", "sim export", "emulate ssc32"} <= names


def test_every_command_is_listed_with_its_own_line_and_builds():
    # the command list comes from helptext.SHORT without importing the commands: it must
    # name exactly the commands there are, and each must build when asked for
    from spidercal.cli import COMMANDS as MODULES, load_command
    from spidercal.cli.helptext import SHORT

    assert set(MODULES) == set(SHORT)
    for name in MODULES:
        assert load_command(name) is not None, name


def test_help_imports_no_command_module():
    import subprocess
    import sys

    code = ("import sys; from spidercal.cli import main; main(['--help']); "
            "print(sorted(m for m in sys.modules if m.startswith('spidercal.cli.') and m.endswith('_cmd')))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.strip().splitlines()[-1] == "[]", r.stdout + r.stderr


@pytest.mark.parametrize("path", COMMANDS, ids=[" ".join(p) for p in COMMANDS])
def test_every_help_has_examples_and_no_python_internals(path, capsys):
    assert main([*path, "--help"]) == 0
    text = capsys.readouterr().out
    assert "Examples:" in text, f"{' '.join(path)} --help has no examples"
    examples = text.split("Examples:")[1]
    assert f"spidercal {' '.join(path)}" in examples or path[0] in examples
    usage = text.splitlines()[0]
    assert usage.startswith(f"Usage: spidercal {' '.join(path)}")
    assert "[[" not in usage and "]]" not in usage, usage
    for internal in ("{", "<str>", "<int>", "<float>", "<list", "<Path>", "]...]", "None"):
        body = text.split("Examples:")[0]
        if internal == "{" and ("--pose" in body or "JSON Lines" in body):  # YAML flow style, JSON examples
            body = usage
        assert internal not in body, f"{' '.join(path)} --help shows {internal!r}"


def test_the_command_list_is_whole(capsys):
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    listing = text.split("Commands:")[1]
    assert "..." not in listing
    for name in ("validate", "jog", "walk", "calibrate", "profile"):
        assert re.search(rf"^  {name} +\S", listing, re.M), name
    # in the order a person meets them (typer alone would put the groups last)
    names = re.findall(r"^  (\S+) ", listing, re.M)
    assert names.index("validate") < names.index("profile") < names.index("ports") < names.index("emulate") \
        < names.index("jog") < names.index("calibrate") < names.index("walk")


@pytest.mark.parametrize("argv, wrong, right", [
    (["walk", "--profil", "x.yaml"], "--profil", "--profile"),
    (["jog", "RF.2", "--profil", "x.yaml"], "--profil", "--profile"),
    (["record", "RF.2", "zero", "--pro", "x.yaml"], "--pro", "--profile"),
    (["fk", "RF", "0", "0", "0", "--jsn"], "--jsn", "--json"),
    (["validate", "--stric"], "--stric", "--strict"),
])
def test_a_misspelled_option_is_named_with_the_right_one(argv, wrong, right, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"no such option: {wrong}" in err
    assert right in err
    assert "unexpected extra argument" not in err


def test_negative_numbers_are_still_values(capsys):
    assert main(["fk", "RF", "-0.1", "-0.3", "-.2"]) == 0
    assert "RF" in capsys.readouterr().out
    assert main(["ik", "LF", "-12", "-6", "10deg"]) == 2  # a length in degrees: the unit is wrong, not the minus
    assert "Z" in capsys.readouterr().err
    assert main(["walk", "--dx", "-20", "--dz", "-5", "--phi", "-30", "--plan"]) == 0


def test_the_profile_is_named_the_same_way_everywhere(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["profile", "new", "myspider"]) == 0
    assert (tmp_path / "myspider.yaml").is_file()
    capsys.readouterr()
    # the name profile new was given finds the file it wrote, as an argument or as --profile
    for argv in (["profile", "show", "myspider"], ["profile", "show", "--profile", "myspider"],
                 ["reach", "--profile", "myspider"], ["reach", "myspider"],
                 ["validate", "--profile", "myspider"], ["validate", "myspider"]):
        assert main(argv) == 0, argv
        assert "myspider" in capsys.readouterr().out, argv
    monkeypatch.setenv("SPIDERCAL_PROFILE", "myspider")
    assert main(["reach"]) == 0
    assert capsys.readouterr().out.startswith("myspider")


def test_two_different_profiles_are_refused(capsys):
    assert main(["reach", "komaromi-2022", "--profile", "other.yaml"]) == 2
    assert "two profiles given" in capsys.readouterr().err


def test_an_unknown_profile_name_says_what_was_looked_for(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["reach", "--profile", "nosuch"]) == 2
    err = capsys.readouterr().err
    assert "'nosuch'" in err and "nosuch'.yaml" in err and "komaromi-2022" in err


@pytest.mark.parametrize("deg", [False, True])
def test_profile_show_at_80_columns_cuts_nothing(reference, deg):
    import io

    from rich.console import Console

    from spidercal.cli.profile_cmd import render_profile

    buffer = io.StringIO()
    out = Console(file=buffer, width=80, highlight=False, markup=False, emoji=False, color_system=None)
    out.print(render_profile(reference, deg, out.width))
    text = buffer.getvalue()
    assert "…" not in text
    table = text.split("calibration (")[1]
    assert max(len(line.rstrip()) for line in table.splitlines()) <= 80
    # every value is there whole: RB.3's mirrored negative limit and LB.3's pulse range
    if not deg:
        assert "(-(0.34pi-0.005))" in table
    assert "820–2116" in table


def test_the_walked_summary_adds_up(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SPIDERCAL_STATE", str(tmp_path / "dry-run.json"))
    assert main(["walk", "--dz", "5", "--fast"]) == 0
    out = capsys.readouterr().out
    m = re.search(r"walked ([\d.]+) cm and [+-][\d.]+° in ([\d.]+) s \(([\d.]+) cm/s", out)
    assert m, out
    distance, seconds, speed = map(float, m.groups())
    assert distance == 5.0
    # the printed figures agree with each other to their printed precision
    assert abs(distance / seconds - speed) <= 0.01 + speed * 0.005 / seconds, (distance, seconds, speed)


def _interrupt_after(monkeypatch, ticks: int):
    """Ctrl-C while the walk streams, after ``ticks`` ticks were sent."""
    from spidercal.rig import Rig

    def stream(self, q_ticks, progress=None):
        for k in range(ticks):
            progress(k)
        raise KeyboardInterrupt

    monkeypatch.setattr(Rig, "stream", stream)


def test_ctrl_c_in_a_walk_says_where_it_stopped_and_what_to_do(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SPIDERCAL_STATE", str(tmp_path / "dry-run.json"))
    _interrupt_after(monkeypatch, 40)
    assert main(["walk", "--dz", "10", "--fast"]) == 130
    out, err = capsys.readouterr()
    assert "powering up 12 servos one at a time" in out
    line, = err.strip().splitlines()
    m = re.match(r"spidercal: walk stopped at ([\d.]+) s of ([\d.]+) s \(tick 40 of (\d+), (.+)\); the servos hold "
                 r"where they are, powered", line)
    assert m, line
    assert 0 < float(m.group(1)) < float(m.group(2))
    assert "`spidercal relax` turns them off" in line and "walked" not in out


def test_a_signal_in_a_walk_names_the_signal_and_where(tmp_path, monkeypatch, capsys):
    import signal

    from spidercal import cli

    monkeypatch.setenv("SPIDERCAL_STATE", str(tmp_path / "dry-run.json"))
    _interrupt_after(monkeypatch, 3)
    monkeypatch.setattr(cli, "_signalled", [signal.SIGTERM])
    assert main(["walk", "--dz", "10", "--fast"]) == 143
    err = capsys.readouterr().err
    assert err.startswith("spidercal: stopped by SIGTERM: walk stopped at ") and "tick 3 of" in err


@pytest.mark.parametrize("words, cword, expected", [
    ("spidercal wa", 1, ["walk"]),
    ("spidercal walk --pro", 2, ["--profile"]),
    ("spidercal jog rb", 2, ["RB.1", "RB.2", "RB.3"]),
    ("spidercal walk --backend ss", 3, ["ssc32"]),
    ("spidercal walk --profile komaromi", 3, ["komaromi-2022"]),
])
def test_shell_completion_completes_commands_options_servos_and_profiles(words, cword, expected):
    # the real process: that is what the shell runs (--install-completion sets it up)
    import os
    import subprocess
    import sys

    env = dict(os.environ, _SPIDERCAL_COMPLETE="complete_bash", COMP_WORDS=words, COMP_CWORD=str(cword))
    r = subprocess.run([sys.executable, "-c", "from spidercal.cli import main; main()"], env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.stdout.split() == expected, (r.stdout, r.stderr)


def test_counts_agree_with_their_nouns(write_profile, reference_text, capsys):
    from spidercal.units import count

    assert (count(0, "error"), count(1, "error"), count(2, "error")) == ("0 errors", "1 error", "2 errors")
    # a profile with exactly one problem says "1 problem", not "1 problem(s)" or "1 problems"
    bad = write_profile(reference_text.replace("spidercal: 1", "spidercal: 1\nbogus_key: 3", 1))
    assert main(["reach", "--profile", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1] == "spidercal: error: 1 problem reading the profile"


@pytest.mark.parametrize("argv, line", [
    (["record", "RF.2", "limit"], "spidercal: error: record: WHAT: 'limit' is not one of zero, negative-limit, "
                                  "positive-limit, direction (see spidercal record --help)"),
    (["record", "RF.2"], "spidercal: error: record: WHAT is missing (zero, negative-limit, positive-limit, direction) "
                         "(see spidercal record --help)"),
    (["validate", "-f", "xml"], "spidercal: error: validate: --format: 'xml' is not one of text, json, github "
                                "(see spidercal validate --help)"),
    (["jog", "RF.2", "--speed", "fast"], "spidercal: error: jog: --speed: 'fast' is not a number (see spidercal jog --help)"),
    (["fk", "RF", "1", "2"], "spidercal: error: fk: T3 is missing (see spidercal fk --help)"),
    (["walk", "--dx", "1", "extra"], "spidercal: error: walk: unexpected extra argument: extra (see spidercal walk --help)"),
    (["bogus"], "spidercal: error: no such command 'bogus' (see spidercal --help)"),
])
def test_usage_errors_are_one_line_in_our_words(argv, line, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.strip() == line
    assert captured.out == ""


def test_a_command_imported_before_main_runs_still_gets_the_help_layout(capsys):
    # a test (or a plugin) importing a command module registers it before main builds the
    # root group: it must get the same help as a command loaded on demand
    from spidercal.cli import walk_cmd  # noqa: F401

    assert main(["walk", "--help"]) == 0
    out = capsys.readouterr().out
    assert "Examples:" in out and "<str>" not in out and "--dx LENGTH" in out
