"""`spidercal calibrate` — the guided, resumable pass over all twelve servos."""

from __future__ import annotations

import sys
from typing import List, Optional

import typer

from . import app
from .common import angle, console, profile_option
from .rigopts import RigOptions, open_rig, with_rig_options

CALIBRATE_HELP = """\
Calibrate servo by servo: channel check (each servo wiggles: did the right joint
move?), direction test, zero, negative and positive limit. Answers are read line
by line from the terminal (or from a script on stdin). Progress is kept beside the
profile after every servo, so an interrupted pass resumes; at the end the changes
are shown and written in one atomic save, with a backup and history.

q quits (exit 0), Ctrl-C stops at once (exit 130), and answers that end before the
pass does (a short script) are exit 2: each keeps the progress and says where it was.

While jogging to a zero or a limit, type a move in rad or with a unit (+0.02,
-3deg, =0.5 to go to q 0.5) and press enter; an empty line records the position.
"""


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
                from ..calibration import QuitPass

                raise QuitPass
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
    from ..calibration import CalibrationPass, PassCallbacks, require_writable, servo_order
    from ..profile import load, parse_servo
    from ..validation import require_structure

    p = load(profile)
    require_writable(p)
    require_structure(p)
    out = console()
    asker = Asker(out)

    def show_changes(rows) -> None:
        from rich.table import Table

        table = Table(title="changes", box=None, title_justify="left", padding=(0, 2, 0, 0))
        for col in ("key", "now", "new"):
            table.add_column(col)
        for row in rows:
            table.add_row(*row)
        out.print(table)

    callbacks = PassCallbacks(
        ask=asker.ask,
        confirm=asker.yes_no,
        say=lambda text, style=None: out.print(text, style=style),
        parse_angle=lambda text: angle(text, "move"),
        show_changes=show_changes,
    )
    calibration = CalibrationPass(p, callbacks, restart=restart, speed=speed)
    order = servo_order([parse_servo(s) for s in servos] if servos else None)
    rig = open_rig(p, rig_options)
    result = calibration.run(rig, order)  # Ctrl-C: Interrupted, saying where and that the progress is kept
    if result.outcome == "ended":  # a script's answers ran out: its input was short, not an interrupt
        from ..errors import BadInput

        raise BadInput(f"calibrate: {result.where}")
    if result.outcome == "quit":
        return
    if result.outcome == "declined":
        raise typer.Exit(1)
    if result.outcome == "saved":
        from .bringup_cmd import report_after_change

        report_after_change(result.profile, out)
