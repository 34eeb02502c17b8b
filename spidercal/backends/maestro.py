"""Pololu Maestro servo controllers (Micro Maestro 6, Mini Maestro 12/18/24).

Serial protocol (Pololu's manual, "Serial Servo Commands"):

- compact protocol: a command byte (top bit set), then data bytes (top bit clear);
- Pololu protocol: ``0xAA``, the device number, the command byte with its top
  bit cleared, then the same data — for several devices on one line.

Targets travel in quarter-microseconds as two 7-bit bytes, low first::

    Set Target 1500 µs on channel 2   →  84 02 70 2E      (6000 = 0x2E·128 + 0x70)

Get Position answers two plain bytes (low first, quarter-µs); Get Moving State
one byte; Get Errors two bytes (and clears them).
"""

from __future__ import annotations

import math
from typing import Iterable

from ..errors import DeviceError, DeviceTimeout
from .base import construct, refuse_options
from .serialport import READ_TIMEOUT, EchoError, SerialBackend, Shifted, echo_message, is_echo, require_port, write_all

SET_TARGET = 0x84
SET_MULTIPLE_TARGETS = 0x9F
SET_SPEED = 0x87
SET_ACCELERATION = 0x89
GET_POSITION = 0x90
GET_MOVING_STATE = 0x93
GET_ERRORS = 0xA1
GO_HOME = 0xA2
POLOLU_START = 0xAA

MAX_QUARTER_US = 0x3FFF  # 14 bits: 4095.75 µs

#: Get Errors bits (Pololu's Maestro user's guide, "Errors")
ERROR_BITS = (
    "serial signal error (framing: a wrong baud rate?)",
    "serial overrun error",
    "serial RX buffer full",
    "serial CRC error (CRC is on in the Maestro's serial settings)",
    "serial protocol error (a malformed command)",
    "serial timeout error (the Maestro's serial timeout passed without a command)",
    "script stack error",
    "script call stack error",
    "script program counter error",
)
SERIAL_MODE_HINT = (
    "a Maestro answers on its USB command port only in serial mode \"USB Dual Port\" or \"USB Chained\" "
    "(the factory \"UART, detect baud rate\" ignores it: set it in Maestro Control Center, Serial Settings)"
)


def decode_errors(bits: int) -> str:
    """Get Errors bits → their names, e.g. "serial protocol error (…), serial timeout error (…)"."""
    names = [text for k, text in enumerate(ERROR_BITS) if bits >> k & 1]
    return ", ".join(names) or "none"
# Set Speed: 0.25 µs per 10 ms → 1 unit = 25 µs/s; Set Acceleration: 0.25 µs per 10 ms per 80 ms
SPEED_UNIT = 25.0  # µs/s
ACCEL_UNIT = 312.5  # µs/s²


def crc7(message: bytes) -> int:
    """Pololu's CRC-7 (polynomial 0x91, bit-reversed) over a command packet: with the Maestro's
    "Enable CRC" on, every packet ends with it, and one whose CRC is wrong is dropped (and flagged)."""
    crc = 0
    for byte in message:
        crc ^= byte
        for _ in range(8):
            crc = (crc ^ 0x91) >> 1 if crc & 1 else crc >> 1
    return crc


def quarter_us(us: float) -> int:
    q = int(round(us * 4))
    if not 0 <= q <= MAX_QUARTER_US:
        raise ValueError(f"{us} µs is outside what a Maestro target can hold (0–4095.75 µs)")
    return q


def seven_bit(value: int) -> bytes:
    """Two data bytes, low 7 bits first."""
    return bytes((value & 0x7F, (value >> 7) & 0x7F))


def set_target(channel: int, us: float) -> bytes:
    return bytes((SET_TARGET, channel)) + seven_bit(quarter_us(us))


def set_multiple_targets(first: int, values: list[float]) -> bytes:
    out = bytearray((SET_MULTIPLE_TARGETS, len(values), first))
    for us in values:
        out += seven_bit(quarter_us(us))
    return bytes(out)


def set_speed(channel: int, us_per_s: float) -> bytes:
    """0 = no limit. Rounded down (never faster than asked), at least 1 unit when limited."""
    units = 0 if us_per_s <= 0 else max(1, min(MAX_QUARTER_US, math.floor(us_per_s / SPEED_UNIT)))
    return bytes((SET_SPEED, channel)) + seven_bit(units)


def set_acceleration(channel: int, us_per_s2: float) -> bytes:
    units = 0 if us_per_s2 <= 0 else max(1, min(255, math.floor(us_per_s2 / ACCEL_UNIT)))
    return bytes((SET_ACCELERATION, channel)) + seven_bit(units)


def pololu(command: bytes, device_number: int) -> bytes:
    """The same command in the Pololu protocol: 0xAA, device, command & 0x7F, data."""
    return bytes((POLOLU_START, device_number, command[0] & 0x7F)) + command[1:]


class MaestroBackend(SerialBackend):
    name = "maestro"
    #: --state too: the rig keeps the targets it sent in that file's folder (targets.json)
    takes = ("port", "baud", "device_number", "state")
    readback_tolerance_us = 0.5  # quarter-µs targets and positions
    error_names = ERROR_BITS
    range_hint = ("a Maestro clamps every target to its channel's Min and Max (factory 992–2000 µs): "
                  "widen them in Maestro Control Center, Channel Settings")

    def __init__(self, port: str, channels: int = 12, baud: int = 115200, device_number: int | None = None,
                 crc: bool = False):
        if channels not in (6, 12, 18, 24):
            raise ValueError(f"a Maestro has 6, 12, 18 or 24 channels, not {channels}")
        if device_number is not None and not 0 <= device_number <= 127:
            raise ValueError(f"--device-number must be 0–127, got {device_number}")
        super().__init__(port, channels, baud)
        self.device_number = device_number
        self.crc = bool(crc)  # every packet ends with its CRC-7 (the Maestro's "Enable CRC")

    @classmethod
    def from_options(cls, profile, port=None, baud=None, device_number=None, state=None) -> "MaestroBackend":
        """``--port`` (needed), ``--baud`` (default: the profile's controller.baud),
        ``--device-number`` (the Pololu protocol); the profile's channel count."""
        refuse_options(cls, cls.name, dict(port=port, baud=baud, device_number=device_number, state=state))
        c = profile.controller
        return construct(cls, cls.name, port=require_port(cls.name, port), channels=c.channel_count,
                         baud=baud or c.baudrate, device_number=device_number, crc=bool(c.crc))

    @property
    def protocol(self) -> str:
        text = "compact" if self.device_number is None else f"Pololu protocol, device {self.device_number}"
        return text + (", CRC-7" if self.crc else "")

    def _packet(self, command: bytes) -> bytes:
        """A command as it goes on the line: in the Pololu protocol if a device number is set,
        with its CRC-7 byte if CRC is on."""
        if self.device_number is not None:
            command = pololu(command, self.device_number)
        return command + bytes((crc7(command),)) if self.crc else command

    def _send(self, command: bytes, what: str) -> None:
        write_all(self.port, self._packet(command), what)

    def _ask_for(self, command: bytes, count: int, what: str) -> bytes:
        return self._exchange(self._packet(command), count, what)

    # the liveness question that does not wait (Backend.ask): Get Errors
    def _question(self, channels: list[int]) -> tuple[bytes, int, str]:
        return self._packet(bytes((GET_ERRORS,))), 2, "Get Errors"

    def _reply(self, data: bytes, query: bytes, channels: list[int], what: str) -> dict[int, float | None]:
        if is_echo(data, query):
            raise EchoError(echo_message(self.url, what, data))
        self._raise_errors(self._error_bits(data))
        return {}

    def _error_bits(self, data: bytes) -> int:
        lo, hi = data
        value = lo | (hi << 8)
        if value >> 9:  # the Maestro defines bits 0–8 only
            raise DeviceError(f"{self.url}: garbled answer to Get Errors: {lo:02X} {hi:02X}")
        return value

    def _raise_errors(self, bits: int) -> None:
        if bits:
            raise DeviceError(
                f"{self.url}: the Maestro reports {decode_errors(bits)} (0x{bits:04X}); on any error a Maestro "
                "sends its servos home, which is \"off\" unless set otherwise: the servos are limp"
            )

    def connect(self) -> str:
        self.open()
        try:
            self.port.reset_input_buffer()
            errors = self.errors()  # any Maestro answers Get Errors (an echo is caught here)
        except EchoError:
            self._drop_port()
            raise
        except DeviceTimeout:
            self._drop_port()
            device = ("; --device-number N speaks the Pololu protocol to device N" if self.device_number is None
                      else f": is {self.device_number} the board's device number? Maestro Control Center, Serial Settings")
            raise DeviceTimeout(
                f"{self.url}: no Maestro answered Get Errors within {READ_TIMEOUT:g} s ({self.protocol}, {self.baud} baud{device}). "
                f"Is it the Maestro's command port (the first of its two)? {SERIAL_MODE_HINT}; "
                + ("with CRC on (controller.crc), is Enable CRC on in its Serial Settings too?" if self.crc else
                   "if its Serial Settings have Enable CRC on, set controller.crc: true in the profile")
            ) from None
        except DeviceError as exc:
            self._drop_port()
            raise DeviceError(f"{exc} — no Maestro answered Get Errors on {self.url} ({self.protocol}, {self.baud} baud)") from None
        self.connected = True
        state = "no errors" if errors == 0 else f"errors it had (now cleared): {decode_errors(errors)}"
        return f"Pololu Maestro on {self.url}: {self.channels} channels, {self.protocol}, {self.baud} baud, {state}"

    def check(self) -> None:
        """Get Errors, answered in time and zero; else stop: any error has sent the servos home
        (unless the reply came shifted by an unexpected byte: then that is what is said)."""
        self._taken(self._get_errors(), b"", [], "Get Errors")

    def set_targets(self, targets: dict[int, float], duration: float | None = None) -> None:
        # Contiguous runs go out as Set Multiple Targets on a Mini Maestro (12+ channels).
        items = sorted(targets.items())
        for ch, us in items:  # all or nothing: check the whole frame before a byte goes out
            self._check_channel(ch)
            if not (isinstance(us, (int, float)) and math.isfinite(us) and 0 <= us * 4 <= MAX_QUARTER_US):
                raise DeviceError(f"channel {ch}: {us} µs is not a pulse a Maestro can give (0–4095.75 µs)")
        run: list[tuple[int, float]] = []

        def flush() -> None:
            if not run:
                return
            if len(run) > 1 and self.channels >= 12:
                self._send(set_multiple_targets(run[0][0], [us for _, us in run]), f"targets for channels {run[0][0]}–{run[-1][0]}")
            else:
                for ch, us in run:
                    self._send(set_target(ch, us), f"a target for channel {ch}")
            run.clear()

        for ch, us in items:
            if run and ch != run[-1][0] + 1:
                flush()
            run.append((ch, us))
        flush()

    def set_speed(self, channel: int, us_per_s: float) -> None:
        self._check_channel(channel)
        self._send(set_speed(channel, us_per_s), f"a speed for channel {channel}")

    def set_acceleration(self, channel: int, us_per_s2: float) -> None:
        self._check_channel(channel)
        self._send(set_acceleration(channel, us_per_s2), f"an acceleration for channel {channel}")

    def positions(self, channels: Iterable[int]) -> dict[int, float | None]:
        out: dict[int, float | None] = {}
        for ch in channels:
            self._check_channel(ch)
            try:
                lo, hi = self._ask_for(bytes((GET_POSITION, ch)), 2, f"Get Position for channel {ch}")
            except DeviceTimeout:
                if not out or ch not in (6, 12, 18):  # channel N is the first a board of N has not
                    raise
                raise DeviceTimeout(
                    f"{self.url}: no answer to Get Position for channel {ch}, where channels {min(out)}–{ch - 1} "
                    f"answered: a Maestro says nothing of a channel it does not have — is it a {ch}-channel board, "
                    f"where the profile says {self.channels} (controller.channels)?") from None
            q = lo | (hi << 8)
            if q > MAX_QUARTER_US:
                raise DeviceError(f"{self.url}: garbled answer to Get Position for channel {ch}: {lo:02X} {hi:02X}")
            out[ch] = None if q == 0 else q / 4.0
        return out

    def moving(self) -> bool:
        (state,) = self._ask_for(bytes((GET_MOVING_STATE,)), 1, "Get Moving State")
        if state not in (0, 1):
            raise DeviceError(f"{self.url}: garbled answer to Get Moving State: {state:02X}")
        return state == 1

    def errors(self) -> int:
        data = self._get_errors()
        try:
            return self._error_bits(data)
        except DeviceError:
            self._shifted(data, "Get Errors")
            raise

    def _get_errors(self) -> bytes:
        """Get Errors' two bytes, asked once (asking clears them); a reply that came shifted is an
        error naming the unexpected byte — or, when its bytes are no error bits at all, garbled."""
        try:
            return self._exchange(self._packet(bytes((GET_ERRORS,))), 2, "Get Errors", again=False)
        except Shifted as exc:
            self._error_bits(exc.data)  # garbled (bits a Maestro does not have): said so
            raise

    def home(self) -> None:
        self._send(bytes((GO_HOME,)), "Go Home")

    def _check_channel(self, ch: int) -> None:
        if not 0 <= ch < self.channels:
            raise DeviceError(f"channel {ch} does not exist on a {self.channels}-channel Maestro")
