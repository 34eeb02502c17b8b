"""The guided calibration pass behind `spidercal calibrate`: the steps and their bookkeeping.

For each servo, in order: **channel** (wiggle it: did the right joint move?),
**direction** (nudge it positive: which way did it turn?), **zero** (jog it to
the joint's zero, record), **limits** (jog to each end, record). Every answer
goes into a :class:`CalibrationSession`, which is saved after each servo to a
progress file beside the profile (``NAME.yaml.calibrate.json``) so an
interrupted pass resumes where it stopped. At the end the changes are shown
against the profile and written in **one** atomic save, each with its history
entry.

This module holds no terminal code: the CLI asks the questions and feeds the
answers in (so a script can answer them too).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .errors import Refused

from .fileio import atomic_write
from .kinematics import JOINTS, LEGS, sigma_to_q, us_to_sigma
from .profile.model import Profile

STEPS = ("channel", "direction", "zero", "negative_limit", "positive_limit")

#: what "positive" looks like on each joint (SPEC §1.1, eq. 2.1)
POSITIVE_MEANS = {
    1: "the leg swings clockwise seen from above (from forward toward the right)",
    2: "the thigh (femur) tips down",
    3: "the knee folds further: the foot moves down and in",
}
ZERO_MEANS = {
    1: "the leg points straight out along its quadrant's diagonal (45° between forward/back and the side)",
    2: "the thigh sits at its design zero (offset -0.16pi: tipped up about 29°)",
    3: "the shin is at right angles to the thigh (offset 0.5pi)",
}


def progress_path(profile_path: Path) -> Path:
    return profile_path.with_name(profile_path.name + ".calibrate.json")


@dataclass
class PendingChange:
    what: str  # key path
    value: Any
    note: str


@dataclass
class CalibrationSession:
    """What the pass has found so far; survives interruptions in the progress file."""

    profile_digest: str | None
    done: list[str] = field(default_factory=list)  # servo names fully calibrated
    changes: list[PendingChange] = field(default_factory=list)

    @classmethod
    def load(cls, path: Path) -> "CalibrationSession | None":
        """The progress kept in ``path`` (None if there is none); :class:`BadInput` (exit 2)
        naming the file when it cannot be what a pass wrote."""
        from .errors import BadInput

        if not path.exists():
            return None
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            digest, done, changes = doc.get("profile_digest"), doc.get("done", []), doc.get("changes", [])
            if doc.get("spidercal_calibrate") != 1 or not isinstance(digest, (str, type(None))) \
                    or not isinstance(done, list) or not all(isinstance(d, str) for d in done) or not isinstance(changes, list):
                raise ValueError("not the progress of a calibration pass")
            pending = []
            for c in changes:
                if not isinstance(c, dict) or not isinstance(c.get("what"), str) or not isinstance(c.get("note"), str):
                    raise ValueError(f"a change that is not a change: {str(c)[:60]}")
                pending.append(PendingChange(c["what"], c.get("value"), c["note"]))
        except (OSError, ValueError, AttributeError, RecursionError) as exc:
            raise BadInput(f"{path}: unreadable calibration progress ({exc}); delete it, or run calibrate with --restart") from None
        return cls(digest, list(done), pending)

    def save(self, path: Path) -> None:
        doc = {"spidercal_calibrate": 1, **asdict(self)}
        atomic_write(path, (json.dumps(doc, indent=1) + "\n").encode("utf-8"), like=path)

    def add(self, what: str, value: Any, note: str) -> None:
        # a later answer for the same key replaces the earlier one
        self.changes = [c for c in self.changes if c.what != what]
        self.changes.append(PendingChange(what, value, note))

    def apply(self, profile: Profile) -> None:
        """Put the pending values into ``profile`` (no history: :meth:`record_into` does that)."""
        for c in self.changes:
            profile.set(c.what, c.value)

    def record_into(self, profile: Profile) -> list:
        """Record every change with its history entry; returns the entries of real changes."""
        entries = []
        for c in self.changes:
            if profile.get(c.what) != c.value:
                entries.append(profile.record(c.what, c.value, note=c.note))
        return entries


def servo_order(only: list[tuple[str, int]] | None = None) -> list[tuple[str, int]]:
    every = [(leg, j) for leg in LEGS for j in JOINTS]
    return [s for s in every if only is None or s in only]


# --- what a record changes ---------------------------------------------------------------

RECORDS = ("zero", "negative-limit", "positive-limit", "direction")


@dataclass(frozen=True)
class RecordChange:
    """One value a record sets: ``path`` in the profile, its ``value``, and ``why`` when it
    follows from another change (a limit kept where it was on the robot)."""

    path: str
    value: Any
    why: str = ""


def record_changes(profile: Profile, leg: str, joint: int, what: str, us: float | None) -> list[RecordChange]:
    """What recording ``what`` at pulse ``us`` (the servo's position now) sets — the value
    itself first, then what must move with it so that nothing else changes on the robot.

    The chain (SPEC §1.4): σ = direction·(q − assembly_offset), µs = center + k·σ.

    - **zero**: this pulse becomes q = 0, i.e. ``assembly_offset' = −direction·σ``. An explicit
      limit L sits at the pulse of σ = direction·(L − a); to stay at that pulse it shifts by
      the same amount, L' = L + (a' − a). (Implicit limits, a ∓ range, follow by themselves.)
    - **a limit**: the q of this pulse under the current calibration.
    - **direction**: flipped. The same pulse now means the mirror image around a, q' − a = −(q − a),
      so the limits swap sides and mirror: negative' = 2a − positive, positive' = 2a − negative
      (an implicit one stays implicit).

    Raises :class:`Refused` for a record that makes no sense (the servo off, past its travel,
    a limit on the wrong side of the zero, a zero past a limit).
    """
    if what not in RECORDS:
        raise ValueError(f"what must be one of {RECORDS}, not {what!r}")
    base = f"legs.{leg}.joints[{joint - 1}]"
    jt = profile.joint(leg, joint)
    a = float(jt.assembly_offset)
    neg = None if jt.negative_limit is None else float(jt.negative_limit)
    pos = None if jt.positive_limit is None else float(jt.positive_limit)
    name = f"{leg}.{joint}"
    if what == "direction":
        out = [RecordChange(f"{base}.direction", -jt.direction)]
        if neg is not None or pos is not None:
            new_neg = None if pos is None else _mirrored(jt.positive_limit, a)
            new_pos = None if neg is None else _mirrored(jt.negative_limit, a)
            why = "mirrored with the direction (the same pulses on the robot)"
            out.append(RecordChange(f"{base}.negative_limit", new_neg, why))
            out.append(RecordChange(f"{base}.positive_limit", new_pos, why))
        return out
    if us is None:
        raise Refused(f"{name} is off (no pulses): move it to the position first (jog), then record")
    if not math.isfinite(us):
        raise Refused(f"{name}: {us} µs is not a pulse; nothing recorded")
    servo = profile.servo_for(leg, joint)
    sigma = us_to_sigma(us, servo.center_us, servo.us_per_rad)
    if abs(sigma) > servo.travel / 2 + 1e-9:
        raise Refused(f"{name}: {us:.1f} µs is past the servo's nominal travel; nothing recorded")
    if what == "zero":
        new_a = round(-sigma_to_q(sigma, jt.direction, 0.0), 4) + 0.0  # the a that puts q = 0 here
        shift = new_a - a
        out = [RecordChange(f"{base}.assembly_offset", new_a)]
        why = f"shifted {shift:+.4f} rad with the zero (the same pulse on the robot)"
        for key, limit, side in (("negative_limit", neg, -1), ("positive_limit", pos, +1)):
            if limit is None:
                continue
            moved = _shifted(getattr(jt, key), shift)
            if side * moved <= 0:
                raise Refused(
                    f"{name}: the new zero would be past its {key} (which would sit at q {moved:+.4f} rad): "
                    "record the limits again first, or check the position; nothing recorded"
                )
            if abs(shift) > 1e-12:
                out.append(RecordChange(f"{base}.{key}", moved, why))
        return out
    q = round(sigma_to_q(sigma, jt.direction, a), 4) + 0.0
    if what == "negative-limit" and not q < 0:
        raise Refused(f"{name}: q {q:+.4f} rad is not below the joint's zero, where a negative limit must be; nothing recorded")
    if what == "positive-limit" and not q > 0:
        raise Refused(f"{name}: q {q:+.4f} rad is not above the joint's zero, where a positive limit must be; nothing recorded")
    key = "negative_limit" if what == "negative-limit" else "positive_limit"
    return [RecordChange(f"{base}.{key}", q)]


def _shifted(value: Any, shift: float) -> float:
    """``value + shift``; an expression keeps its text (``-0.25pi`` → ``-0.25pi-0.1``)."""
    from .profile.model import Expr

    from .units import evaluate

    moved = _clean(float(value) + shift)
    text = getattr(value, "text", None)
    if text is None:
        return moved
    # fold into a trailing constant: 0.34pi+0.02 shifted +0.0111 → 0.34pi+0.0311
    m = re.fullmatch(r"(.*[^\d.\s][^+-]*?)\s*([+-]\s*\d+(?:\.\d*)?)", text)
    head, const = (m.group(1), float(m.group(2).replace(" ", ""))) if m else (text, 0.0)
    const = round(const + shift, 6)
    text = head + (f"{const:+.6f}".rstrip("0").rstrip(".") if const else "")
    return Expr(evaluate(text).value, text)  # the value exactly as the file will read back


def _mirrored(value: Any, a: float) -> float:
    """``2a − value``; an expression keeps its text (``0.34pi+0.02`` around 0.02 →
    ``0.04-(0.34pi+0.02)``)."""
    from .profile.model import Expr
    from .units import evaluate

    text = getattr(value, "text", None)
    if text is None:
        return _clean(2 * a - float(value))
    twice = round(2 * a, 6)
    text = f"-({text})" if twice == 0 else f"{twice:g}-({text})"
    return Expr(evaluate(text).value, text)


def _clean(x: float) -> float:
    """A float without the noise of its arithmetic (1e-9 rad is 0.6 nano-µs of pulse)."""
    return round(x, 9) + 0.0


def describe_changes(changes: list[RecordChange], profile_before: Profile) -> list[str]:
    """"key old → new" per change, with why for the ones that follow from the record."""
    out = []
    for c in changes:
        old = profile_before.get(c.path)
        old_text = "(default)" if old is None else str(getattr(old, "text", old))
        new_text = "(default)" if c.value is None else str(getattr(c.value, "text", c.value))
        out.append(f"{c.path.rsplit('.', 1)[1]}: {old_text} → {new_text}" + (f" ({c.why})" if c.why else ""))
    return out
