"""`spidercal drive`: a command file, standard input (a program, the deadman), the keyboard's live
view (in a pty), the trace it writes, and the bad input it refuses before anything moves."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from spidercal.cli.drive_view import DriveState, build_view
from spidercal.kinematics import JOINTS, LEGS


@pytest.fixture
def moves(tmp_path):
    path = tmp_path / "moves.jsonl"
    path.write_text('{"t": 0, "vz": 30}\n{"t": 2.0, "wz": 30}\n{"t": 5.0}\n', encoding="utf-8")
    return path


def frames_of(path):
    records = [json.loads(line) for line in path.read_text().splitlines()]
    return records[0], [r for r in records if r["type"] == "frame"], records[-1]


def test_a_command_file_drives_and_the_trace_says_what_was_followed(cli, moves, tmp_path):
    trace = tmp_path / "drive.jsonl"
    r = cli("drive", "--input", str(moves), "--fast", "--trace", str(trace))
    assert r.returncode == 0, r.stderr
    assert "drive: first command vx 0 vz 30 cm/s" in r.stdout
    last = r.stdout.strip().splitlines()[-1]
    assert last.startswith("drive: moved") and "(input ended)" in last and "stands at" in last
    header, frames, summary = frames_of(trace)
    assert header["mode"] == "drive" and isinstance(header["start"], int)
    assert all({"cmd", "compute_ms"} <= set(f) for f in frames)
    # the command in force changes with the file, and ends at zero
    by_t = {round(f["t"], 2): f["cmd"] for f in frames}
    fast = by_t[1.0]  # beyond the crawl that way: scaled down, the direction kept, and said
    assert fast["vx"] == 0.0 and fast["wz"] == 0.0 and 10.0 < fast["vz"] < 30.0
    assert "is beyond the crawl in that direction: following" in r.stdout
    # forward, then turning on the spot (90° away): a stop first, which the ticks say, then the turn
    assert by_t[2.1] == {"vx": 0.0, "vz": 0.0, "wz": 0.0}
    assert by_t[4.0] == {"vx": 0.0, "vz": 0.0, "wz": pytest.approx(np.radians(30))}
    assert frames[-1]["cmd"] == {"vx": 0.0, "vz": 0.0, "wz": 0.0}
    # every tick kept the margins; the robot went forward, then turned right
    need = 1.0
    assert min(f["zmp_margin"] for f in frames) >= need - 1e-6
    assert min(f["margin"] for f in frames if len(f["stance"]) == 3) >= need - 1e-6
    assert frames[-1]["body"]["z"] > 10 and frames[-1]["body"]["yaw"] > 0.1
    assert summary["type"] == "summary"


def test_in_real_time_the_planner_runs_a_step_ahead(cli, moves, tmp_path):
    trace = tmp_path / "live.jsonl"
    r = cli("drive", "--input", str(moves), "--trace", str(trace))  # the fake clock: pacing passes at once
    assert r.returncode == 0, r.stderr
    _, frames, _ = frames_of(trace)
    # forward, then a stop before turning on the spot: how far it got depends on how far ahead the
    # planner was when the turn came (9.7 cm once; 12 in the same process)
    assert frames[-1]["body"]["z"] > 5 and frames[-1]["body"]["yaw"] > 0.1


def test_a_bad_line_is_named_and_nothing_moves(cli, tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"t": 0, "vz": 8}\n{"t": 1, "vz": "fast"}\n', encoding="utf-8")
    state = tmp_path / "state.json"
    r = cli("drive", "--input", str(bad), "--fast", "--state", str(state))
    assert r.returncode == 2
    assert r.stderr.strip() == f'spidercal: error: {bad}:2: vz: "fast" is not a number'
    assert not state.exists()  # nothing connected, nothing moved


def test_without_a_terminal_the_keyboard_view_says_what_to_give(cli):
    r = cli("drive", "--fast")
    assert r.returncode == 2 and "--input FILE" in r.stderr and len(r.stderr.splitlines()) == 1


def test_fast_is_for_simulated_servos_only(cli, moves):
    r = cli("drive", "--input", str(moves), "--fast", "--backend", "maestro", "--port", "/dev/null")
    assert r.returncode == 2 and "--fast" in r.stderr


def test_standard_input_takes_timed_lines_at_their_time_and_ends_with_it(cli, tmp_path):
    trace = tmp_path / "stdin.jsonl"
    r = cli("drive", "--input", "-", "--fast", "--trace", str(trace), input='{"t": 0, "vz": 6}\n{"t": 2}\n')
    assert r.returncode == 0, r.stderr
    _, frames, _ = frames_of(trace)
    assert {f["cmd"]["vz"] for f in frames if f["t"] < 1.9} == {6.0}
    assert frames[-1]["cmd"]["vz"] == 0.0 and frames[-1]["body"]["z"] > 3  # the end of the input stops the robot


def test_a_line_and_the_end_at_once_moves_nothing(cli, tmp_path):
    r = cli("drive", "--input", "-", "--fast", input='{"vz": 6}\n')
    assert r.returncode == 0 and r.stdout.strip().endswith("drive: nothing driven")


def test_a_program_that_falls_silent_trips_the_deadman(tmp_path):
    """A real process reading a real pipe: one line, then nothing for a second, then the end."""
    trace = tmp_path / "deadman.jsonl"
    env = dict(os.environ, XDG_STATE_HOME=str(tmp_path / "state"), SPIDERCAL_CACHE=os.environ.get("SPIDERCAL_CACHE", ""))
    proc = subprocess.Popen([sys.executable, "-m", "spidercal", "drive", "--input", "-", "--trace", str(trace)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    proc.stdin.write(b'{"vz": 8}\n')
    proc.stdin.flush()
    time.sleep(6.0)  # standing up (3 s), driving, then the deadman
    out, err = proc.communicate(timeout=60)  # (closes the pipe: the end of the input)
    assert proc.returncode == 0, err.decode()
    assert b"no command for 0.5 s: slowing to a stop" in out
    _, frames, _ = frames_of(trace)
    moving = [f for f in frames if f["cmd"]["vz"] == 8.0]
    stopped = [f for f in frames if f["cmd"]["vz"] == 0.0 and f["t"] > (moving[0]["t"] if moving else 0)]
    assert moving and stopped


# --- the live view ---------------------------------------------------------------------


def test_the_keys_change_the_command_a_step_at_a_time():
    s = DriveState()
    for key in ("up", "up", "right", ".", "+", "up"):
        s.key(key)
    assert (s.vx, s.vz, s.wz) == (2.0, 9.0, 10.0)
    s.key(" ")
    assert (s.vx, s.vz, s.wz) == (0.0, 0.0, 0.0)
    s.key("q")
    assert s.quit


def test_the_keyboard_drives_in_process_on_a_fake_clock(fake_clock, tmp_path):
    """The keyboard's path without a terminal: keys as the ticks come, the real loop on the
    dry-run rig (standing up on the fake clock), the view's state taken from every tick."""
    from rich.console import Console

    from spidercal.backends.dryrun import DryRunBackend
    from spidercal.cli.drive_view import KeyboardSource
    from spidercal.driving import run_drive
    from spidercal.gait.drive import Drive
    from spidercal.profile import load
    from spidercal.rig import Rig

    profile = load()
    engine = Drive(profile)

    class Keys:  # ↑ twice at once, q after 4 s
        def __init__(self):
            self.calls = 0

        def read(self):
            self.calls += 1
            return {1: ["up", "up"], 200: ["q"]}.get(self.calls, [])

    state = DriveState()
    seen = []

    def on_tick(tick, eng):
        state.observe(tick, eng)
        if len(seen) < 200:
            seen.append(state.actual)

    rig = Rig(profile, DryRunBackend(channels=12, persist=False), realtime=True)
    with rig:
        q0 = engine.robot.neutral.q
        rig.move({(leg, j): float(q0[i, j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS})
        # unpaced, as --fast (the engine in this process plans a step in more than a tick: in real
        # time the CLI runs it a step ahead in a process of its own, tested in a pty below)
        result = run_drive(rig, engine, KeyboardSource(state, Keys()), realtime=False, on_tick=on_tick,
                           stop=lambda: state.quit)  # as the CLI runs it: q is a quit, not the input's end
    assert result.how == "quit" and engine.at_rest
    assert max(v[1] for v in seen) > 2.0  # the body really went forward, seen in its own frame
    assert state.followed == (0.0, 0.0, 0.0) and state.message.startswith("stopping on four feet")
    assert {t.cmd for t in result.ticks[5:150]} == {(0.0, 4.0, 0.0)}
    buf = io.StringIO()
    Console(file=buf, width=80, force_terminal=False, color_system=None).print(build_view(state))
    assert "vz  +0.0" in buf.getvalue() and "least on 3 feet +1." in buf.getvalue()


def test_the_view_fits_80_columns_and_24_rows():
    from rich.console import Console

    s = DriveState(vx=2, vz=8, wz=-15, followed=(2, 8, -15), actual=(1.9, 7.6, -14.2), com_margin=3.21,
                   zmp_margin=2.5, min_margin=1.12, load=0.87, load_joint="RF.2", p99_ms=1.4, t=12.34,
                   phase="step 7 swing LB", message="command … is beyond the crawl in that direction", identity="dry-run")
    buf = io.StringIO()
    Console(file=buf, width=80, force_terminal=False, color_system=None).print(build_view(s))
    lines = buf.getvalue().splitlines()
    assert len(lines) <= 24 and max(len(line) for line in lines) <= 80
    text = buf.getvalue()
    for shown in ("vz  +8.0", "CoM +3.21 cm", "ZMP +2.50 cm", "peak load 87% of stall (RF.2)", "p99 1.40 ms", "step 7 swing LB"):
        assert shown in text


def test_the_live_view_in_a_terminal_drives_and_quits(tmp_path):
    from tests.cli.test_jog_view import LiveJog

    env = {"XDG_STATE_HOME": str(tmp_path / "state"), "SPIDERCAL_CACHE": os.environ.get("SPIDERCAL_CACHE", "")}
    view = LiveJog(["drive", "--trace", str(tmp_path / "keys.jsonl")], env)
    try:
        view.wait_for("spidercal drive", "asked")
        view.press("\x1b[A", "vz +2.0")  # ↑ once: 2 cm/s forward
        view.press("\x1b[A", "vz +4.0")
        time.sleep(1.0)
        view.press("q", "stopping on four feet")
        assert view.exit_code() == 0
    finally:
        view.close()
    _, frames, _ = frames_of(tmp_path / "keys.jsonl")
    assert any(f["cmd"]["vz"] == 4.0 for f in frames) and frames[-1]["cmd"]["vz"] == 0.0


def test_ctrl_c_in_the_live_view_stops_at_once_and_keeps_the_trace(tmp_path):
    from tests.cli.test_jog_view import LiveJog, flat

    trace = tmp_path / "cut.jsonl"
    env = {"XDG_STATE_HOME": str(tmp_path / "state"), "SPIDERCAL_CACHE": os.environ.get("SPIDERCAL_CACHE", "")}
    view = LiveJog(["drive", "--trace", str(trace)], env)
    try:
        view.wait_for("spidercal drive", "asked")
        view.press("\x1b[A", "vz +2.0")
        time.sleep(1.0)
        view.mark = len(view.raw)
        os.write(view.master, b"\x03")
        assert view.exit_code() == 130
        out = flat(view.after_exit())
    finally:
        view.close()
    assert "drive stopped at" in out and "the servos hold where they are" in out and "Traceback" not in out
    _, frames, _ = frames_of(trace)  # the ticks sent up to the interrupt, written after it
    assert len(frames) > 20 and frames[-1]["cmd"]["vz"] == 2.0


def test_a_tick_waited_for_while_the_robot_stands_still_is_not_late(fake_clock):
    """The loop's pacing: a tick that comes late after the servos held a still stance (a start
    being planned) only starts the motion later; one late while the robot moves is counted late.
    Either way the ticks after it keep a period apart (nothing is caught up)."""
    from types import SimpleNamespace

    from spidercal.driving import run_drive

    q0 = np.zeros((4, 3))
    slow = {6: 0.1, 12: 0.1}  # s the engine takes over these ticks (on the fake clock)

    class Engine:
        robot = SimpleNamespace(rate=50.0)
        requested = followed = (0.0, 0.0, 0.0)
        at_rest = True
        clipped = False
        notices: list = []

        def __init__(self):
            self.k = 0

        def command(self, *cmd):
            self.requested = self.followed = tuple(cmd)

        def next_tick(self):
            self.k += 1
            fake_clock.sleep(slow.get(self.k, 0.0))
            q = q0 + (0.0 if self.k <= 6 else 0.001 * (self.k - 6))  # still, then moving from the 7th
            return SimpleNamespace(k=self.k, t=self.k / 50.0, q=q, phase="stand" if self.k <= 6 else "walk", cmd=None)

    class Source:
        def poll(self, t):
            return None, t >= 0.4, False

    sent = []
    rig = SimpleNamespace(begin_live=lambda: None, send_live=lambda q, label: sent.append(fake_clock.now()), end_live=lambda: None, wait_live=lambda budget: None)
    result = run_drive(rig, Engine(), Source(), realtime=True, clock=fake_clock)
    assert result.waited_still == 1 and result.late == 1  # tick 6 after still ones; tick 12 while moving
    assert 70 < result.worst_late_ms < 90  # 100 ms, less the period it had anyway
    from spidercal.rig import MIN_GAP

    gaps = np.diff(sent)
    # never closer than MIN_GAP of a period, even after a late one (a tick a little late is made
    # up over the next ones: a sleep that overslept does not drift the whole drive later)
    assert gaps.min() > 0.02 * MIN_GAP - 1e-6
