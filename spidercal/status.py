"""All twelve servos at a glance: target, read-back, limits, state, and the controller's errors.

:func:`read_status` asks a connected backend where every servo's pulse is
(``positions``), whether anything moves (``moving``) and which error bits it
reports (``errors``), and sets that against the targets spidercal last sent
(the rig's :class:`~spidercal.rig.TargetMemory`) and the profile's calibration.
It **never sends a target, a speed or a power-up**: a status is safe to take at
any time, even of a robot that is standing.

A servo's state:

- ``at target`` — its pulse is the target it was last sent (within the
  controller's resolution);
- ``moving`` — not yet there, and the controller says it is still moving;
- ``not there`` — not at its target and nothing moves: clamped by the
  controller's own range, stalled, or driven by something else;
- ``off`` — no pulses (never powered, relaxed, or sent home by an error);
- ``on`` — pulsing, but spidercal remembers no target for it.

Order: ``LEGS`` × joints 1–3 (``RF.1 … LB.3``), as everywhere else.
Units: pulses µs, joint angles q rad (θ = offset + q).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .backends.base import Backend
from .profile.model import Profile
from .rig import ALL_SERVOS
from .safety import SafetyGate, Servo

AT_TARGET = "at target"
MOVING = "moving"
NOT_THERE = "not there"
OFF = "off"
ON = "on"


@dataclass(frozen=True)
class ServoStatus:
    """One servo. Pulses in µs, angles q in rad; None where not known (``target_us``) or
    off (``position_us``). ``limits_us`` is the pulse range of the limits, low first."""

    servo: Servo
    channel: int
    target_us: float | None
    target_q: float | None
    position_us: float | None
    position_q: float | None
    limits_q: tuple[float, float]
    limits_us: tuple[float, float]
    state: str
    note: str = ""

    @property
    def name(self) -> str:
        return f"{self.servo[0]}.{self.servo[1]}"

    def to_json(self) -> dict:
        return {
            "servo": self.name,
            "leg": self.servo[0],
            "joint": self.servo[1],
            "channel": self.channel,
            "state": self.state,
            "target": None if self.target_us is None else {"us": self.target_us, "q": self.target_q},
            "position": None if self.position_us is None else {"us": self.position_us, "q": self.position_q},
            "limits": {"q": list(self.limits_q), "us": list(self.limits_us)},
            "note": self.note or None,
        }


@dataclass(frozen=True)
class ControllerErrors:
    """Error bits the controller reported; ``names`` decoded (the Maestro's, from Pololu's
    user's guide); ``bits`` 0 when none."""

    bits: int
    names: tuple[str, ...] = ()

    def __str__(self) -> str:
        if not self.bits:
            return "none"
        return ", ".join(self.names) + f" (0x{self.bits:04X})" if self.names else f"0x{self.bits:04X}"

    def to_json(self) -> dict:
        return {"bits": self.bits, "names": list(self.names)}


@dataclass
class RigStatus:
    backend: str
    identity: str
    servos: list[ServoStatus]
    moving: bool
    errors: ControllerErrors

    def to_json(self) -> dict:
        return {
            "backend": self.backend,
            "identity": self.identity,
            "moving": self.moving,
            "errors": self.errors.to_json(),
            "servos": [s.to_json() for s in self.servos],
        }


def decode_errors(backend: Backend, bits: int) -> ControllerErrors:
    """The bits with their names where the controller's are known (:attr:`Backend.error_names`: a Maestro's)."""
    if not bits:
        return ControllerErrors(0)
    known = backend.error_names
    if known:
        names = tuple(text for k, text in enumerate(known) if bits >> k & 1)
        unknown = bits >> len(known)
        if unknown:
            names += (f"unknown bits 0x{unknown << len(known):04X}",)
        return ControllerErrors(bits, names)
    return ControllerErrors(bits)


def connect_keeping_errors(backend: Backend) -> tuple[str, int]:
    """Connect ``backend``; its identity and the error bits its connect read.

    A Maestro's Get Errors *clears* the bits it reports, and its connect asks it
    once (to see that a Maestro answers): the bits that call read are kept here, or
    a status taken right after an error would never show it.
    """
    seen = []
    plain = backend.errors

    def keeping() -> int:
        bits = plain()
        seen.append(bits)
        return bits

    backend.errors = keeping  # type: ignore[method-assign]  # this instance, for this connect only
    try:
        identity = backend.connect()
    finally:
        del backend.errors
    bits = 0
    for b in seen:
        bits |= b
    return identity, bits


def read_status(profile: Profile, backend: Backend, targets: dict[int, float], errors_seen: int = 0,
                identity: str = "") -> RigStatus:
    """What every servo is doing now, read from a connected ``backend`` (nothing is sent
    but questions). ``targets`` are the pulses last sent, channel → µs (the target
    memory); ``errors_seen`` bits read before (by connect) are reported with the ones
    read now.

    Raises :class:`~spidercal.errors.DeviceError` when the controller does not answer.
    """
    gate = SafetyGate(profile)
    channels = sorted(gate.joints[s].channel for s in ALL_SERVOS)
    found = backend.positions(channels)
    moving = backend.moving()
    bits = errors_seen | backend.errors()
    tolerance = backend.readback_tolerance_us
    rows = []
    for servo in ALL_SERVOS:
        spec = gate.joints[servo]
        ch = spec.channel
        target = targets.get(ch) or None
        us = found.get(ch)
        lo_us, hi_us = sorted((spec.us(spec.lower), spec.us(spec.upper)))
        notes = []
        if us is None:
            state = OFF
            if target is not None:
                notes.append(f"it was sent {target:.1f} µs: did the controller reset, or send its servos home?")
        elif target is None:
            state = ON
            notes.append("pulsing, but spidercal remembers sending it nothing (another program, or a lost memory)")
        elif abs(us - target) <= tolerance:
            state = AT_TARGET
        elif moving:
            state = MOVING
        else:
            state = NOT_THERE
            notes.append(f"sent {target:.1f} µs, the controller holds {us:.1f} µs and nothing moves: clamped, stalled, "
                         f"or driven by another program? ({backend.range_hint})")
        q = None if us is None else spec.q_from_us(us)
        if q is not None:
            if not math.isfinite(q) or q < spec.lower - 1e-9:
                notes.append(f"past its negative limit {spec.lower:+.4f} rad")
            elif q > spec.upper + 1e-9:
                notes.append(f"past its positive limit {spec.upper:+.4f} rad")
        rows.append(ServoStatus(
            servo=servo,
            channel=ch,
            target_us=target,
            target_q=None if target is None else spec.q_from_us(target),
            position_us=us,
            position_q=q,
            limits_q=(spec.lower, spec.upper),
            limits_us=(lo_us, hi_us),
            state=state,
            note="; ".join(notes),
        ))
    return RigStatus(backend.name, identity, rows, moving, decode_errors(backend, bits))
