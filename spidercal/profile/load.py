"""Read a profile file: YAML → checked values → :class:`~.model.Profile`.

Every problem of a file is collected and raised together as one
:class:`~spidercal.errors.ProfileError`, each as ``FILE:LINE: key.path: what``.
This stage checks that the file *can be read as a profile*: the version key,
YAML syntax, duplicate and unknown keys, types, finite numbers, expressions.
Whether the robot it describes is right (four legs, unique channels,
directions ±1, limits, reach) is :mod:`spidercal.validation`'s job.
"""

from __future__ import annotations

import difflib
import hashlib
import math
from datetime import date, datetime
from pathlib import Path
from typing import Any, Callable

from ..errors import Problem, ProfileError
from ..kinematics import LEGS
from ..units import ANGLE, LENGTH, ExpressionError, evaluate
from ..untrusted import NotRead, read_regular
from .model import (
    SERVO_KEYS,
    Body,
    Controller,
    Expr,
    Gait,
    HistoryEntry,
    Joint,
    Leg,
    Profile,
    ServoSpec,
)
from .yamltree import KeyPath
from .yamltree import MAX_BYTES, REJECTED, format_path, load_tree

FORMAT_VERSION = 1

_MISSING = object()


class _Reader:
    """Turns the plain tree into model values, noting problems with their lines."""

    def __init__(self, filename: str, lines: dict[KeyPath, int], data: Any = None):
        self.filename = filename
        self.lines = lines
        self.data = data
        self.problems: list[Problem] = []

    # --- reporting -------------------------------------------------------
    def line(self, path: KeyPath) -> int | None:
        while path:
            if path in self.lines:
                return self.lines[path]
            path = path[:-1]
        return self.lines.get((), None)

    def problem(self, path: KeyPath, message: str) -> None:
        if self.value_at(path) is REJECTED:
            return  # its tag was refused already; nothing more to say about it
        self.problems.append(Problem(self.filename, self.line(path), format_path(path), message))

    def sorted(self) -> list[Problem]:
        return sorted(self.problems, key=lambda p: p.line or 0)

    def value_at(self, path: KeyPath) -> Any:
        node = self.data
        for part in path:
            try:
                node = node[part]
            except (KeyError, IndexError, TypeError):
                return None
        return node

    # --- structure -------------------------------------------------------
    def mapping(self, value: Any, path: KeyPath, fields: dict[str, Any], what: str,
                allow_empty: tuple[str, ...] = ("history",)) -> dict[str, Any] | None:
        """Check that ``value`` is a mapping whose keys are among ``fields``.

        ``fields`` maps key → (converter, default); default ``_MISSING`` means
        required. Returns the converted values (``None`` for a failed field).
        """
        if not isinstance(value, dict):
            self.problem(path, f"expected a mapping of {what}, got {_kind(value)}")
            return None
        out: dict[str, Any] = {}
        for key in value:
            if key not in fields:
                self.unknown(path, key, list(fields))
        for key, (convert, default) in fields.items():
            if key in value and value[key] is None and key in allow_empty:
                out[key] = convert(None, path + (key,)) if key == "history" else None
            elif key in value and value[key] is None:
                # never "absent": an empty limit would silently widen to the servo's edge
                leave = "leave the key out for its default" if default is not _MISSING else "it is required"
                self.problem(path + (key,), f"{key} is empty: give it a value ({leave})")
                out[key] = None
            elif key in value:
                out[key] = convert(value[key], path + (key,))
            elif default is _MISSING:
                self.problem(path, f"missing required key {key!r}")
                out[key] = None
            else:
                out[key] = default
        return out

    def unknown(self, path: KeyPath, key: Any, known: list[str]) -> None:
        close = difflib.get_close_matches(str(key), known, n=1, cutoff=0.6)
        if not close:
            close = [k for k in known if k.lower() == str(key).lower()]
        hint = f" (did you mean {close[0]!r}?)" if close else f" (known here: {', '.join(known)})"
        self.problem(path + (key,), f"unknown key {key!r}{hint}")

    # --- scalars ---------------------------------------------------------
    def quantity(self, dimension: str | None) -> Callable[[Any, KeyPath], Any]:
        name = {ANGLE: "an angle", LENGTH: "a length", None: "a number"}[dimension]
        example = {ANGLE: " (a number in rad, or like 0.25pi, 45deg)", LENGTH: " (a number in cm, or like 20mm)", None: ""}[dimension]

        def convert(value: Any, path: KeyPath):
            if isinstance(value, bool) or not isinstance(value, (int, float, str)):
                self.problem(path, f"expected {name}{example}, got {_kind(value)}")
                return None
            if isinstance(value, str):
                try:
                    q = evaluate(value)
                except ExpressionError as exc:
                    self.problem(path, f"cannot read {value!r} as {name}: {exc}")
                    return None
                if q.dimension is not None and q.dimension != dimension:
                    self.problem(path, f"{value!r} is {'an' if q.dimension == ANGLE else 'a'} {q.dimension}, expected {name}{example}")
                    return None
                return Expr(q.value, value.strip())
            if isinstance(value, int):
                # keep how it was written (1500, not 1500.0) for saving it back
                try:
                    return Expr(float(value), str(value))
                except OverflowError:  # a YAML integer with hundreds of digits
                    self.problem(path, f"expected {name}{example}, got a number too large to use")
                    return None
            try:
                number = float(value)
            except OverflowError:  # a YAML integer with hundreds of digits
                self.problem(path, f"expected {name}{example}, got a number too large to use")
                return None
            text = getattr(value, "text", None)
            if not math.isfinite(number):
                self.problem(path, f"expected {name}{example}, got {text or repr(value)} (NaN and infinities are not allowed)")
                return None
            if text is not None and text != repr(number) and text != f"{number:.1f}":
                return Expr(number, text)  # 2e-4 and 0.50 stay as they were written
            return number

        return convert

    def within(self, convert: Callable[[Any, KeyPath], Any], lo: float, hi: float, unit: str, what: str,
               open_low: bool = False) -> Callable[[Any, KeyPath], Any]:
        """``convert``, then a plausible range: ``lo``–``hi`` (``lo`` itself excluded if
        ``open_low``); outside it is a problem with the line, never a number used."""

        def check(value: Any, path: KeyPath):
            v = convert(value, path)
            if v is None:
                return None
            items = v if isinstance(v, tuple) else (v,)
            for x in items:
                x = float(x)
                if not (lo < x if open_low else lo <= x) or x > hi:
                    unit_ = f" {unit}" if unit else ""
                    span = f"above {lo:g} and at most {hi:g}{unit_}" if open_low else f"within {lo:g}–{hi:g}{unit_}"
                    self.problem(path, f"{x:g}{unit_} is not a plausible {what}: it must be {span}")
                    return None
            return v

        return check

    def integer(self, value: Any, path: KeyPath):
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and math.isfinite(value) and value == int(value):
                self.problem(path, f"expected a whole number, got {value!r} (write it without the decimal point)")
            else:
                self.problem(path, f"expected a whole number, got {_kind(value)}")
            return None
        return value

    def boolean(self, value: Any, path: KeyPath):
        if not isinstance(value, bool):
            self.problem(path, f"expected true or false, got {_kind(value)}")
            return None
        return value

    def text(self, value: Any, path: KeyPath):
        if not isinstance(value, str):
            self.problem(path, f"expected text, got {_kind(value)}")
            return None
        return value

    def vector3(self, dimension: str | None, what: str = "[x, y, z] (three lengths in cm)"):
        convert = self.quantity(dimension)

        def vec(value: Any, path: KeyPath):
            if not isinstance(value, list) or len(value) != 3:
                self.problem(path, f"expected {what}, got {_kind(value)}")
                return None
            items = [convert(v, path + (i,)) for i, v in enumerate(value)]
            return None if any(v is None for v in items) else tuple(items)

        return vec


def _kind(value: Any) -> str:
    if value is None:
        return "nothing (an empty value)"
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, str):
        return f"the text {value!r}"
    if isinstance(value, float) and not math.isfinite(value):
        return getattr(value, "text", None) or repr(value)
    if isinstance(value, float):
        return f"float {float(value)!r}"
    return f"{type(value).__name__} {value!r}"


def parse_profile(text: str, filename: str) -> Profile:
    """Parse profile text; raise :class:`ProfileError` with every problem found."""
    data, lines, problems = load_tree(text, filename)
    r = _Reader(filename, lines, data)
    r.problems.extend(problems)
    if data is None and not problems:
        r.problems.append(Problem(filename, 1, "", "the file is empty; a profile starts with 'spidercal: 1'"))
    if data is None or data is REJECTED:
        raise ProfileError(r.sorted())
    if not isinstance(data, dict):
        r.problem((), f"expected a profile (a mapping starting with 'spidercal: 1'), got {_kind(data)}")
        raise ProfileError(r.sorted())

    # The version key comes first: a newer format is not worth reading further.
    version = data.get("spidercal", _MISSING)
    if version is _MISSING:
        r.problem((), "not a spidercal profile: the version key 'spidercal: 1' is missing")
        raise ProfileError(r.sorted())
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        r.problem(("spidercal",), f"the format version must be a whole number like 1, got {_kind(version)}")
        raise ProfileError(r.sorted())
    if version > FORMAT_VERSION:
        r.problem(
            ("spidercal",),
            f"this profile is format {version}, newer than this spidercal understands ({FORMAT_VERSION}); "
            "please update spidercal",
        )
        raise ProfileError(r.sorted())

    angle, length, number = r.quantity(ANGLE), r.quantity(LENGTH), r.quantity(None)
    w = r.within
    servo_fields: dict[str, Any] = {
        "model": (r.text, ServoSpec.model),
        "center_us": (w(number, 500, 2500, "µs", "pulse centre"), ServoSpec.center_us),
        "us_per_rad": (w(number, 50, 5000, "µs/rad", "pulse per radian", True), ServoSpec.us_per_rad),
        "range": (w(angle, 0, math.pi, "rad", "usable range either side", True), ServoSpec.range),
        "travel": (w(angle, 0, 2 * math.pi, "rad", "servo travel", True), ServoSpec.travel),
        "max_speed": (w(number, 0, 100, "rad/s", "servo speed", True), ServoSpec.max_speed),
        "max_accel": (w(number, 0, 1e5, "rad/s²", "servo acceleration", True), ServoSpec.max_accel),
        "max_jerk": (w(number, 0, 1e8, "rad/s³", "servo jerk", True), ServoSpec.max_jerk),
        "torque": (w(number, 0, 100, "N·m", "servo torque", True), ServoSpec.torque),
        "max_load": (w(number, 0, 1, "", "share of the stall torque a plan may ask", True), ServoSpec.max_load),
        "stiffness": (w(number, 0, 1e4, "N·m/rad", "servo stiffness", True), ServoSpec.stiffness),
        "rotor_inertia": (w(number, 0, 1, "kg·m²", "rotor inertia", True), ServoSpec.rotor_inertia),
        "spline_teeth": (w(r.integer, 4, 100, "teeth", "spline"), ServoSpec.spline_teeth),
    }
    assert set(servo_fields) == set(SERVO_KEYS)
    override_fields = {k: (conv, _MISSING) for k, (conv, _) in servo_fields.items()}

    def servo_overrides(raw: dict, path: KeyPath) -> dict[str, Any]:
        out = {}
        for key in SERVO_KEYS:
            if key in raw:
                value = override_fields[key][0](raw[key], path + (key,))
                if value is not None:
                    out[key] = value
        return out

    def joints(value: Any, path: KeyPath):
        if not isinstance(value, list):
            r.problem(path, f"expected a list of joints (1 hip yaw, 2 hip pitch, 3 knee), got {_kind(value)}")
            return None
        out = []
        joint_fields = {
            "channel": (w(r.integer, 0, 31, "", "channel"), _MISSING),
            "offset": (w(angle, -2 * math.pi, 2 * math.pi, "rad", "joint zero"), _MISSING),
            "direction": (r.integer, _MISSING),
            "assembly_offset": (w(angle, -math.pi, math.pi, "rad", "assembly offset"), 0.0),
            "negative_limit": (w(angle, -math.pi, math.pi, "rad", "limit"), None),
            "positive_limit": (w(angle, -math.pi, math.pi, "rad", "limit"), None),
        }
        all_fields = {**joint_fields, **{k: (lambda v, p: v, None) for k in SERVO_KEYS}}
        for i, raw in enumerate(value):
            p = path + (i,)
            fields = r.mapping(raw, p, all_fields, "joint settings")
            if fields is None:
                out.append(None)
                continue
            overrides = servo_overrides(raw, p)
            fields = {k: fields[k] for k in joint_fields}
            out.append(None if _failed(fields, joint_fields) else Joint(**fields, servo=overrides))
        return out

    leg_fields = {
        "mount": (w(r.vector3(LENGTH), -100, 100, "cm", "mount coordinate"), _MISSING),
        "d1": (w(length, 0, 100, "cm", "link length"), _MISSING),
        "d2": (w(length, 0, 100, "cm", "link length", True), _MISSING),
        "d3": (w(length, 0, 100, "cm", "link length", True), _MISSING),
        "d3x": (w(length, -20, 20, "cm", "foot tip offset"), 0.0),
        "joints": (joints, _MISSING),
        "masses": (w(r.vector3(None, "[coxa, femur, tibia] (three masses in g)"), 0, 10_000, "g", "link mass"), None),
    }

    def legs(value: Any, path: KeyPath):
        if not isinstance(value, dict):
            r.problem(path, f"expected a mapping of legs (RF, RB, LF, LB), got {_kind(value)}")
            return None
        out: dict[str, Leg] = {}
        for name, raw in value.items():
            p = path + (name,)
            if name not in LEGS:
                close = [leg for leg in LEGS if leg == str(name).upper()] or difflib.get_close_matches(str(name), LEGS, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                r.problem(p, f"unknown leg {name!r}{hint}; legs are RF, RB, LF, LB")
                continue
            fields = r.mapping(raw, p, leg_fields, "leg settings")
            if fields is None or _failed(fields, leg_fields) or any(j is None for j in fields["joints"]):
                continue
            out[name] = Leg(**fields)
        return out

    def history(value: Any, path: KeyPath):
        if value is None:
            return []
        if not isinstance(value, list):
            r.problem(path, f"expected a list of changes, got {_kind(value)}")
            return []
        out = []
        entry_fields = {
            "when": (_timestamp(r), _MISSING),
            "what": (r.text, _MISSING),
            "old": (_recorded_value(r), None),
            "new": (_recorded_value(r), None),
            "note": (r.text, None),
        }
        for i, raw in enumerate(value):
            fields = r.mapping(raw, path + (i,), entry_fields, "change records (when, what, old, new)", allow_empty=("old", "new"))
            if fields is not None and not _failed(fields, entry_fields):
                out.append(HistoryEntry(**fields))
        return out

    def section(fields: dict[str, Any], what: str, build: Callable[..., Any]):
        def convert(value: Any, path: KeyPath):
            out = r.mapping(value, path, fields, what)
            return None if out is None or _failed(out, fields) else build(**out)

        return convert

    top_fields = {
        "spidercal": (lambda v, p: v, _MISSING),
        "name": (r.text, _MISSING),
        "description": (r.text, None),
        "servo": (section(servo_fields, "servo settings", ServoSpec), ServoSpec()),
        "controller": (
            section(
                {
                    "type": (_choice(r, ("maestro", "ssc32")), _MISSING),
                    "baud": (w(r.integer, 300, 4_000_000, "baud", "baud rate"), None),
                    "min_us": (w(number, 0, 4095.75, "µs", "pulse"), None),
                    "max_us": (w(number, 0, 4095.75, "µs", "pulse"), None),
                    "channels": (w(r.integer, 1, 32, "", "channel count"), None),
                    "crc": (r.boolean, None),
                },
                "controller settings",
                Controller,
            ),
            _MISSING,
        ),
        "body": (
            section(
                {"height": (w(length, 0, 100, "cm", "body height"), _MISSING),
                 "com": (w(r.vector3(LENGTH), -50, 50, "cm", "centre-of-mass coordinate"), _MISSING),
                 "mass": (w(number, 0, 100_000, "g", "trunk mass", True), None),
                 "foot_radius": (w(length, 0, 5, "cm", "foot radius"), None)},
                "body settings",
                Body,
            ),
            _MISSING,
        ),
        "gait": (
            section(
                {
                    "step_height": (w(length, 0, 50, "cm", "step height", True), _MISSING),
                    "r_off": (w(length, 0, 100, "cm", "sector radius"), _MISSING),
                    "r_reach": (w(length, 0, 100, "cm", "sector depth", True), _MISSING),
                    "phi_op": (w(angle, 0, math.pi, "rad", "sector width", True), Gait.phi_op),
                    "stability_margin": (w(length, 0, 20, "cm", "stability margin"), Gait.stability_margin),
                    "rate_hz": (w(number, 1, 1000, "Hz", "tick rate"), Gait.rate_hz),
                    "max_body_accel": (w(number, 0, 10_000, "cm/s²", "body acceleration", True), Gait.max_body_accel),
                    "max_body_jerk": (w(number, 0, 1e6, "cm/s³", "body jerk", True), Gait.max_body_jerk),
                },
                "gait settings",
                Gait,
            ),
            _MISSING,
        ),
        "legs": (legs, _MISSING),
        "history": (history, []),
    }
    fields = r.mapping(data, (), top_fields, "profile settings")
    if r.problems or fields is None:
        raise ProfileError(r.sorted())
    fields["version"] = fields.pop("spidercal")
    return Profile(**fields, lines=lines)


def _failed(values: dict[str, Any], fields: dict[str, Any]) -> bool:
    """A required field that failed to convert (optional ones may be None)."""
    return any(values[k] is None and d is _MISSING for k, (_, d) in fields.items())


def _choice(r: _Reader, options: tuple[str, ...]):
    def convert(value: Any, path: KeyPath):
        if value not in options:
            close = difflib.get_close_matches(str(value), options, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            r.problem(path, f"expected one of {', '.join(options)}, got {_kind(value)}{hint}")
            return None
        return value

    return convert


def _recorded_value(r: _Reader):
    """A history entry's old or new value: plain data that a profile can hold and write back."""

    def convert(value: Any, path: KeyPath):
        if isinstance(value, (datetime, date)):
            return value.isoformat()
        if value is None or isinstance(value, (bool, str)):
            return value
        if isinstance(value, int):
            return value
        if isinstance(value, float):
            if math.isfinite(value):
                return float(value)
            r.problem(path, f"a recorded value must be a finite number, text or a list of them, got {value!r}")
            return None
        if isinstance(value, list):
            return [convert(v, path + (i,)) for i, v in enumerate(value)]
        if isinstance(value, dict):
            return {str(k): convert(v, path + (k,)) for k, v in value.items()}
        r.problem(path, f"a recorded value must be a number, text or a list of them, got {_kind(value)}")
        return None

    return convert


def _timestamp(r: _Reader):
    def convert(value: Any, path: KeyPath):
        if isinstance(value, datetime):
            return value.isoformat().replace("+00:00", "Z")
        if isinstance(value, date):
            return value.isoformat()
        if isinstance(value, str):
            return value
        r.problem(path, f"expected a time like 2026-12-13T22:15:00Z, got {_kind(value)}")
        return None

    return convert


def read_profile(path: str | Path) -> Profile:
    """Read and parse a profile file; :class:`ProfileError` (exit 2) if it can't be."""
    path = Path(path)
    name = str(path)
    try:
        raw = read_regular(path, MAX_BYTES)  # never more than the bound; a FIFO or a device: refused
    except NotRead as exc:
        if exc.kind == "folder":
            reason = "is a folder, not a profile file"
        elif exc.kind == "too-big":
            reason = f"the file is {exc.size:,} bytes, more than a profile may be ({MAX_BYTES:,})"
        else:
            reason = exc.reason
        raise ProfileError([Problem(name, None, "", reason)]) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise ProfileError([Problem(name, line, "", "not UTF-8 text")]) from None
    profile = parse_profile(text, name)
    profile.source = path
    profile.digest = hashlib.sha256(raw).hexdigest()
    return profile
