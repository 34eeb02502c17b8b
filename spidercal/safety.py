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
the slow first move after connect). :meth:`check_frames` (frames of some servos) and
:meth:`check_q` (frames of the whole robot, (T, 4, 3)) re-check any frame sequence — a
walk's, a drive's tick — against the same rules, written once (:meth:`SafetyGate._first_broken`):
limits, pulses and speed in one vectorised pass.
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
        bounds = (None, None) if recording_limits else (np.array([spec.lower]), np.array([spec.upper]))
        broken = self._first_broken(np.array([[q]]), None, *bounds, None, pulses=lambda x: spec.us(x))
        if broken is not None:
            rule, _, _, value, limit = broken
            if rule in ("lower", "upper"):
                side = "negative_limit" if rule == "lower" else "positive_limit"
                raise Refused(f"{name}: q {q:+.4f} rad is past its {side} {limit:+.4f} rad; nothing moved")
            lo, hi = self.pulse_range
            raise Refused(
                f"{name}: q {q:+.4f} rad needs a {value:.0f} µs pulse, outside the controller's {lo:g}–{hi:g} µs; nothing moved"
            )
        return spec.us(q)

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
        """Every frame within limits and every per-tick change within the speed allowed (the
        start too, when given for every servo: a reading past a limit is never a ramp's start —
        the rig moves such a servo by one target, paced by the controller)."""
        if not frames:
            return
        servos = list(frames[0])
        q = np.array([[f[s] for s in servos] for f in frames], dtype=float)
        begin = np.array([start[s] for s in servos], dtype=float) if start is not None and all(s in start for s in servos) else None
        specs = [self.joints[s] for s in servos]
        lower = None if recording_limits else np.array([sp.lower for sp in specs])
        upper = None if recording_limits else np.array([sp.upper for sp in specs])
        top = np.array([self.speed_for(s, speed_limit) for s in servos])
        broken = self._first_broken(q, begin, lower, upper, top, limit_start=True)
        if broken is None:
            return
        rule, _, i, value, limit = broken
        if rule == "nan":
            raise Refused("a planned frame holds a value that is not a number; nothing moved")
        if rule in ("lower", "upper"):
            raise Refused(f"{servo_label(servos[i])}: a planned frame passes its limits; nothing moved")
        raise Refused(f"{servo_label(servos[i])}: a planned frame turns {value:.2f} rad/s, "
                      f"faster than the {limit:.2f} rad/s allowed; nothing moved")

    def _first_broken(self, q: np.ndarray, start: np.ndarray | None, lower, upper, top,
                      pulses=None, limit_start: bool = False) -> tuple | None:
        """The rules every frame keeps — the one place they are written: each value a number;
        within ``lower``/``upper`` (n,) (None: no limit rule, as while recording limits; the start
        too with ``limit_start``); each pulse ``pulses(q)`` within the controller's range (None:
        not asked); each change per tick, from ``start`` (n,) when given, within ``top`` (n,) rad/s.
        ``q`` is (T, n). The first rule broken, as (rule, frame, servo index, value, limit) —
        rule "nan", "lower", "upper", "pulse" or "speed"; frame −1 is the start; a speed is the
        change into that frame — or None."""
        seq = q if start is None else np.vstack([start[None], q])
        first = 0 if start is None else -1  # the frame index of seq[0]
        if not np.all(np.isfinite(seq)):
            t, i = np.argwhere(~np.isfinite(seq))[0]
            return ("nan", int(t) + first, int(i), float("nan"), float("nan"))
        if lower is not None:
            checked = seq if limit_start else q
            below, above = checked < lower - 1e-9, checked > upper + 1e-9
            if below.any() or above.any():
                t, i = np.argwhere(below | above)[0]
                t0 = first if limit_start else 0
                if below[t, i]:
                    return ("lower", int(t) + t0, int(i), float(checked[t, i]), float(lower[i]))
                return ("upper", int(t) + t0, int(i), float(checked[t, i]), float(upper[i]))
        if pulses is not None:
            us = pulses(q)
            p_lo, p_hi = self.pulse_range
            out = (us < p_lo - 1e-6) | (us > p_hi + 1e-6)
            if out.any():
                t, i = np.argwhere(out)[0]
                return ("pulse", int(t), int(i), float(us[t, i]), float(p_lo if us[t, i] < p_lo else p_hi))
        if top is not None and len(seq) > 1:
            speed = np.abs(np.diff(seq, axis=0)) * self.rate_hz
            fast = speed > top * (1 + 1e-9) + 1e-12
            if fast.any():
                t, i = np.argwhere(fast)[0]
                return ("speed", int(t) + first + 1, int(i), float(speed[t, i]), float(top[i]))
        return None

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
        names = [f"{leg}.{j}" for leg in LEGS for j in JOINTS]
        where = (lambda t: labels[t]) if labels is not None else (lambda t: f"frame {t + 1}")
        flat = q.reshape(len(q), 12)
        begin = None if start is None else np.asarray(start, dtype=float).reshape(12)
        pulses = {}

        def us_of(x: np.ndarray) -> np.ndarray:
            pulses["us"] = self.us_of(x.reshape(len(x), 4, 3))
            return pulses["us"].reshape(len(x), 12)

        broken = self._first_broken(flat, begin, lo.reshape(12), hi.reshape(12), top.reshape(12), pulses=us_of)
        if broken is None:
            return pulses["us"] if "us" in pulses else self.us_of(q)
        rule, t, i, value, limit = broken
        if rule == "nan":
            raise Refused(f"{where(max(t, 0))}: a planned frame holds a value that is not a number; nothing moved")
        if rule in ("lower", "upper"):
            side = "negative_limit" if rule == "lower" else "positive_limit"
            raise Refused(f"{where(t)}: {names[i]} q {value:+.4f} rad is past its {side} {limit:+.4f} rad; nothing moved")
        if rule == "pulse":
            p_lo, p_hi = self.pulse_range
            raise Refused(f"{where(t)}: {names[i]} needs {value:.0f} µs, outside the controller's "
                          f"{p_lo:g}–{p_hi:g} µs; nothing moved")
        leg, joint = LEGS[i // 3], JOINTS[i % 3]
        raise TooFast(f"{where(t)}: {names[i]} would turn {value:.2f} rad/s, above its {limit:g}; nothing moved",
                      (leg, joint), value / limit)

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
