"""Bring-up commands: ports, jog, record, stand, home, relax (emulate: :mod:`.emulate_cmd`)."""

from __future__ import annotations

import math
from enum import Enum
from typing import List, Optional

import typer

from . import app
from .common import angle, console, no_negative_zero, profile_option
from .common import NUMBERS
from .rigopts import RigOptions, open_rig, with_rig_options


def say_power_up(rig, servos, out, then: str = "") -> None:
    """Servos that are off come on one at a time: say so, rather than seconds of silence."""
    from ..rig import POWER_UP_PAUSE
    from ..units import count

    off = rig.powered_off(servos)
    if off:
        pause = f" ({POWER_UP_PAUSE * len(off):.1f} s)" if rig.realtime else ""
        out.print(f"powering up {count(len(off), 'servo')} one at a time{pause}{then}", soft_wrap=True)
        out.file.flush()


def stand_up(rig, q0, out, say: bool = True) -> None:
    """Before a walk or a drive: the servos to the neutral stance ``q0`` (4, 3) at a gentle pace,
    saying first which come on (unless ``say`` is False), and what the controller said meanwhile."""
    from ..kinematics import JOINTS, LEGS

    print_notes(rig)
    stance = {(leg, j): float(q0[i, j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS}
    if say:
        say_power_up(rig, stance, out, then=", then standing")
    rig.move(stance, speed_limit=1.0)
    print_notes(rig)


def print_notes(rig) -> None:
    """What the controller's readings said that was not believed, and what the line did that was
    not an error (bytes dropped), on stderr."""
    from ..untrusted import escaped

    line = rig.backend.notes
    for note in rig.notes + line:
        console(stderr=True).print(f"spidercal: note: {escaped(note)}", soft_wrap=True, highlight=False)
    rig.notes.clear()
    line.clear()


def profile_lock(path):
    """The profile's save lock, for a whole read-modify-write; a folder that cannot hold the
    lock is :class:`NotWritable` (exit 2), a lock held too long a refusal (exit 1)."""
    import contextlib

    from ..errors import NotWritable, Refused
    from ..fileio import LockTimeout, locked

    @contextlib.contextmanager
    def guard():
        try:
            with locked(path):
                yield
        except LockTimeout as exc:
            raise Refused(f"{exc}; nothing was recorded: try again when it is done") from None
        except PermissionError as exc:
            raise NotWritable(f"{path}: cannot write here ({exc.strerror}); nothing was recorded") from None

    return guard()


@app.command("ports")
def ports() -> None:
    """List serial ports, marking known servo controllers (Pololu Maestro: USB vendor 0x1FFB)."""
    from ..backends.ports import list_ports
    from ..untrusted import escaped

    out = console()
    found = list_ports()
    if not found:
        out.print("no serial ports found (is the controller plugged in, and its USB cable a data cable?)")
        return
    for p in found:
        mark = f"  <- {p.controller}" if p.controller else ""
        out.print(f"{escaped(p.device)}  {escaped(p.description)}  {p.vid_pid}{mark}")  # the device's own words


@app.command("jog", **NUMBERS)
@with_rig_options
def jog(
    servo: str = typer.Argument(..., help="The servo: LEG.JOINT, e.g. RF.2 (rf2, rb.femur work too)."),
    to: Optional[str] = typer.Option(None, "--to", help="Move to this joint angle q (rad, or 10deg) and exit."),
    by: Optional[str] = typer.Option(None, "--by", help="Move by this much (q, rad) and exit."),
    us: Optional[float] = typer.Option(None, "--us", help="Move to this pulse width (µs) and exit."),
    speed: float = typer.Option(1.0, "--speed", help="Slew limit, rad/s (never above servo.max_speed)."),
    profile: Optional[str] = profile_option(),
    rig_options: RigOptions = RigOptions(),
) -> None:
    """Jog one servo. With --to, --by or --us: move, read the pulse back, and exit (exit 3
    with both values when the controller holds another, e.g. clamped). Without: a live view
    of the servo with keys to nudge it and record zero, limits and direction.

    \b
    Keys in the live view:
      ←/→  h/l        nudge by the step
      ↑/↓  k/j        step ×10 / ÷10 (0.001, 0.01, 0.1 rad)
      0               go to the joint's zero (q = 0)
      c               go to the servo's pulse centre (σ = 0)
      = VALUE enter   go to a typed target: 0.3 (rad), 12deg, 0.2rad, 0.1pi, 1500us (esc cancels)
      z               record the zero here
      [  ]            record the negative / positive limit here
      d               flip the direction
      u               undo the last record
      Tab  Shift-Tab  next / previous servo
      space           relax the servo (pulses off)
      s               save the records (atomic, the old file kept as .bak)
      S NAME enter    save as a new profile NAME.yaml (the original stays as it is)
      ?               all keys on screen
      q               quit (asks first when records are unsaved)
    Nudges and typed targets may pass a recorded limit (that is how one is found) but
    never the servo's nominal travel or the controller's pulse range, nor the slew limit.
    Ctrl-C stops at once: the servos hold where they are (exit 130)."""
    from ..calibration import load_for_motion
    from ..errors import BadInput, Refused
    from ..profile import parse_servo

    leg, joint = parse_servo(servo)
    given = [name for name, v in (("--to", to), ("--by", by), ("--us", us)) if v is not None]
    if len(given) > 1:
        raise BadInput(f"{' and '.join(given)}: give one target, not several")
    if not math.isfinite(speed) or speed <= 0:
        raise BadInput(f"--speed: must be a positive number of rad/s, got {speed}")
    p = load_for_motion(profile)
    if not given:
        from .jog_view import run_jog_view

        run_jog_view(p, (leg, joint), open_rig(p, rig_options), speed)
        return
    rig = open_rig(p, rig_options)
    out = console()
    with rig:
        current = rig.commanded[(leg, joint)]
        if to is not None:
            target = angle(to, "--to")
        elif by is not None:
            if current is None:
                raise Refused(f"{leg}.{joint} is off (no pulses), so 'by' has nothing to add to: use --to or --us first")
            target = current + angle(by, "--by")
        else:
            if not math.isfinite(us):
                raise BadInput(f"--us: {us} is not a pulse width")
            target = rig.target_of_pulse((leg, joint), us)
        print_notes(rig)
        rig.move({(leg, joint): target}, speed_limit=speed)
        print_notes(rig)
        spec = rig.spec((leg, joint))
        # readback: the controller says where the pulse is; a clamp or a reset shows here
        missed = rig.verify([(leg, joint)])
        if missed:
            from ..errors import DeviceError

            raise DeviceError(f"{missed[0]} (asked for q {no_negative_zero(target):+.4f} rad)")
        out.print(
            f"{leg}.{joint} at q {no_negative_zero(target):+.4f} rad (σ {no_negative_zero(spec.sigma(target)):+.4f} rad, "
            f"{spec.us(target):.1f} µs, read back) on {rig.identity}"
        )



class Record(str, Enum):
    zero = "zero"
    negative_limit = "negative-limit"
    positive_limit = "positive-limit"
    direction = "direction"


@app.command("record", **NUMBERS)
@with_rig_options
def record(
    servo: str = typer.Argument(..., help="The servo: LEG.JOINT, e.g. RF.2."),
    what: Record = typer.Argument(..., help="zero, negative-limit, positive-limit or direction."),
    at: Optional[str] = typer.Option(None, "--at", help="Record at this joint angle q (rad, current calibration) instead of where the servo is."),
    at_us: Optional[float] = typer.Option(None, "--at-us", help="Record at this pulse width (µs) instead of where the servo is."),
    profile: Optional[str] = profile_option(),
    rig_options: RigOptions = RigOptions(),
) -> None:
    """Record a servo's zero (sets assembly_offset), a limit, or flip its direction,
    at its current position (read back from the controller: a position the servo did not
    reach is refused). A new zero moves explicit limits with it and a flipped direction
    mirrors them, so that they stay where they are on the robot. Saved in place (your
    comments stay), atomically, with a backup and a history entry."""
    from ..calibration import require_writable
    from ..errors import BadInput, Refused
    from ..profile import load, parse_servo, read_profile, save_profile
    from ..profile.save import backup_path

    leg, joint = parse_servo(servo)
    if at is not None and at_us is not None:
        raise BadInput("--at and --at-us: give one, not both")
    if at_us is not None and not math.isfinite(at_us):
        raise BadInput(f"--at-us: {at_us} is not a pulse width")
    first = load(profile)
    require_writable(first)
    # read-modify-write under the profile's lock: a record that waits for another reads what
    # that one saved, so both land, in order (never a lost update)
    with profile_lock(first.source):
        p = read_profile(first.source)
        from ..validation import require_structure

        require_structure(p)
        source = f"via {rig_options.backend}"
        if what is Record.direction:
            us = None
        elif at is not None:
            from ..safety import SafetyGate

            spec = SafetyGate(p).joints[(leg, joint)]
            us = spec.us(angle(at, "--at"))
            source = f"--at {at}"
        elif at_us is not None:
            us, source = at_us, f"--at-us {at_us:g}"
        else:
            rig = open_rig(p, rig_options)
            with rig:
                # record only where the servo got to: the pulse read back must be the one it was
                # last sent (a controller clamps to its own range; a reset turns pulses off)
                missed = rig.verify([(leg, joint)])
                us = rig.pulse_of((leg, joint))
                if missed:
                    raise Refused(f"{missed[0]}; nothing recorded")
                if (leg, joint) in rig.unknown:
                    raise Refused(f"{rig.doubts[(leg, joint)]}: the reading is not trusted; nothing recorded (jog it to the position again)")
            source = f"at {us:.2f} µs via {rig_options.backend}" if us is not None else source
        from ..calibration import describe_changes, record_changes

        changes = record_changes(p, leg, joint, what.value, us)
        said = describe_changes(changes, p)
        for c in changes:
            note = f"spidercal record {leg}.{joint} {what.value} {source}" + (f": {c.why}" if c.why else "")
            p.record(c.path, c.value, note=note)
        path = save_profile(p)
        out = console()
        out.print(f"{leg}.{joint} {said[0]}; saved {path} (previous version in {backup_path(path)})")
        for line in said[1:]:
            out.print(f"  and {line}")
        report_after_change(p, out)


def report_after_change(profile, out) -> None:
    """What a recorded change did to the profile's validity, so nobody finds out mid-walk."""
    from ..validation import validate_profile

    report = validate_profile(profile)
    for f in report.errors:
        out.print(f"now invalid: {profile.source}:{f.line}: {f.path}: {f.message}", style="red", soft_wrap=True)
    if report.errors:
        out.print("fix these (record the limits again, or edit them) before moving the robot", style="red")


def _pose_command(pose: str, profile, speed, rig_options: RigOptions) -> None:
    from ..calibration import load_for_motion
    from ..gait.ticks import stance_q
    from ..kinematics import JOINTS, LEGS

    p = load_for_motion(profile)
    q = stance_q(p) if pose == "stand" else [[0.0] * 3 for _ in LEGS]
    target = {(leg, j): float(q[i][j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS}
    rig = open_rig(p, rig_options)
    out = console()
    with rig:
        print_notes(rig)
        say_power_up(rig, target, out)
        frames = rig.move(target, speed_limit=speed)
        print_notes(rig)
    out.print(f"{pose}: all twelve servos in place ({frames} frames) on {rig.identity}")


@app.command("stand")
@with_rig_options
def stand(
    speed: float = typer.Option(1.0, "--speed", help="rad/s, never above servo.max_speed."),
    profile: Optional[str] = profile_option(),
    rig_options: RigOptions = RigOptions(),
) -> None:
    """Stand: every foot at its sector centre on the ground (the neutral stance)."""
    _pose_command("stand", profile, speed, rig_options)


@app.command("home")
@with_rig_options
def home(
    speed: float = typer.Option(1.0, "--speed", help="rad/s, never above servo.max_speed."),
    profile: Optional[str] = profile_option(),
    rig_options: RigOptions = RigOptions(),
) -> None:
    """Home: every joint at q = 0, its zero (the pose to check a calibration by eye)."""
    _pose_command("home", profile, speed, rig_options)


@app.command("relax")
@with_rig_options
def relax(
    servos: Optional[List[str]] = typer.Argument(None, metavar="[SERVO]...", help="Servos to relax (default: all)."),
    profile: Optional[str] = profile_option(),
    rig_options: RigOptions = RigOptions(),
) -> None:
    """Pulses off: the servos go limp (the robot will sink if it is standing)."""
    from ..profile import load, parse_servo
    from ..validation import require_structure

    p = load(profile)
    require_structure(p)
    chosen = [parse_servo(s) for s in servos] if servos else None
    rig = open_rig(p, rig_options)
    with rig:
        rig.relax(chosen)
    console().print(f"relaxed {'all servos' if chosen is None else ', '.join(f'{l}.{j}' for l, j in chosen)} on {rig.identity}")
