"""The differences between two profiles, field by field, in the profile's own terms.

:func:`diff_profiles` compares two *parsed* profiles (not their text: comments,
layout and the way a number is written do not count, ``0.25pi`` and ``0.7853981…``
are the same value) and returns one :class:`Difference` per field that differs,
in the order a profile file lists them: name and description, ``servo``,
``controller``, ``body``, ``gait``, each leg's geometry, each joint's calibration
(``channel``, ``offset``, ``direction``, ``assembly_offset``, the limits, the
joint's own servo overrides), then ``history``.

A field's ``path`` is the key path of the profile (``legs.RF.joints[1].offset``,
the same a history entry names); values keep their written form (an
:class:`~.model.Expr` keeps its text) so that they can be shown as written.
A limit left out of a file is ``None`` here, shown with the edge it stands for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from ..kinematics import JOINTS, LEGS
from .model import SERVO_KEYS, Profile

#: the unit of each field, as a profile writes it (docs/reference.md#profile-fields: cm, rad, µs)
UNITS: dict[str, str] = {
    "center_us": "µs", "us_per_rad": "µs/rad", "range": "rad", "travel": "rad", "max_speed": "rad/s",
    "max_accel": "rad/s²", "max_jerk": "rad/s³", "torque": "N·m", "stiffness": "N·m/rad", "rotor_inertia": "kg·m²",
    "baud": "baud", "min_us": "µs", "max_us": "µs",
    "height": "cm", "com": "cm", "mass": "g", "foot_radius": "cm",
    "step_height": "cm", "r_off": "cm", "r_reach": "cm", "phi_op": "rad", "stability_margin": "cm", "rate_hz": "Hz",
    "max_body_accel": "cm/s²", "max_body_jerk": "cm/s³",
    "mount": "cm", "d1": "cm", "d2": "cm", "d3": "cm", "d3x": "cm", "masses": "g",
    "offset": "rad", "assembly_offset": "rad", "negative_limit": "rad", "positive_limit": "rad",
}

JOINT_FIELDS = ("channel", "offset", "direction", "assembly_offset", "negative_limit", "positive_limit")
LEG_FIELDS = ("mount", "d1", "d2", "d3", "d3x", "masses")


@dataclass(frozen=True)
class Difference:
    """One field that differs: ``a`` in the first profile, ``b`` in the second.

    ``section`` is ``profile``, ``servo``, ``controller``, ``body``, ``gait``,
    ``geometry``, ``calibration`` or ``history``; ``servo`` names the joint
    (``RF.2``) for calibration fields; ``MISSING`` stands for a part one profile
    does not have (a leg, a joint).
    """

    section: str
    path: str
    field: str
    a: Any
    b: Any
    servo: str | None = None
    a_default: float | None = None  # what a limit left out (None) stands for, rad
    b_default: float | None = None

    @property
    def unit(self) -> str:
        return UNITS.get(self.field, "")


class _Missing:
    def __repr__(self) -> str:
        return "MISSING"


MISSING = _Missing()


def _same(a: Any, b: Any) -> bool:
    """Equal as values: numbers by value (however written), lists item by item."""
    if a is MISSING or b is MISSING:
        return a is b
    if a is None or b is None:
        return a is None and b is None
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return float(a) == float(b) or (math.isnan(a) and math.isnan(b))
    return a == b


def diff_profiles(a: Profile, b: Profile) -> list[Difference]:
    """Every field in which ``a`` and ``b`` differ, in file order (empty: the same profile)."""
    out: list[Difference] = []

    def compare(section: str, path: str, field: str, x: Any, y: Any, servo: str | None = None, defaults=(None, None)) -> None:
        if not _same(x, y):
            out.append(Difference(section, path, field, x, y, servo, *defaults))

    for key in ("version", "name", "description"):
        compare("profile", key if key != "version" else "spidercal", key, getattr(a, key), getattr(b, key))
    for key in SERVO_KEYS:
        compare("servo", f"servo.{key}", key, getattr(a.servo, key), getattr(b.servo, key))
    for f in fields(a.controller):
        compare("controller", f"controller.{f.name}", f.name, getattr(a.controller, f.name), getattr(b.controller, f.name))
    for f in fields(a.body):
        compare("body", f"body.{f.name}", f.name, getattr(a.body, f.name), getattr(b.body, f.name))
    for f in fields(a.gait):
        compare("gait", f"gait.{f.name}", f.name, getattr(a.gait, f.name), getattr(b.gait, f.name))

    legs = [leg for leg in LEGS if leg in a.legs or leg in b.legs]
    legs += sorted((set(a.legs) | set(b.legs)) - set(LEGS))
    for leg in legs:
        la, lb = a.legs.get(leg), b.legs.get(leg)
        if la is None or lb is None:
            compare("geometry", f"legs.{leg}", leg, MISSING if la is None else "present", MISSING if lb is None else "present")
            continue
        for key in LEG_FIELDS:
            compare("geometry", f"legs.{leg}.{key}", key, getattr(la, key), getattr(lb, key), leg)
        for j in range(1, max(len(la.joints), len(lb.joints)) + 1):
            name = f"{leg}.{j}"
            base = f"legs.{leg}.joints[{j - 1}]"
            ja = la.joints[j - 1] if j <= len(la.joints) else None
            jb = lb.joints[j - 1] if j <= len(lb.joints) else None
            if ja is None or jb is None:
                compare("calibration", base, "joint", MISSING if ja is None else "present", MISSING if jb is None else "present", name)
                continue
            for key in JOINT_FIELDS:
                defaults = (None, None)
                if key.endswith("_limit") and j in JOINTS:
                    defaults = (_limit_default(a, leg, j, key), _limit_default(b, leg, j, key))
                compare("calibration", f"{base}.{key}", key, getattr(ja, key), getattr(jb, key), name, defaults)
            for key in SERVO_KEYS:
                if key in ja.servo or key in jb.servo:
                    compare("calibration", f"{base}.{key}", key, ja.servo.get(key), jb.servo.get(key), name)

    if a.history != b.history:
        common = 0
        for x, y in zip(a.history, b.history):
            if x != y:
                break
            common += 1
        out.append(Difference("history", "history", "history", _entries(a.history, common), _entries(b.history, common)))
    return out


def _limit_default(p: Profile, leg: str, joint: int, key: str) -> float | None:
    """The edge a limit left out stands for: assembly_offset ∓ range (rad)."""
    try:
        lo, hi = p.limits(leg, joint)
    except (KeyError, IndexError, TypeError):
        return None
    return lo if key == "negative_limit" else hi


@dataclass(frozen=True)
class HistorySummary:
    """A profile's history as far as it differs: ``count`` entries, of which the first
    ``common`` are the same in both profiles; ``latest`` the last one's when and what."""

    count: int
    common: int
    latest: str | None

    def __str__(self) -> str:
        own = self.count - self.common
        text = f"{self.count} entr{'y' if self.count == 1 else 'ies'}"
        return text + (f", {own} not in the other" if own else "")


def _entries(history: list, common: int) -> HistorySummary:
    last = history[-1] if history else None
    latest = f"{last.when} {last.what}" if last is not None else None
    return HistorySummary(len(history), common, latest)


def written(value: Any) -> str:
    """A value as the profile writes it: an expression's text, numbers shortest."""
    if value is MISSING:
        return "(missing)"
    if value is None:
        return "(not set)"
    text = getattr(value, "text", None)
    if text is not None:
        return text
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}" if abs(value) >= 1e-4 or value == 0 else repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(written(v) for v in value) + "]"
    if isinstance(value, str) and "\n" in value:
        first = value.strip().splitlines()[0] if value.strip() else ""
        return f"{first[:40]}… ({len(value.splitlines())} lines)"
    return str(value)


def shown(value: Any, default: float | None = None) -> str:
    """For a person: as written, with the number an expression means, and what a limit left
    out stands for."""
    if value is None and default is not None:
        return f"(default: {default:+.4f})"
    text = written(value)
    if getattr(value, "text", None) is not None and isinstance(value, float):
        number = f"{float(value):.6g}"
        if number != text:
            text += f" ({number})"
    return text


def as_json(value: Any) -> Any:
    """A value for ``--json``: numbers as numbers (an expression by its value), lists as lists."""
    if value is MISSING:
        return None
    if isinstance(value, HistorySummary):
        return {"entries": value.count, "in_common": value.common, "latest": value.latest}
    if isinstance(value, (list, tuple)):
        return [as_json(v) for v in value]
    if isinstance(value, float) and not isinstance(value, bool):
        return float(value)
    return value
