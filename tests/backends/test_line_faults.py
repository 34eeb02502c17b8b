"""A line that loses bytes, a controller that answers late, a stray byte: none of them turns
into a wrong or a violent move (issue 18, items 1, 2 and 8).

The real serial code talks to the emulators over pseudo-terminals, in real time (the
answers' deadlines are real time); the line's faults are wrappers around the emulators
(``Lossy``, ``Slow``, and the ones below). What the emulators executed is read from their
own logs, so "no pulse past a limit went unnoticed" is measured at the controller.
"""

from __future__ import annotations

import re
import time

import pytest

pytest.importorskip("pty", reason="needs POSIX ptys")

import spidercal.rig as rigmod  # noqa: E402
from spidercal.backends.emulators import Lossy, MaestroEmulator, Slow, Ssc32Emulator, start_pty_thread  # noqa: E402
from spidercal.backends.maestro import MaestroBackend  # noqa: E402
from spidercal.backends.ssc32 import Ssc32Backend  # noqa: E402
from spidercal.errors import DeviceError, DeviceTimeout  # noqa: E402
from spidercal.gait.ticks import stance_q  # noqa: E402
from spidercal.kinematics import JOINTS, LEGS  # noqa: E402
from spidercal.profile import load  # noqa: E402
from spidercal.rig import Rig  # noqa: E402
from spidercal.watch import REPLY_LIMIT, LineFault, Watch  # noqa: E402


@pytest.fixture
def quick_power_up(monkeypatch):
    monkeypatch.setattr(rigmod, "POWER_UP_PAUSE", 0.02)


PROFILE = load()
STAND = {(leg, j): float(stance_q(PROFILE)[i][j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS}
HOME = {servo: 0.0 for servo in STAND}


class Clean:
    """A line that carries its first ``clean`` bytes whole, then goes the way of ``fault``."""

    def __init__(self, emulator, clean: int, fault):
        self.emulator, self.left, self.fault = emulator, clean, fault

    def feed(self, data: bytes) -> bytes:
        k = min(self.left, len(data))
        self.left -= k
        out = self.emulator.feed(data[:k]) if k else b""
        return out + (self.fault.feed(data[k:]) if k < len(data) else b"")


class DropOne:
    """A line that loses one byte: the first ``S`` after ``after`` bytes (the speed's digits then
    run into the pulse's: ``#1P1451S318`` arrives as ``#1P1451318``)."""

    def __init__(self, emulator, after: int = 0):
        self.emulator, self.after, self.dropped = emulator, after, b""

    def feed(self, data: bytes) -> bytes:
        out = bytearray()
        for byte in data:
            self.after -= 1
            if self.after < 0 and not self.dropped and byte == ord("S"):
                self.dropped = bytes([byte])
                continue
            out.append(byte)
        return self.emulator.feed(bytes(out))


def executed(log: list[tuple[float, str]]) -> list[tuple[float, int, int]]:
    """(time, channel, µs) of every target the SSC-32 emulator took, from its log."""
    out = []
    for t, line in log:
        if line.startswith("group move"):
            out += [(t, int(ch), int(us)) for ch, us in re.findall(r"#(\d+)P(\d+)", line)]
    return out


def bring_up(path: str, poses, log_frames: list) -> DeviceError | None:
    """Stand up from off, then home and stand again, on an SSC-32 at ``path``; every frame sent
    is logged with its time. The error it stopped with, or None."""
    rig = Rig(PROFILE, Ssc32Backend(path, baud=115200))
    send = rig.backend.set_targets

    def logged(targets, duration=None):
        log_frames.append((time.monotonic(), dict(targets)))
        return send(targets, duration)

    rig.backend.set_targets = logged
    try:
        rig.connect()
        for pose in poses:
            rig.move(pose, speed_limit=2.0)
    except DeviceError as exc:
        return exc
    finally:
        try:
            rig.close()
        except DeviceError:
            pass
    return None


@pytest.mark.parametrize("every", [3, 7, 13, 25, 40, 50])
def test_a_lossy_ssc32_line_is_caught_by_the_tick_after_a_wrong_pulse(pty_servers, quick_power_up, every):
    """However the line loses bytes, either every pulse the SSC-32 executed was one sent (and the
    moves ended read back), or the rig stopped (exit 3) with at most one frame after the first
    wrong one executed — a line without a checksum cannot keep the first from running."""
    log: list[tuple[float, str]] = []
    emulator = Ssc32Emulator(log=lambda text: log.append((time.monotonic(), text)))
    frames: list = []
    # whole while it connects and the first servos power up, then every N-th byte lost
    path = pty_servers(Clean(emulator, 600 + 53 * every, Lossy(emulator, every)))
    error = bring_up(path, (STAND, HOME, STAND), frames)
    sent = {}
    for _, frame in frames:
        for ch, us in frame.items():
            sent.setdefault(ch, set()).add(int(round(us)))
    wrong = [(t, ch, us) for t, ch, us in executed(log) if us and int(us) not in sent.get(ch, ())]
    if error is None:
        assert not wrong, f"completed, but the controller executed pulses never sent: {wrong[:3]}"
    else:
        assert isinstance(error, (LineFault, DeviceTimeout)), error
        if wrong:
            after = sum(1 for t, _ in frames if t > wrong[0][0])
            assert after <= 1, f"{after} frames went out after the first wrong pulse ({wrong[0]}): {error}"


def test_a_lost_s_that_runs_a_speed_into_a_pulse_stops_stand_naming_the_servo(pty_servers, quick_power_up):
    """The fault the campaign found: ``stand`` said "all twelve servos in place" (exit 0) while
    the SSC-32 ran #1P500 on RF.2 (limits 820–2180 µs). Now the power-up is read back at once."""
    log: list[tuple[float, str]] = []
    emulator = Ssc32Emulator(log=lambda text: log.append((time.monotonic(), text)))
    line = DropOne(emulator, after=200)  # past VER and the first read-back: a power-up's S
    error = bring_up(pty_servers(line), (STAND,), [])
    assert line.dropped == b"S"
    assert isinstance(error, LineFault), error
    text = str(error)
    assert re.match(r"[RL][FB]\.[123]: sent \d+\.\d µs, the controller holds ", text), text
    assert "the serial line may have lost or changed a command" in text and "checksum" in text


def test_a_lost_s_mid_stream_is_caught_at_the_next_tick(pty_servers, quick_power_up):
    """Mid-stream (home → stand), one lost S: LineFault, with at most one frame after the wrong
    one — the read-back behind each frame, not the one at the move's end, caught it."""
    log: list[tuple[float, str]] = []
    emulator = Ssc32Emulator(log=lambda text: log.append((time.monotonic(), text)))
    frames: list = []
    line = Clean(emulator, 0, emulator)
    path = pty_servers(line)
    rig_error = bring_up(path, (STAND,), frames)
    assert rig_error is None
    # the same controller, now behind a line that will lose the next S it carries
    dropper = DropOne(emulator)
    line.fault, line.left = dropper, 0
    frames.clear()
    error = bring_up(path, (HOME,), frames)
    assert dropper.dropped == b"S"
    assert isinstance(error, LineFault), error
    sent = {ch for _, frame in frames for ch in frame}
    last = executed(log)[-1]
    wrong_at = [t for t, ch, us in executed(log) if ch in sent and us in (500, 2500)]
    assert wrong_at, "the lost S made no wild pulse: the test's fault did not happen"
    assert sum(1 for t, _ in frames if t > wrong_at[0]) <= 1, last
    # the watch's words (a frame's read-back), not the move's final read-back ("the controller holds")
    assert "the controller outputs" in str(error) and "the serial line lost or changed a command" in str(error)


@pytest.mark.parametrize("kind", ["maestro", "ssc32"])
@pytest.mark.parametrize("delay", [0.0, 0.03, 0.15, 0.25])  # (0.03: late, within REPLY_LIMIT even on a busy machine)
def test_a_slow_controller_never_gets_a_burst_and_one_too_slow_stops_the_walk(pty_servers, quick_power_up, kind, delay):
    """Answers 0–250 ms late: the frames keep a period apart (no target change within 18 ms
    above what max_speed allows in 20 ms); a controller slower than REPLY_LIMIT stops (exit 3)
    naming the late answer."""
    emulator = MaestroEmulator(channels=12, min_us=800, max_us=2200) if kind == "maestro" else Ssc32Emulator()
    path = pty_servers(Slow(emulator, delay))
    backend = (MaestroBackend(path) if kind == "maestro" else Ssc32Backend(path, baud=115200))
    rig = Rig(PROFILE, backend)
    frames = []
    send = backend.set_targets

    def logged(targets, duration=None):
        frames.append((time.monotonic(), dict(targets)))
        return send(targets, duration)

    backend.set_targets = logged
    error = None
    try:
        rig.connect()
        rig.move(STAND)
        frames.clear()
        rig.move(HOME, speed_limit=0.5)  # ~0.8 s of frames: liveness is asked on the way
    except DeviceError as exc:
        error = exc
    finally:
        try:
            rig.close()
        except DeviceError:
            pass
    if delay > REPLY_LIMIT:
        assert isinstance(error, DeviceTimeout), error
        assert "has not answered" in str(error) or "no Maestro answered" in str(error) or "no SSC-32 answered" in str(error)
    else:
        assert error is None, error
        assert len(frames) > 10
    gate = rig.gate
    allowed = {gate.joints[s].channel: gate.speed_for(s, None) * gate.joints[s].us_per_rad / gate.rate_hz for s in gate.joints}
    changes: dict[int, list] = {}
    last: dict[int, float] = {}
    for t, frame in frames:
        for ch, us in frame.items():
            if ch in last:
                changes.setdefault(ch, []).append((t, abs(us - last[ch])))
            last[ch] = us
    for ch, items in changes.items():
        for i, (t, _) in enumerate(items):
            within = sum(d for u, d in items[i:] if u - t < 0.018)
            assert within <= allowed[ch] * 1.0001, (ch, within, allowed[ch])


class StrayAt:
    """A Maestro whose ``n``-th reply comes with a stray byte before it (noise, in the reply's
    direction)."""

    def __init__(self, emulator, n: int, byte: bytes = b"\x02"):
        self.emulator, self.n, self.byte, self.replies = emulator, n, byte, 0

    def feed(self, data: bytes) -> bytes:
        reply = self.emulator.feed(data)
        if reply:
            self.replies += 1
            if self.replies == self.n:
                return self.byte + reply
        return reply


def test_a_stray_byte_before_get_errors_reply_is_named_not_read_as_an_error(pty_servers):
    """One stray 0x02 ahead of Get Errors' reply used to read as "serial overrun … servos are
    limp" (the reply shifted by a byte) while the Maestro had no error. Asking again would find
    its errors cleared, so it stops — naming the unexpected byte, not an error it did not have."""
    emulator = MaestroEmulator(channels=12)
    backend = MaestroBackend(pty_servers(StrayAt(emulator, n=2)))
    backend.connect()  # reply 1
    try:
        with pytest.raises(DeviceError) as info:
            backend.check()  # reply 2: the stray byte comes with it
        text = str(info.value)
        assert "an unexpected byte on the line" in text and "02 00 00" in text, text
        assert "overrun" not in text and "limp" not in text
    finally:
        backend.close()


def test_a_stray_byte_before_a_position_is_dropped_and_the_question_asked_again(pty_servers):
    emulator = MaestroEmulator(channels=12)
    backend = MaestroBackend(pty_servers(StrayAt(emulator, n=2)))
    backend.connect()  # reply 1
    try:
        backend.set_targets({3: 1500.0})
        assert backend.positions([3]) == {3: 1500.0}  # reply 2 came shifted; asked again, aligned
        assert any("came shifted" in note and "02" in note for note in backend.notes), backend.notes
        assert backend.errors() == 0 and backend.positions([3, 4]) == {3: 1500.0, 4: None}
    finally:
        backend.close()


def test_a_stray_byte_ahead_of_a_streamed_liveness_answer_is_named(pty_servers):
    """Behind frames too (Backend.ask): a shifted Get Errors is named, not read as an error."""
    emulator = MaestroEmulator(channels=12)
    backend = MaestroBackend(pty_servers(StrayAt(emulator, n=2)))
    backend.connect()
    try:
        backend.ask()
        with pytest.raises(DeviceError, match="an unexpected byte on the line"):
            backend.answer(wait=None)
    finally:
        backend.close()


def test_bytes_nobody_asked_for_are_dropped_before_a_question(pty_servers):
    emulator = MaestroEmulator(channels=12)
    line = StrayAt(emulator, n=0)
    path = pty_servers(line)
    backend = MaestroBackend(path)
    backend.connect()
    try:
        emulator_reply = emulator.feed  # the stray bytes: a reply to nothing, before the next question

        def noisy(data: bytes) -> bytes:
            return emulator_reply(data) + b"\x7f"  # every reply followed by one byte more, later read as stray

        line.emulator = type("Noisy", (), {"feed": staticmethod(noisy)})()
        time.sleep(0.01)
        with pytest.raises(DeviceError, match=r"Get Errors came with 1 byte\(s\) more than a reply has \(bytes 00 00 7f\)"):
            backend.check()  # a byte too many after the reply: Get Errors is not asked twice (it clears them)
    finally:
        backend.close()


# --- the watch itself, without a line -------------------------------------------------------


class Answers:
    """A backend whose answers the test writes: the pulses it reads back, or None (not yet)."""

    name = "fake"
    where = "fake:0"
    line_checked = False
    readback_tolerance_us = 6.0

    def __init__(self):
        self.reading: dict | None = {}
        self.asked: list = []

    def readback_room(self, period):
        return 12

    def stray_after(self):
        return b""

    def ask(self, channels=()):
        self.asked.append(list(channels))

    def answer(self, wait=0.0):
        if self.reading is None and wait:
            time.sleep(min(wait, 0.2))
        return self.reading


def test_the_watch_takes_a_pulse_within_the_last_frames_and_refuses_one_outside():
    backend = Answers()
    watch = Watch(backend, {1: "RF.2"}, 0.02, time.monotonic, 0.25, before={1: 1500.0})
    watch.frame({1: 1510.0})
    backend.reading = {1: 1500.0}  # still where it was: within the last frames
    watch.ready()
    watch.frame({1: 1520.0})
    backend.reading = {1: 1530.0}  # 10 µs past the newest target: more than QP's resolution
    with pytest.raises(LineFault, match=r"RF\.2 \(channel 1\): the controller outputs 1530 µs, but it was sent 1500–1520 µs"):
        watch.ready()


def test_the_watch_stops_a_stream_whose_read_back_does_not_come():
    backend = Answers()
    watch = Watch(backend, {1: "RF.2"}, 0.02, time.monotonic, 0.25, before={1: 1500.0})
    watch.frame({1: 1510.0})
    backend.reading = None  # no answer, ever
    started = time.monotonic()
    with pytest.raises(DeviceTimeout, match="has not answered the pulses it was asked for"):
        watch.ready()
    assert time.monotonic() - started < REPLY_LIMIT + 0.5  # (a busy machine's sleeps run long)


# --- a Maestro's CRC mode -------------------------------------------------------------------------


class FlipBit:
    """A line that flips bit 6 of the high byte of the next Set Target it carries: 1500 µs
    (``84 01 70 2E``) arrives as ``84 01 70 6E``, 2048 µs more, which the Maestro clamps to its
    channel's maximum — unless the packet's CRC-7 gives it away."""

    def __init__(self, emulator):
        self.emulator, self.at, self.flipped = emulator, None, False

    def feed(self, data: bytes) -> bytes:
        out = bytearray(data)
        for i, byte in enumerate(out):
            if self.flipped:
                break
            if self.at is None and byte == 0x84:
                self.at = 0
            elif self.at is not None:
                self.at += 1
                if self.at == 3:
                    out[i] ^= 0x40
                    self.flipped = True
        return self.emulator.feed(bytes(out))


@pytest.mark.parametrize("crc", [False, True])
def test_with_crc_on_a_target_the_line_changed_never_executes(pty_servers, crc):
    emulator = MaestroEmulator(channels=12, min_us=800, max_us=2200, crc=crc)
    line = FlipBit(emulator)
    backend = MaestroBackend(pty_servers(line), crc=crc)
    assert backend.connect().endswith("no errors") and ("CRC-7" in backend.protocol) is crc
    try:
        backend.set_targets({1: 1500.0})  # a single target: Set Target
        time.sleep(0.02)
        assert line.flipped
        if crc:
            # dropped, and flagged: the next question says so (and a Maestro sends its servos home)
            assert emulator.target_us(1) == 0.0
            with pytest.raises(DeviceError, match="serial CRC error"):
                backend.check()
        else:
            assert emulator.target_us(1) == 2200.0  # what a line without CRC does: the wrong target ran
    finally:
        backend.close()


def test_controller_crc_is_a_profile_field_a_maestro_takes_and_an_ssc32_refuses(tmp_path, reference_text):
    from spidercal.profile import load as load_profile
    from spidercal.validation import validate_profile

    text = reference_text.replace("  channels: 12\n", "  channels: 12\n  crc: true\n", 1)
    assert text != reference_text
    path = tmp_path / "crc.yaml"
    path.write_text(text, encoding="utf-8")
    profile = load_profile(path)
    assert profile.controller.crc is True
    assert MaestroBackend.from_options(profile, port="/dev/null").crc is True
    assert not validate_profile(profile).errors
    path.write_text(text.replace("type: maestro", "type: ssc32", 1), encoding="utf-8")
    errors = validate_profile(load_profile(path)).errors
    assert any(e.path == "controller.crc" and "no CRC mode" in e.message for e in errors), errors
    path.write_text(text.replace("crc: true", "crc: yes-please"), encoding="utf-8")
    from spidercal.errors import ProfileError

    with pytest.raises(ProfileError, match="crc: expected true or false"):
        load_profile(path)


def test_a_maestro_in_crc_mode_without_controller_crc_is_told_so(pty_servers):
    backend = MaestroBackend(pty_servers(MaestroEmulator(channels=12, crc=True)))
    with pytest.raises(DeviceTimeout, match="Enable CRC on, set controller.crc: true in the profile"):
        backend.connect()


def test_a_maestro_with_fewer_channels_than_the_profile_is_named(pty_servers):
    backend = MaestroBackend(pty_servers(MaestroEmulator(channels=6)), channels=12)
    backend.connect()
    try:
        with pytest.raises(DeviceTimeout, match=r"channels 0–5 answered: .* is it a 6-channel board, where the profile says 12"):
            backend.positions(range(12))
    finally:
        backend.close()


def test_cli_stand_on_a_line_that_lost_an_s_exits_3_in_one_line(cli, pty_servers, quick_power_up, tmp_path, reference_text):
    """The campaign's case through the command line: ``stand`` on an SSC-32 whose line loses a
    byte. It used to print "all twelve servos in place", exit 0."""
    profile = tmp_path / "robot.yaml"
    profile.write_text(reference_text, encoding="utf-8")
    line = DropOne(Ssc32Emulator(), after=200)
    r = cli("stand", "--profile", str(profile), "--backend", "ssc32", "--port", pty_servers(line), "--baud", "115200",
            "--state", str(tmp_path / "state.json"))
    assert line.dropped == b"S"
    assert r.returncode == 3, r.stdout + r.stderr
    assert "all twelve servos in place" not in r.stdout
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("spidercal: error: ")]
    assert len(errors) == 1 and "the serial line may have lost or changed a command" in errors[0], r.stderr
    assert "Traceback" not in r.stderr
