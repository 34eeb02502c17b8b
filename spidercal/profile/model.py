"""The profile as Python objects: robot geometry, calibration, gait parameters.

A profile is what the YAML file says, nothing derived: a limit left out of the
file stays ``None`` here and means "the edge of the servo's usable travel"
(see :meth:`Profile.limits`). Numbers written as expressions keep their text
(:class:`Expr`) so that saving writes ``0.34pi-0.1`` back, not 0.96814...
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import BadInput
from ..kinematics import JOINTS, LEGS, CalibrationChain, LegGeometry, q_to_theta


class Expr(float):
    """A float that remembers how it was written, e.g. ``Expr(0.968, "0.34pi-0.1")``.

    It compares and computes like the float it is; arithmetic on it gives plain
    floats, so a changed value naturally loses its old text.
    """

    def __new__(cls, value: float, text: str):
        obj = super().__new__(cls, value)
        obj.text = text
        return obj

    def __getnewargs__(self):
        return (float(self), self.text)

    def __repr__(self) -> str:
        return f"Expr({float(self)!r}, {self.text!r})"


SERVO_KEYS = (
    "model",
    "center_us",
    "us_per_rad",
    "range",
    "travel",
    "max_speed",
    "max_accel",
    "max_jerk",
    "torque",
    "max_load",
    "stiffness",
    "rotor_inertia",
    "spline_teeth",
)


@dataclass
class ServoSpec:
    """A servo type. Angles rad, pulses µs, speed rad/s.

    ``range`` is the usable travel either side of the pulse centre (thesis:
    ±0.34π found in practice); ``travel`` the nominal full travel from the data
    sheet (145° for the SH-0255MG) — past ±travel/2 the servo hits its stop.

    What the gait may ask of the joint: ``max_speed`` (rad/s), ``max_accel``
    (rad/s²), ``max_jerk`` (rad/s³) and ``max_load``, the share of its stall
    ``torque`` (N·m; 3.1 kg·cm = 0.304 N·m) a plan may ask of it on a tick (≤ 1;
    the weight it carries through the leg's lever, the ground forces centred on
    the zero-moment point, with the back-EMF of turning on top: no tick of a
    walk or a drive asks more). What the servo is, for the physics simulator:
    ``stiffness``
    of its position loop (N·m/rad: the torque per radian of error before it
    saturates) and ``rotor_inertia``, the motor and gears seen at the output
    shaft (kg·m²).
    """

    model: str = "generic"
    center_us: float = 1500.0
    us_per_rad: float = 636.62
    range: float = Expr(0.34 * math.pi, "0.34pi")
    travel: float = Expr(math.radians(145.0), "145deg")
    max_speed: float = 6.54
    max_accel: float = 300.0
    max_jerk: float = 20000.0
    torque: float = 0.304
    max_load: float = 0.95
    stiffness: float = 8.0
    rotor_inertia: float = Expr(2e-4, "2e-4")
    spline_teeth: int = 25

    @property
    def half_tooth(self) -> float:
        """Half the angle between two spline teeth, rad: the most a horn can be off."""
        return math.pi / self.spline_teeth


#: per controller type: (factory pulse range µs, channels, default baud)
CONTROLLER_DEFAULTS: dict[str, tuple[tuple[float, float], int, int]] = {
    # Maestro channels are clamped to 992–2000 µs until configured otherwise.
    "maestro": ((992.0, 2000.0), 12, 115200),
    "ssc32": ((500.0, 2500.0), 32, 9600),
}


@dataclass
class Controller:
    type: str = "maestro"
    baud: int | None = None
    min_us: float | None = None
    max_us: float | None = None
    channels: int | None = None
    crc: bool | None = None  # a Maestro's "Enable CRC": every packet carries its CRC-7 (None: off)

    @property
    def pulse_range(self) -> tuple[float, float]:
        lo, hi = CONTROLLER_DEFAULTS.get(self.type, ((500.0, 2500.0), 32, 9600))[0]
        return (lo if self.min_us is None else self.min_us, hi if self.max_us is None else self.max_us)

    @property
    def channel_count(self) -> int:
        return self.channels if self.channels is not None else CONTROLLER_DEFAULTS.get(self.type, (0, 32, 0))[1]

    @property
    def baudrate(self) -> int:
        return self.baud if self.baud is not None else CONTROLLER_DEFAULTS.get(self.type, (0, 0, 9600))[2]


FOOT_RADIUS = 0.4  # cm, a foot's round tip when the profile does not say


@dataclass
class Body:
    """The trunk. ``com`` is its centre of mass in the body frame (cm); ``mass`` (g)
    is optional. Without masses the legs count as massless and ``com`` is the whole
    robot's; with them (``body.mass`` and every leg's ``masses``) the robot's centre
    of mass is computed from the legs' poses on every tick (:mod:`spidercal.mass`)."""

    height: float  # H: ground to the lowest point of the body, cm
    com: tuple[float, float, float]  # the trunk's centre of mass in the body frame, cm
    mass: float | None = None  # g
    foot_radius: float | None = None  # cm: the feet's round tips (None: FOOT_RADIUS)

    @property
    def foot(self) -> float:
        """The feet's radius, cm: what the tips of eq. (2.1) are the centres of."""
        return FOOT_RADIUS if self.foot_radius is None else float(self.foot_radius)


@dataclass
class Gait:
    step_height: float  # h, cm
    r_off: float  # inner radius of the reach sector, cm
    r_reach: float  # radial depth of the sector, cm
    phi_op: float = Expr(math.pi / 2, "90deg")  # angular width of the sector
    stability_margin: float = 1.0  # cm, for the CoM and the zero-moment point
    rate_hz: float = 50.0
    max_body_accel: float = 150.0  # cm/s², the body's horizontal acceleration
    max_body_jerk: float = 3000.0  # cm/s³


@dataclass
class Joint:
    channel: int
    offset: float
    direction: int
    assembly_offset: float = 0.0
    negative_limit: float | None = None
    positive_limit: float | None = None
    servo: dict[str, Any] = field(default_factory=dict)  # overrides of the profile's servo


@dataclass
class Leg:
    mount: tuple[float, float, float]
    d1: float
    d2: float
    d3: float
    d3x: float
    joints: list[Joint]
    masses: tuple[float, float, float] | None = None  # g: coxa, femur, tibia (each with what it carries)

    @property
    def geometry(self) -> LegGeometry:
        return LegGeometry(tuple(float(v) for v in self.mount), float(self.d1), float(self.d2), float(self.d3), float(self.d3x))


@dataclass
class HistoryEntry:
    """One recorded change: when (ISO 8601, UTC), what (key path), old and new value."""

    when: str
    what: str
    old: Any
    new: Any
    note: str | None = None


@dataclass
class Calibration(CalibrationChain):
    """All twelve joints as ``(4, 3)`` arrays: leg (``LEGS`` order) × joint (1, 2, 3).

    The chain's conversions (:class:`~spidercal.kinematics.CalibrationChain`) work on
    all twelve at once: ``cal.us(q)`` for q of shape ``(..., 4, 3)``."""

    channel: np.ndarray
    offset: np.ndarray
    direction: np.ndarray
    assembly_offset: np.ndarray
    lower: np.ndarray  # effective negative limit, q, rad
    upper: np.ndarray  # effective positive limit, q, rad
    center_us: np.ndarray
    us_per_rad: np.ndarray
    max_speed: np.ndarray
    max_accel: np.ndarray
    max_jerk: np.ndarray
    range: np.ndarray
    travel: np.ndarray


@dataclass
class Profile:
    name: str
    servo: ServoSpec
    controller: Controller
    body: Body
    gait: Gait
    legs: dict[str, Leg]
    history: list[HistoryEntry] = field(default_factory=list)
    description: str | None = None
    version: int = 1
    # where it came from; not part of the profile's value
    source: Path | None = field(default=None, compare=False, repr=False)
    lines: dict = field(default_factory=dict, compare=False, repr=False)
    digest: str | None = field(default=None, compare=False, repr=False)

    # --- per-joint views -------------------------------------------------
    def joint(self, leg: str, joint: int) -> Joint:
        return self.legs[leg].joints[joint - 1]

    def servo_for(self, leg: str, joint: int) -> ServoSpec:
        """The servo of one joint: the profile's servo with the joint's overrides."""
        return replace(self.servo, **self.joint(leg, joint).servo)

    def limits(self, leg: str, joint: int) -> tuple[float, float]:
        """Effective ``(negative_limit, positive_limit)`` in q, rad.

        A limit left out of the file is the edge of the servo's usable travel:
        σ = ±range, i.e. q = assembly_offset ± range. Both edges are symmetric
        about the assembly offset, so the direction does not matter here.
        """
        j = self.joint(leg, joint)
        rng = self.servo_for(leg, joint).range
        lo = j.negative_limit if j.negative_limit is not None else j.assembly_offset - rng
        hi = j.positive_limit if j.positive_limit is not None else j.assembly_offset + rng
        return float(lo), float(hi)

    @property
    def has_masses(self) -> bool:
        """Masses for the trunk and every link: the whole robot's CoM can be computed."""
        return self.body.mass is not None and all(self.legs[leg].masses is not None for leg in LEGS if leg in self.legs)

    def hip_range(self, leg: str) -> tuple[float, float]:
        """Joint 1's limits as kinematic angles θ1, for choosing the IK branch."""
        lo, hi = self.limits(leg, 1)
        offset = float(self.joint(leg, 1).offset)
        return q_to_theta(lo, offset), q_to_theta(hi, offset)

    def calibration(self) -> Calibration:
        """The calibration chain's parameters as ``(4, 3)`` arrays (needs all 12 joints)."""
        cols: dict[str, list[list[float]]] = {k: [] for k in Calibration.__dataclass_fields__}
        for leg in LEGS:
            rows: dict[str, list[float]] = {k: [] for k in cols}
            for j in JOINTS:
                joint = self.joint(leg, j)
                servo = self.servo_for(leg, j)
                lo, hi = self.limits(leg, j)
                rows["channel"].append(joint.channel)
                rows["offset"].append(joint.offset)
                rows["direction"].append(joint.direction)
                rows["assembly_offset"].append(joint.assembly_offset)
                rows["lower"].append(lo)
                rows["upper"].append(hi)
                rows["center_us"].append(servo.center_us)
                rows["us_per_rad"].append(servo.us_per_rad)
                rows["max_speed"].append(servo.max_speed)
                rows["max_accel"].append(servo.max_accel)
                rows["max_jerk"].append(servo.max_jerk)
                rows["range"].append(servo.range)
                rows["travel"].append(servo.travel)
            for k in cols:
                cols[k].append(rows[k])
        arrays = {k: np.asarray(v, dtype=int if k in ("channel", "direction") else float) for k, v in cols.items()}
        return Calibration(**arrays)

    # --- recorded changes ------------------------------------------------
    def get(self, what: str) -> Any:
        """The value at key path ``what`` (``legs.RF.joints[1].assembly_offset``)."""
        target, key = _resolve(self, what)
        return _get(target, key)

    def set(self, what: str, value: Any) -> None:
        """Set the value at key path ``what`` without a history entry (for undo)."""
        target, key = _resolve(self, what)
        _set(target, key, value)

    def record(self, what: str, new: Any, note: str | None = None, when: datetime | None = None) -> HistoryEntry:
        """Set the value at key path ``what`` (``legs.RF.joints[1].assembly_offset``),
        and append what changed to ``history``. Returns the entry."""
        target, key = _resolve(self, what)
        old = _get(target, key)
        _set(target, key, new)
        stamp = (when or datetime.now(timezone.utc)).astimezone(timezone.utc)
        entry = HistoryEntry(
            when=stamp.replace(microsecond=0).isoformat().replace("+00:00", "Z"),
            what=what,
            old=_plain(old),
            new=_plain(new),
            note=note,
        )
        self.history.append(entry)
        return entry


def _plain(value: Any) -> Any:
    if isinstance(value, Expr):
        return value.text
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


_PATH_PART = re.compile(r"([A-Za-z_][A-Za-z_0-9]*)|\[(\d+)\]", re.ASCII)


def _resolve(profile: Profile, what: str):
    parts: list[Any] = []
    for m in _PATH_PART.finditer(what):
        parts.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
    if not parts:
        raise KeyError(what)
    obj: Any = profile
    for part in parts[:-1]:
        obj = _get(obj, part)
    return obj, parts[-1]


def _get(obj: Any, key: Any) -> Any:
    if isinstance(obj, (dict, list)):
        return obj[key]
    if isinstance(key, str) and hasattr(obj, key):
        return getattr(obj, key)
    raise KeyError(key)


def _set(obj: Any, key: Any, value: Any) -> None:
    if isinstance(obj, (dict, list)):
        obj[key] = value
    elif isinstance(key, str) and hasattr(obj, key):
        setattr(obj, key, value)
    else:
        raise KeyError(key)


# --- servo names: RB.2, rb2, RB2, rb.femur ----------------------------------

JOINT_NAMES = {"1": 1, "2": 2, "3": 3, "coxa": 1, "yaw": 1, "femur": 2, "pitch": 2, "tibia": 3, "knee": 3}
JOINT_LABELS = {1: "hip yaw (coxa)", 2: "hip pitch (femur)", 3: "knee (tibia)"}
_SERVO = re.compile(r"^\s*(rf|rb|lf|lb)\s*[._-]?\s*([a-z0-9]+)\s*$", re.IGNORECASE)


def parse_servo(text: str) -> tuple[str, int]:
    """``"rb.femur"`` → ``("RB", 2)``; raise :class:`BadInput` naming the servo."""
    m = _SERVO.match(text)
    if m and m.group(2).lower() in JOINT_NAMES:
        return m.group(1).upper(), JOINT_NAMES[m.group(2).lower()]
    raise BadInput(
        f"unknown servo {text!r}: write LEG.JOINT with LEG one of RF, RB, LF, LB and JOINT 1, 2, 3 "
        "(or coxa, femur, tibia), e.g. RB.2"
    )


def parse_leg(text: str) -> str:
    leg = text.strip().upper()
    if leg not in LEGS:
        raise BadInput(f"unknown leg {text!r}: legs are RF, RB, LF, LB")
    return leg


def servo_name(leg: str, joint: int) -> str:
    return f"{leg}.{joint}"
