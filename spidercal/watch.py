"""Watching the controller while frames stream: questions that never hold up a frame, and
answers checked against what was sent.

Every tick, before the rig sends a frame, :class:`Watch` takes the answer to the question
asked behind the last one (:meth:`~spidercal.backends.base.Backend.answer`) and checks it;
after the frame, it

- asks the next question right behind the frame (:meth:`~spidercal.backends.base.Backend.ask`):
  how the controller is, every ``POLL_PERIOD`` — and, on a line that carries no checksum (an
  SSC-32: :attr:`~spidercal.backends.base.Backend.line_checked` False), where its pulses are,
  every tick, as many channels as the line has room for beside the frames, round robin.

**A pulse read back must be one that was sent.** Right behind frame k the controller has just
taken it, so a channel's pulse lies between the targets of the last few frames (k−2 … k: each
frame's change is within the servo's speed, which the controller's own limit enforces). A
reading outside that span, by more than the controller's resolution, is a command the line
lost or changed — ``#5P1451S4163`` arriving as ``#5P14514163`` — and the stream stops
(:class:`LineFault`, exit 3) at the tick after the controller took it: a line without a
checksum cannot keep the first wrong command from running, only the second.

**A late answer stops the stream.** An answer that has not come :data:`REPLY_LIMIT` after its
question stops it too (:class:`~spidercal.errors.DeviceTimeout`, exit 3): a controller that
slow is not one to walk on. A liveness answer may take a few ticks while frames go on; a
read-back answer is waited for before the next frame (the motion slips), so that no frame goes
out behind one not verified. Either way frames keep a period apart: a slow reply can never
bunch them into a burst.

Without real time (``blocking``: frames sent as fast as they go) each answer is waited for at
the tick it is due, and a pulse may be anywhere between the targets sent since the stream
began (the servos lag behind frames that do not wait for them): wild pulses are caught, small
ones only when the move is read back at its end.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Callable

from .errors import DeviceError, DeviceTimeout

REPLY_LIMIT = 0.1  # s a streaming controller may take to answer (5 ticks at 50 Hz)
SPAN = 3  # frames whose targets a pulse read back may lie between (this one and the two before)


class LineFault(DeviceError):
    """A pulse the controller outputs that was never sent: the line lost or changed a command."""


class Watch:
    """The questions and checks of one stream (see the module's docstring)."""

    def __init__(self, backend, names: dict[int, str], period: float, clock: Callable[[], float],
                 poll_period: float, blocking: bool = False, before: dict[int, float] | None = None):
        self.backend = backend
        self.names = names  # channel → "RF.2", for messages
        self.period = period
        self.clock = clock
        self.poll_period = poll_period
        self.blocking = blocking
        self.readback = not backend.line_checked
        # channel → the targets of the last SPAN frames (µs), from what was sent before the stream
        self.sent: dict[int, deque] = {}
        for ch, us in (before or {}).items():
            if us:
                self._remember(ch, us)
        self._asked_at: float | None = None
        self._frames = 0  # frames gone out
        self._asked_behind = -1  # … and the one the last question went out behind
        self._span: dict[int, tuple[float, float, float]] = {}  # channel asked → (low, high, last sent)
        self._next = clock()  # when the next liveness question is due
        self._turn = 0  # round robin over the channels read back

    def ready(self, budget: float = 0.0) -> None:
        """Before a frame goes out: the answer to the last question taken and checked, waited for
        (on the port) at most ``budget`` s — the time left before the frame is due: a wait that
        costs no time. On a line that carries no checksum the frame waits for it longer, up to
        REPLY_LIMIT after the question (the motion slips, it never bursts), so that no frame goes
        out behind one not verified; elsewhere an answer may take a few ticks (never past
        REPLY_LIMIT) while frames go on."""
        if self._asked_at is None:
            return
        if self.blocking:
            self._check(self.backend.answer(wait=None))
            return
        # (answers take real time, whatever the rig's clock says: the reply's deadline is kept in it)
        got = self.backend.answer()
        if got is None:
            left = REPLY_LIMIT - (time.monotonic() - self._asked_at)
            wait = left if self.readback else min(budget, left)
            if wait > 0:
                got = self.backend.answer(wait=wait)
        if got is not None:
            self._check(got)
            return
        late = time.monotonic() - self._asked_at
        if late > REPLY_LIMIT or self.readback:
            what = "the pulses it was asked for" if self._span else "how it is"
            raise DeviceTimeout(
                f"{self._url()}: the controller has not answered {what} {late * 1e3:.0f} ms after it was asked; "
                f"streaming at {1 / self.period:g} Hz needs an answer within {REPLY_LIMIT * 1e3:.0f} ms — a slow line or "
                "a busy controller, or a question the line lost (an SSC-32 answers nothing to a command it cannot "
                "read): stopped, the servos hold the last frame sent")

    def frame(self, pulses: dict[int, float]) -> None:
        """A frame just went out (µs per channel): the next question, right behind it."""
        for ch, us in pulses.items():
            self._remember(ch, us)
        self._frames += 1
        if self._asked_at is not None:
            return  # one question at a time: the last is still on its way
        now = self.clock()
        if not (self.readback or now >= self._next):
            return
        self._ask(self._pick() if self.readback else [])
        if now >= self._next:
            self._next = now + self.poll_period

    def _remember(self, ch: int, us: float) -> None:
        """``us`` sent to ``ch``: the last SPAN targets kept (without real time, every target since
        the stream began: kept as the lowest, the highest and the last); off forgets them."""
        recent = self.sent.setdefault(ch, deque(maxlen=SPAN))
        if not us:
            recent.clear()  # off: nothing before counts, and an off channel is not read back
            return
        us = float(us)
        if self.blocking and recent:
            low, high, _ = recent
            recent.clear()
            recent.extend((min(low, us), max(high, us), us))
        elif self.blocking:
            recent.extend((us, us, us))
        else:
            recent.append(us)

    def _ask(self, channels: list[int]) -> None:
        self._span = {}
        for ch in channels:
            recent = self.sent[ch]
            self._span[ch] = (min(recent), max(recent), recent[-1])  # (blocking: lowest, highest, last)
        self.backend.ask(channels)
        self._asked_at = time.monotonic()
        self._asked_behind = self._frames

    def finish(self) -> None:
        """The stream ended: the controller's answer to a question asked behind the last frame,
        waited for and checked (asked now, if the last question went out before it)."""
        if self._asked_at is not None:
            self._check(self.backend.answer(wait=None))
        if self._frames and self._asked_behind != self._frames:
            self._ask(self._pick() if self.readback else [])
            self._check(self.backend.answer(wait=None))

    def _pick(self) -> list[int]:
        """The channels this tick reads back: as many as the line has room for, round robin."""
        channels = sorted(ch for ch, recent in self.sent.items() if recent)
        if not channels:
            return []
        room = max(1, min(len(channels), self.backend.readback_room(self.period)))
        start = self._turn % len(channels)
        self._turn = start + room
        return [channels[(start + i) % len(channels)] for i in range(room)]

    def _check(self, got: dict) -> None:
        self._asked_at = None
        tolerance = self.backend.readback_tolerance_us
        for ch, (low, high, last) in self._span.items():
            us = got.get(ch)
            if us is not None and low - tolerance <= us <= high + tolerance:
                continue
            extra = self.backend.stray_after()
            if extra:
                raise DeviceError(f"{self._url()}: the read-back came with {len(extra)} byte(s) more than it has: an "
                                  "unexpected byte on the line (noise? a reset?) shifted it; stopped")
            held = "no pulses (off)" if us is None else f"{us:.0f} µs"
            over = "since the stream began" if self.blocking else f"over the last {SPAN} frames"
            span = f"{last:.0f} µs" if high - low < 0.5 else f"{low:.0f}–{high:.0f} µs {over}"
            raise LineFault(
                f"{self.names.get(ch, f'channel {ch}')} (channel {ch}): the controller outputs {held}, but it was sent "
                f"{span}: the serial line lost or changed a command (this controller's commands carry no checksum) — check "
                "the cable, its ground and the baud rate; stopped, the servos hold what the controller has")
        self._span = {}

    def _url(self) -> str:
        return self.backend.where or self.backend.name or type(self.backend).__name__
