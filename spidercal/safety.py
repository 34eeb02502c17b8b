"""The safety gate: the one place every servo command passes before a byte is sent.

jog, record, calibrate, stand, home and walk all hand their wishes to
:class:`SafetyGate` in joint terms (q, rad). It refuses — raising
:class:`~spidercal.errors.Refused` before anything moves, naming the servo, the
value and the limit — any target

- past the joint's limits (while recording limits: past the servo's nominal
  travel instead, the stop that burns servos),
- whose pulse the controller cannot give (outside ``controller.min_us/max_us``),
- that is not a finite number,

and it turns a move into frames at ``gait.rate_hz`` whose per-tick change never
exceeds the speed allowed (``servo.max_speed``, or less: the jog slew limit,
the slow first move after connect). :meth:`check_frames` re-checks any frame
sequence (a walk's, say) against limits and speed in one vectorised pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import Refused, TooFast
from .kinematics import JOINTS, LEGS, CalibrationChain, servo_chain
from .profile.model import Profile

Servo = tuple[str, int]  # ("RF", 2)

#: the first move after connecting, rad/s: nobody knows yet how the robot stands
FIRST_MOVE_SPEED = 0.5


def servo_label(servo: Servo) -> str:
    return f"{servo[0]}.{servo[1]}"


@dataclass(frozen=True)
class JointSpec(CalibrationChain):
    """Everything the gate knows about one joint (q in rad, pulses in µs). Its chain
    (``sigma``, ``us``, ``q_from_us``…) is :class:`~spidercal.kinematics.CalibrationChain`'s."""

    channel: int
    lower: float
    upper: float
    offset: float
    direction: int
    assembly_offset: float
    center_us: float
    us_per_rad: float
    max_speed: float  # rad/s
    travel: float  # nominal full travel, rad


class SafetyGate:
    def __init__(self, profile: Profile):
        self.profile = profile
        self.pulse_range = profile.controller.pulse_range
        self.rate_hz = float(profile.gait.rate_hz)
        self.joints: dict[Servo, JointSpec] = {}
        for leg in LEGS:
            for j in JOINTS:
                jt = profile.joint(leg, j)
                servo = profile.servo_for(leg, j)
                chain = servo_chain(profile, leg, j)
                lo, hi = profile.limits(leg, j)
                self.joints[(leg, j)] = JointSpec(
                    channel=jt.channel,
                    lower=lo,
                    upper=hi,
                    offset=chain.offset,
                    direction=chain.direction,
                    assembly_offset=chain.assembly_offset,
                    center_us=chain.center_us,
                    us_per_rad=chain.us_per_rad,
                    max_speed=float(servo.max_speed),
                    travel=float(servo.travel),
                )

    # --- single targets --------------------------------------------------
    def check_target(self, servo: Servo, q: float, recording_limits: bool = False) -> float:
        """The pulse (µs) for joint angle ``q``, or :class:`Refused` saying why not."""
        spec = self.joints[servo]
        name = servo_label(servo)
        if not math.isfinite(q):
            raise Refused(f"{name}: target {q!r} is not a number; nothing moved")
        if recording_limits:
            half = spec.travel / 2
            sigma = spec.sigma(q)
            if abs(sigma) > half + 1e-9:
                raise Refused(
                    f"{name}: q {q:+.4f} rad puts the servo at σ {math.degrees(sigma):+.1f}°, past its nominal "
                    f"travel ±{math.degrees(half):.1f}° (the mechanical stop); nothing moved"
                )
        elif not spec.lower - 1e-9 <= q <= spec.upper + 1e-9:
            side = "negative_limit" if q < spec.lower else "positive_limit"
            limit = spec.lower if q < spec.lower else spec.upper
            raise Refused(f"{name}: q {q:+.4f} rad is past its {side} {limit:+.4f} rad; nothing moved")
        us = spec.us(q)
        lo, hi = self.pulse_range
        if not lo - 1e-6 <= us <= hi + 1e-6:
            raise Refused(
                f"{name}: q {q:+.4f} rad needs a {us:.0f} µs pulse, outside the controller's {lo:g}–{hi:g} µs; nothing moved"
            )
        return us

    def check_pulse(self, servo: Servo, us: float, recording_limits: bool = False) -> float:
        """The joint angle of a raw pulse, after checking it like a joint target."""
        q = self.joints[servo].q_from_us(us)
        self.check_target(servo, q, recording_limits)
        return q

    # --- moves -----------------------------------------------------------
    def speed_for(self, servo: Servo, limit: float | None = None) -> float:
        """rad/s allowed for ``servo``: its max_speed, or ``limit`` if that is lower."""
        top = self.joints[servo].max_speed
        return top if limit is None else min(top, limit)

    def plan(
        self,
        start: dict[Servo, float],
        target: dict[Servo, float],
        speed_limit: float | None = None,
        recording_limits: bool = False,
    ) -> list[dict[Servo, float]]:
        """Frames (q per servo) from ``start`` to ``target``, one per tick at ``rate_hz``.

        All servos arrive together; the slowest sets the pace, so that no joint
        turns faster than :meth:`speed_for` allows. The end points are checked
        (and every frame in between lies between them, so within limits too).
        """
        for servo, q in target.items():
            self.check_target(servo, q, recording_limits)
        for servo, q in start.items():
            if servo in target:
                self.check_target(servo, q, recording_limits=True)
        duration = 0.0
        for servo, q in target.items():
            dq = abs(q - start.get(servo, q))
            duration = max(duration, dq / self.speed_for(servo, speed_limit))
        ticks = max(1, math.ceil(duration * self.rate_hz - 1e-9))
        frames = []
        for k in range(1, ticks + 1):
            s = k / ticks
            frames.append({servo: start.get(servo, q) + (q - start.get(servo, q)) * s for servo, q in target.items()})
        self.check_frames(frames, start, speed_limit, recording_limits)
        return frames

    def check_frames(
        self,
        frames: list[dict[Servo, float]],
        start: dict[Servo, float] | None = None,
        speed_limit: float | None = None,
        recording_limits: bool = False,
    ) -> None:
        """Every frame within limits and every per-tick change within the speed allowed."""
        if not frames:
            return
        servos = list(frames[0])
        q = np.array([[f[s] for s in servos] for f in frames], dtype=float)
        if start is not None and all(s in start for s in servos):
            q = np.vstack([[start[s] for s in servos], q])
        if not np.all(np.isfinite(q)):
            raise Refused("a planned frame holds a value that is not a number; nothing moved")
        step = np.abs(np.diff(q, axis=0)) if len(q) > 1 else np.zeros((0, len(servos)))
        for i, servo in enumerate(servos):
            spec = self.joints[servo]
            if not recording_limits:
                # the start too: a reading past a limit is never a ramp's start (the rig moves
                # such a servo by one target, paced by the controller)
                lo, hi = spec.lower, spec.upper
                if q[:, i].min() < lo - 1e-9 or q[:, i].max() > hi + 1e-9:
                    raise Refused(f"{servo_label(servo)}: a planned frame passes its limits; nothing moved")
            allowed = self.speed_for(servo, speed_limit) / self.rate_hz
            if step.size and step[:, i].max() > allowed * (1 + 1e-9) + 1e-12:
                raise Refused(
                    f"{servo_label(servo)}: a planned frame turns {step[:, i].max() * self.rate_hz:.2f} rad/s, "
                    f"faster than the {allowed * self.rate_hz:.2f} rad/s allowed; nothing moved"
                )

    # --- frames of the whole robot: (T, 4, 3) q, legs in LEGS order ------------------------
    def arrays(self):
        """(lower, upper, max_speed) as (4, 3) arrays: the joints' limits in q, and rad/s."""
        if not hasattr(self, "_arrays"):
            self._arrays = tuple(np.array([[getattr(self.joints[(leg, j)], name) for j in JOINTS] for leg in LEGS], dtype=float)
                                 for name in ("lower", "upper", "max_speed"))
        return self._arrays

    def check_q(self, q: np.ndarray, start: np.ndarray | None = None, labels=None) -> np.ndarray:
        """Check frames ``q`` (T, 4, 3) and return their pulses (T, 4, 3) µs: every q within its
        limits, every pulse within the controller's range, every change per tick (from ``start``,
        (4, 3), when given) within the joint's speed. :class:`Refused` names the first frame
        (``labels[t]``), the servo and the rule."""
        q = np.asarray(q, dtype=float)
        lo, hi, top = self.arrays()
        names = [[f"{leg}.{j}" for j in JOINTS] for leg in LEGS]
        where = (lambda t: labels[t]) if labels is not None else (lambda t: f"frame {t + 1}")
        if not np.all(np.isfinite(q)):
            t = int(np.argwhere(~np.isfinite(q))[0][0])
            raise Refused(f"{where(t)}: a planned frame holds a value that is not a number; nothing moved")
        below, above = q < lo - 1e-9, q > hi + 1e-9
        if below.any() or above.any():
            t, i, j = np.argwhere(below | above)[0]
            side = "negative_limit" if below[t, i, j] else "positive_limit"
            limit = lo[i, j] if below[t, i, j] else hi[i, j]
            raise Refused(f"{where(t)}: {names[i][j]} q {q[t, i, j]:+.4f} rad is past its {side} {limit:+.4f} rad; nothing moved")
        us = self.us_of(q)
        p_lo, p_hi = self.pulse_range
        out = (us < p_lo - 1e-6) | (us > p_hi + 1e-6)
        if out.any():
            t, i, j = np.argwhere(out)[0]
            raise Refused(f"{where(t)}: {names[i][j]} needs {us[t, i, j]:.0f} µs, outside the controller's "
                          f"{p_lo:g}–{p_hi:g} µs; nothing moved")
        seq = q if start is None else np.concatenate([np.asarray(start, dtype=float)[None], q])
        if len(seq) > 1:
            speed = np.abs(np.diff(seq, axis=0)) * self.rate_hz
            fast = speed > top * (1 + 1e-9) + 1e-12
            if fast.any():
                t, i, j = np.argwhere(fast)[0]  # the change into frame t (from start), or into frame t + 1
                raise TooFast(f"{where(t if start is not None else t + 1)}: {names[i][j]} would turn {speed[t, i, j]:.2f} "
                              f"rad/s, above its {top[i, j]:g}; nothing moved", (LEGS[i], JOINTS[j]),
                              speed[t, i, j] / top[i, j])
        return us

    def us_of(self, q: np.ndarray) -> np.ndarray:
        """Pulses (…, 4, 3) of q (…, 4, 3) through every joint's calibration chain."""
        if not hasattr(self, "_chain"):
            from .kinematics import CalibrationChain

            chain = CalibrationChain()
            for attr in ("offset", "direction", "assembly_offset", "center_us", "us_per_rad"):
                setattr(chain, attr, np.array([[getattr(self.joints[(leg, j)], attr) for j in JOINTS] for leg in LEGS], dtype=float))
            self._chain = chain
        return self._chain.us(q)

    def pulses(self, frame: dict[Servo, float]) -> dict[int, float]:
        """Channel → µs for a checked frame."""
        return {self.joints[s].channel: self.joints[s].us(q) for s, q in frame.items()}
