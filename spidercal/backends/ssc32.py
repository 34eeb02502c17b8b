"""Lynxmotion SSC-32 / SSC-32U: ASCII commands, each ending with a carriage return.

- group move ``#<ch>P<µs>[S<µs/s>]…[T<ms>]\\r``, e.g. ``#5P1600#10P750T2500\\r``;
  all servos of a group arrive together; 500–2500 µs; ``P0`` turns pulses off;
- ``Q\\r`` → ``.`` when the move is done, ``+`` while moving;
- ``QP <ch>\\r`` → one byte, the pulse width / 10 µs; several in one line;
- ``VER\\r`` → the firmware's version text; ``STOP <ch>\\r``.
"""

from __future__ import annotations

from typing import Iterable

from ..errors import DeviceError, DeviceTimeout
from .base import construct, refuse_options
from .serialport import EchoError, SerialBackend, echo_message, is_echo, require_port, shown, write_all

MIN_US, MAX_US = 500, 2500
MAX_TIME_MS = 65535  # the longest T a group move can carry
LINE_USE = 0.8  # of the line's bytes a tick may fill, frame and read-back together
QP_BYTES = 4  # "QP11": one channel's share of a read-back question (spaces are not needed)


def group_move(targets: dict[int, float], speeds: dict[int, float] | None = None, duration: float | None = None) -> bytes:
    """``#<ch>P<µs>[S<µs/s>]…[T<ms>]\\r`` for a frame (0 µs = pulses off)."""
    speeds = speeds or {}
    parts = []
    for ch, us in sorted(targets.items()):
        pw = int(round(us))
        if pw != 0 and not MIN_US <= pw <= MAX_US:
            raise ValueError(f"{us} µs is outside the SSC-32's {MIN_US}–{MAX_US} µs")
        text = f"#{ch}P{pw}"
        if pw and speeds.get(ch):
            text += f"S{max(1, int(speeds[ch]))}"
        parts.append(text)
    if duration is not None and duration > 0:
        ms = int(round(duration * 1000))
        if ms > MAX_TIME_MS:
            raise ValueError(f"a group move of {duration:g} s is longer than the SSC-32's T can time (65.535 s)")
        parts.append(f"T{ms}")
    return ("".join(parts) + "\r").encode("ascii")


class Ssc32Backend(SerialBackend):
    name = "ssc32"
    #: --state too: the rig keeps the targets it sent in that file's folder (targets.json)
    takes = ("port", "baud", "state")
    readback_tolerance_us = 6.0  # QP answers the pulse in 10 µs steps
    line_checked = False  # plain ASCII, no checksum: what arrived is read back (QP)
    silence_hint = ("it answered before, and an SSC-32 answers nothing to a command it cannot read: the serial line "
                    "may be losing or changing bytes (check the cable, its ground and the baud rate); stopped")
    range_hint = "an SSC-32 gives 500–2500 µs only: controller.min_us/max_us in the profile must lie within it"

    def __init__(self, port: str, channels: int = 32, baud: int = 9600):
        if baud not in (9600, 38400, 115200):
            raise ValueError(f"the SSC-32 runs at 9600, 38400 or 115200 baud, not {baud}")
        super().__init__(port, channels, baud)
        self.speeds: dict[int, float] = {}
        self.version = ""
        self._frame_bytes = 0  # the last group move's length
    @classmethod
    def from_options(cls, profile, port=None, baud=None, device_number=None, state=None) -> "Ssc32Backend":
        """``--port`` (needed), ``--baud`` (default: the profile's controller.baud when the
        profile's controller is an SSC-32, else the board's factory 9600); all 32 channels."""
        refuse_options(cls, cls.name, dict(port=port, baud=baud, device_number=device_number, state=state))
        c = profile.controller
        return construct(cls, cls.name, port=require_port(cls.name, port), channels=32,
                         baud=baud or (c.baudrate if c.type == "ssc32" else 9600))

    def connect(self) -> str:
        self.open()
        try:
            self.port.reset_input_buffer()
            write_all(self.port, b"VER\r", "VER")
            reply = self.port.read_until(b"\r", 64)
        except DeviceError:
            self._drop_port()
            raise
        text = reply.rstrip(b"\r\n").decode("ascii", "replace").strip()
        if is_echo(reply, b"VER\r"):
            self._drop_port()
            raise EchoError(echo_message(self.url, "VER", reply))
        if not reply.endswith(b"\r") or not text or not text.isprintable():
            self._drop_port()
            raise DeviceTimeout(f"{self.url}: no SSC-32 answered VER ({self.baud} baud): got {shown(reply)}")
        self.version = text
        self.connected = True
        return f"Lynxmotion SSC-32 on {self.url}: {text}, {self.baud} baud"

    def set_targets(self, targets: dict[int, float], duration: float | None = None) -> None:
        for ch in targets:
            self._check_channel(ch)
        if targets:
            try:
                frame = group_move(targets, self.speeds, duration)
            except ValueError as exc:
                raise DeviceError(f"{self.url}: {exc}") from None
            write_all(self.port, frame, "a group move")
            self._frame_bytes = len(frame)

    def readback_room(self, period: float) -> int:
        """How many channels one tick's read-back may ask for: what is left of the line (at
        LINE_USE of its bytes) after the last group move, at least one."""
        free = self.baud / 10.0 * period * LINE_USE - self._frame_bytes - 1
        return max(1, int(free // QP_BYTES))

    def _asked_channels(self, channels: list[int]) -> list[int]:
        for ch in channels:
            self._check_channel(ch)
        return channels

    def _question(self, channels: list[int]) -> tuple[bytes, int, str]:
        if not channels:
            return b"Q\r", 1, "Q"
        return ("".join(f"QP{ch}" for ch in channels) + "\r").encode("ascii"), len(channels), "QP"

    def _reply(self, data: bytes, query: bytes, channels: list[int], what: str) -> dict[int, float | None]:
        if is_echo(data, query):
            raise EchoError(echo_message(self.url, what, data))
        if not channels:
            if data not in (b".", b"+"):
                raise DeviceError(f"{self.url}: garbled answer to Q: {shown(data)} (expected . or +)")
            return {}
        return self._pulses(data, channels)

    def _pulses(self, data: bytes, channels: list[int]) -> dict[int, float | None]:
        bad = [b for b in data if b and not MIN_US // 10 <= b <= MAX_US // 10]
        if bad:
            raise DeviceError(f"{self.url}: garbled answer to QP: {data.hex(' ')} (a pulse is 0 or 50–250 tens of µs)")
        return {ch: (None if b == 0 else b * 10.0) for ch, b in zip(channels, data)}

    def set_speed(self, channel: int, us_per_s: float) -> None:
        self._check_channel(channel)
        self.speeds[channel] = max(0.0, us_per_s)

    def positions(self, channels: Iterable[int]) -> dict[int, float | None]:
        channels = list(channels)
        for ch in channels:
            self._check_channel(ch)
        if not channels:
            return {}
        sent = (" ".join(f"QP {ch}" for ch in channels) + "\r").encode("ascii")
        return self._pulses(self._exchange(sent, len(channels), "QP"), channels)

    def moving(self) -> bool:
        reply = self._exchange(b"Q\r", 1, "Q")
        if reply not in (b".", b"+"):
            raise DeviceError(f"{self.url}: garbled answer to Q: {shown(reply)} (expected . or +)")
        return reply == b"+"

    def check(self) -> None:
        """``Q`` answered in time with "." or "+" (the SSC-32 has no error register)."""
        self.moving()

    def _check_channel(self, ch: int) -> None:
        if not 0 <= ch < self.channels:
            raise DeviceError(f"channel {ch} does not exist on a {self.channels}-channel SSC-32")
