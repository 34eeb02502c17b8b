"""The guided calibration pass behind `spidercal calibrate`: the steps and their bookkeeping.

For each servo, in order: **channel** (wiggle it: did the right joint move?),
**direction** (nudge it positive: which way did it turn?), **zero** (jog it to
the joint's zero, record), **limits** (jog to each end, record). Every answer
goes into a :class:`CalibrationSession`, which is saved after each servo to a
progress file beside the profile (``NAME.yaml.calibrate.json``) so an
interrupted pass resumes where it stopped. At the end the changes are shown
against the profile and written in **one** atomic save, each with its history
entry.

This module holds no terminal code. :class:`CalibrationPass` is the pass's step
machine; it talks through the callbacks it is given (:class:`PassCallbacks`: ask,
confirm, say, show the changes), so the CLI only asks and prints, and a script or a
test can answer as well.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

from .errors import BadInput, Refused
from .fileio import atomic_write
from .kinematics import JOINTS, LEGS, sigma_to_q, us_to_sigma
from .profile.model import Profile
from .units import no_negative_zero
from .untrusted import read_regular

STEPS = ("channel", "direction", "zero", "negative_limit", "positive_limit")
WIGGLE = 0.05  # rad either side of the zero, for the channel check
NUDGE = 0.10  # rad, for the direction test

#: what "positive" looks like on each joint (docs/reference.md#body-frame-and-names, eq. 2.1)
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
        if not path.exists():
            return None
        try:
            doc = json.loads(read_regular(path, 10_000_000).decode("utf-8"))  # a FIFO or a device: refused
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


def load_for_motion(profile_name) -> Profile:
    """The profile ``profile_name`` names (a file, or a bundled profile's name; None: the
    reference robot), if it passes validation: errors refuse (:class:`ProfileInvalid`,
    nothing moved); warnings are allowed."""
    from .errors import Problem, ProfileInvalid
    from .profile import load
    from .validation import validate_profile

    p = load(profile_name)
    report = validate_profile(p)
    if report.errors:
        raise ProfileInvalid(
            [Problem(report.file, f.line, f.path, f.message) for f in report.errors],
            hint=f"nothing moved; run `spidercal validate {report.file}`",
        )
    return p


def is_bundled(profile: Profile) -> bool:
    """Whether ``profile`` was read from the profiles shipped with spidercal."""
    from .profile import bundled_dir

    return bundled_dir().resolve() in Path(profile.source).resolve().parents


def require_writable(profile: Profile) -> None:
    """:class:`Refused` for a bundled profile, which is never written (saying how to make
    one's own)."""
    if is_bundled(profile):
        raise Refused(
            f"{profile.name} is a bundled profile and is never written; make your own first: "
            f"spidercal profile new myspider --from {profile.name}, then --profile myspider.yaml"
        )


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

    The chain (docs/reference.md#calibration-chain): σ = direction·(q − assembly_offset), µs = center + k·σ.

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
        raise Refused(f"{name}: q {q:+.4f} rad is not below the joint's zero, and a negative limit must lie below it; nothing recorded")
    if what == "positive-limit" and not q > 0:
        raise Refused(f"{name}: q {q:+.4f} rad is not above the joint's zero, and a positive limit must lie above it; nothing recorded")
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
    if twice == 0 and re.fullmatch(r"[+-]?\d*\.?\d+(?:pi|deg|rad)?", text.strip()):
        # one signed term mirrors by its sign: -0.25pi → 0.25pi, not -(-0.25pi)
        bare = text.strip().lstrip("+")
        text = bare[1:] if bare.startswith("-") else f"-{bare}"
    else:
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


# --- the pass: calibrate's step machine ---------------------------------------------------


class QuitPass(Exception):
    """The person asked to stop (``q``): the pass ends, its progress kept."""


@dataclass
class PassCallbacks:
    """How a :class:`CalibrationPass` talks to whoever runs it.

    - ``ask(question) -> str``: one answer line (stripped); raise :class:`EOFError` when the
      answers ended (a script ran out) and :class:`QuitPass` when the person quits; both
      stop the pass with its progress kept;
    - ``confirm(question) -> bool``: a yes/no question (EOFError and QuitPass as for ``ask``);
    - ``say(text, style)``: one line of output; ``style`` is ``None``, ``"bold"`` (a
      servo's heading) or ``"yellow"`` (a refusal: the pass goes on);
    - ``parse_angle(text) -> float``: a typed move in rad or with a unit (``-3deg``),
      :class:`BadInput` when it is not one;
    - ``show_changes(rows)``: the changes about to be saved, ``(key, now, new)`` texts.
    """

    ask: Callable[[str], str]
    confirm: Callable[[str], bool]
    say: Callable[[str, "str | None"], None]
    parse_angle: Callable[[str], float]
    show_changes: Callable[[list[tuple[str, str, str]]], None]


@dataclass
class PassResult:
    """How a pass ended: ``"saved"`` (``profile`` is the profile as written),
    ``"unchanged"`` (nothing to write), ``"quit"`` (the person quit; progress kept),
    ``"ended"`` (the answers ran out before the pass did; progress kept) or ``"declined"``
    (the save was declined, progress kept). ``where`` says where a quit or an end came;
    Ctrl-C raises :class:`~spidercal.errors.Interrupted`, with where and the progress."""

    outcome: str
    profile: Profile | None = None
    where: str = ""


def _written(value: Any) -> str:
    """A profile value as a person reads it: its expression as written, a number to 0.0001 rad
    (not 0.7553981633974483), and a limit not in the file as the servo's edge (not None)."""
    text = getattr(value, "text", None)
    if text is not None:
        return str(text)
    if value is None:
        return "(not set: the servo's edge)"
    if isinstance(value, float):
        from .units import no_negative_zero

        return f"{no_negative_zero(value):.4f}".rstrip("0").rstrip(".") if value != int(value) else f"{value:g}"
    return str(value)


def _base(leg: str, j: int) -> str:
    return f"legs.{leg}.joints[{j - 1}]"


class CalibrationPass:
    """``spidercal calibrate``'s steps over the servos of ``profile``, servo by servo:
    channel (wiggle: did the right joint move? if not, which channel is it on: moved, or
    swapped with the servo there), direction (nudge positive: flipped if it turned the
    other way), zero, negative and positive limit (jog, then record where it stands).

    Constructing it reads the progress of an earlier pass (:func:`progress_path`; say
    ``restart`` to drop it), refusing when the profile changed since that began, and puts
    its pending values into ``profile``; open the rig on that profile afterwards and hand
    it to :meth:`run`. Every answer is kept in :attr:`session`, saved after each servo;
    nothing touches the profile's file until the end, where the changes are shown and,
    confirmed, written in one atomic save with their history.
    """

    def __init__(self, profile: Profile, callbacks: PassCallbacks, restart: bool = False, speed: float = 1.0):
        self.profile = profile
        self.io = callbacks
        self.speed = speed
        self.path = Path(profile.source)
        self.progress = progress_path(self.path)
        session = None if restart else CalibrationSession.load(self.progress)
        if session is not None and session.profile_digest != profile.digest:
            raise Refused(f"{self.path} changed since the calibration in {self.progress} began; run again with --restart to start over")
        if session is None:
            session = CalibrationSession(profile.digest)
        else:
            self.say(f"resuming: {len(session.done)} servo(s) done ({', '.join(session.done) or 'none'}), {len(session.changes)} change(s) pending")
        session.apply(profile)
        self.session = session
        self.rig = None
        self.where = "the start"  # the step the pass is in, for a quit, an end of input or a Ctrl-C

    def say(self, text: str, style: str | None = None) -> None:
        self.io.say(text, style)

    # --- the whole pass --------------------------------------------------
    def run(self, rig, order: list[tuple[str, int]]) -> PassResult:
        """Calibrate the servos of ``order`` (:func:`servo_order`) on ``rig`` (a
        :class:`~spidercal.rig.Rig` on this profile, not yet connected), then offer the
        one save. Refusals of a move or a record are said and the pass goes on; device
        errors propagate (the progress of finished servos is kept)."""
        from .errors import Interrupted

        self.rig = rig
        with rig:
            self.say(f"calibrating {self.profile.name} ({self.path}) on {rig.identity}")
            try:
                for servo in order:
                    if f"{servo[0]}.{servo[1]}" in self.session.done:
                        continue
                    self.calibrate_servo(servo)
            except (EOFError, QuitPass, KeyboardInterrupt) as exc:
                self.session.save(self.progress)
                from .units import count

                kept = (f"progress kept in {self.progress} ({len(self.session.done)} of {count(len(order), 'servo')} done, "
                        f"{count(len(self.session.changes), 'change')} pending, nothing written to the profile yet): "
                        "run the same command again to resume")
                if isinstance(exc, KeyboardInterrupt):
                    raise Interrupted(f"calibrate stopped at {self.where}; the servo holds where it is, powered; {kept}") from None
                if isinstance(exc, QuitPass):
                    self.say(f"\nquit at {self.where}; {kept}")
                    return PassResult("quit", where=self.where)
                return PassResult("ended", where=f"the answers ended at {self.where}, before the pass did; {kept}")
        return self.finish()

    def calibrate_servo(self, servo: tuple[str, int]) -> None:
        """All steps for one servo, then its progress saved."""
        from .profile.model import JOINT_LABELS

        leg, j = servo
        name = f"{leg}.{j}"
        spec = self.rig.spec(servo)
        self.say(f"\n== {name} {JOINT_LABELS[j]}, channel {spec.channel} ==", "bold")
        self.where = f"{name}'s channel check"
        self.check_channel(servo)
        self.where = f"{name}'s direction test"
        self.check_direction(servo)
        self.where = f"{name}'s zero"
        self.jog_then_record(servo, f"[zero] jog {name} to its zero ({ZERO_MEANS[j]}).", "zero", keep=True)
        self.where = f"{name}'s negative limit"
        self.jog_then_record(servo, f"[negative limit] jog {name} to where it must stop on the negative side.", "negative-limit", keep=True)
        self.where = f"{name}'s positive limit"
        self.jog_then_record(servo, f"[positive limit] jog {name} to where it must stop on the positive side.", "positive-limit", keep=True)
        self.where = f"{name}, back at its zero"
        self.rig.move({servo: 0.0}, speed_limit=self.speed)
        self.session.done.append(name)
        self.session.save(self.progress)

    # --- the steps -------------------------------------------------------
    def change(self, what: str, value: Any, note: str) -> None:
        """One answer: kept in the session, in the profile, and in the rig's safety gate."""
        self.session.add(what, value, note)
        self.profile.set(what, value)
        self.rig.recalibrate(self.profile)

    def _move(self, servo, q: float) -> None:
        self.rig.move({servo: q}, speed_limit=self.speed, recording_limits=True)

    def check_channel(self, servo: tuple[str, int]) -> None:
        """1. wiggle around the zero until the person says the right joint moved (or skips)."""
        from .profile.model import JOINT_LABELS

        p, rig = self.profile, self.rig
        leg, j = servo
        name = f"{leg}.{j}"
        while True:
            for q in (0.0, WIGGLE, -WIGGLE, 0.0):
                self._move(servo, q)
            if self.io.confirm(f"[channel] {name} wiggled on channel {rig.spec(servo).channel}. Did the {leg} {JOINT_LABELS[j]} move?"):
                return
            rig.relax([servo])
            answer = self.io.ask(f"  which channel is {name} plugged into? (number; enter skips {name})")
            if not answer:
                return
            if not (answer.isascii() and answer.isdigit()) or int(answer) >= p.controller.channel_count:
                self.say(f"  not a channel of this {p.controller.channel_count}-channel controller", "yellow")
                continue
            wanted, current = int(answer), p.joint(leg, j).channel
            if wanted == current:
                self.say(f"  {name} is on channel {current} already", "yellow")
                continue
            others = [o for o in servo_order() if o != servo and p.joint(*o).channel == wanted]
            if others:
                # two servos on one channel drive each other's joints: swap, or nothing
                ol, oj = others[0]
                other = f"{ol}.{oj}"
                if not self.io.confirm(f"  channel {wanted} is {other}'s: swap them ({name} on {wanted}, {other} on {current})?"):
                    self.say(f"  not changed: {name} stays on channel {current}", "yellow")
                    continue
                self.change(f"{_base(ol, oj)}.channel", current, f"spidercal calibrate {name}: swapped channels with {other}")
                self.say(f"  {other} channel = {current}")
            self.change(f"{_base(leg, j)}.channel", wanted, f"spidercal calibrate {name}: moved to channel {wanted}")
            self.say(f"  {name} channel = {wanted}")

    def check_direction(self, servo: tuple[str, int]) -> None:
        """2. nudge positive: a servo that turned the other way has its direction flipped
        (its explicit limits mirrored, :func:`record_changes`)."""
        leg, j = servo
        name = f"{leg}.{j}"
        self._move(servo, 0.0)
        self._move(servo, NUDGE)
        if not self.io.confirm(f"[direction] {name} moved +{NUDGE} rad: positive means {POSITIVE_MEANS[j]}. Did it turn that way?"):
            changes = record_changes(self.profile, leg, j, "direction", None)
            for line in describe_changes(changes, self.profile):
                self.say(f"  {name} {line}")
            for c in changes:
                self.change(c.path, c.value, f"spidercal calibrate {name}: direction test" + (f": {c.why}" if c.why else ""))
        self._move(servo, 0.0)

    def jog_then_record(self, servo: tuple[str, int], prompt: str, record_key: str, keep: bool) -> None:
        """3., 4. jog by typed moves (``+0.02``, ``-3deg``, ``=0.5`` to go to q 0.5) until an
        empty answer records ``record_key`` (a :data:`RECORDS` name) where the servo is —
        read back first: only where it got to — or ``k`` (with ``keep``) keeps the value."""
        p, rig = self.profile, self.rig
        leg, j = servo
        while True:
            q = rig.commanded[servo]
            where = "off" if q is None else f"q {no_negative_zero(q):+.4f} rad, {rig.spec(servo).us(q):.1f} µs"
            answer = self.io.ask(f"{prompt} [{where}] move (+0.02, -3deg, =0.5), enter records{', k keeps it' if keep else ''}:")
            if answer == "":
                missed = rig.verify([servo])
                if missed:  # only where the servo got to
                    self.say(f"  not recorded: {missed[0]}", "yellow")
                    continue
                us = None if q is None else rig.spec(servo).us(q)
                try:
                    changes = record_changes(p, leg, j, record_key, us)
                except Refused as exc:
                    self.say(f"  {exc}", "yellow")
                    continue
                for line in describe_changes(changes, p):
                    self.say(f"  {leg}.{j} {line}")
                for c in changes:
                    self.change(c.path, c.value, f"spidercal calibrate {leg}.{j} {record_key} at {us:.2f} µs" + (f": {c.why}" if c.why else ""))
                return
            if keep and answer.lower() == "k":
                return
            if answer.lower() in ("q", "quit"):
                raise QuitPass
            try:
                if answer.startswith("="):
                    target = self.io.parse_angle(answer[1:])
                else:
                    if q is None:
                        raise Refused(f"{leg}.{j} is off: give a position with =, e.g. =0")
                    target = q + self.io.parse_angle(answer)
                self._move(servo, target)
            except (Refused, BadInput) as exc:  # a refused move is a message, the pass goes on
                self.say(f"  {exc}", "yellow")

    # --- the end: the diff, then one save --------------------------------
    def finish(self) -> PassResult:
        """Show what changed against the file as it is now and, confirmed, write it all in
        one atomic save (a backup, a history entry per change); :class:`Refused` when the
        file changed on disk during the pass (nothing written, progress kept)."""
        from .profile import read_profile, save_profile

        path, progress, session = self.path, self.progress, self.session
        fresh = read_profile(path)
        if fresh.digest != session.profile_digest:
            raise Refused(f"{path} changed on disk during the calibration; nothing written (progress kept in {progress})")
        real = [c for c in session.changes if fresh.get(c.what) != c.value]
        if not real:
            progress.unlink(missing_ok=True)
            self.say("no changes: the profile already holds these values")
            return PassResult("unchanged")
        self.io.show_changes([(c.what, _written(fresh.get(c.what)), _written(c.value)) for c in real])
        try:
            ok = self.io.confirm(f"write these {len(real)} change(s) to {path} (the old file is kept as .bak)?")
        except (EOFError, QuitPass):
            ok = False
        if not ok:
            session.save(progress)
            self.say(f"nothing written; progress kept in {progress}")
            return PassResult("declined")
        entries = session.record_into(fresh)
        written = save_profile(fresh)
        progress.unlink(missing_ok=True)
        self.say(f"saved {len(entries)} change(s) to {written}; previous version in {written.name}.bak")
        return PassResult("saved", fresh)
