"""One contract for every backend, and the exact bytes the serial backends put on the wire.

The same tests run against the dry-run backend and against the real Maestro and
SSC-32 backends talking through pyserial over a pseudo-terminal to the emulators
(the controllers' manuals; STYLE: "the tests drive the real serial code over a pty"). Time is
real and short: servos are slowed with ``set_speed`` so motion can be watched.

Wire frames are read back from the pty server's log (``rx <hex>``, one line per
chunk it read; a frame may be split over chunks, so the chunks are joined). A
query with a reply (Get Errors, ``Q``) is sent after each command as a barrier:
when its answer arrives, everything before it has been received and logged.
"""

from __future__ import annotations

import json
import math
import re
import sys
import time
from dataclasses import dataclass

import pytest

from spidercal.backends.base import Backend
from spidercal.backends.dryrun import DryRunBackend
from spidercal.backends.emulators import MaestroEmulator, Ssc32Emulator, start_pty_thread
from spidercal.backends.maestro import MaestroBackend
from spidercal.backends.ssc32 import Ssc32Backend
from spidercal.errors import DeviceError

NO_PTY = sys.platform == "win32"  # the emulators are served on POSIX pseudo-terminals

BACKENDS = ["dry-run", "maestro", "maestro-pololu", "ssc32"]


def rx_bytes(log: list[str]) -> bytes:
    """Everything the pty server received, joined over its chunks."""
    return bytes.fromhex(" ".join(line[3:] for line in list(log) if line.startswith("rx ")))


def wait_for(predicate, timeout: float = 5.0, interval: float = 0.02):
    """Poll ``predicate`` until it is truthy or ``timeout`` s pass; return its last value."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(interval)


@dataclass
class Connected:
    """A connected backend and what its connect() said."""

    kind: str
    backend: Backend
    description: str
    names: tuple[str, ...]  # what the description must mention
    resolution: float  # µs: how finely positions() reports a pulse width


@pytest.fixture(params=BACKENDS)
def connected(request, tmp_path, pty_servers):
    kind = request.param
    if kind == "dry-run":
        backend = DryRunBackend(channels=12, state=tmp_path / "dry-run.json")
        names, resolution = ("dry-run", "12"), 1e-9
    elif kind in ("maestro", "maestro-pololu"):
        path = pty_servers(MaestroEmulator(channels=12, min_us=500, max_us=2500))
        device = 12 if kind == "maestro-pololu" else None
        backend = MaestroBackend(path, channels=12, device_number=device)
        names = ("Pololu Maestro", path, "12 channels") + (("device 12",) if device else ("compact",))
        resolution = 0.25
    else:
        path = pty_servers(Ssc32Emulator())
        backend = Ssc32Backend(path, baud=9600)
        names, resolution = ("SSC-32", path, "SSC32-V2.50USB", "9600 baud"), 5.0
    try:
        description = backend.connect()
        yield Connected(kind, backend, description, names, resolution)
    finally:
        backend.close()  # before the pty server stops (pty_servers' teardown runs after this)


# ---------------------------------------------------------------------------------------
# The contract


def test_connect_returns_one_line_naming_the_controller(connected):
    text = connected.description
    assert connected.backend.connected is True
    assert "\n" not in text and text == text.strip() and text
    for name in connected.names:
        assert name in text, f"{name!r} not in {text!r}"


def test_servo_moves_toward_its_target_and_reaches_it(connected):
    b = connected.backend
    b.set_targets({3: 1400.0})
    # a servo that was off starts at its first target: nobody knows where it stood
    assert b.positions([3]) == {3: 1400.0}
    b.set_speed(3, 250.0)  # 200 µs in 0.8 s: room for several looks on the way, even on a busy machine
    b.set_targets({3: 1600.0})
    samples = [b.positions([3])[3]]
    deadline = time.monotonic() + 5.0
    while samples[-1] != 1600.0 and time.monotonic() < deadline:
        time.sleep(0.05)
        samples.append(b.positions([3])[3])
    assert samples[-1] == 1600.0, samples
    assert samples == sorted(samples), f"not monotonic toward the target: {samples}"
    between = {s for s in samples if 1400.0 < s < 1600.0}
    assert len(between) >= 2, f"never seen on its way: {samples}"
    # the SSC-32 reports pulses in 10 µs steps: "1600" may still be 1595 on its way
    assert wait_for(lambda: not b.moving(), timeout=1.0)
    assert b.positions([3]) == {3: 1600.0}


def test_moving_is_true_while_moving_then_false(connected):
    b = connected.backend
    b.set_targets({6: 1000.0})
    assert b.moving() is False  # jumped straight there from off
    b.set_speed(6, 500.0)
    b.set_targets({6: 1500.0})  # 1 s: the second look at 0.1 s has 0.9 s to spare
    assert b.moving() is True
    time.sleep(0.1)
    assert b.moving() is True
    assert wait_for(lambda: not b.moving(), timeout=5.0)
    assert b.positions([6]) == {6: 1500.0}


def test_set_speed_slows_a_move_measurably(connected):
    """250 µs/s: a 100 µs move is not done after 0.1 s, is done after 0.6 s."""
    b, res = connected.backend, connected.resolution
    # the backend's own clock: the dry-run's is the wall clock, which the system may be slewing
    # (0.5 % fast on this machine once), an emulator's the monotonic one
    now = getattr(b, "clock", time.monotonic)
    b.set_targets({2: 1500.0})
    b.set_speed(2, 250.0)
    sent = now()
    b.set_targets({2: 1600.0})
    assert b.moving() is True  # a round trip: the controller has the target now
    started_by = now()
    time.sleep(0.1)
    asked = now()
    pos = b.positions([2])[2]
    answered = now()
    # where a 250 µs/s servo can be, given when the move began and when it was asked
    low = 1500.0 + 250.0 * max(0.0, asked - started_by) - res
    high = min(1600.0, 1500.0 + 250.0 * (answered - sent)) + res
    assert low <= pos <= high, (pos, low, high)
    if answered - sent < 0.38:  # always, unless the machine stalled for over a quarter second
        assert pos < 1600.0, "arrived within 0.1 s: the speed limit did nothing"
    time.sleep(max(0.0, started_by + 0.6 - now()))
    assert b.positions([2]) == {2: 1600.0}
    assert b.moving() is False


def test_speed_zero_lifts_the_limit_again(connected):
    b = connected.backend
    b.set_targets({4: 1200.0})
    b.set_speed(4, 25.0)  # 200 µs would take 8 s
    b.set_speed(4, 0.0)  # no limit: a hobby servo's own pace (~4170 µs/s), 0.05 s
    b.set_targets({4: 1400.0})
    assert wait_for(lambda: b.positions([4]) == {4: 1400.0}, timeout=0.6), b.positions([4])


def test_relax_turns_the_pulses_off(connected):
    b = connected.backend
    b.set_targets({0: 1500.0, 1: 1700.0})
    assert b.positions([0, 1]) == {0: 1500.0, 1: 1700.0}
    b.relax([0])
    assert b.positions([0, 1]) == {0: None, 1: 1700.0}
    b.relax([1])
    assert b.positions([0, 1]) == {0: None, 1: None}
    assert b.moving() is False


def test_positions_of_several_channels_at_once(connected):
    b = connected.backend
    assert b.positions([0, 5, 11]) == {0: None, 5: None, 11: None}  # off at power-up
    b.set_targets({0: 1000.0, 1: 1250.0, 5: 2000.0, 11: 800.0})
    got = b.positions([11, 0, 1, 5, 7])
    assert got == {0: 1000.0, 1: 1250.0, 5: 2000.0, 7: None, 11: 800.0}
    assert list(got) == [11, 0, 1, 5, 7]  # in the order asked
    assert b.positions([]) == {}


def test_a_channel_beyond_the_controller_raises_device_error(connected):
    b = connected.backend
    beyond = b.channels  # 12 (dry-run, Maestro) or 32 (SSC-32)
    with pytest.raises(DeviceError, match=rf"channel {beyond}\b.*{beyond}-channel"):
        b.set_targets({beyond: 1500.0})
    with pytest.raises(DeviceError, match=rf"channel {beyond}\b"):
        b.positions([beyond])
    with pytest.raises(DeviceError, match=rf"channel {beyond}\b"):
        b.set_speed(beyond, 100.0)
    with pytest.raises(DeviceError, match=r"channel -1\b"):
        b.set_targets({-1: 1500.0})
    # refused before anything was sent: the line is still in step
    b.set_targets({beyond - 1: 1500.0})
    assert b.positions([beyond - 1]) == {beyond - 1: 1500.0}


def test_a_frame_with_a_channel_beyond_the_controller_moves_nothing(connected):
    # all or nothing: the channels before the bad one must not have been sent (or simulated)
    b = connected.backend
    with pytest.raises(DeviceError, match=r"channel 99\b"):
        b.set_targets({0: 1500.0, 2: 1500.0, 99: 1500.0})
    assert b.positions([0, 2]) == {0: None, 2: None}
    assert b.moving() is False


@pytest.mark.parametrize("us", [5000.0, -5.0, math.nan], ids=["5000us", "negative", "nan"])
def test_a_pulse_no_controller_can_give_raises_device_error_and_moves_nothing(connected, us):
    # found by this suite: the Maestro raised a bare ValueError here, after nothing was sent
    b = connected.backend
    with pytest.raises(DeviceError):
        b.set_targets({0: 1500.0, 1: us})
    assert b.positions([0, 1]) == {0: None, 1: None}


# ---------------------------------------------------------------------------------------
# Maestro: the bytes on the wire


def set_target_bytes(ch: int, us: float) -> bytes:
    """Written here from the controllers' manuals, not imported: quarter-µs as two 7-bit bytes, low first."""
    q = round(us * 4)
    return bytes([0x84, ch, q & 0x7F, q >> 7])


@dataclass
class Wire:
    backend: object
    emulator: object
    log: list[str]
    barrier: bytes
    errors: int = 0

    def sent(self) -> bytes:
        """What the backend sent since the last call, found after a barrier query."""
        if isinstance(self.backend, Ssc32Backend):
            self.backend.moving()
        else:
            self.errors = self.backend.errors()
        data = rx_bytes(self.log)
        self.log.clear()
        assert data.endswith(self.barrier), data.hex(" ")
        return data[: -len(self.barrier)]


@pytest.fixture
def wire(pty_servers):
    """Open a backend on a fresh emulator, with the wire log cleared after connect."""
    backends = []

    def open_wire(kind: str = "maestro", channels: int = 12, device_number: int | None = None) -> Wire:
        log: list[str] = []
        if kind == "maestro":
            emulator = MaestroEmulator(channels=channels, device_number=12, min_us=500, max_us=2500)
            backend = MaestroBackend(pty_servers(emulator, log.append), channels=channels, device_number=device_number)
            barrier = b"\xa1" if device_number is None else bytes([0xAA, device_number, 0x21])
        else:
            emulator = Ssc32Emulator()
            backend = Ssc32Backend(pty_servers(emulator, log.append), baud=9600)
            barrier = b"Q\r"
        backends.append(backend)
        backend.connect()  # its query was answered, so it is logged already
        log.clear()
        return Wire(backend, emulator, log, barrier)

    yield open_wire
    for backend in backends:
        backend.close()


def test_maestro_set_target_1500_us_on_channel_2(wire):
    w = wire()
    w.backend.set_targets({2: 1500.0})
    assert w.sent() == bytes.fromhex("84 02 70 2e")
    assert w.errors == 0
    assert w.emulator.target_us(2) == 1500.0


def test_maestro_quarter_microseconds(wire):
    w = wire()
    w.backend.set_targets({0: 1234.25})  # 4937 quarter-µs = 38·128 + 73
    assert w.sent() == bytes([0x84, 0x00, 73, 38])
    w.backend.set_targets({0: 1234.3})  # rounds to the nearest quarter
    assert w.sent() == bytes([0x84, 0x00, 73, 38])


def test_maestro_pololu_protocol_device_12(wire):
    w = wire(device_number=12)
    w.backend.set_targets({2: 1500.0})
    assert w.sent() == bytes.fromhex("aa 0c 04 02 70 2e")
    assert w.errors == 0
    assert w.emulator.target_us(2) == 1500.0


def test_maestro_pololu_protocol_queries_carry_the_device_number(wire):
    w = wire(device_number=12)
    w.backend.set_targets({2: 1500.0})
    w.sent()
    assert w.backend.positions([2]) == {2: 1500.0}
    assert w.backend.moving() is False
    w.backend.set_speed(2, 250.0)
    assert w.sent() == bytes.fromhex("aa 0c 10 02  aa 0c 13  aa 0c 07 02 0a 00")
    assert w.errors == 0


def test_maestro_twelve_channels_go_out_as_one_set_multiple_targets(wire):
    w = wire(channels=12)
    targets = {ch: 1000.0 + 75.0 * ch for ch in range(12)}
    w.backend.set_targets(targets)
    frame = w.sent()
    expected = bytes([0x9F, 12, 0]) + b"".join(set_target_bytes(ch, us)[2:] for ch, us in targets.items())
    assert len(frame) == 27
    assert frame == expected
    assert w.errors == 0
    assert [w.emulator.target_us(ch) for ch in range(12)] == list(targets.values())


def test_maestro_non_contiguous_channels_go_out_as_separate_set_targets(wire):
    w = wire(channels=12)
    w.backend.set_targets({9: 1800.0, 1: 1500.0, 3: 1600.0})
    assert w.sent() == set_target_bytes(1, 1500) + set_target_bytes(3, 1600) + set_target_bytes(9, 1800)


def test_maestro_contiguous_runs_and_single_channels_mixed(wire):
    w = wire(channels=12)
    w.backend.set_targets({5: 1700.0, 0: 1100.0, 1: 1200.0})
    expected = bytes([0x9F, 2, 0]) + set_target_bytes(0, 1100)[2:] + set_target_bytes(1, 1200)[2:] + set_target_bytes(5, 1700)
    assert w.sent() == expected
    assert w.errors == 0


def test_micro_maestro_gets_set_target_not_set_multiple_targets(wire):
    w = wire(channels=6)
    w.backend.set_targets({0: 1100.0, 1: 1200.0, 2: 1300.0})
    frame = w.sent()
    assert 0x9F not in frame
    assert frame == set_target_bytes(0, 1100) + set_target_bytes(1, 1200) + set_target_bytes(2, 1300)
    assert w.errors == 0  # the Micro Maestro understood every byte
    assert [w.emulator.target_us(ch) for ch in range(3)] == [1100.0, 1200.0, 1300.0]


@pytest.mark.parametrize(
    "us_per_s, units",
    [
        (250.0, 10),  # 1 unit = 0.25 µs / 10 ms = 25 µs/s
        (249.9, 9),  # rounded down: never faster than asked
        (25.0, 1),
        (24.9, 1),  # never 0 (that would mean "no limit") for a positive speed
        (0.001, 1),
        (0.0, 0),  # no limit
        (5000.0, 200),  # two 7-bit bytes: 200 = 1·128 + 72
        (1e9, 0x3FFF),  # the largest a Set Speed can carry
    ],
)
def test_maestro_set_speed_bytes(wire, us_per_s, units):
    w = wire()
    w.backend.set_speed(2, us_per_s)
    assert w.sent() == bytes([0x87, 0x02, units & 0x7F, units >> 7])
    assert w.emulator.channels_state[2].speed == units


def test_maestro_relax_and_positions_bytes(wire):
    w = wire(channels=12)
    w.backend.relax([4])
    assert w.sent() == bytes.fromhex("84 04 00 00")
    w.backend.positions([4, 7])
    assert w.sent() == bytes.fromhex("90 04 90 07")


# ---------------------------------------------------------------------------------------
# SSC-32: the bytes on the wire


def test_ssc32_group_move_with_duration(wire):
    w = wire("ssc32")
    w.backend.set_targets({10: 750.0, 5: 1600.0}, duration=2.5)
    assert w.sent() == b"#5P1600#10P750T2500\r"
    assert (w.emulator.target_us(5), w.emulator.target_us(10)) == (1600.0, 750.0)


def test_ssc32_speed_goes_into_the_group_move_and_relax_is_p0(wire):
    w = wire("ssc32")
    w.backend.set_speed(5, 300.0)
    assert w.sent() == b""  # the SSC-32 takes speeds per move, not as a command of their own
    w.backend.set_targets({5: 1600.0, 6: 1400.0})
    assert w.sent() == b"#5P1600S300#6P1400\r"
    w.backend.relax([5, 6])
    assert w.sent() == b"#5P0#6P0\r"


def test_ssc32_positions_query_all_channels_in_one_line(wire):
    w = wire("ssc32")
    w.backend.set_targets({0: 1500.0, 3: 2000.0})
    w.sent()
    assert w.backend.positions([0, 3, 4]) == {0: 1500.0, 3: 2000.0, 4: None}
    assert rx_bytes(w.log) == b"QP 0 QP 3 QP 4\r"


# ---------------------------------------------------------------------------------------
# Dry-run: the state file


class FakeClock:
    """time.time() that only moves when the test says so."""

    def __init__(self, now: float = 1_765_665_000.0) -> None:
        self.now = now

    def __call__(self) -> float:
        return self.now


def test_dry_run_state_carries_a_move_on_across_invocations(tmp_path):
    state, clock = tmp_path / "dry-run.json", FakeClock()
    first = DryRunBackend(channels=12, state=state, clock=clock)
    first.connect()
    first.set_targets({2: 1000.0})
    first.set_speed(2, 250.0)
    first.set_targets({2: 2000.0})  # 4 s
    clock.now += 1.0
    assert first.positions([2]) == {2: 1250.0}
    clock.now += 0.25  # (binary fractions of a second keep the arithmetic exact)
    first.close()
    saved = json.loads(state.read_text(encoding="utf-8"))
    assert saved["spidercal_dry_run"] == 1
    assert saved["saved_at"] == clock.now
    assert saved["channels"]["2"] == {"target": 2000.0, "position": 1312.5, "speed": 250.0}

    clock.now += 0.75  # between the two commands the simulated servo kept going
    second = DryRunBackend(channels=12, state=state, clock=clock)
    second.connect()
    assert second.positions([2, 3]) == {2: 1500.0, 3: None}
    assert second.moving() is True
    clock.now += 2.0
    assert second.positions([2]) == {2: 2000.0}
    assert second.moving() is False
    second.close()


def test_dry_run_state_of_an_arrived_and_a_relaxed_servo(tmp_path):
    state = tmp_path / "nested" / "dry-run.json"  # the folder is made on save
    first = DryRunBackend(channels=12, state=state)
    first.connect()
    first.set_targets({0: 1500.0, 1: 1700.0})
    first.relax([1])
    first.close()
    second = DryRunBackend(channels=12, state=state)
    assert second.connect().startswith("dry-run")
    assert second.positions([0, 1]) == {0: 1500.0, 1: None}
    assert second.moving() is False
    second.close()


def test_dry_run_state_with_real_time_between_invocations(tmp_path):
    state = tmp_path / "dry-run.json"
    first = DryRunBackend(channels=12, state=state)
    first.connect()
    first.set_targets({5: 1000.0})
    first.set_speed(5, 250.0)
    sent = time.time()  # the dry-run backend's own clock
    first.set_targets({5: 1200.0})  # 0.8 s
    first.close()
    second = DryRunBackend(channels=12, state=state)
    second.connect()
    pos = second.positions([5])[5]
    answered = time.time()
    # neither frozen nor restarted: where 250 µs/s since `sent` puts it, at most
    assert 1000.0 <= pos <= min(1200.0, 1000.0 + 250.0 * (answered - sent)) + 1e-6, pos
    if pos < 1200.0:
        assert second.moving() is True
    assert wait_for(lambda: second.positions([5]) == {5: 1200.0}, timeout=3.0)
    second.close()


CORRUPT_STATES = {
    "not json": "{this is not json",
    "a list": "[]",
    "another format": '{"spidercal_dry_run": 2, "saved_at": 1.0, "channels": {}}',
    "no channels": '{"spidercal_dry_run": 1, "saved_at": 1.0}',
    "channel not a number": '{"spidercal_dry_run": 1, "saved_at": 1.0, "channels": {"two": {"target": 1500}}}',
    "target missing": '{"spidercal_dry_run": 1, "saved_at": 1.0, "channels": {"2": {"position": 1500}}}',
    "position text": '{"spidercal_dry_run": 1, "saved_at": 1.0, "channels": {"2": {"target": 1500, "position": "x"}}}',
    "empty": "",
}


@pytest.mark.parametrize("content", list(CORRUPT_STATES.values()), ids=list(CORRUPT_STATES))
def test_dry_run_corrupt_state_file_says_to_delete_it(tmp_path, content):
    state = tmp_path / "dry-run.json"
    state.write_text(content, encoding="utf-8")
    backend = DryRunBackend(channels=12, state=state)
    with pytest.raises(DeviceError) as info:
        backend.connect()
    message = str(info.value)
    assert str(state) in message
    assert "delete it" in message
    assert "\n" not in message
    assert backend.connected is False
    assert state.read_text(encoding="utf-8") == content  # left for the user to look at


def test_dry_run_state_file_in_binary_garbage(tmp_path):
    state = tmp_path / "dry-run.json"
    state.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(DeviceError, match="delete it"):
        DryRunBackend(channels=12, state=state).connect()


IMPOSSIBLE_CHANNELS = {
    "nan position": ("2", {"target": 1500.0, "position": math.nan, "speed": 0.0}),
    "negative speed": ("2", {"target": 1500.0, "position": 1400.0, "speed": -250.0}),
    "infinite speed": ("2", {"target": 1500.0, "position": 1400.0, "speed": math.inf}),
    "negative target": ("2", {"target": -1500.0, "position": 1400.0, "speed": 0.0}),
    "channel beyond the controller": ("40", {"target": 1500.0, "position": 1400.0, "speed": 0.0}),
    "negative channel": ("-1", {"target": 1500.0, "position": 1400.0, "speed": 0.0}),
}


@pytest.mark.parametrize("key, channel", list(IMPOSSIBLE_CHANNELS.values()), ids=list(IMPOSSIBLE_CHANNELS))
def test_dry_run_state_with_impossible_values_is_corrupt(tmp_path, key, channel):
    # before the fix, "position": NaN loaded and positions() said nan; "speed": -250 made the
    # simulated servo run away from its target
    state = tmp_path / "dry-run.json"
    state.write_text(json.dumps({"spidercal_dry_run": 1, "saved_at": time.time(), "channels": {key: channel}}))
    backend = DryRunBackend(channels=12, state=state)
    try:
        with pytest.raises(DeviceError, match=rf"^{re.escape(str(state))}: .*delete it"):
            backend.connect()
    finally:
        backend.persist = False  # leave the file as written
        backend.close()


def test_dry_run_corrupt_state_through_the_cli(cli, tmp_path):
    state = tmp_path / "dry-run.json"
    state.write_text("{broken", encoding="utf-8")
    r = cli("jog", "RF.2", "--to", "0.1", "--backend", "dry-run", "--state", str(state))
    assert r.returncode == 3, r.stderr
    assert "Traceback" not in r.stderr + r.stdout
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("spidercal: error: ")
    assert str(state) in lines[0] and "delete it" in lines[0]
    assert state.read_text(encoding="utf-8") == "{broken"
