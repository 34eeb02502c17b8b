"""`spidercal calibrate` — the guided, resumable pass over all twelve servos."""

from __future__ import annotations

import sys
from typing import List, Optional

import typer

from . import app
from .bringup_cmd import require_writable
from .common import angle, console, no_negative_zero, profile_option
from .rigopts import RigOptions, open_rig, with_rig_options

WIGGLE = 0.05  # rad either side of the zero
NUDGE = 0.10  # rad, for the direction test

CALIBRATE_HELP = """\
Calibrate servo by servo: channel check (each servo wiggles: did the right joint
move?), direction test, zero, negative and positive limit. Answers are read line
by line from the terminal (or from a script on stdin). Progress is kept beside the
profile after every servo, so an interrupted pass resumes; at the end the changes
are shown and written in one atomic save, with a backup and history.

While jogging to a zero or a limit, type a move in rad or with a unit (+0.02,
-3deg, =0.5 to go to q 0.5) and press enter; an empty line records the position.
"""


def _shown(value) -> str:
    return str(getattr(value, "text", value))


class Asker:
    """Questions on stdout, answers from stdin lines (a person or a script)."""

    def __init__(self, out):
        self.out = out

    def ask(self, question: str) -> str:
        self.out.print(question, end=" ", soft_wrap=True)
        sys.stdout.flush()
        line = sys.stdin.readline()
        if not line:
            raise EOFError
        answer = line.strip()
        if not sys.stdin.isatty():
            self.out.print(answer, soft_wrap=True)  # a scripted answer, shown as if typed
        return answer

    def yes_no(self, question: str) -> bool:
        while True:
            answer = self.ask(f"{question} [y/n]").lower()
            if answer in ("y", "yes"):
                return True
            if answer in ("n", "no"):
                return False
            if answer in ("q", "quit"):
                raise EOFError
            self.out.print("answer y or n (q quits, keeping the progress)")


@app.command("calibrate", help=CALIBRATE_HELP)
@with_rig_options
def calibrate(
    servos: Optional[List[str]] = typer.Option(None, "--servo", help="Only these servos (repeatable). Default: all twelve."),
    restart: bool = typer.Option(False, "--restart", help="Drop the progress of an earlier, unfinished pass."),
    speed: float = typer.Option(1.0, "--speed", help="Slew limit while jogging, rad/s."),
    profile: Optional[str] = profile_option(),
    rig_options: RigOptions = RigOptions(),
) -> None:
    from ..calibration import POSITIVE_MEANS, ZERO_MEANS, CalibrationSession, describe_changes, progress_path, record_changes, servo_order
    from ..errors import Refused
    from ..profile import load, parse_servo, read_profile, save_profile
    from ..profile.model import JOINT_LABELS
    from ..validation import require_structure

    p = load(profile)
    require_writable(p)
    require_structure(p)
    out = console()
    asker = Asker(out)
    path = p.source
    progress = progress_path(path)
    session = None if restart else CalibrationSession.load(progress)
    if session is not None and session.profile_digest != p.digest:
        raise Refused(f"{path} changed since the calibration in {progress} began; run again with --restart to start over")
    if session is None:
        session = CalibrationSession(p.digest)
    else:
        out.print(f"resuming: {len(session.done)} servo(s) done ({', '.join(session.done) or 'none'}), {len(session.changes)} change(s) pending")
    session.apply(p)
    order = servo_order([parse_servo(s) for s in servos] if servos else None)
    rig = open_rig(p, rig_options)

    def base(leg, j):
        return f"legs.{leg}.joints[{j - 1}]"

    def change(what: str, value, note: str) -> None:
        session.add(what, value, note)
        p.set(what, value)
        rig.recalibrate(p)

    def jog_then_record(servo, prompt: str, record_key: str, keep: bool) -> None:
        leg, j = servo
        while True:
            q = rig.commanded[servo]
            where = "off" if q is None else f"q {no_negative_zero(q):+.4f} rad, {rig.gate.joints[servo].us(q):.1f} µs"
            answer = asker.ask(f"{prompt} [{where}] move (+0.02, -3deg, =0.5), enter records{', k keeps it' if keep else ''}:")
            if answer == "":
                missed = rig.verify([servo])
                if missed:  # only where the servo got to
                    out.print(f"  not recorded: {missed[0]}", style="yellow")
                    continue
                us = None if q is None else rig.gate.joints[servo].us(q)
                try:
                    changes = record_changes(p, leg, j, record_key, us)
                except Refused as exc:
                    out.print(f"  {exc}", style="yellow")
                    continue
                for line in describe_changes(changes, p):
                    out.print(f"  {leg}.{j} {line}")
                for c in changes:
                    change(c.path, c.value, f"spidercal calibrate {leg}.{j} {record_key} at {us:.2f} µs" + (f": {c.why}" if c.why else ""))
                return
            if keep and answer.lower() == "k":
                return
            if answer.lower() in ("q", "quit"):
                raise EOFError
            try:
                if answer.startswith("="):
                    target = angle(answer[1:], "move")
                else:
                    if q is None:
                        raise Refused(f"{leg}.{j} is off: give a position with =, e.g. =0")
                    target = q + angle(answer, "move")
                rig.move({servo: target}, speed_limit=speed, recording_limits=True)
            except Exception as exc:  # noqa: BLE001 - a refused move is a message, the pass goes on
                from ..errors import BadInput

                if not isinstance(exc, (Refused, BadInput)):
                    raise
                out.print(f"  {exc}", style="yellow")

    with rig:
        out.print(f"calibrating {p.name} ({path}) on {rig.identity}")
        try:
            for servo in order:
                leg, j = servo
                name = f"{leg}.{j}"
                if name in session.done:
                    continue
                spec = rig.gate.joints[servo]
                out.print(f"\n== {name} {JOINT_LABELS[j]}, channel {spec.channel} ==", style="bold")
                # 1. channel: wiggle around the zero
                while True:
                    for q in (0.0, WIGGLE, -WIGGLE, 0.0):
                        rig.move({servo: q}, speed_limit=speed, recording_limits=True)
                    if asker.yes_no(f"[channel] {name} wiggled on channel {rig.gate.joints[servo].channel}. Did the {leg} {JOINT_LABELS[j]} move?"):
                        break
                    rig.relax([servo])
                    answer = asker.ask(f"  which channel is {name} plugged into? (number; enter skips {name})")
                    if not answer:
                        break
                    if not answer.isdigit() or int(answer) >= p.controller.channel_count:
                        out.print(f"  not a channel of this {p.controller.channel_count}-channel controller", style="yellow")
                        continue
                    wanted, current = int(answer), p.joint(leg, j).channel
                    if wanted == current:
                        out.print(f"  {name} is on channel {current} already", style="yellow")
                        continue
                    others = [o for o in servo_order() if o != servo and p.joint(*o).channel == wanted]
                    if others:
                        # two servos on one channel drive each other's joints: swap, or nothing
                        ol, oj = others[0]
                        other = f"{ol}.{oj}"
                        if not asker.yes_no(f"  channel {wanted} is {other}'s: swap them ({name} on {wanted}, {other} on {current})?"):
                            out.print(f"  not changed: {name} stays on channel {current}", style="yellow")
                            continue
                        change(f"{base(ol, oj)}.channel", current, f"spidercal calibrate {name}: swapped channels with {other}")
                        out.print(f"  {other} channel = {current}")
                    change(f"{base(leg, j)}.channel", wanted, f"spidercal calibrate {name}: moved to channel {wanted}")
                    out.print(f"  {name} channel = {wanted}")
                # 2. direction: nudge positive
                rig.move({servo: 0.0}, speed_limit=speed, recording_limits=True)
                rig.move({servo: NUDGE}, speed_limit=speed, recording_limits=True)
                if not asker.yes_no(f"[direction] {name} moved +{NUDGE} rad: positive means {POSITIVE_MEANS[j]}. Did it turn that way?"):
                    changes = record_changes(p, leg, j, "direction", None)
                    for line in describe_changes(changes, p):
                        out.print(f"  {name} {line}")
                    for c in changes:
                        change(c.path, c.value, f"spidercal calibrate {name}: direction test" + (f": {c.why}" if c.why else ""))
                rig.move({servo: 0.0}, speed_limit=speed, recording_limits=True)
                # 3. zero, 4. limits
                jog_then_record(servo, f"[zero] jog {name} to its zero ({ZERO_MEANS[j]}).", "zero", keep=True)
                jog_then_record(servo, f"[negative limit] jog {name} to where it must stop on the negative side.", "negative-limit", keep=True)
                jog_then_record(servo, f"[positive limit] jog {name} to where it must stop on the positive side.", "positive-limit", keep=True)
                rig.move({servo: 0.0}, speed_limit=speed)
                session.done.append(name)
                session.save(progress)
        except EOFError:
            session.save(progress)
            out.print(f"\nstopped; progress kept in {progress}: run the same command again to resume")
            raise typer.Exit(130)

    # the diff, then one save
    fresh = read_profile(path)
    if fresh.digest != session.profile_digest:
        raise Refused(f"{path} changed on disk during the calibration; nothing written (progress kept in {progress})")
    real = [c for c in session.changes if fresh.get(c.what) != c.value]
    if not real:
        progress.unlink(missing_ok=True)
        out.print("no changes: the profile already holds these values")
        return
    from rich.table import Table

    table = Table(title="changes", box=None, title_justify="left", padding=(0, 2, 0, 0))
    for col in ("key", "now", "new"):
        table.add_column(col)
    for c in real:
        table.add_row(c.what, _shown(fresh.get(c.what)), _shown(c.value))
    out.print(table)
    try:
        ok = asker.yes_no(f"write these {len(real)} change(s) to {path} (the old file is kept as .bak)?")
    except EOFError:
        ok = False
    if not ok:
        session.save(progress)
        out.print(f"nothing written; progress kept in {progress}")
        raise typer.Exit(1)
    entries = session.record_into(fresh)
    written = save_profile(fresh)
    progress.unlink(missing_ok=True)
    out.print(f"saved {len(entries)} change(s) to {written}; previous version in {written.name}.bak")
    from .bringup_cmd import report_after_change

    report_after_change(fresh, out)
