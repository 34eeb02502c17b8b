"""Virtual servo controllers: a Pololu Maestro and a Lynxmotion SSC-32.

Each emulator is a byte-in, byte-out machine: :meth:`feed` takes whatever bytes
arrived (any chunking; the parser keeps its state between calls) and returns the
reply bytes. Servo motion is computed from an injectable ``clock`` (seconds,
``time.monotonic`` by default), so tests can drive time by hand. :func:`serve_pty`
puts an emulator behind a pseudo-terminal, so the real serial code (pyserial) can
talk to it exactly as to a USB controller.

Units: pulse widths are stored in quarter-microseconds (the Maestro's own unit,
``qus`` below); the SSC-32 speaks whole microseconds at its edge. Library code:
nothing here prints; what happens is described to the optional ``log(text)``.
"""

from __future__ import annotations

import math
import os
import re
import select
import threading
import time
from dataclasses import dataclass
from typing import Callable, Protocol

from .maestro import crc7  # the same CRC-7 as the backend's: a Maestro in CRC mode checks it

Clock = Callable[[], float]
Log = Callable[[str], None]

# Maestro speed unit: 0.25 µs per 10 ms = 25 µs/s = 100 quarter-µs per second.
QUS_PER_S_PER_SPEED_UNIT = 100.0
# Even "unlimited" speed moves at a hobby servo's pace: 0.16 s per 60° at
# 1000 µs per 90° → 666.7 µs in 0.16 s ≈ 4167 µs/s.
HOBBY_SERVO_US_PER_S = (1000.0 / 90.0) * 60.0 / 0.16

# Maestro error bits (Pololu's manual, "Errors"); Get Errors reports and clears them.
SIGNAL_ERROR = 0x0001  # bit 0: serial signal error (a framing error: wrong baud rate)
OVERRUN_ERROR = 0x0002  # bit 1: serial overrun
RX_BUFFER_FULL = 0x0004  # bit 2: serial RX buffer full
CRC_ERROR = 0x0008  # bit 3: a packet's CRC byte was wrong
PROTOCOL_ERROR = 0x0010  # bit 4: serial protocol error
TIMEOUT_ERROR = 0x0020  # bit 5: no valid command within the serial timeout

#: the Maestro's serial modes (Maestro Control Center, Serial Settings)
SERIAL_MODES = ("usb-dual-port", "usb-chained", "uart-detect-baud", "uart-fixed-baud")


def us_to_qus(us: float) -> int:
    """Microseconds → quarter-microseconds (rounded)."""
    return round(us * 4)


def speed_units_from_us_per_s(us_per_s: float) -> float:
    """A rate in µs/s → Maestro speed units (0.25 µs per 10 ms)."""
    return us_per_s * 4 / QUS_PER_S_PER_SPEED_UNIT


class Emulator(Protocol):
    """Anything :func:`serve_pty` can serve."""

    def feed(self, data: bytes) -> bytes: ...


@dataclass
class ServoChannel:
    """One servo output.

    ``target`` is the commanded pulse width (int, quarter-µs; 0 = off) and
    ``position`` the pulse width being sent now (float, quarter-µs; 0 = off).
    ``speed`` is in Maestro units (0.25 µs per 10 ms); 0 = unlimited, which moves at
    ``free_rate`` (quarter-µs/s; infinite on a Maestro: the pulse jumps to the target).
    ``acceleration`` is in Maestro units (0.25 µs per 10 ms per 80 ms, 0–255; 0 = none):
    the pulse's rate ramps up and down at it, as a Maestro's does. Non-zero targets are
    clamped to ``[min_target, max_target]`` (quarter-µs).
    """

    min_target: int
    max_target: int
    target: int = 0
    position: float = 0.0
    speed: float = 0.0
    acceleration: int = 0
    free_rate: float = math.inf
    velocity: float = 0.0  # quarter-µs/s, signed, while accelerating

    @property
    def rate(self) -> float:
        """Current slew-rate limit, quarter-µs per second."""
        if self.speed > 0:
            return self.speed * QUS_PER_S_PER_SPEED_UNIT
        return self.free_rate

    @property
    def accel(self) -> float:
        """Acceleration limit, quarter-µs/s² (inf when none): 1 unit = 0.25 µs / 10 ms / 80 ms."""
        return self.acceleration * 1250.0 if self.acceleration > 0 else math.inf

    @property
    def moving(self) -> bool:
        return self.position != self.target

    def set_target(self, target: int) -> int:
        """Command a pulse width (quarter-µs; 0 = off); returns the target after clamping.

        A channel that was off starts pulsing at the target at once.
        """
        if target == 0:
            self.target, self.position, self.velocity = 0, 0.0, 0.0
            return 0
        self.target = min(max(target, self.min_target), self.max_target)
        if self.position == 0 or math.isinf(self.rate) and math.isinf(self.accel):
            self.position = float(self.target)  # off before, or no limit: the pulse jumps
        return self.target

    def stop(self) -> None:
        """Hold where the pulse width is now."""
        self.target = round(self.position)
        self.position = float(self.target)
        self.velocity = 0.0

    def advance(self, dt: float) -> None:
        """Move ``position`` toward ``target`` for ``dt`` seconds at :attr:`rate`
        (and, with an acceleration, ramping the rate up and down at :attr:`accel`)."""
        if dt <= 0 or not self.moving:
            self.velocity = 0.0 if not self.moving else self.velocity
            return
        if math.isinf(self.accel):
            step = self.rate * dt
            gap = self.target - self.position
            self.position = float(self.target) if abs(gap) <= step else self.position + math.copysign(step, gap)
            return
        # trapezoidal ramp in 1 ms sub-steps: speed up, cruise at the limit, slow down so as
        # to stop at the target (v² = 2·a·gap)
        a, top = self.accel, self.rate
        h = 0.001
        while dt > 1e-12 and self.moving:
            step_t = min(h, dt)
            dt -= step_t
            gap = self.target - self.position
            sign = 1.0 if gap > 0 else -1.0
            v = self.velocity * sign  # speed toward the target (negative: moving away)
            brake = math.sqrt(2 * a * abs(gap))
            v = min(v + a * step_t, top, brake) if v < brake else max(v - a * step_t, brake)
            move = v * step_t
            if move >= abs(gap) or abs(gap) < 0.5 and v < a * h:
                self.position, self.velocity = float(self.target), 0.0
            else:
                self.position += sign * move
                self.velocity = sign * v


class _Clocked:
    """Shared bookkeeping: channels, a clock, a log, a lock for use from a pty thread."""

    def __init__(self, channels: list[ServoChannel], clock: Clock, log: Log | None):
        self.channels_state = channels
        self._clock = clock
        self._log = log
        self._last = clock()
        self._lock = threading.RLock()

    def _note(self, text: str) -> None:
        if self._log is not None:
            self._log(text)

    _frozen_now = False

    @property
    def frozen(self) -> bool:
        """True after :meth:`freeze`: the controller reads nothing more (a hung controller)."""
        return self._frozen_now

    def freeze(self) -> None:
        """Hang now: read nothing more, answer nothing (the servos hold their pulses)."""
        self._frozen_now = True
        self._note("frozen: reading nothing more")

    def _update(self) -> None:
        now = self._clock()
        dt, self._last = now - self._last, now
        for channel in self.channels_state:
            channel.advance(dt)

    def position_us(self, ch: int) -> float:
        """Pulse width being sent on ``ch`` now, µs (0 = off)."""
        with self._lock:
            self._update()
            return self.channels_state[ch].position / 4

    def target_us(self, ch: int) -> float:
        """Target of ``ch`` after clamping, µs (0 = off)."""
        with self._lock:
            return self.channels_state[ch].target / 4

    @property
    def moving(self) -> bool:
        """True while any servo has not reached its target."""
        with self._lock:
            self._update()
            return any(c.moving for c in self.channels_state)


# ---------------------------------------------------------------------------------------
# Pololu Maestro

# command byte -> (name, number of data bytes; None = Set Multiple Targets, variable)
_MAESTRO_COMMANDS: dict[int, tuple[str, int | None]] = {
    0x84: ("set target", 3),
    0x87: ("set speed", 3),
    0x89: ("set acceleration", 3),
    0x90: ("get position", 1),
    0x93: ("get moving state", 0),
    0x9F: ("set multiple targets", None),
    0xA1: ("get errors", 0),
    0xA2: ("go home", 0),
}
_POLOLU_START = 0xAA


class MaestroEmulator(_Clocked):
    """A Pololu Maestro (Micro 6, Mini 12/18/24) speaking the compact and Pololu protocols.

    ``channels`` is 6, 12, 18 or 24; ``device_number`` (0–127) is the address that
    Pololu-protocol packets must carry; ``min_us``/``max_us`` clamp every non-zero
    target (the factory default is 992–2000 µs). Every channel is off at start.

    As a real Maestro behaves (Pololu's user's guide):

    - speed 0 means no limit: the pulse jumps to its target; a speed limits the rate,
      an acceleration (Pololu's units) ramps it up and down;
    - malformed input sets the serial-protocol-error bit; a wrong CRC byte (with
      ``crc``) the CRC bit; no valid command for ``serial_timeout`` s the timeout bit;
      Get Errors reports and clears them. **Any error sends every servo home**, and
      the factory home is "off": the servos go limp;
    - ``serial_mode`` "uart-detect-baud" (the factory setting) or "uart-fixed-baud":
      the USB command port is not connected to the command processor, bytes on it are
      ignored; "usb-dual-port" and "usb-chained" answer on it;
    - 0xAA starts a Pololu-protocol packet; a command byte where the device number
      should be is a protocol error and is not executed.

    Faults for tests: ``lie_position`` ``{channel: (µs, times)}`` answers Get Position
    with a made-up pulse (``times`` replies; 0 = always); ``freeze_after`` s after the
    first byte (or at :meth:`freeze`) the controller stops reading (the line's buffer
    fills, nothing answers); :meth:`inject_error` sets an error bit as the line would.
    For a port that echoes, wrap it in :class:`Echo`.
    Raises ``ValueError`` for an impossible ``channels``, ``device_number`` or mode.
    """

    def __init__(
        self,
        channels: int = 12,
        device_number: int = 12,
        clock: Clock = time.monotonic,
        log: Log | None = None,
        min_us: float = 992.0,
        max_us: float = 2000.0,
        serial_mode: str = "usb-dual-port",
        crc: bool = False,
        serial_timeout: float = 0.0,
        lie_position: dict[int, tuple[float, int]] | None = None,
        freeze_after: float | None = None,
    ):
        if channels not in (6, 12, 18, 24):
            raise ValueError(f"a Maestro has 6, 12, 18 or 24 channels, not {channels}")
        if not 0 <= device_number <= 127:
            raise ValueError(f"Maestro device number must be 0-127, not {device_number}")
        if serial_mode not in SERIAL_MODES:
            raise ValueError(f"serial mode must be one of {', '.join(SERIAL_MODES)}, not {serial_mode!r}")
        low, high = us_to_qus(min_us), us_to_qus(max_us)
        super().__init__([ServoChannel(low, high) for _ in range(channels)], clock, log)
        self.device_number = device_number
        self.serial_mode = serial_mode
        self.crc = crc
        self.serial_timeout = serial_timeout
        self.lies = {ch: [us, times] for ch, (us, times) in (lie_position or {}).items()}
        self.freeze_after = freeze_after
        self.errors = 0
        self._first_byte: float | None = None
        self._last_command = clock()
        self._reset_parser()

    @property
    def frozen(self) -> bool:
        """True once ``freeze_after`` has passed since the first byte (or after :meth:`freeze`):
        nothing is read any more."""
        if self._frozen_now:
            return True
        return self.freeze_after is not None and self._first_byte is not None and self._clock() - self._first_byte >= self.freeze_after

    def inject_error(self, bit: int, text: str = "injected") -> None:
        """An error as the line or a script would cause it: the bit is set, the servos go home."""
        with self._lock:
            self._update()
            self._error(bit, f"error 0x{bit:04X}: {text}")

    def _update(self) -> None:
        super()._update()
        if self.serial_timeout > 0 and self._clock() - self._last_command > self.serial_timeout:
            self._last_command = self._clock()
            self._error(TIMEOUT_ERROR, f"serial timeout: no valid command in {self.serial_timeout:g} s")

    def _error(self, bit: int, text: str) -> None:
        """Set an error bit; like a real Maestro, any error sends the servos home (off)."""
        self.errors |= bit
        self._note(text)
        if any(c.target for c in self.channels_state):
            for channel in self.channels_state:
                channel.set_target(0)
            self._note("error: every servo sent home (off: limp)")

    # parser state: a command byte with its data so far, or the Pololu header so far
    def _reset_parser(self) -> None:
        self._command: int | None = None
        self._data = bytearray()
        self._device: int | None = None  # None = compact protocol
        self._pololu_stage = 0  # 1: device number expected, 2: command expected
        self._skipping = False  # after an unknown command: drop its data bytes
        self._packet = bytearray()  # the packet's bytes so far, for its CRC

    def _protocol_error(self, text: str) -> None:
        self._error(PROTOCOL_ERROR, f"protocol error: {text}")

    def feed(self, data: bytes) -> bytes:
        """Consume serial bytes (any chunking); return the reply bytes they ask for."""
        reply = bytearray()
        with self._lock:
            if data and self._first_byte is None:
                self._first_byte = self._clock()
            if self.serial_mode.startswith("uart"):
                self._note(f"ignored {len(data)} byte(s) on the USB command port: serial mode {self.serial_mode}")
                return b""
            for byte in data:
                self._feed_byte(byte, reply)
        return bytes(reply)

    def _feed_byte(self, byte: int, reply: bytearray) -> None:
        if self.crc and self._command is not None and len(self._data) == self._expected_length():
            self._check_crc(byte, reply)
            return
        if byte & 0x80:
            if self._pololu_stage == 1:
                # 0xAA, then a command byte where the device number belongs: not executed
                self._protocol_error(f"device number expected after 0xAA, got 0x{byte:02X}; dropped")
                self._reset_parser()
                self._skipping = True
                return
            if self._command is not None or self._pololu_stage:
                what = _MAESTRO_COMMANDS[self._command][0] if self._command is not None else "Pololu header"
                self._protocol_error(f"data byte expected, got 0x{byte:02X}; partial {what} dropped")
            self._reset_parser()
            if byte == _POLOLU_START:
                self._pololu_stage = 1
                self._packet = bytearray((byte,))
            else:
                self._begin(byte, reply)
            return
        if self._pololu_stage or self._command is not None:
            self._packet.append(byte)
        if self._pololu_stage == 1:
            self._device, self._pololu_stage = byte, 2
        elif self._pololu_stage == 2:
            self._pololu_stage = 0
            self._begin(byte | 0x80, reply)
        elif self._command is not None:
            self._data.append(byte)
            if len(self._data) == self._expected_length() and not self.crc:
                self._finish(reply)
        elif not self._skipping:
            self._protocol_error(f"data byte 0x{byte:02X} without a command")
            self._skipping = True

    def _begin(self, command: int, reply: bytearray) -> None:
        for_us = self._device is None or self._device == self.device_number
        known = command in _MAESTRO_COMMANDS and not (command == 0x9F and len(self.channels_state) < 12)
        if not known:
            self._skipping = True
            if for_us:
                extra = " (Micro Maestro has no Set Multiple Targets)" if command == 0x9F else ""
                self._protocol_error(f"unknown command 0x{command:02X}{extra}")
            return
        self._command = command
        if not self._packet:
            self._packet = bytearray((command,))
        if self._expected_length() == 0 and not self.crc:
            self._finish(reply)

    def _check_crc(self, byte: int, reply: bytearray) -> None:
        """With CRC on, every packet ends with its CRC-7; a wrong one drops the packet."""
        packet = bytes(self._packet)
        if byte != crc7(packet):
            self._reset_parser()
            self._error(CRC_ERROR, f"CRC error: packet {packet.hex(' ')} ended with 0x{byte:02X}, not 0x{crc7(packet):02X}")
            return
        self._finish(reply)

    def _expected_length(self) -> int:
        assert self._command is not None
        length = _MAESTRO_COMMANDS[self._command][1]
        if length is not None:
            return length
        # Set Multiple Targets: n, first channel, then n × (lo hi)
        return 2 + 2 * self._data[0] if self._data else 1

    def _finish(self, reply: bytearray) -> None:
        command, data, device = self._command, bytes(self._data), self._device
        self._reset_parser()
        assert command is not None
        name = _MAESTRO_COMMANDS[command][0]
        if device is not None and device != self.device_number:
            self._note(f"ignored {name}: addressed to device {device}, this is device {self.device_number}")
            return
        self._update()
        self._last_command = self._clock()
        self._execute(command, name, data, reply)

    def _channel(self, ch: int, name: str) -> ServoChannel | None:
        if ch >= len(self.channels_state):
            self._protocol_error(f"{name}: channel {ch} does not exist ({len(self.channels_state)} channels)")
            return None
        return self.channels_state[ch]

    def _execute(self, command: int, name: str, data: bytes, reply: bytearray) -> None:
        if command in (0x84, 0x87, 0x89):
            channel = self._channel(data[0], name)
            if channel is None:
                return
            value = data[1] | data[2] << 7
            if command == 0x84:
                self._set_target(data[0], channel, value)
            elif command == 0x87:
                channel.speed = value
                self._note(f"set speed ch {data[0]} = {value} ({value * 0.25:g} µs per 10 ms)")
            else:
                channel.acceleration = value
                self._note(f"set acceleration ch {data[0]} = {value}")
        elif command == 0x9F:
            count, first = data[0], data[1]
            if first + count > len(self.channels_state):
                self._protocol_error(f"{name}: channels {first}..{first + count - 1} do not all exist")
                return
            self._note(f"set multiple targets: {count} from ch {first}")
            for i in range(count):
                value = data[2 + 2 * i] | data[3 + 2 * i] << 7
                self._set_target(first + i, self.channels_state[first + i], value)
        elif command == 0x90:
            channel = self._channel(data[0], name)
            if channel is None:
                return
            position = round(channel.position)
            lie = self.lies.get(data[0])
            if lie is not None:
                true, position = position, us_to_qus(lie[0])
                lie[1] -= 1
                if lie[1] == 0:
                    del self.lies[data[0]]
                self._note(f"get position ch {data[0]} → {position / 4:.2f} µs (a lie: it is at {true / 4:.2f} µs)")
            else:
                self._note(f"get position ch {data[0]} → {position / 4:.2f} µs")
            reply += bytes((position & 0xFF, position >> 8 & 0xFF))
        elif command == 0x93:
            moving = any(c.moving for c in self.channels_state)
            reply.append(1 if moving else 0)
            self._note(f"get moving state → {int(moving)}")
        elif command == 0xA1:
            errors, self.errors = self.errors, 0
            reply += bytes((errors & 0xFF, errors >> 8 & 0xFF))
            self._note(f"get errors → 0x{errors:04X}")
        elif command == 0xA2:
            for channel in self.channels_state:
                channel.set_target(0)
            self._note("go home: every channel off")

    def _set_target(self, ch: int, channel: ServoChannel, value: int) -> None:
        got = channel.set_target(value)
        if value == 0:
            self._note(f"set target ch {ch} = 0 (off)")
        elif got != value:
            self._note(f"set target ch {ch} = {value / 4:.2f} µs, clamped to {got / 4:.2f} µs")
        else:
            self._note(f"set target ch {ch} = {value / 4:.2f} µs")


# ---------------------------------------------------------------------------------------
# Lynxmotion SSC-32

_SERVO = r"#\s*(\d+)\s*P\s*(\d+)\s*(?:S\s*(\d+)\s*)?"
_GROUP_MOVE = re.compile(rf"(?P<servos>(?:{_SERVO})+)(?:T\s*(?P<time>\d+))?\s*")
_QUERY_PULSE = re.compile(r"(?:QP\s*\d+\s*)+")
_STOP = re.compile(r"STOP\s*(\d+)\s*")
SSC32_CHANNELS = 32
SSC32_MIN_US, SSC32_MAX_US = 500, 2500


class Ssc32Emulator(_Clocked):
    """A Lynxmotion SSC-32/SSC-32U: 32 channels, ASCII lines ending in CR.

    Pulse widths are 500–2500 µs (clamped; ``P0`` turns a channel off); ``S`` is a
    servo's speed in µs/s and ``T`` the time in ms for the whole group, whose
    servos all arrive together (with both, the slower wins). Lines that cannot be
    understood are ignored and logged. ``version`` is what ``VER`` answers.
    """

    def __init__(self, clock: Clock = time.monotonic, log: Log | None = None, version: str = "SSC32-V2.50USB"):
        low, high = us_to_qus(SSC32_MIN_US), us_to_qus(SSC32_MAX_US)
        super().__init__([ServoChannel(low, high, free_rate=HOBBY_SERVO_US_PER_S * 4) for _ in range(SSC32_CHANNELS)], clock, log)
        self.version = version
        self._line = bytearray()

    def feed(self, data: bytes) -> bytes:
        """Consume serial bytes (any chunking); return the replies of every finished line."""
        reply = bytearray()
        with self._lock:
            for byte in data:
                if byte == 0x0D:
                    line, self._line = self._line.decode("ascii", errors="replace"), bytearray()
                    self._update()
                    reply += self._execute(line.strip().upper())
                elif byte != 0x0A:
                    self._line.append(byte)
        return bytes(reply)

    def _execute(self, line: str) -> bytes:
        if not line:
            return b""
        if line == "VER":
            self._note(f"version → {self.version}")
            return self.version.encode("ascii") + b"\r"
        if line == "Q":
            moving = any(c.moving for c in self.channels_state)
            self._note(f"query movement → {'moving' if moving else 'done'}")
            return b"+" if moving else b"."
        if _QUERY_PULSE.fullmatch(line):
            return self._query_pulses([int(ch) for ch in re.findall(r"\d+", line)])
        if m := _STOP.fullmatch(line):
            ch = int(m.group(1))
            if ch < SSC32_CHANNELS:
                self.channels_state[ch].stop()
                self._note(f"stop ch {ch} at {self.channels_state[ch].position / 4:.0f} µs")
                return b""
        elif m := _GROUP_MOVE.fullmatch(line):
            servos = [(int(ch), int(pw), int(s) if s else None) for ch, pw, s in re.findall(_SERVO, m["servos"])]
            if all(ch < SSC32_CHANNELS for ch, _, _ in servos):
                self._group_move(servos, int(m["time"]) if m["time"] else None)
                return b""
        self._note(f"ignored line {line!r}")
        return b""

    def _query_pulses(self, channels: list[int]) -> bytes:
        out = bytearray()
        for ch in channels:
            if ch >= SSC32_CHANNELS:
                self._note(f"ignored QP{ch}: no such channel")
                continue
            us = self.channels_state[ch].position / 4
            out.append(math.floor(us / 10 + 0.5))
            self._note(f"query pulse width ch {ch} → {us:.0f} µs")
        return bytes(out)

    def _group_move(self, servos: list[tuple[int, int, int | None]], time_ms: int | None) -> None:
        """Start a group move: (channel, µs, speed µs/s or None) for each servo, time in ms."""
        distances: dict[int, float] = {}
        for ch, us, _ in servos:
            channel = self.channels_state[ch]
            channel.set_target(us_to_qus(us))
            distances[ch] = abs(channel.target - channel.position) / 4  # µs
        # the group lasts as long as its slowest member, and at least T
        duration = (time_ms or 0) / 1000
        for ch, _, speed in servos:
            if speed:
                duration = max(duration, distances[ch] / speed)
        for ch, _, speed in servos:
            rate = distances[ch] / duration if duration > 0 else 0.0  # 0: the servo's own pace
            self.channels_state[ch].speed = speed_units_from_us_per_s(rate)
        moves = " ".join(f"#{ch}P{self.channels_state[ch].target / 4:.0f}" for ch, _, _ in servos)
        self._note(f"group move {moves} in {duration:.3f} s" if duration else f"group move {moves}")


# ---------------------------------------------------------------------------------------
# A port that echoes


class Echo:
    """A line that sends back every byte it receives, then whatever ``emulator`` answers
    (``None``: nothing more — a loopback plug, or a terminal with echo on)."""

    def __init__(self, emulator: Emulator | None = None):
        self.emulator = emulator

    @property
    def frozen(self) -> bool:
        return bool(getattr(self.emulator, "frozen", False))

    def feed(self, data: bytes) -> bytes:
        return bytes(data) + (self.emulator.feed(data) if self.emulator is not None else b"")


class Lossy:
    """A line that loses every ``every``-th byte on its way to ``emulator`` (noise, a loose
    cable): what arrives is garbled, and a Maestro flags it (protocol error) and sends its
    servos home."""

    def __init__(self, emulator: Emulator, every: int):
        if every < 2:
            raise ValueError(f"every must be 2 or more, not {every}")
        self.emulator, self.every, self._count = emulator, every, 0

    @property
    def frozen(self) -> bool:
        return bool(getattr(self.emulator, "frozen", False))

    def feed(self, data: bytes) -> bytes:
        kept = bytearray()
        for byte in data:
            self._count += 1
            if self._count % self.every:
                kept.append(byte)
        return self.emulator.feed(bytes(kept))


class Slow:
    """A controller that answers ``delay`` s late (a busy controller, a slow USB hub, a chained
    line at a low baud rate): each reply leaves ``delay`` s after the bytes that asked for it
    arrived; commands act at once. :func:`serve_pty` sends what is :meth:`due`."""

    def __init__(self, emulator: Emulator, delay: float, clock: Clock = time.monotonic):
        if not (math.isfinite(delay) and delay >= 0):
            raise ValueError(f"delay must be a number of seconds ≥ 0, not {delay!r}")
        self.emulator, self.delay, self.clock = emulator, float(delay), clock
        self._queue: list[tuple[float, bytes]] = []
        self._lock = threading.Lock()

    @property
    def frozen(self) -> bool:
        return bool(getattr(self.emulator, "frozen", False))

    def feed(self, data: bytes) -> bytes:
        reply = self.emulator.feed(data)
        if reply:
            with self._lock:
                self._queue.append((self.clock() + self.delay, reply))
        return self.due()

    def due(self) -> bytes:
        """The replies whose time has come, in order."""
        now = self.clock()
        out = bytearray()
        with self._lock:
            while self._queue and self._queue[0][0] <= now:
                out += self._queue.pop(0)[1]
        return bytes(out)


# ---------------------------------------------------------------------------------------
# Pseudo-terminal server


def serve_pty(
    emulator: Emulator,
    on_ready: Callable[[str], None],
    stop_event: threading.Event,
    log: Log | None = None,
) -> None:
    """Serve ``emulator`` on a new pseudo-terminal until ``stop_event`` is set.

    Calls ``on_ready(path)`` with the slave's device path (e.g. ``/dev/pts/7``) once
    clients may open it. The slave fd stays open here, so a client can close and
    reopen the port. POSIX only; raises ``OSError`` if no pty can be made.
    """
    import pty
    import tty

    master, slave = pty.openpty()
    try:
        tty.setraw(slave)
        path = os.ttyname(slave)
        if log:
            log(f"pty ready at {path}")
        on_ready(path)
        late = getattr(emulator, "due", None)
        while not stop_event.is_set():
            if getattr(emulator, "frozen", False):  # a hung controller reads nothing more
                stop_event.wait(0.01)
                continue
            readable, _, _ = select.select([master], [], [], 0.001 if late else 0.005)
            held = late() if late else b""  # replies held back (Slow) whose time has come
            while held:
                held = held[os.write(master, held) :]
            if not readable:
                continue
            try:
                data = os.read(master, 4096)
            except OSError:  # EIO while no client has the slave open on some systems
                continue
            if log:
                log(f"rx {data.hex(' ')}")
            reply = emulator.feed(data)
            if reply and log:
                log(f"tx {reply.hex(' ')}")
            while reply:
                reply = reply[os.write(master, reply) :]
    finally:
        os.close(slave)
        os.close(master)


def start_pty_thread(emulator: Emulator, log: Log | None = None) -> tuple[str, Callable[[], None]]:
    """Run :func:`serve_pty` in a daemon thread; return ``(slave path, stop)``.

    ``stop()`` ends the server and waits (up to 2 s) for it to close the pty.
    Raises ``OSError`` when the server could not start.
    """
    ready = threading.Event()
    stop_event = threading.Event()
    outcome: dict[str, object] = {}

    def on_ready(path: str) -> None:
        outcome["path"] = path
        ready.set()

    def run() -> None:
        try:
            serve_pty(emulator, on_ready, stop_event, log)
        except BaseException as exc:  # handed to the caller below
            outcome["error"] = exc
            ready.set()

    thread = threading.Thread(target=run, name=f"pty-{type(emulator).__name__}", daemon=True)
    thread.start()
    if not ready.wait(5.0) or "path" not in outcome:
        stop_event.set()
        raise OSError(f"emulator pty did not start: {outcome.get('error', 'timed out')}")

    def stop() -> None:
        stop_event.set()
        thread.join(2.0)

    return str(outcome["path"]), stop
