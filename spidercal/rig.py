"""The robot on the bench: a profile, a backend and the safety gate between them.

:class:`Rig` is what jog, record, calibrate, stand, home and relax drive. It
knows where each servo was last commanded (in q), plans every move through the
:class:`~spidercal.safety.SafetyGate` and streams it at ``gait.rate_hz``.

Bring-up rules, all here:

- the first move after connecting runs at ``FIRST_MOVE_SPEED`` (0.5 rad/s) with
  the controller's own speed limit set as a backstop;
- servos that are off are powered up **one at a time**, each straight at its
  target (a controller cannot know where an unpowered servo stands, so the
  first pulse is a jump), with a pause between them;
- Ctrl-C (KeyboardInterrupt) stops streaming at once: the servos **hold** the
  last frame sent (they stay powered); ``relax`` turns pulses off;
- a communication error mid-move stops and propagates (exit 3); nothing here
  writes the profile.
"""

from __future__ import annotations

import time
from typing import Callable, Iterable

from .backends.base import Backend
from .errors import Refused
from .kinematics import JOINTS, LEGS
from .profile.model import Profile
from .safety import FIRST_MOVE_SPEED, SafetyGate, Servo

ALL_SERVOS: list[Servo] = [(leg, j) for leg in LEGS for j in JOINTS]
POWER_UP_PAUSE = 0.25  # s between servos coming on


class Rig:
    def __init__(
        self,
        profile: Profile,
        backend: Backend,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        realtime: bool = True,
    ):
        self.profile = profile
        self.backend = backend
        self.gate = SafetyGate(profile)
        self.clock = clock
        self.sleep = sleep
        self.realtime = realtime
        self.commanded: dict[Servo, float | None] = {s: None for s in ALL_SERVOS}
        self.first_move = True
        self.identity = ""
        self.on_frame: Callable[[dict[Servo, float]], None] | None = None

    # --- connection ------------------------------------------------------
    def connect(self) -> str:
        self.identity = self.backend.connect()
        self.read_back()
        return self.identity

    def close(self) -> None:
        self.backend.close()

    def __enter__(self) -> "Rig":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def read_back(self, servos: Iterable[Servo] | None = None) -> dict[Servo, float | None]:
        """Ask the controller what each servo outputs now; update what we believe (q)."""
        servos = list(servos or ALL_SERVOS)
        by_channel = {self.gate.joints[s].channel: s for s in servos}
        found = self.backend.positions(sorted(by_channel))
        out = {}
        for ch, us in found.items():
            servo = by_channel[ch]
            q = None if us is None else self.gate.joints[servo].q_from_us(us)
            self.commanded[servo] = q
            out[servo] = q
        return out

    def pulse_of(self, servo: Servo) -> float | None:
        return self.backend.positions([self.gate.joints[servo].channel])[self.gate.joints[servo].channel]

    def recalibrate(self, profile: Profile) -> None:
        """Take a changed calibration: each servo keeps its pulse, so its q is re-read."""
        old = self.gate
        self.profile = profile
        self.gate = SafetyGate(profile)
        for servo, q in self.commanded.items():
            if q is not None:
                self.commanded[servo] = self.gate.joints[servo].q_from_us(old.joints[servo].us(q))

    # --- motion ----------------------------------------------------------
    def move(
        self,
        target: dict[Servo, float],
        speed_limit: float | None = None,
        recording_limits: bool = False,
    ) -> int:
        """Move servos to joint angles ``target`` (rad); returns the frames sent.

        Everything is checked before the first byte goes out.
        """
        if self.first_move:
            speed_limit = FIRST_MOVE_SPEED if speed_limit is None else min(speed_limit, FIRST_MOVE_SPEED)
        # servos that are off come on one at a time, straight at their target
        off = [s for s in target if self.commanded.get(s) is None]
        for servo in target:
            self.gate.check_target(servo, target[servo], recording_limits)
        running = {s: q for s, q in target.items() if s not in off}
        start = {s: self.commanded[s] for s in running}
        frames = self.gate.plan(start, running, speed_limit, recording_limits) if running else []
        self._set_speed_backstop(target, speed_limit)
        for servo in off:
            self._send({servo: target[servo]})
            self.commanded[servo] = target[servo]
            if self.realtime:
                self.sleep(POWER_UP_PAUSE)
        self._stream(frames)
        self.first_move = False
        return len(frames) + len(off)

    def _set_speed_backstop(self, servos: Iterable[Servo], speed_limit: float | None) -> None:
        """The controller's own speed limit, so that even a lost frame cannot race."""
        for servo in servos:
            spec = self.gate.joints[servo]
            us_per_s = self.gate.speed_for(servo, speed_limit) * spec.us_per_rad
            self.backend.set_speed(spec.channel, us_per_s)

    def _send(self, frame: dict[Servo, float]) -> None:
        self.backend.set_targets(self.gate.pulses(frame))
        if self.on_frame is not None:
            self.on_frame(frame)

    def _stream(self, frames: list[dict[Servo, float]]) -> None:
        period = 1.0 / self.gate.rate_hz
        t0 = self.clock()
        for k, frame in enumerate(frames):
            if self.realtime:
                due = t0 + k * period
                wait = due - self.clock()
                if wait > 0:
                    self.sleep(wait)
            self._send(frame)
            for servo, q in frame.items():
                self.commanded[servo] = q

    def stream(self, q_ticks, progress: Callable[[int], None] | None = None) -> None:
        """Send precomputed frames (``q_ticks``: (T, 4, 3) rad, legs × joints) at ``rate_hz``.

        The whole sequence is checked first — limits, pulses, and speed from where
        the servos are now — and every frame goes through the gate again on its way.
        """
        frames = [
            {(leg, j): float(q_ticks[t, i, j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS}
            for t in range(len(q_ticks))
        ]
        if not frames:
            return
        start = {s: q for s, q in self.commanded.items() if q is not None}
        if len(start) != len(ALL_SERVOS):
            raise Refused("some servos are off: stand first (spidercal stand), then walk; nothing moved")
        for servo, q in frames[0].items():
            self.gate.check_target(servo, q)
        self.gate.check_frames(frames, start)
        self._set_speed_backstop(ALL_SERVOS, None)
        period = 1.0 / self.gate.rate_hz
        t0 = self.clock()
        for k, frame in enumerate(frames):
            if self.realtime:
                wait = t0 + k * period - self.clock()
                if wait > 0:
                    self.sleep(wait)
            self._send(frame)
            self.commanded.update(frame)
            if progress is not None:
                progress(k)

    def relax(self, servos: Iterable[Servo] | None = None) -> None:
        """Pulses off: the servos go limp (nothing is checked: off is always safe)."""
        servos = list(servos or ALL_SERVOS)
        self.backend.relax(sorted(self.gate.joints[s].channel for s in servos))
        for servo in servos:
            self.commanded[servo] = None
