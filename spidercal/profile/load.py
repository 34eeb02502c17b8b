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
from .yamltree import Path as KeyPath
from .yamltree import REJECTED, format_path, load_tree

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
    def mapping(self, value: Any, path: KeyPath, fields: dict[str, Any], what: str) -> dict[str, Any] | None:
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
            if key in value and value[key] is None and default is None:
                out[key] = None  # an optional key left empty: as if it were not there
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
            if not math.isfinite(number):
                self.problem(path, f"expected {name}{example}, got {value!r} (NaN and infinities are not allowed)")
                return None
            return number

        return convert

    def integer(self, value: Any, path: KeyPath):
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and math.isfinite(value) and value == int(value):
                self.problem(path, f"expected a whole number, got {value!r} (write it without the decimal point)")
            else:
                self.problem(path, f"expected a whole number, got {_kind(value)}")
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
        return repr(value)
    return f"{type(value).__name__} {value!r}"


def parse_profile(text: str, filename: str) -> Profile:
    """Parse profile text; raise :class:`ProfileError` with every problem found."""
    data, lines, problems = load_tree(text, filename)
    r = _Reader(filename, lines, data)
    r.problems.extend(problems)
    if data is None and not problems:
        r.problem((), "the file is empty; a profile starts with 'spidercal: 1'")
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
    servo_fields: dict[str, Any] = {
        "model": (r.text, ServoSpec.model),
        "center_us": (number, ServoSpec.center_us),
        "us_per_rad": (number, ServoSpec.us_per_rad),
        "range": (angle, ServoSpec.range),
        "travel": (angle, ServoSpec.travel),
        "max_speed": (number, ServoSpec.max_speed),
        "max_accel": (number, ServoSpec.max_accel),
        "max_jerk": (number, ServoSpec.max_jerk),
        "torque": (number, ServoSpec.torque),
        "stiffness": (number, ServoSpec.stiffness),
        "rotor_inertia": (number, ServoSpec.rotor_inertia),
        "spline_teeth": (r.integer, ServoSpec.spline_teeth),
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
            "channel": (r.integer, _MISSING),
            "offset": (angle, _MISSING),
            "direction": (r.integer, _MISSING),
            "assembly_offset": (angle, 0.0),
            "negative_limit": (angle, None),
            "positive_limit": (angle, None),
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
        "mount": (r.vector3(LENGTH), _MISSING),
        "d1": (length, _MISSING),
        "d2": (length, _MISSING),
        "d3": (length, _MISSING),
        "d3x": (length, 0.0),
        "joints": (joints, _MISSING),
        "masses": (r.vector3(None, "[coxa, femur, tibia] (three masses in g)"), None),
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
            fields = r.mapping(raw, path + (i,), entry_fields, "change records (when, what, old, new)")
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
                    "baud": (r.integer, None),
                    "min_us": (number, None),
                    "max_us": (number, None),
                    "channels": (r.integer, None),
                },
                "controller settings",
                Controller,
            ),
            _MISSING,
        ),
        "body": (
            section(
                {"height": (length, _MISSING), "com": (r.vector3(LENGTH), _MISSING), "mass": (number, None),
                 "foot_radius": (length, None)},
                "body settings",
                Body,
            ),
            _MISSING,
        ),
        "gait": (
            section(
                {
                    "step_height": (length, _MISSING),
                    "r_off": (length, _MISSING),
                    "r_reach": (length, _MISSING),
                    "phi_op": (angle, Gait.phi_op),
                    "stability_margin": (length, Gait.stability_margin),
                    "rate_hz": (number, Gait.rate_hz),
                    "max_body_accel": (number, Gait.max_body_accel),
                    "max_body_jerk": (number, Gait.max_body_jerk),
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
                return value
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
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ProfileError([Problem(name, None, "", "no such file")]) from None
    except IsADirectoryError:
        raise ProfileError([Problem(name, None, "", "is a folder, not a profile file")]) from None
    except PermissionError:
        raise ProfileError([Problem(name, None, "", "permission denied")]) from None
    except OSError as exc:
        raise ProfileError([Problem(name, None, "", f"cannot read: {exc.strerror or exc}")]) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise ProfileError([Problem(name, line, "", "not UTF-8 text")]) from None
    profile = parse_profile(text, name)
    profile.source = path
    profile.digest = hashlib.sha256(raw).hexdigest()
    return profile
