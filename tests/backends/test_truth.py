"""What the controller really does: readback, readings that lie, liveness, echoes, serial modes.

Each fault of issue 9 is injected into the emulator behind a pty and the real CLI
(``spidercal.cli.main`` in this process: its exit code, its time to exit and its message
are the point; a real process where a hang must end one) drives the real serial code
against it. The emulators' servos move by the CLI's clock, whose sleeps pass at once: the
bytes flow in real time, the waits between frames do not. The emulator's own log says
which pulses left: none past a limit, whatever the controller said.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from spidercal.backends.emulators import PROTOCOL_ERROR, Echo, MaestroEmulator, Ssc32Emulator, start_pty_thread

from ..cli.test_bringup import decode_maestro, facts, frames_of, one_error_line, quarter


class Line:
    """An emulator on a pty, with every byte it received and every note it logged."""

    def __init__(self, emulator, wrap=None):
        self.emulator = emulator
        self.rx: list[bytes] = []
        self.notes: list[str] = []
        self.on_note = None
        served = wrap(emulator) if wrap else emulator
        if hasattr(emulator, "_log"):
            emulator._log = self._note
        self.port, self._stop = start_pty_thread(served, log=self._raw)

    def _raw(self, text: str) -> None:
        if text.startswith("rx "):
            self.rx.append(bytes.fromhex(text[3:]))

    def _note(self, text: str) -> None:
        self.notes.append(text)
        if self.on_note is not None:
            self.on_note(text)

    def sent(self) -> list[tuple]:
        return decode_maestro(b"".join(self.rx))

    def close(self) -> None:
        self._stop()


@pytest.fixture
def lines():
    made: list[Line] = []

    def make(emulator, wrap=None) -> Line:
        line = Line(emulator, wrap)
        made.append(line)
        return line

    yield make
    for line in made:
        line.close()


@pytest.fixture
def robot(tmp_path, reference_text):
    path = tmp_path / "robot.yaml"
    path.write_text(reference_text, encoding="utf-8")
    return path


def env_for(tmp_path: Path) -> dict:
    env = dict(os.environ)
    env.pop("SPIDERCAL_DEBUG", None)
    env.update({"SPIDERCAL_STATE": str(tmp_path / "dry-run.json"), "XDG_STATE_HOME": str(tmp_path / "xdg"), "COLUMNS": "200"})
    return env


_cli: list = []  # this test's in-process CLI (the fixture below)


@pytest.fixture(autouse=True)
def _in_process(run_in_process):
    _cli[:] = [run_in_process]
    yield
    _cli.clear()


def run(tmp_path, robot, line, *args, backend="maestro"):
    """The CLI, in this process; ``.seconds`` is how long it took to exit."""
    started = time.monotonic()
    r = _cli[0](*args, "--profile", str(robot), "--backend", backend, "--port", line.port, env=env_for(tmp_path))
    r.seconds = time.monotonic() - started
    return r


def assert_no_pulse_past_a_limit(robot: Path, line: Line) -> int:
    """Every target the Maestro received (decoded from its log) within its joint's limits;
    returns how many there were."""
    count = 0
    for f in (facts(robot, leg, j) for leg in ("RF", "RB", "LF", "LB") for j in (1, 2, 3)):
        low, high = limit_pulses(robot, f.leg, f.joint)
        pulses = [us for us in pulses_on(line, f.channel) if us]
        assert all(low - 0.25 <= us <= high + 0.25 for us in pulses), (f.name, low, high, min(pulses), max(pulses))
        count += len(pulses)
    return count


def pulses_on(line: Line, channel: int) -> list[float]:
    return [fr[channel] for fr in frames_of(line.sent()) if channel in fr]


def limit_pulses(robot: Path, leg: str, joint: int) -> tuple[float, float]:
    f = facts(robot, leg, joint)
    lo, hi = f.limits()
    return tuple(sorted((quarter(f.us(lo)), quarter(f.us(hi)))))


# --- readback -----------------------------------------------------------------------------


def test_a_clamped_jog_says_so_and_record_refuses_the_clamped_position(fake_clock, tmp_path, robot, lines):
    # factory channel range 992–2000 µs; RF.2's limits allow 850 µs (the profile's 800–2200)
    line = lines(MaestroEmulator(clock=fake_clock.now, channels=12, min_us=992, max_us=2000))
    r = run(tmp_path, robot, line, "jog", "RF.2", "--us", "850")
    assert r.returncode == 3, r.stdout + r.stderr
    assert r.seconds < 10  # the readback waits half a second for the pulse, no more
    assert assert_no_pulse_past_a_limit(robot, line) == 1
    message = one_error_line(r)
    assert "RF.2: sent 850.0 µs, the controller holds 992.0 µs" in message
    assert "it stopped short (a Maestro clamps every target to its channel's Min and Max (factory 992–2000 µs): " \
           "widen them in Maestro Control Center, Channel Settings)" in message
    assert r.stdout == ""

    before = robot.read_bytes()
    r = run(tmp_path, robot, line, "record", "RF.2", "positive-limit")
    assert r.returncode == 1, r.stdout + r.stderr
    assert r.seconds < 10
    message = one_error_line(r)
    assert "RF.2: sent 850.0 µs, the controller holds 992.0 µs" in message and message.endswith("nothing recorded")
    assert robot.read_bytes() == before  # nothing recorded, nothing saved


def test_a_jog_the_controller_reaches_reads_back_and_record_takes_it(fake_clock, tmp_path, robot, lines):
    line = lines(MaestroEmulator(clock=fake_clock.now, channels=12, min_us=800, max_us=2200))
    r = run(tmp_path, robot, line, "jog", "RF.2", "--us", "1600")
    assert r.returncode == 0, r.stderr
    assert "1600.0 µs, read back)" in r.stdout
    r = run(tmp_path, robot, line, "record", "RF.2", "zero")
    assert r.returncode == 0, r.stderr
    assert "at 1600.00 µs via maestro" in yaml.safe_load(robot.read_text())["history"][-1]["note"]


def test_a_controller_that_sent_its_servos_home_is_caught_before_a_record(fake_clock, tmp_path, robot, lines):
    emulator = MaestroEmulator(clock=fake_clock.now, channels=12, min_us=800, max_us=2200)
    line = lines(emulator)
    assert run(tmp_path, robot, line, "jog", "RF.2", "--us", "1600").returncode == 0
    emulator.inject_error(PROTOCOL_ERROR)  # the line hiccups: the Maestro sends its servos home (off)
    r = run(tmp_path, robot, line, "record", "RF.2", "zero")
    assert r.returncode == 1
    assert "RF.2 is off (no pulses)" in one_error_line(r)


# --- a reading is data, not truth ------------------------------------------------------------


@pytest.mark.parametrize("remembered", [True, False], ids=["last command remembered", "no memory"])
def test_a_lying_position_never_starts_a_ramp_past_the_limit(fake_clock, tmp_path, robot, lines, remembered):
    f = facts(robot, "RF", 1)
    low, high = limit_pulses(robot, "RF", 1)
    emulator = MaestroEmulator(clock=fake_clock.now, channels=12, min_us=800, max_us=2200)
    line = lines(emulator)
    assert run(tmp_path, robot, line, "jog", "RF.1", "--to", "0").returncode == 0
    if not remembered:
        (tmp_path / "targets.json").unlink()  # beside the state file
    line.rx.clear()
    # one corrupted Get Position: 2150 µs while the servo sits at 1500, past RF.1's limit
    emulator.lies = {f.channel: [2150.0, 1]}
    r = run(tmp_path, robot, line, "jog", "RF.1", "--to", "0.1")
    assert r.returncode == 0, r.stderr
    assert r.seconds < 10  # 0.1 rad at 0.5 rad/s, paced by the controller
    assert_no_pulse_past_a_limit(robot, line)
    note = r.stderr.strip()
    assert note.startswith("spidercal: note: RF.1 reads 2150.0 µs, but ")
    assert ("it was last sent 1500.0 µs and nothing is moving" if remembered else f"past its limits ({low:.0f}–{high:.0f} µs)") in note
    assert "not trusted" in note and "paced by the controller at 0.5 rad/s" in note
    pulses = pulses_on(line, f.channel)
    assert pulses and all(low <= us <= high for us in pulses), pulses  # nothing past a limit left
    assert pulses == [quarter(f.us(0.1))]  # one target, paced by the controller ...
    speeds = [c for c in line.sent() if c[0] == "set speed" and c[1] == f.channel]
    assert speeds and speeds[-1][2] == math.floor(0.5 * f.us_per_rad / 25)  # ... at the first-move speed
    assert emulator.position_us(f.channel) == pytest.approx(quarter(f.us(0.1)))


def test_a_walk_moves_a_servo_it_does_not_believe_by_the_controller_not_by_a_ramp(fake_clock, tmp_path, robot, lines):
    low, high = limit_pulses(robot, "RF", 1)
    emulator = MaestroEmulator(clock=fake_clock.now, channels=12, min_us=800, max_us=2200)
    line = lines(emulator)
    assert run(tmp_path, robot, line, "stand").returncode == 0
    emulator.lies = {0: [2150.0, 1]}
    line.rx.clear()
    r = run(tmp_path, robot, line, "walk", "--dz", "5")
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stderr.startswith("spidercal: note: RF.1 reads 2150.0 µs, but it was last sent ")
    pulses = pulses_on(line, 0)
    assert len(pulses) > 20 and all(low <= us <= high for us in pulses)
    assert_no_pulse_past_a_limit(robot, line)


def test_the_rig_never_streams_a_walk_from_a_reading_it_does_not_believe(reference):
    from spidercal.backends.dryrun import DryRunBackend
    from spidercal.errors import Refused
    from spidercal.gait.ticks import stance_q
    from spidercal.rig import Rig

    import numpy as np

    rig = Rig(reference, DryRunBackend(channels=12, persist=False), realtime=False)
    rig.connect()
    q0 = stance_q(reference)
    rig.move({s: float(q0[i // 3, i % 3]) for i, s in enumerate(sorted(rig.commanded, key=lambda s: ("RF RB LF LB".split().index(s[0]), s[1])))})
    sent = len(rig.backend.frames)
    rig.unknown.add(("LB", 3))
    with pytest.raises(Refused, match="LB.3: where the controller says they are is not believable"):
        rig.stream(np.repeat(q0[None], 5, axis=0))
    assert len(rig.backend.frames) == sent


# --- liveness --------------------------------------------------------------------------------


def hang_after(line: Line, emulator, frame_note: str, frames: int) -> list[float]:
    """Freeze ``emulator`` when its log has noted ``frames`` frames (``frame_note``) from now;
    the list gets the moment it froze."""
    frozen_at: list[float] = []
    seen = [0]

    def count(text: str) -> None:
        if text.startswith(frame_note):
            seen[0] += 1
            if seen[0] == frames:
                frozen_at.append(time.monotonic())
                emulator.freeze()

    line.on_note = count
    return frozen_at


def test_a_controller_that_hangs_mid_walk_stops_it_within_a_second(fake_clock, tmp_path, robot, lines):
    emulator = MaestroEmulator(clock=fake_clock.now, channels=12, min_us=800, max_us=2200)
    line = lines(emulator)
    assert run(tmp_path, robot, line, "stand").returncode == 0
    frozen_at = hang_after(line, emulator, "set multiple targets", 25)
    # a real process, in real time: it must end (exit 3) within a second of the hang
    proc = subprocess.Popen([sys.executable, "-m", "spidercal", "walk", "--dz", "20", "--profile", str(robot),
                             "--backend", "maestro", "--port", line.port],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env_for(tmp_path))
    out, err = proc.communicate(timeout=60)
    ended = time.monotonic()
    assert frozen_at, "the walk never streamed 25 frames"
    assert proc.returncode == 3, out + err
    assert ended - frozen_at[0] < 1.0 + 0.3  # 1 s, and a little for the process to end
    assert f"{line.port}: the controller has not answered how it is" in err  # (Get Errors, asked behind a frame)
    assert "walked" not in out
    assert_no_pulse_past_a_limit(robot, line)


def test_a_maestro_error_mid_walk_stops_it_and_says_the_servos_went_limp(fake_clock, tmp_path, robot, lines):
    emulator = MaestroEmulator(clock=fake_clock.now, channels=12, min_us=800, max_us=2200)
    line = lines(emulator)
    assert run(tmp_path, robot, line, "stand").returncode == 0

    seen = [0]

    def error_after_20_frames(text: str) -> None:
        if text.startswith("set multiple targets"):
            seen[0] += 1
            if seen[0] == 20:
                threading.Thread(target=emulator.inject_error, args=(PROTOCOL_ERROR,)).start()

    line.on_note = error_after_20_frames
    started = time.monotonic()
    r = run(tmp_path, robot, line, "walk", "--dz", "20")
    assert r.returncode == 3, r.stdout + r.stderr
    message = one_error_line(r)
    assert "the Maestro reports serial protocol error (a malformed command) (0x0010)" in message
    assert "sends its servos home" in message and "limp" in message
    assert time.monotonic() - started < 30
    assert_no_pulse_past_a_limit(robot, line)


# --- echoes and serial modes ---------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["maestro", "ssc32"])
@pytest.mark.parametrize("command", [("jog", "RF.2", "--to", "0.2"), ("walk", "--dz", "10")])
def test_a_port_that_echoes_is_not_a_controller(tmp_path, robot, lines, backend, command):
    line = lines(None, wrap=lambda _: Echo())
    r = run(tmp_path, robot, line, *command, backend=backend)
    assert r.returncode == 3, r.stdout + r.stderr
    assert r.seconds < 15  # one read timeout (a walk plans first)
    message = one_error_line(r)
    assert "is an echo of what was sent" in message and "no controller answered" in message


def test_an_ssc32_behind_an_echoing_port_is_not_believed_either(fake_clock, tmp_path, robot, lines):
    line = lines(Ssc32Emulator(clock=fake_clock.now), wrap=Echo)
    r = run(tmp_path, robot, line, "jog", "RF.2", "--to", "0.2", backend="ssc32")
    assert r.returncode == 3
    assert "the answer to VER is an echo" in one_error_line(r)


def test_a_factory_fresh_maestro_is_told_apart_by_its_serial_mode(fake_clock, tmp_path, robot, lines):
    line = lines(MaestroEmulator(clock=fake_clock.now, serial_mode="uart-detect-baud"))
    r = run(tmp_path, robot, line, "jog", "RF.2", "--to", "0.2")
    assert r.returncode == 3 and r.seconds < 10
    message = one_error_line(r)
    assert f"{line.port}: no Maestro answered Get Errors" in message
    assert '"USB Dual Port" or "USB Chained"' in message and "115200 baud" in message


def test_a_line_that_drops_bytes_is_caught_by_the_maestros_errors(fake_clock, tmp_path, robot, lines):
    from spidercal.backends.emulators import Lossy

    emulator = MaestroEmulator(clock=fake_clock.now, channels=12, min_us=800, max_us=2200)
    line = lines(emulator)
    assert run(tmp_path, robot, line, "stand").returncode == 0
    lossy = lines(emulator, wrap=lambda emu: Lossy(emu, 97))  # the same Maestro, a noisy cable
    r = run(tmp_path, robot, lossy, "walk", "--dz", "20")
    assert r.returncode == 3, r.stdout + r.stderr
    assert r.seconds < 30
    message = one_error_line(r)
    assert "the Maestro reports serial protocol error" in message and "limp" in message


def test_an_ssc32_that_hangs_mid_walk_stops_it(fake_clock, tmp_path, robot, lines):
    emulator = Ssc32Emulator(clock=fake_clock.now)
    line = lines(emulator)
    assert run(tmp_path, robot, line, "stand", backend="ssc32").returncode == 0
    frozen_at = hang_after(line, emulator, "group move", 25)
    r = run(tmp_path, robot, line, "walk", "--dz", "20", backend="ssc32")
    ended = time.monotonic()
    assert frozen_at and r.returncode == 3, r.stdout + r.stderr
    assert ended - frozen_at[0] < 1.0 + 0.3
    # the read-back asked behind each frame (QP) is what goes unanswered
    assert f"{line.port}: the controller has not answered the pulses it was asked for" in one_error_line(r)


def test_an_ssc32_move_longer_than_its_t_can_time_is_refused():
    from spidercal.backends.ssc32 import group_move

    assert group_move({5: 1600}, duration=65.535).endswith(b"T65535\r")
    with pytest.raises(ValueError, match="longer than the SSC-32's T can time"):
        group_move({5: 1600}, duration=65.6)
