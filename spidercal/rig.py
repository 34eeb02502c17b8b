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
  writes the profile;
- **a reading is data, not truth**: a position read from the controller that lies
  outside the joint's limits (or its nominal travel, while recording limits), or
  that disagrees with the target the controller was last sent (remembered between
  commands), is not used as a ramp's start. Such a servo is *unknown*: its move is
  one target, paced by the controller's own speed limit set to the first-move speed
  — whatever the servo's real position, no pulse past a limit leaves and nothing
  turns faster than that. :attr:`Rig.notes` says so;
- **liveness**: while frames stream the controller is asked how it is
  (:meth:`Backend.check`) behind every frame, and after every servo powered up; no answer
  or an error stops the stream (exit 3);
- **readback**: :meth:`Rig.verify` reads the pulses back after a move and says
  where they differ from the targets, and why;
- **a line without a checksum** (an SSC-32): every servo powered up is read back at once,
  every stream reads pulses back as it goes (:mod:`spidercal.watch`), every move is read back
  when it ends; a pulse that is not one sent stops with :class:`~spidercal.watch.LineFault`
  (exit 3) — "all in place" is said only of pulses read back;
- **time**: frames leave a period apart (never closer than ``MIN_GAP`` of one); a frame that
  is late (the machine was busy) goes when it can and the ones after keep a period from it — the motion slips, it never
  catches up in a burst (:attr:`Rig.slips` counts them). Questions to the controller never hold
  up a frame (:class:`~spidercal.watch.Watch`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from . import clock as clocks
from .backends.base import Backend
from .errors import Refused
from .fileio import atomic_write, locked
from .kinematics import JOINTS, LEGS
from .profile.model import Profile
from .safety import FIRST_MOVE_SPEED, JointSpec, SafetyGate, Servo
from .untrusted import read_regular
from .watch import LineFault, Watch

ALL_SERVOS: list[Servo] = [(leg, j) for leg in LEGS for j in JOINTS]
POWER_UP_PAUSE = 0.25  # s between servos coming on
POLL_PERIOD = 0.25  # s: the controller is checked at least this often while it paces a move itself (streams: every frame)
SETTLE_TIME = 0.5  # s a move's pulses may take, beyond the move itself, to read back at their targets
READBACK_POLL = 0.02  # s between readings while waiting for them to settle
#: of a period, the least time between two frames: a frame a little late (a sleep that overslept)
#: is made up for over the next ones, never by sending two frames closer than this
MIN_GAP = 0.95


@dataclass(frozen=True)
class Mismatch:
    """A servo whose read-back pulse is not the target it was sent."""

    servo: Servo
    target_us: float
    read_us: float | None
    why: str

    def __str__(self) -> str:
        read = "off" if self.read_us is None else f"{self.read_us:.1f} µs"
        return f"{self.servo[0]}.{self.servo[1]}: sent {self.target_us:.1f} µs, the controller holds {read}: {self.why}"


class TargetMemory:
    """The pulses a controller was last sent, kept between commands (a JSON file in the state
    folder), so that the next command can tell a reading that disagrees with them."""

    def __init__(self, path: Path | None, key: str):
        self.path, self.key = path, key

    def load(self) -> dict[int, float]:
        if self.path is None or not self.path.exists():
            return {}
        try:
            doc = json.loads(read_regular(self.path, 1_000_000).decode("utf-8"))
            return {int(ch): float(us) for ch, us in doc.get(self.key, {}).items() if math.isfinite(float(us))}
        except (OSError, ValueError, TypeError, AttributeError):
            return {}  # a memory that cannot be read is no memory: readings are then checked by limits only

    def save(self, targets: dict[int, float]) -> None:
        if self.path is None:
            return
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with locked(self.path):  # other controllers' entries, saved meanwhile, stay
                try:
                    doc = json.loads(self.path.read_text(encoding="utf-8")) if self.path.exists() else {}
                except ValueError:
                    doc = {}
                if not isinstance(doc, dict):
                    doc = {}
                doc[self.key] = {str(ch): us for ch, us in sorted(targets.items()) if us}
                atomic_write(self.path, (json.dumps(doc, indent=1) + "\n").encode("utf-8"))
        except OSError:
            pass  # the memory is a help, not a duty: the next command checks readings by limits


class Rig:
    def __init__(
        self,
        profile: Profile,
        backend: Backend,
        clock: Callable[[], float] | None = None,
        sleep: Callable[[float], None] | None = None,
        realtime: bool = True,
        memory: Path | None = None,
        memory_key: str | None = None,
    ):
        self.profile = profile
        self.backend = backend
        self.gate = SafetyGate(profile)
        # pacing, power-up pauses, readback waits and liveness checks all go by this clock:
        # real time unless given (tests put in one whose sleeps pass at once: spidercal.clock)
        source = clocks.default()
        self.clock = clock or source.now
        self.sleep = sleep or source.sleep
        self.realtime = realtime
        self.commanded: dict[Servo, float | None] = {s: None for s in ALL_SERVOS}
        self.readings: dict[Servo, float | None] = {}  # µs, as last read from the controller
        self.sent: dict[int, float] = {}  # channel → µs last sent, this command or (memory) before
        self.unknown: set[Servo] = set()  # pulsing, but where is not known
        self.doubts: dict[Servo, str] = {}  # why, for each unknown servo
        self.notes: list[str] = []  # what the readings said that was not believed
        self.memory = TargetMemory(memory, memory_key or backend.name) if memory is not None else None
        self.first_move = True
        self.identity = ""
        self.on_frame: Callable[[dict[Servo, float]], None] | None = None
        self._last_check = 0.0
        self.slips = 0  # frames of a stream sent late, the motion slipping (never caught up)
        self._live: Watch | None = None

    # --- what callers need of the gate -----------------------------------------
    def spec(self, servo: Servo) -> JointSpec:
        """``servo``'s rules and calibration chain: channel, limits, speed, q ↔ µs."""
        return self.gate.joints[servo]

    def target_of_pulse(self, servo: Servo, us: float, recording_limits: bool = False) -> float:
        """The joint angle a raw pulse ``us`` means for ``servo``, checked as any target is
        (:class:`~spidercal.errors.Refused` past a limit, or past the travel while recording)."""
        return self.gate.check_pulse(servo, us, recording_limits)

    # --- connection ------------------------------------------------------
    def connect(self) -> str:
        self.identity = self.backend.connect()
        if self.memory is not None:
            self.sent = self.memory.load()
        self.read_back()
        return self.identity

    def close(self) -> None:
        try:
            if self.memory is not None and self.backend.connected:
                self.memory.save(self.sent)
        finally:
            self.backend.close()

    def __enter__(self) -> "Rig":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def read_back(self, servos: Iterable[Servo] | None = None) -> dict[Servo, float | None]:
        """Ask the controller what each servo outputs now; update what we believe (q).

        A reading outside the servo's nominal travel or the controller's pulse range, or
        one that disagrees with the pulse last sent while nothing moves, is not believed:
        the servo is :attr:`unknown` and a note says why.
        """
        servos = list(servos or ALL_SERVOS)
        by_channel = {self.gate.joints[s].channel: s for s in servos}
        found = self.backend.positions(sorted(by_channel))
        still = None
        out = {}
        for ch, us in found.items():
            servo = by_channel[ch]
            self.readings[servo] = us
            self.unknown.discard(servo)
            if us is None:
                self.commanded[servo] = None
                self.sent.pop(ch, None)
                out[servo] = None
                continue
            spec = self.gate.joints[servo]
            q = spec.q_from_us(us)
            doubt = self._doubt(servo, us)
            if doubt is None and ch in self.sent and abs(self.sent[ch] - us) > self.backend.readback_tolerance_us:
                if still is None:
                    still = not self.backend.moving()
                if still:
                    doubt = f"it was last sent {self.sent[ch]:.1f} µs and nothing is moving"
            if doubt is not None:
                self._distrust(servo, us, doubt)
            self.commanded[servo] = q
            out[servo] = q
        return out

    def _distrust(self, servo: Servo, us: float, doubt: str) -> None:
        """Mark ``servo`` unknown: its reading ``us`` is not believed, for the reason ``doubt``."""
        self.unknown.add(servo)
        self.doubts[servo] = f"{servo[0]}.{servo[1]} reads {us:.1f} µs, but {doubt}"
        self.notes.append(
            f"{self.doubts[servo]}: the reading is not trusted; "
            f"its move is paced by the controller at {FIRST_MOVE_SPEED:g} rad/s from wherever it is"
        )

    def _doubt(self, servo: Servo, us: float, recording_limits: bool = True) -> str | None:
        """Why a reading cannot be right (None: it can): past the servo's travel, the pulse
        range, or (unless recording limits) the joint's limits."""
        spec = self.gate.joints[servo]
        lo, hi = self.gate.pulse_range
        if not math.isfinite(us) or not lo - 1e-6 <= us <= hi + 1e-6:
            return f"that is outside the controller's {lo:g}–{hi:g} µs"
        if abs(spec.sigma(spec.q_from_us(us))) > spec.travel / 2 + 1e-9:
            return "that is past the servo's nominal travel"
        if not recording_limits:
            q = spec.q_from_us(us)
            if not spec.lower - 1e-9 <= q <= spec.upper + 1e-9:
                a, b = sorted((spec.us(spec.lower), spec.us(spec.upper)))
                return f"that is past its limits ({a:.0f}–{b:.0f} µs)"
        return None

    def powered_off(self, servos: Iterable[Servo]) -> list[Servo]:
        """The ones among ``servos`` that are off: a move powers them up one at a time."""
        return [s for s in servos if self.commanded.get(s) is None]

    def pulse_of(self, servo: Servo) -> float | None:
        """The pulse the servo outputs now, as read (µs; None when off)."""
        ch = self.gate.joints[servo].channel
        us = self.backend.positions([ch])[ch]
        self.readings[servo] = us
        return us

    def verify(self, servos: Iterable[Servo], within: float = SETTLE_TIME) -> list[Mismatch]:
        """Read the servos' pulses back until each is at the target it was sent (within the
        controller's resolution) or ``within`` seconds pass; the ones that are not, and why."""
        want = {}
        for s in servos:
            ch = self.gate.joints[s].channel
            if ch in self.sent:  # sent by this command, or (remembered) by the one before
                want[s] = self.sent[ch]
            elif self.commanded.get(s) is not None:
                want[s] = self.gate.joints[s].us(self.commanded[s])
        servos = list(want)
        if not servos:
            return []
        tolerance = self.backend.readback_tolerance_us
        deadline = self.clock() + within
        while True:
            read = {s: self.pulse_of(s) for s in servos}
            off = {s: us for s, us in read.items() if us is None or abs(us - want[s]) > tolerance}
            if not off or self.clock() >= deadline:
                break
            self._pass(READBACK_POLL)
        if not off:
            return []
        moving = self.backend.moving()
        out = []
        for servo, us in off.items():
            if us is None:
                why = "it is off (no pulses): did the controller reset, or send its servos home?"
            elif moving:
                why = f"still on its way after {within:g} s more than the move's own time (a speed or acceleration set on the controller?)"
            else:
                why = f"it stopped short ({self.backend.range_hint})"
            out.append(Mismatch(servo, want[servo], us, why))
        return out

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
        off = self.powered_off(target)
        for servo in target:
            self.gate.check_target(servo, target[servo], recording_limits)
        # a servo whose reading is past where it may be (for this move) is not ramped from it
        for servo in target:
            us = self.readings.get(servo)
            if servo not in off and servo not in self.unknown and us is not None and self.commanded[servo] == self.gate.joints[servo].q_from_us(us):
                doubt = self._doubt(servo, us, recording_limits)
                if doubt is not None:
                    self._distrust(servo, us, doubt)
        unknown = [s for s in target if s in self.unknown and s not in off]
        running = {s: q for s, q in target.items() if s not in off and s not in unknown}
        start = {s: self.commanded[s] for s in running}
        frames = self.gate.plan(start, running, speed_limit, recording_limits) if running else []
        self._set_speed_backstop(running, speed_limit)
        self._set_speed_backstop(off, speed_limit)
        pace = FIRST_MOVE_SPEED if speed_limit is None else min(speed_limit, FIRST_MOVE_SPEED)
        if unknown:
            self._set_speed_backstop(unknown, pace)
        for servo in off:
            self._send({servo: target[servo]})
            self.commanded[servo] = target[servo]
            if self.realtime:
                self.sleep(POWER_UP_PAUSE)
            if not self.backend.line_checked:
                self._confirm([servo], "powered up")  # a servo off jumps to its first pulse: read it back now
            else:
                self._check(force=True)  # a command the controller found garbled stops the power-up here
        if unknown:
            # one target each; the controller's speed limit paces it from the true position
            self._send({s: target[s] for s in unknown})
            slowest = 0.0
            for servo in unknown:
                spec = self.gate.joints[servo]
                far = max(abs(target[servo] - spec.lower), abs(target[servo] - spec.upper), abs(target[servo] - self.commanded[servo]))
                slowest = max(slowest, far / self.gate.speed_for(servo, pace))
                self.commanded[servo] = target[servo]
            self._await(slowest)
            self.unknown.difference_update(unknown)
        self._stream(frames)
        if not self.backend.line_checked:
            self._confirm(list(target), "moved")
        self.first_move = False
        return len(frames) + len(off) + (1 if unknown else 0)

    def _confirm(self, servos: list[Servo], what: str) -> None:
        """On a line without a checksum: read ``servos`` back; a pulse that is not the one sent is
        :class:`LineFault` (exit 3), before anything else is sent."""
        missed = self.verify(servos)
        if missed:
            raise LineFault(f"{missed[0]} — after it was {what}: the serial line may have lost or changed a command "
                            "(this controller's commands carry no checksum); check the cable, its ground and the baud rate; "
                            "stopped")

    def _await(self, seconds: float) -> None:
        """Let a controller-paced move run (checking the controller) until it is done or
        ``seconds`` pass."""
        deadline = self.clock() + seconds
        while self.clock() < deadline:
            self._check(force=True)
            if not self.backend.moving() or not (self.realtime or not self.backend.keeps_time):
                return
            self._pass(POLL_PERIOD)

    def _pass(self, seconds: float) -> None:
        """Let ``seconds`` pass for the servos: a simulator's time passes only when asked."""
        if self.backend.keeps_time:
            self.sleep(seconds)
        else:
            self.backend.hold(seconds)

    def _check(self, force: bool = False) -> None:
        """The controller's liveness check, at most every POLL_PERIOD unless forced."""
        now = self.clock()
        if force or now - self._last_check >= POLL_PERIOD:
            self._last_check = now
            self.backend.check()

    def _set_speed_backstop(self, servos: Iterable[Servo], speed_limit: float | None) -> None:
        """The controller's own speed limit, so that even a lost frame cannot race."""
        for servo in servos:
            spec = self.gate.joints[servo]
            us_per_s = self.gate.speed_for(servo, speed_limit) * spec.us_per_rad
            self.backend.set_speed(spec.channel, us_per_s)

    def _send(self, frame: dict[Servo, float]) -> dict[int, float]:
        pulses = self.gate.pulses(frame)
        self.backend.set_targets(pulses)
        self.sent.update(pulses)
        if self.on_frame is not None:
            self.on_frame(frame)
        return pulses

    def _watch(self) -> Watch:
        names = {spec.channel: f"{leg}.{j}" for (leg, j), spec in self.gate.joints.items()}
        # liveness behind every frame: a Maestro flags a garbled command (a protocol or CRC error)
        # and the stream stops at the next tick, before more of a bad line's commands arrive
        period = 1.0 / self.gate.rate_hz
        return Watch(self.backend, names, period, self.clock, period, blocking=not self.realtime, before=self.sent)

    def _stream(self, frames: list[dict[Servo, float]], progress: Callable[[int], None] | None = None) -> None:
        """Send ``frames`` at ``rate_hz`` (or as fast as they go without real time), checking
        the controller's liveness on the way and after the last."""
        period = 1.0 / self.gate.rate_hz
        watch = self._watch()
        t0 = self.clock()
        last = None
        for k, frame in enumerate(frames):
            if self.realtime:
                due = t0 + k * period if last is None else max(t0 + k * period, last + period * MIN_GAP)
                # the last answer, waited for while the frame is not due yet (on a line without a
                # checksum, for as long as it takes: no frame goes out behind one not read back)
                watch.ready(budget=max(0.0, due - self.clock()))
                wait = due - self.clock()
                if wait > 0:
                    self.sleep(wait)
                wait = due - self.clock()
                if last is not None and -wait > period * 0.5:
                    self.slips += 1
                    t0 -= wait  # late: the motion slips, the next frames keep a period from this one
                last = self.clock()
            else:
                watch.ready()
            pulses = self._send(frame)
            self.commanded.update(frame)
            watch.frame(pulses)
            if progress is not None:
                progress(k)
        if frames:
            watch.finish()  # (the controller asked how it is behind the last frame: its liveness check)
            self._last_check = self.clock()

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
        start = self._ready_to_stream("walk")
        for servo, q in frames[0].items():
            self.gate.check_target(servo, q)
        self.gate.check_frames(frames, start)
        self._set_speed_backstop(ALL_SERVOS, None)
        self._stream(frames, progress)
        if not self.backend.line_checked:
            self._confirm(ALL_SERVOS, "walked")

    def _ready_to_stream(self, what: str) -> dict[Servo, float]:
        """Where every servo is (q), when all are on and believable; else :class:`Refused`: stand first."""
        start = {s: q for s, q in self.commanded.items() if q is not None}
        if len(start) != len(ALL_SERVOS):
            raise Refused(f"some servos are off: stand first (spidercal stand), then {what}; nothing moved")
        doubtful = sorted(s for s in ALL_SERVOS if s in self.unknown or self._doubt(s, self.gate.joints[s].us(start[s]), False))
        if doubtful:
            names = ", ".join(f"{leg}.{j}" for leg, j in doubtful)
            raise Refused(f"{names}: where the controller says they are is not believable (past a limit, or not what "
                          f"it was sent): stand first (spidercal stand), then {what}; nothing moved")
        return start

    # --- live streaming: one frame at a time (spidercal drive) -----------------------
    def begin_live(self) -> np.ndarray:
        """Get ready to send frames one at a time (:meth:`send_live`): every servo on and where
        it is believable (else :class:`Refused`: stand first), the controller's own speed limit
        set as a backstop. Returns where the servos are, q (4, 3)."""
        start = self._ready_to_stream("drive")
        self._set_speed_backstop(ALL_SERVOS, None)
        self._last_check = self.clock()
        self._live = self._watch()
        return np.array([[start[(leg, j)] for j in JOINTS] for leg in LEGS])

    def send_live(self, q: np.ndarray, label: str | None = None) -> None:
        """Send one frame q (4, 3) now: checked by the gate first (limits, pulses, and speed from
        the frame sent before, one tick earlier); then the controller is watched as in a stream
        (:class:`~spidercal.watch.Watch`: its answers, never waited for). Pacing is the caller's."""
        last = np.array([[self.commanded[(leg, j)] for j in JOINTS] for leg in LEGS])
        self.gate.check_q(np.asarray(q, dtype=float)[None], start=last, labels=None if label is None else [label])
        frame = {(leg, j): float(q[i][j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS}
        if self._live is None:
            self._live = self._watch()
        self._live.ready()
        pulses = self._send(frame)
        self.commanded.update(frame)
        self._live.frame(pulses)

    def wait_live(self, budget: float) -> None:
        """While the next live frame is not due (``budget`` s): take the controller's last answer
        as it comes, so that the wait costs no time (:meth:`Watch.ready`)."""
        if self._live is not None:
            self._live.ready(budget=budget)

    def end_live(self) -> None:
        """The live stream ended (the robot at rest): the last answer taken and checked, and on a
        line without a checksum every servo read back (:class:`LineFault` where one is not
        what was sent)."""
        if self._live is not None:
            self._live.finish()
            self._live = None
        if not self.backend.line_checked:
            self._confirm(ALL_SERVOS, "driven")

    def relax(self, servos: Iterable[Servo] | None = None) -> None:
        """Pulses off: the servos go limp (nothing is checked: off is always safe)."""
        servos = list(servos or ALL_SERVOS)
        self.backend.relax(sorted(self.gate.joints[s].channel for s in servos))
        for servo in servos:
            self.commanded[servo] = None
            self.sent.pop(self.gate.joints[servo].channel, None)
            self.unknown.discard(servo)
