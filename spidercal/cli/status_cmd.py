"""`spidercal status [--watch]` — all twelve servos at a glance, without moving any."""

from __future__ import annotations

import contextlib
import math
import sys
from typing import Optional

import typer

from . import app
from .common import console, no_negative_zero, profile_option
from .keys import cbreak
from .rigopts import RigOptions, open_rig, with_rig_options

WATCH_PERIOD = 0.25  # s between readings in --watch (4 Hz)

STATE_STYLE = {"at target": "green", "moving": "cyan", "not there": "bold red", "off": "yellow", "on": "yellow"}


@app.command("status")
@with_rig_options
def status(
    watch: bool = typer.Option(False, "--watch", "-w", help="Keep reading and redrawing (4 times a second) until q or Ctrl-C."),
    as_json: bool = typer.Option(False, "--json", help="Print the status as JSON (once)."),
    deg: bool = typer.Option(False, "--deg", help="Show joint angles in degrees instead of radians."),
    profile: Optional[str] = profile_option(),
    rig_options: RigOptions = RigOptions(),
) -> int:
    """All twelve servos: channel, the target last sent (spidercal remembers it between
    commands), the pulse read back and its joint angle q, the limits, and whether each is
    at its target, moving, not there (clamped, stalled, or driven by something else) or
    off; and the controller's error bits. Nothing is sent but questions: no target, no
    power-up. --watch redraws it live (q quits; Ctrl-C exits 130, like jog's view)."""
    from ..errors import BadInput
    from ..profile import load
    from ..validation import require_structure

    if watch and as_json:
        raise BadInput("--watch and --json: give one (--json prints once, for scripts)")
    if watch and not sys.stdout.isatty():
        raise BadInput("--watch: needs a terminal to draw on; without --watch, status prints once")
    p = load(profile)
    require_structure(p)
    reader = StatusReader(p, lambda: open_rig(p, rig_options))
    if watch:
        return _watch(reader, deg)
    try:
        now = reader.read()
    finally:
        reader.close()
    if as_json:
        from ..untrusted import json_text

        doc = {"profile": {"name": p.name, "path": str(p.source)}, **now.to_json()}
        typer.echo(json_text(doc, indent=1))
        return 0
    console().print(render_status(now, deg))
    return 0


class StatusReader:
    """Readings, one after another, from the backend a command asked for.

    A serial controller stays connected between readings. The dry-run controller is a
    file, which another command may change at any time: it is read afresh for every
    reading, and never written (a status changes nothing)."""

    def __init__(self, profile, make_rig):
        self.profile = profile
        self.make_rig = make_rig
        self.rig = None
        self.errors_seen = 0

    def read(self):
        from ..status import connect_keeping_errors, read_status

        if self.rig is None:
            rig = self.make_rig()
            self.identity, bits = connect_keeping_errors(rig.backend)
            self.rig = rig
            self.errors_seen |= bits
        memory = self.rig.memory.load() if self.rig.memory is not None else {}
        now = read_status(self.profile, self.rig.backend, memory, self.errors_seen, self.identity)
        self.errors_seen = now.errors.bits
        if self.rig.backend.state_elsewhere:  # (the dry-run's file: other commands write it)
            self.close()
        return now

    def close(self) -> None:
        if self.rig is None:
            return
        backend, self.rig = self.rig.backend, None
        backend.persist = False  # a status writes no state: it only looked
        backend.close()


def _angle(q: float | None, deg: bool) -> str:
    if q is None:
        return "–"
    q = no_negative_zero(q)
    return f"{math.degrees(q):+.1f}°" if deg else f"{q:+.4f}"


def render_status(now, deg: bool = False, watching: bool = False):
    """The status as a table with the controller's line above and the notes below (pure)."""
    from rich.console import Group
    from rich.table import Table
    from rich.text import Text

    from ..untrusted import escaped

    unit = "°" if deg else "rad"
    head = Text(escaped(now.identity or now.backend))  # the controller's own words: escaped
    errors = Text("controller errors" + (" (since the view started)" if watching else "") + ": ")
    errors.append(str(now.errors), style="bold red" if now.errors.bits else "green")
    # two-line headings and one space between columns: 75 columns wide, so that at 80 no value is cut
    table = Table(box=None, padding=(0, 1, 0, 0), title_justify="left")
    for col in ("servo", "ch", "state", "target\nµs", f"target\nq {unit}", "read\nµs", f"read\nq {unit}",
                f"limits\nq {unit}", "limits\nµs"):
        table.add_column(col, justify="left" if col in ("servo", "state") else "right", no_wrap=True)
    for s in now.servos:
        lo, hi = s.limits_q
        table.add_row(
            s.name,
            str(s.channel),
            Text(s.state.upper() if s.state == "not there" else s.state, style=STATE_STYLE.get(s.state, "")),
            "–" if s.target_us is None else f"{s.target_us:.1f}",
            _angle(s.target_q, deg),
            "off" if s.position_us is None else f"{s.position_us:.1f}",
            _angle(s.position_q, deg),
            f"{_angle(lo, deg)} … {_angle(hi, deg)}",
            f"{s.limits_us[0]:.0f}–{s.limits_us[1]:.0f}",
        )
    parts = [head, errors, table]
    notes = [s for s in now.servos if s.note]
    for s in notes:
        parts.append(Text(f"{s.name}: {escaped(s.note)}", style="bold red" if s.state == "not there" or "past" in s.note else "dim"))
    if now.moving:
        parts.append(Text("the controller says servos are moving", style="cyan"))
    return Group(*parts)


def _watch(reader: StatusReader, deg: bool) -> int:
    """Redraw at 4 Hz until q (exit 0); Ctrl-C propagates (exit 130, as in jog's view)."""
    import os
    import select
    import time

    from rich.live import Live
    from rich.panel import Panel
    from rich.console import Group
    from rich.text import Text

    out = console()
    keys = sys.stdin.isatty()
    fd = sys.stdin.fileno() if keys else None

    def view(now):
        footer = Text(f"{time.strftime('%H:%M:%S')}  read {1 / WATCH_PERIOD:g}× a second; nothing is sent but questions.  "
                      + ("q quits, Ctrl-C too" if keys else "Ctrl-C quits"), style="dim")
        return Panel(Group(render_status(now, deg, watching=True), footer), title="spidercal status", title_align="left")

    try:
        with cbreak(fd) if keys else contextlib.nullcontext(), \
                Live(view(reader.read()), console=out, auto_refresh=False, transient=False) as live:
            while True:
                due = time.monotonic() + WATCH_PERIOD
                while keys and (left := due - time.monotonic()) > 0:
                    ready, _, _ = select.select([fd], [], [], left)
                    if ready:
                        data = os.read(fd, 64).decode("utf-8", "replace")
                        if not data or "q" in data:
                            return 0
                if not keys:
                    time.sleep(WATCH_PERIOD)
                live.update(view(reader.read()), refresh=True)
    finally:
        reader.close()
