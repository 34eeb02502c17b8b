"""The Maestro and SSC-32 emulators, byte for byte, with a fake clock and over a real pty.

The frames are checked against an independent decoder written here from the controllers' manuals,
so that a mistake shared by the emulator and the backends cannot hide.
"""

from __future__ import annotations

import re
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spidercal.backends.emulators import MaestroEmulator, Ssc32Emulator, start_pty_thread

# ---------------------------------------------------------------------------------------
# An independent reading of the controllers' manuals (nothing imported from the emulators)

MAESTRO_LENGTHS = {0x84: 3, 0x87: 3, 0x89: 3, 0x90: 1, 0x93: 0, 0xA1: 0, 0xA2: 0}


def decode_maestro(frame: bytes) -> list[tuple]:
    """Decode a stream of well-formed Maestro commands into ``(device, name, *values)``.

    ``device`` is None for the compact protocol. Targets come out in quarter-µs.
    """
    out: list[tuple] = []
    i = 0
    while i < len(frame):
        device = None
        if frame[i] == 0xAA:
            device, command, i = frame[i + 1], frame[i + 2] | 0x80, i + 3
        else:
            command, i = frame[i], i + 1
        assert command & 0x80, f"command byte expected at {i - 1}"
        if command == 0x9F:
            n, first = frame[i], frame[i + 1]
            data = frame[i + 2 : i + 2 + 2 * n]
            assert len(data) == 2 * n and all(b < 0x80 for b in data)
            values = [data[2 * k] + 128 * data[2 * k + 1] for k in range(n)]
            out.append((device, "set multiple targets", first, values))
            i += 2 + 2 * n
            continue
        data = frame[i : i + MAESTRO_LENGTHS[command]]
        assert all(b < 0x80 for b in data), "data bytes have the top bit clear"
        i += len(data)
        name = {0x84: "set target", 0x87: "set speed", 0x89: "set acceleration"}.get(command)
        if name:
            out.append((device, name, data[0], data[1] + 128 * data[2]))
        elif command == 0x90:
            out.append((device, "get position", data[0]))
        else:
            out.append((device, {0x93: "get moving state", 0xA1: "get errors", 0xA2: "go home"}[command]))
    return out


def word(reply: bytes) -> int:
    """A plain 16-bit little-endian reply (Get Position, Get Errors)."""
    assert len(reply) == 2
    return reply[0] + 256 * reply[1]


def set_target(ch: int, us: float) -> bytes:
    q = round(us * 4)
    return bytes([0x84, ch, q & 0x7F, q >> 7])


def set_speed(ch: int, units: int) -> bytes:
    return bytes([0x87, ch, units & 0x7F, units >> 7])


def get_position(ch: int) -> bytes:
    return bytes([0x90, ch])


MOVING, ERRORS, HOME = b"\x93", b"\xa1", b"\xa2"


def decode_ssc32_group(line: str) -> tuple[dict[int, tuple[int, int | None]], int | None]:
    """``#<ch>P<µs>[S<µs/s>]…[T<ms>]\\r`` → ({ch: (µs, speed)}, time_ms)."""
    assert line.endswith("\r")
    m = re.fullmatch(r"((?:#\d+P\d+(?:S\d+)?)+)(?:T(\d+))?\r", line)
    assert m, line
    servos = {int(c): (int(p), int(s) if s else None) for c, p, s in re.findall(r"#(\d+)P(\d+)(?:S(\d+))?", m[1])}
    return servos, int(m[2]) if m[2] else None


class FakeClock:
    """Seconds that pass only when a test says so."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock()


@pytest.fixture
def maestro(clock) -> MaestroEmulator:
    return MaestroEmulator(clock=clock)


# ---------------------------------------------------------------------------------------
# Maestro: the manual's examples


def test_spec_set_target_bytes_set_channel_2_to_1500_us(maestro):
    frame = bytes.fromhex("84 02 70 2E")
    assert set_target(2, 1500) == frame
    assert decode_maestro(frame) == [(None, "set target", 2, 6000)]
    assert maestro.feed(frame) == b""
    assert maestro.target_us(2) == 1500.0
    # off before: pulses start at the target at once
    assert maestro.position_us(2) == 1500.0
    # 6000 qus as a plain 16-bit word is 70 17 (as two 7-bit bytes it would be 70 2E)
    assert maestro.feed(get_position(2)) == bytes.fromhex("70 17")


def test_spec_pololu_protocol_frame_reaches_device_12_only(clock):
    frame = bytes.fromhex("AA 0C 04 02 70 2E")
    assert decode_maestro(frame) == [(12, "set target", 2, 6000)]
    mine, other = MaestroEmulator(device_number=12, clock=clock), MaestroEmulator(device_number=13, clock=clock)
    assert mine.feed(frame) == b"" and other.feed(frame) == b""
    assert mine.target_us(2) == 1500.0
    assert other.target_us(2) == 0.0 and other.position_us(2) == 0.0
    query = bytes.fromhex("AA 0C 10 02")  # Get Position ch 2, Pololu protocol
    assert mine.feed(query) == bytes.fromhex("70 17")
    assert other.feed(query) == b""  # not addressed to it: no reply
    assert other.errors == 0


def test_pololu_packets_for_another_device_raise_no_errors_here(maestro):
    # an unknown command and a missing channel, both addressed to device 13
    maestro.feed(bytes.fromhex("AA 0D 00 01 02") + bytes.fromhex("AA 0D 04 1F 70 2E"))
    assert maestro.feed(ERRORS) == b"\x00\x00"
    maestro.feed(bytes.fromhex("AA 0C 00"))  # the same unknown command for device 12
    assert maestro.feed(ERRORS) == b"\x10\x00"


def test_spec_multiple_targets_frame_is_27_bytes_and_sets_all_12(maestro):
    targets_us = [1000 + 80 * k for k in range(12)]
    frame = bytes([0x9F, 12, 0]) + b"".join(set_target(0, us)[2:] for us in targets_us)
    assert len(frame) == 27
    assert decode_maestro(frame) == [(None, "set multiple targets", 0, [us * 4 for us in targets_us])]
    assert maestro.feed(frame) == b""
    assert [maestro.target_us(ch) for ch in range(12)] == targets_us
    assert [word(maestro.feed(get_position(ch))) for ch in range(12)] == [us * 4 for us in targets_us]
    assert maestro.errors == 0


def test_multiple_targets_from_a_middle_channel(maestro):
    frame = bytes([0x9F, 2, 5]) + set_target(0, 1200)[2:] + set_target(0, 1800)[2:]
    maestro.feed(frame)
    assert [maestro.target_us(ch) for ch in (4, 5, 6, 7)] == [0.0, 1200.0, 1800.0, 0.0]


def test_multiple_targets_past_the_last_channel_is_refused(maestro):
    frame = bytes([0x9F, 3, 10]) + set_target(0, 1500)[2:] * 3
    maestro.feed(frame)
    assert [maestro.target_us(ch) for ch in (10, 11)] == [0.0, 0.0]
    assert word(maestro.feed(ERRORS)) == 0x0010


# ---------------------------------------------------------------------------------------
# Maestro: limits, off, motion, speed


def test_targets_are_clamped_to_the_factory_range(maestro, clock):
    maestro.feed(set_target(0, 1500) + set_target(0, 2200) + set_target(1, 1500) + set_target(1, 800))
    assert maestro.target_us(0) == 2000.0 and maestro.target_us(1) == 992.0
    clock.now += 1.0
    assert word(maestro.feed(get_position(0))) == 2000 * 4
    assert word(maestro.feed(get_position(1))) == 992 * 4
    assert maestro.feed(MOVING) == b"\x00"


def test_clamp_range_is_configurable(clock):
    wide = MaestroEmulator(clock=clock, min_us=500, max_us=2500)
    wide.feed(set_target(3, 2200))
    assert wide.position_us(3) == 2200.0


def test_target_zero_turns_the_pulses_off(maestro):
    maestro.feed(set_target(4, 1500) + set_target(4, 0))
    assert maestro.feed(get_position(4)) == b"\x00\x00"
    assert maestro.target_us(4) == 0.0
    assert maestro.feed(MOVING) == b"\x00"


def test_servos_are_off_at_power_up(maestro):
    assert [maestro.feed(get_position(ch)) for ch in range(12)] == [b"\x00\x00"] * 12


def test_speed_0_moves_the_pulse_at_once(maestro, clock):
    # Pololu: "a speed of 0 makes the speed unlimited": the pulse jumps, the servo follows
    maestro.feed(set_target(0, 1000) + set_target(0, 2000))
    assert word(maestro.feed(get_position(0))) == 8000
    assert maestro.feed(MOVING) == b"\x00"


def test_speed_10_is_250_us_per_second(maestro, clock):
    speed = set_speed(0, 10)
    assert speed == bytes.fromhex("87 00 0A 00")
    assert decode_maestro(speed) == [(None, "set speed", 0, 10)]
    maestro.feed(speed + set_target(0, 1500) + set_target(0, 2000))
    clock.now += 1.0
    assert word(maestro.feed(get_position(0))) == 1750 * 4
    clock.now += 0.99
    assert maestro.feed(MOVING) == b"\x01"
    clock.now += 0.01
    assert word(maestro.feed(get_position(0))) == 2000 * 4
    assert maestro.feed(MOVING) == b"\x00"
    assert maestro.channels_state[0].speed == 10


def test_speed_change_mid_move_applies_from_then_on(maestro, clock):
    maestro.feed(set_speed(0, 10) + set_target(0, 1000) + set_target(0, 2000))
    clock.now += 1.0  # 250 µs done
    maestro.feed(set_speed(0, 20))
    clock.now += 1.0  # then 500 µs more
    assert maestro.position_us(0) == pytest.approx(1750.0)


def test_acceleration_is_stored(maestro):
    maestro.feed(bytes.fromhex("89 03 05 01"))
    assert maestro.channels_state[3].acceleration == 5 + 128


def test_go_home_turns_every_channel_off(maestro):
    maestro.feed(set_target(0, 1500) + set_target(11, 1700) + HOME)
    assert [maestro.position_us(ch) for ch in (0, 11)] == [0.0, 0.0]
    assert maestro.feed(MOVING) == b"\x00"


# ---------------------------------------------------------------------------------------
# Maestro: errors, chunking, models


def test_interrupted_command_sets_protocol_error_and_get_errors_clears_it(maestro):
    assert maestro.feed(ERRORS) == b"\x00\x00"
    maestro.feed(set_target(2, 1500))
    # Set Target cut short by Get Position: the partial command is dropped, 0x90 starts anew;
    # the error sends every servo home, and the factory home is "off": channel 2 is limp
    reply = maestro.feed(bytes.fromhex("84 02 90 02"))
    assert reply == bytes.fromhex("00 00")
    assert maestro.target_us(2) == 0.0
    assert maestro.errors == 0x0010
    assert maestro.feed(ERRORS) == b"\x10\x00"
    assert maestro.feed(ERRORS) == b"\x00\x00"


def test_channel_out_of_range_is_a_protocol_error_and_ignored(maestro):
    assert maestro.feed(set_target(12, 1500) + get_position(12)) == b""
    assert word(maestro.feed(ERRORS)) == 0x0010
    assert all(maestro.target_us(ch) == 0.0 for ch in range(12))


def test_unknown_command_is_a_protocol_error_and_the_next_command_works(maestro):
    assert maestro.feed(bytes.fromhex("80 01 02") + get_position(0)) == b"\x00\x00"
    assert word(maestro.feed(ERRORS)) == 0x0010


def test_every_decoded_command_is_logged(clock):
    lines: list[str] = []
    maestro = MaestroEmulator(clock=clock, log=lines.append)
    maestro.feed(set_target(2, 1500) + get_position(2) + bytes.fromhex("84 02 90"))
    assert lines[0] == "set target ch 2 = 1500.00 µs"
    assert lines[1] == "get position ch 2 → 1500.00 µs"
    assert lines[2].startswith("protocol error: data byte expected, got 0x90")
    assert lines[3] == "error: every servo sent home (off: limp)"
    assert len(lines) == 4  # the Get Position just begun is not finished yet


STREAM = (
    set_speed(1, 10)
    + set_target(1, 1000)
    + set_target(1, 2000)
    + bytes.fromhex("AA 0C 04 02 70 2E")
    + bytes.fromhex("AA 0D 04 03 70 2E")
    + get_position(1)
    + get_position(2)
    + MOVING
    + bytes.fromhex("84 05 90 05")
    + ERRORS
    + bytes([0x9F, 2, 6]) + set_target(0, 1100)[2:] + set_target(0, 1900)[2:]
    + get_position(7)
)
STREAM_REPLY = bytes.fromhex("A0 0F  70 17  01  00 00  10 00  B0 1D")


def test_whole_stream_gives_the_expected_replies(clock):
    assert MaestroEmulator(clock=clock).feed(STREAM) == STREAM_REPLY


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(min_value=0, max_value=len(STREAM)), max_size=12))
def test_any_chunking_gives_the_same_replies_and_state(cuts):
    emulator = MaestroEmulator(clock=FakeClock())
    edges = [0, *sorted(cuts), len(STREAM)]
    reply = b"".join(emulator.feed(STREAM[a:b]) for a, b in zip(edges, edges[1:]))
    assert reply == STREAM_REPLY
    # the protocol error (84 05 90 05) sent channels 1 and 2 home (off); 6 and 7 came after
    assert [emulator.target_us(ch) for ch in (1, 2, 3, 6, 7)] == [0.0, 0.0, 0.0, 1100.0, 1900.0]


def test_bytes_one_by_one_match_the_whole(clock):
    one_by_one = MaestroEmulator(clock=clock)
    assert b"".join(one_by_one.feed(bytes([b])) for b in STREAM) == STREAM_REPLY


def test_micro_maestro_rejects_set_multiple_targets(clock):
    micro = MaestroEmulator(channels=6, clock=clock)
    frame = bytes([0x9F, 2, 0]) + set_target(0, 1500)[2:] * 2
    assert micro.feed(frame + get_position(0)) == b"\x00\x00"
    assert micro.target_us(0) == 0.0 and micro.target_us(1) == 0.0
    assert word(micro.feed(ERRORS)) == 0x0010
    micro.feed(set_target(5, 1500))
    assert micro.target_us(5) == 1500.0
    micro.feed(set_target(6, 1500))
    assert word(micro.feed(ERRORS)) == 0x0010  # a Micro Maestro has channels 0-5


@pytest.mark.parametrize("channels", [0, 8, 16, 32])
def test_impossible_channel_counts_are_refused(channels):
    with pytest.raises(ValueError, match="6, 12, 18 or 24"):
        MaestroEmulator(channels=channels)


@pytest.mark.parametrize("channels", [6, 12, 18, 24])
def test_every_maestro_size_has_its_channels(channels):
    assert len(MaestroEmulator(channels=channels).channels_state) == channels


# ---------------------------------------------------------------------------------------
# SSC-32


@pytest.fixture
def ssc(clock) -> Ssc32Emulator:
    return Ssc32Emulator(clock=clock)


def qp(ssc: Ssc32Emulator, ch: int) -> int:
    reply = ssc.feed(f"QP{ch}\r".encode())
    assert len(reply) == 1
    return reply[0]


def test_spec_group_move_all_servos_arrive_together_in_t(ssc, clock):
    line = "#5P1600#10P750T2500\r"
    assert decode_ssc32_group(line) == ({5: (1600, None), 10: (750, None)}, 2500)
    ssc.feed(b"#5P1000#10P1000\r")  # off before: both jump there
    assert (qp(ssc, 5), qp(ssc, 10)) == (100, 100)
    assert ssc.feed(line.encode("ascii")) == b""
    clock.now += 1.25
    assert ssc.position_us(5) == pytest.approx(1300.0)
    assert ssc.position_us(10) == pytest.approx(875.0)
    assert ssc.feed(b"Q\r") == b"+"
    clock.now += 1.25
    assert (qp(ssc, 5), qp(ssc, 10)) == (160, 75)
    assert ssc.feed(b"Q\r") == b"."


def test_first_move_on_an_off_channel_jumps(ssc):
    ssc.feed(b"#3P1500T3000\r")
    assert qp(ssc, 3) == 150
    assert ssc.feed(b"Q\r") == b"."


def test_pulse_widths_are_clamped_to_500_2500(ssc, clock):
    ssc.feed(b"#0P3000#1P100\r")
    assert (qp(ssc, 0), qp(ssc, 1)) == (250, 50)
    assert ssc.target_us(0) == 2500.0 and ssc.target_us(1) == 500.0


def test_s_is_microseconds_per_second(ssc, clock):
    ssc.feed(b"#0P1000\r#0P2000S500\r")
    clock.now += 1.0
    assert qp(ssc, 0) == 150
    clock.now += 1.0
    assert qp(ssc, 0) == 200 and ssc.feed(b"Q\r") == b"."


def test_t_and_s_together_the_slower_wins(ssc, clock):
    ssc.feed(b"#0P2000\r#0P1000S1000T500\r")  # S: 1 s, T: 0.5 s
    clock.now += 0.5
    assert ssc.position_us(0) == pytest.approx(1500.0)
    assert ssc.feed(b"Q\r") == b"+"
    ssc2 = Ssc32Emulator(clock=clock)
    ssc2.feed(b"#0P2000\r#0P1000S4000T1000\r")  # S: 0.25 s, T: 1 s
    clock.now += 0.5
    assert ssc2.position_us(0) == pytest.approx(1500.0)


def test_query_several_pulse_widths_in_one_line(ssc):
    ssc.feed(b"#0P1500#1P2000#2P750\r")
    assert ssc.feed(b"QP0 QP1 QP2\r") == bytes([150, 200, 75])
    assert ssc.feed(b"QP 1\r") == bytes([200])


def test_version(ssc):
    assert ssc.feed(b"VER\r") == b"SSC32-V2.50USB\r"
    assert Ssc32Emulator(version="SSC32-1.06XE").feed(b"VER\r\n") == b"SSC32-1.06XE\r"


def test_stop_holds_the_servo_where_it_is(ssc, clock):
    ssc.feed(b"#0P1000\r#0P2000S1000\r")
    clock.now += 0.5
    ssc.feed(b"STOP 0\r")
    assert ssc.feed(b"Q\r") == b"."
    clock.now += 1.0
    assert qp(ssc, 0) == 150
    assert ssc.target_us(0) == 1500.0


def test_p0_turns_the_pulses_off(ssc):
    ssc.feed(b"#7P1500\r")
    assert qp(ssc, 7) == 150
    ssc.feed(b"#7P0\r")
    assert qp(ssc, 7) == 0
    assert ssc.feed(b"Q\r") == b"."


def test_malformed_lines_are_ignored_and_logged(clock):
    lines: list[str] = []
    ssc = Ssc32Emulator(clock=clock, log=lines.append)
    assert ssc.feed(b"HELLO\r#40P1500\r#1P\r") == b""
    assert all(c.target == 0 for c in ssc.channels_state)
    assert lines == ["ignored line 'HELLO'", "ignored line '#40P1500'", "ignored line '#1P'"]


def test_lines_in_chunks_and_lf_ignored(ssc):
    text = b"#2P1200\r\nQP2\r\nVER\r\n#3P14\n00\rQP3\r"
    reply = b"".join(ssc.feed(bytes([b])) for b in text)
    assert reply == bytes([120]) + b"SSC32-V2.50USB\r" + bytes([140])


# ---------------------------------------------------------------------------------------
# Over a real pseudo-terminal, through pyserial

pty_only = pytest.mark.skipif(sys.platform == "win32", reason="needs POSIX ptys")


def open_port(path: str):
    import serial

    return serial.serial_for_url(path, baudrate=115200, timeout=0.5, write_timeout=0.5, exclusive=True)


@pytest.fixture
def served():
    stops = []

    def serve(emulator):
        path, stop = start_pty_thread(emulator)
        stops.append(stop)
        return path

    yield serve
    for stop in stops:
        stop()


@pty_only
def test_pty_maestro_set_target_then_get_position(served):
    emulator = MaestroEmulator()
    path = served(emulator)
    with open_port(path) as port:
        port.write(bytes.fromhex("84 02 70 2E") + bytes.fromhex("90 02"))
        assert port.read(2) == bytes.fromhex("70 17")
        port.write(ERRORS)
        assert port.read(2) == b"\x00\x00"
    assert emulator.target_us(2) == 1500.0
    # the server keeps the pty alive: a second client finds the same controller
    with open_port(path) as port:
        port.write(set_target(3, 1250) + get_position(3))
        assert word(port.read(2)) == 1250 * 4


@pty_only
def test_pty_ssc32_version(served):
    path = served(Ssc32Emulator())
    with open_port(path) as port:
        port.write(b"VER\r")
        assert port.read_until(b"\r") == b"SSC32-V2.50USB\r"
        port.write(b"#0P1500\rQP0\r")
        assert port.read(1) == bytes([150])


# --- a Maestro as it really behaves (issue 9) -----------------------------------------------


def set_acceleration(ch: int, units: int) -> bytes:
    return bytes([0x89, ch, units & 0x7F, units >> 7])


def test_acceleration_ramps_the_pulse_up_and_down(maestro, clock):
    # Pololu: acceleration 1 = 0.25 µs per 10 ms per 80 ms = 312.5 µs/s²; 4 → 1250 µs/s²
    maestro.feed(set_target(0, 1000) + set_acceleration(0, 4) + set_target(0, 2000))
    clock.now += 0.2  # accelerating from rest: ½·a·t² = 25 µs
    assert maestro.position_us(0) == pytest.approx(1025.0, abs=1.5)
    clock.now += 0.2  # 0.4 s: 100 µs
    assert maestro.position_us(0) == pytest.approx(1100.0, abs=2.0)
    # 1000 µs with no speed limit: a triangle, 2·√(500/625) ≈ 1.79 s; arrives at rest
    clock.now += 1.3
    assert 1500 < maestro.position_us(0) < 2000 and maestro.moving
    clock.now += 0.2
    assert maestro.position_us(0) == 2000.0 and not maestro.moving


def test_the_factory_serial_mode_ignores_the_command_port(clock):
    lines: list[str] = []
    maestro = MaestroEmulator(clock=clock, serial_mode="uart-detect-baud", log=lines.append)
    assert maestro.feed(ERRORS + set_target(0, 1500) + get_position(0)) == b""
    assert maestro.target_us(0) == 0.0
    assert "serial mode uart-detect-baud" in lines[-1]
    with pytest.raises(ValueError, match="serial mode must be one of"):
        MaestroEmulator(serial_mode="usb")


def test_crc_mode_wants_the_crc7_byte_and_drops_a_wrong_one(clock):
    from spidercal.backends.emulators import crc7

    maestro = MaestroEmulator(clock=clock, crc=True)
    # Pololu's worked example: 83 01 → CRC 0x17 (their manual, "Cyclic Redundancy Check")
    assert crc7(bytes.fromhex("83 01")) == 0x17
    good = set_target(0, 1500)
    maestro.feed(good + bytes([crc7(good)]))
    assert maestro.target_us(0) == 1500.0
    assert maestro.feed(ERRORS + bytes([crc7(ERRORS)])) == b"\x00\x00"
    bad = set_target(0, 1600)
    maestro.feed(bad + bytes([crc7(bad) ^ 1]))
    assert maestro.errors & 0x0008 and maestro.target_us(0) == 0.0  # dropped, and the error sent it home


def test_a_serial_timeout_sets_its_bit_and_sends_the_servos_home(clock):
    maestro = MaestroEmulator(clock=clock, serial_timeout=1.0)
    maestro.feed(set_target(0, 1500))
    clock.now += 0.9
    assert maestro.target_us(0) == 1500.0 and maestro.position_us(0) == 1500.0
    clock.now += 0.2
    assert maestro.position_us(0) == 0.0  # home is "off": limp
    assert word(maestro.feed(ERRORS)) == 0x0020


def test_0xaa_then_a_command_byte_is_a_protocol_error_not_a_command(maestro):
    maestro.feed(bytes([0xAA]) + set_target(0, 1500))
    assert maestro.target_us(0) == 0.0
    assert word(maestro.feed(ERRORS)) == 0x0010


def test_injected_faults_lie_freeze_and_echo(clock):
    from spidercal.backends.emulators import Echo

    maestro = MaestroEmulator(clock=clock, lie_position={0: (2150.0, 1)}, freeze_after=5.0)
    maestro.feed(set_target(0, 1500))
    assert word(maestro.feed(get_position(0))) == 2150 * 4  # the lie, once
    assert word(maestro.feed(get_position(0))) == 1500 * 4
    assert not maestro.frozen
    clock.now += 5.0
    assert maestro.frozen  # the pty server reads nothing more from now on
    assert Echo().feed(b"VER\r") == b"VER\r"
    assert Echo(MaestroEmulator(clock=clock)).feed(ERRORS) == ERRORS + b"\x00\x00"
