"""`spidercal status`: every servo's target, read-back, limits and state, and the controller's
errors — against the dry-run controller and the Maestro emulator over a pty, in-process.

Expected pulses are worked out here from the profile text with the calibration chain (docs/reference.md)
(µs = center_us + us_per_rad · direction · (q − assembly_offset)), not taken from
the library. A status must never move anything: the Maestro tests decode every byte
it sent and find only questions.
"""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path

import pytest

from spidercal.backends.emulators import MaestroEmulator, start_pty_thread
from spidercal.cli import main

ORDER = [f"{leg}.{j}" for leg in ("RF", "RB", "LF", "LB") for j in (1, 2, 3)]


# RF.2 (channel 1) in the reference profile: direction −1, assembly_offset 0.02
def rf2_us(q: float) -> float:
    return 1500 + 636.62 * -1 * (q - 0.02)


@pytest.fixture
def robot(tmp_path, reference_text, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "xdg"))  # never the user's state folder
    monkeypatch.delenv("SPIDERCAL_STATE", raising=False)
    path = tmp_path / "robot.yaml"
    path.write_text(reference_text, encoding="utf-8")
    return path


def run(capsys, *args: str) -> tuple[int, str, str]:
    capsys.readouterr()
    rc = main(list(args))
    got = capsys.readouterr()
    return rc, got.out, got.err


def status_json(capsys, *args: str) -> dict:
    rc, out, err = run(capsys, "status", "--json", *args)
    assert rc == 0, err
    doc = json.loads(out)
    assert [s["servo"] for s in doc["servos"]] == ORDER
    return doc


def servo(doc: dict, name: str) -> dict:
    return next(s for s in doc["servos"] if s["servo"] == name)


# --- dry-run ---------------------------------------------------------------------------


def test_a_fresh_controller_shows_every_servo_off_and_writes_nothing(robot, tmp_path, capsys):
    state = tmp_path / "dry-run.json"
    doc = status_json(capsys, "--profile", str(robot), "--state", str(state))
    assert doc["backend"] == "dry-run" and doc["errors"] == {"bits": 0, "names": []}
    assert [s["channel"] for s in doc["servos"]] == list(range(12))
    assert all(s["state"] == "off" and s["position"] is None and s["target"] is None for s in doc["servos"])
    rf2 = servo(doc, "RF.2")
    # RF.2's limits (thesis table 6): negative the default 0.02 − 0.34π, positive 0.34π + 0.02
    assert rf2["limits"]["q"] == pytest.approx([0.02 - 0.34 * 3.141592653589793, 0.34 * 3.141592653589793 + 0.02])
    assert rf2["limits"]["us"] == pytest.approx(sorted([rf2_us(rf2["limits"]["q"][0]), rf2_us(rf2["limits"]["q"][1])]))
    assert not state.exists() and not (tmp_path / "targets.json").exists()  # a status only looks


def test_a_servo_at_its_target_and_one_whose_pulse_is_not_what_was_sent(robot, tmp_path, capsys):
    state = tmp_path / "dry-run.json"
    rc, _, err = run(capsys, "jog", "RF.2", "--to", "0.3", "--profile", str(robot), "--state", str(state))
    assert rc == 0, err
    before = state.read_bytes(), (tmp_path / "targets.json").read_bytes()
    doc = status_json(capsys, "--profile", str(robot), "--state", str(state))
    rf2 = servo(doc, "RF.2")
    assert rf2["state"] == "at target" and rf2["note"] is None
    assert rf2["target"]["us"] == pytest.approx(rf2_us(0.3), abs=1e-3)
    assert rf2["position"]["us"] == pytest.approx(rf2_us(0.3), abs=1e-3)
    assert rf2["position"]["q"] == pytest.approx(0.3, abs=1e-6)
    assert all(s["state"] == "off" for s in doc["servos"] if s["servo"] != "RF.2")
    assert (state.read_bytes(), (tmp_path / "targets.json").read_bytes()) == before  # nothing written

    # the controller holds another pulse than spidercal last sent, and nothing moves: the
    # state file edited as another program (or a reset) would leave it
    doc_state = json.loads(state.read_text(encoding="utf-8"))
    doc_state["channels"]["1"].update(target=1400.0, position=1400.0)
    state.write_text(json.dumps(doc_state), encoding="utf-8")
    doc = status_json(capsys, "--profile", str(robot), "--state", str(state))
    rf2 = servo(doc, "RF.2")
    assert rf2["state"] == "not there"
    assert rf2["position"]["us"] == 1400.0 and rf2["target"]["us"] == pytest.approx(rf2_us(0.3), abs=1e-3)
    assert f"sent {rf2_us(0.3):.1f} µs, the controller holds 1400.0 µs and nothing moves" in rf2["note"]

    rc, out, err = run(capsys, "status", "--profile", str(robot), "--state", str(state))
    assert rc == 0 and err == ""
    lines = out.splitlines()
    assert lines[0] == f"dry-run: 12 simulated channels, state in {state}"
    assert lines[1] == "controller errors: none"
    row = next(line for line in lines if line.startswith("RF.2 "))
    assert row.split()[:7] == ["RF.2", "1", "NOT", "THERE", f"{rf2_us(0.3):.1f}", "+0.3000", "1400.0"]
    assert f"RF.2: sent {rf2_us(0.3):.1f} µs, the controller holds 1400.0 µs" in out
    # degrees on request
    rc, out, _ = run(capsys, "status", "--deg", "--profile", str(robot), "--state", str(state))
    row = next(line for line in out.splitlines() if line.startswith("RF.2 "))
    assert "+17.2°" in row  # q 0.3 rad

    # at 80 columns every value is there whole (the table is laid out for the terminal)
    import io

    from rich.console import Console

    from spidercal.cli import main as _main  # noqa: F401 - the CLI's modules loaded
    from spidercal.cli.status_cmd import render_status
    from spidercal.profile import read_profile
    from spidercal.backends import backend_for
    from spidercal.status import read_status

    p = read_profile(robot)
    backend = backend_for("dry-run", p, state=str(state))
    backend.connect()
    try:
        now = read_status(p, backend, {1: rf2_us(0.3)})
    finally:
        backend.close()
    for deg in (False, True):
        buffer = io.StringIO()
        Console(file=buffer, width=80, color_system=None, markup=False).print(render_status(now, deg))
        table = buffer.getvalue().split("controller errors")[1]
        rows = [line for line in table.splitlines() if re.match(r"(RF|RB|LF|LB)\.\d +\d", line)]
        assert len(rows) == 12 and max(len(line.rstrip()) for line in rows) <= 80
        rf2_row = next(line for line in rows if line.startswith("RF.2 "))
        assert "NOT THERE" in rf2_row and "1400.0" in rf2_row and "820–2180" in rf2_row, rf2_row


def test_a_reading_past_a_limit_is_flagged(robot, tmp_path, capsys):
    state = tmp_path / "dry-run.json"
    # RF.1 at 2100 µs: q = −(2100 − 1500)/636.62 + 0 = −0.9425 rad, past its negative limit −0.25π
    state.write_text(json.dumps({"spidercal_dry_run": 1, "saved_at": 0.0,
                                 "channels": {"0": {"target": 2100.0, "position": 2100.0, "speed": 0.0}}}), encoding="utf-8")
    doc = status_json(capsys, "--profile", str(robot), "--state", str(state))
    rf1 = servo(doc, "RF.1")
    assert rf1["state"] == "on"  # pulsing, no target remembered
    assert rf1["position"]["q"] == pytest.approx(-600 / 636.62)
    assert "past its negative limit -0.7854 rad" in rf1["note"]


def test_bad_combinations_are_exit_2(robot, tmp_path, capsys):
    rc, out, err = run(capsys, "status", "--watch", "--json", "--profile", str(robot))
    assert rc == 2 and err == "spidercal: error: --watch and --json: give one (--json prints once, for scripts)\n"
    rc, out, err = run(capsys, "status", "--watch", "--profile", str(robot), "--state", str(tmp_path / "s.json"))
    assert rc == 2 and err == "spidercal: error: --watch: needs a terminal to draw on; without --watch, status prints once\n"
    rc, out, err = run(capsys, "status", "--backend", "maestro", "--profile", str(robot))
    assert rc == 2 and "--port is needed with --backend maestro" in err


# --- the Maestro emulator on a pty --------------------------------------------------------


@pytest.fixture
def maestro():
    if sys.platform == "win32":
        pytest.skip("needs POSIX ptys")
    rx: list[str] = []
    emulator = MaestroEmulator(channels=12, min_us=800, max_us=2200)  # configured like the reference robot's
    port, stop = start_pty_thread(emulator, log=lambda text: rx.append(text) if text.startswith("rx ") else None)
    try:
        yield emulator, port, rx
    finally:
        stop()


def commands_sent(port: str, rx: list) -> list[int]:
    """The command bytes the CLI sent since the last call (after a Get Errors of our own, so
    that the emulator has read everything before it)."""
    import serial

    with serial.Serial(port, 115200, timeout=2) as line:
        line.write(bytes((0xA1,)))
        assert len(line.read(2)) == 2
    stream = b"".join(bytes.fromhex(text[3:]) for text in list(rx))
    rx.clear()
    assert stream[-1] == 0xA1
    return [b for b in stream[:-1] if b & 0x80]  # command bytes: the top bit set, data bytes have it clear


def test_maestro_status_asks_only_questions_and_shows_what_the_controller_says(robot, tmp_path, capsys, maestro):
    emulator, port, rx = maestro
    options = ("--profile", str(robot), "--backend", "maestro", "--port", port, "--state", str(tmp_path / "dry-run.json"))
    rc, _, err = run(capsys, "jog", "RF.2", "--to", "0.3", *options)
    assert rc == 0, err
    commands_sent(port, rx)
    memory = (tmp_path / "targets.json").read_bytes()

    doc = status_json(capsys, *options)
    assert doc["backend"] == "maestro" and doc["identity"].startswith(f"Pololu Maestro on {port}")
    rf2 = servo(doc, "RF.2")
    target = round(rf2_us(0.3) * 4) / 4  # quarter-µs
    assert rf2["state"] == "at target" and rf2["position"]["us"] == target
    assert all(s["state"] == "off" for s in doc["servos"] if s["servo"] != "RF.2")
    sent = commands_sent(port, rx)
    # Get Errors, Get Position ×12, Get Moving State, Get Errors: no target, no speed, nothing else
    assert sorted(set(sent)) == [0x90, 0x93, 0xA1] and sent.count(0x90) == 12
    assert emulator.target_us(1) == target

    # a controller that answers another pulse than it was sent: shown as not there
    emulator.lies[1] = [1400.0, 0]  # always
    doc = status_json(capsys, *options)
    rf2 = servo(doc, "RF.2")
    assert rf2["state"] == "not there" and rf2["position"]["us"] == 1400.0
    assert "clamps every target to its channel's Min and Max" in rf2["note"]
    del emulator.lies[1]

    # an error the controller reports (it sends its servos home, off): the bits, decoded
    emulator.inject_error(0x10, "a malformed command")
    doc = status_json(capsys, *options)
    assert doc["errors"] == {"bits": 16, "names": ["serial protocol error (a malformed command)"]}
    rf2 = servo(doc, "RF.2")
    assert rf2["state"] == "off"
    assert rf2["note"] == f"it was sent {rf2_us(0.3):.1f} µs: did the controller reset, or send its servos home?"
    assert set(commands_sent(port, rx)) == {0x90, 0x93, 0xA1}

    emulator.inject_error(0x20, "timeout")
    rc, out, err = run(capsys, "status", *options)
    assert rc == 0, err
    assert ("controller errors: serial timeout error (the Maestro's serial timeout passed without a command) (0x0020)"
            in out.splitlines())
    assert (tmp_path / "targets.json").read_bytes() == memory  # the targets remembered stay as the jog left them


# --- --watch, on a terminal ------------------------------------------------------------------


@pytest.mark.skipif(sys.platform == "win32", reason="needs POSIX ptys")
@pytest.mark.parametrize("leave, code", [("q", 0), ("\x03", 130)])
def test_watch_redraws_until_q_or_ctrl_c(robot, tmp_path, leave, code):
    from .cli.test_jog_view import LiveJog

    state = tmp_path / "dry-run.json"
    view = LiveJog(["status", "--watch", "--profile", str(robot), "--state", str(state)],
                   {"XDG_STATE_HOME": str(tmp_path / "xdg")})
    try:
        view.wait_for("spidercal status", "controller errors (since the view started): none", "RF.2 1 off", "LB.3 11 off",
                      "q quits")
        # another command moves a servo meanwhile: the view shows it on a later reading
        env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent), "XDG_STATE_HOME": str(tmp_path / "xdg")}
        import subprocess

        r = subprocess.run([sys.executable, "-m", "spidercal", "jog", "RF.2", "--to", "0.3", "--profile", str(robot),
                            "--state", str(state)], env=env, capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        view.mark = len(view.raw)
        view.wait_for(f"RF.2 1 at target {rf2_us(0.3):.1f} +0.3000")
        view.mark = len(view.raw)
        os.write(view.master, leave.encode())
        assert view.exit_code() == code
        if code == 130:
            assert "spidercal: interrupted" in view.after_exit()
        assert "Traceback" not in view.after_exit()
    finally:
        view.close()
