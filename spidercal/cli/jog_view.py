"""The live jog view: one servo on screen, keys to move it and record its calibration.

The view is a pure function of :class:`JogSession` (:func:`build_view`), shown
with rich's ``Live`` and redrawn after each key. Records (zero, limits,
direction) change the profile in memory at once — the view and the safety
gate use them right away — and are written only by ``s`` (atomically, with a
backup and history). ``q`` asks before dropping unsaved records; ``S`` saves them as a new profile
under a name typed in the view instead (the original file is left as it is).

``=`` then a value and enter sets the servo's target directly: ``0.3`` (rad),
``12deg``, ``0.2rad``, ``0.1pi``, or a pulse ``1500us``. It goes through the
same gate as a nudge (the nominal travel, the pulse range, the slew limit); a
refused value says why on the message line and nothing moves.

While this view is open a servo may be nudged past its recorded limits (that
is how a limit is found), but never past the servo's nominal travel, and
never faster than the slew limit. ``space`` relaxes the servo (pulses off);
Ctrl-C stops at once and leaves the servos held where they are.
"""

from __future__ import annotations

import math
import os
import select
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import BadInput, Refused, SpidercalError
from ..profile.model import JOINT_LABELS, Profile
from ..rig import ALL_SERVOS, Rig
from ..safety import Servo
from .common import no_negative_zero
from .keys import cbreak, split_keys

STEPS = (0.001, 0.01, 0.1)  # rad

KEYS_HELP = (
    "←/→ h/l nudge   ↑/↓ k/j step ×10 ÷10   0 joint zero   c servo centre   z record zero here\n"
    "[ / ] record negative / positive limit here   d flip direction   Tab / Shift-Tab next / previous servo\n"
    "space relax (pulses off)   u undo last record   s save   ? help   q quit\n"
    "= type a target, enter sets it (0.3, 12deg, 0.2rad, 1500us; esc cancels)   S save as a new profile (type its name)"
)
KEYS_SHORT = "←/→ nudge  ↑/↓ step  0 zero  c centre  z [ ] d record  s save  u undo  ? help  q quit  = target  S save as"
TARGET_EXAMPLES = "0.3, 12deg, 0.2rad, 0.1pi or 1500us"
ENTER = ("\r", "\n")
BACKSPACE = ("\x7f", "\x08")
ESCAPE = "\x1b"


def parse_target(text: str) -> tuple[str, float]:
    """A typed target: ``("us", µs)`` for a pulse (``1500us``, ``1500 µs``), else ``("q", rad)``
    for a joint angle (``0.3``, ``12deg``, ``0.2rad``, ``0.1pi``); :class:`BadInput` says why not."""
    from .common import angle

    value = text.strip()
    if not value:
        raise BadInput(f"no target typed: type one, e.g. {TARGET_EXAMPLES}")
    for unit in ("us", "µs"):
        if value.lower().endswith(unit):
            number = value[: -len(unit)].strip()
            try:
                us = float(number)
            except ValueError:
                raise BadInput(f"{value!r} is not a pulse width: write e.g. 1500us") from None
            if not math.isfinite(us) or us <= 0:
                raise BadInput(f"{value!r} is not a pulse width: write e.g. 1500us")
            return "us", us
    return "q", angle(value, "target", example=f"type e.g. {TARGET_EXAMPLES}")


def save_as_target(text: str) -> Path:
    """The file a typed "save as" name means: ``NAME.yaml``, or the name itself if it ends in
    .yaml/.yml (as ``profile new`` takes it); :class:`BadInput` for one that cannot be a name."""
    name = text.strip()
    path = Path(name) if name.endswith((".yaml", ".yml")) else Path(f"{name}.yaml")
    if not name or not path.stem or path.name.startswith(".") or any(ch in name for ch in "\n\r\t"):
        raise BadInput("type a name for the new profile (e.g. myspider), then enter")
    return path


@dataclass
class Change:
    paths: list[str]  # key paths in the profile: the value recorded, and what moved with it
    olds: list[Any]  # the value objects before (Expr kept, for undo)
    history_index: int  # where its history entry sits
    text: str  # for the screen


@dataclass
class JogSession:
    profile: Profile
    rig: Rig
    servo: Servo
    speed: float
    step: float = 0.01
    message: str = ""
    unsaved: list[Change] = field(default_factory=list)
    show_help: bool = False
    confirm_quit: bool = False
    confirm_save_as: bool = False
    done: bool = False
    readback: Any = None  # a Mismatch when the controller does not hold what it was sent
    typing: str | None = None  # "target" after =, "save as" after S: keys go into `typed`
    typed: str = ""

    # --- what the keys do ------------------------------------------------
    @property
    def q(self) -> float | None:
        return self.rig.commanded[self.servo]

    @property
    def name(self) -> str:
        return f"{self.servo[0]}.{self.servo[1]}"

    def move_to(self, q: float) -> None:
        self.readback = None
        self.rig.move({self.servo: q}, speed_limit=self.speed, recording_limits=True)
        if self.rig.notes:
            self.message = self.rig.notes[-1]
            self.rig.notes.clear()
        missed = self.rig.verify([self.servo])
        self.readback = missed[0] if missed else None

    def nudge(self, sign: int) -> None:
        if self.q is None:
            raise Refused(f"{self.name} is off: press 0 (joint zero) or c (servo centre) to power it")
        self.move_to(self.q + sign * self.step)

    def record(self, changes: list, label: str) -> None:
        """Record a record's changes (the value, and the limits that move with it) as one step
        that ``u`` undoes."""
        from ..calibration import describe_changes

        said = describe_changes(changes, self.profile)
        olds = [self.profile.get(c.path) for c in changes]
        index = len(self.profile.history)
        for c in changes:
            self.profile.record(c.path, c.value, note=f"spidercal jog {self.name}: {label}" + (f": {c.why}" if c.why else ""))
        self.rig.recalibrate(self.profile)
        self.unsaved.append(Change([c.path for c in changes], olds, index, f"{self.name} " + "; ".join(said)))
        self.message = f"recorded {self.name} " + "; ".join(said) + " (unsaved: s saves)"

    def record_here(self, what: str) -> None:
        from ..calibration import record_changes

        q = self.q
        if what != "direction" and q is None:
            raise Refused(f"{self.name} is off: move it to the position first")
        if what != "direction":
            # only where the servo is: the controller must hold the pulse it was sent
            missed = self.rig.verify([self.servo])
            self.readback = missed[0] if missed else None
            if missed:
                raise Refused(f"not recorded: {missed[0]}")
        us = None if q is None else self.rig.spec(self.servo).us(q)
        self.record(record_changes(self.profile, *self.servo, what, us), what)

    def undo(self) -> None:
        if not self.unsaved:
            self.message = "nothing to undo"
            return
        change = self.unsaved.pop()
        for path, old in reversed(list(zip(change.paths, change.olds))):
            self.profile.set(path, old)
        del self.profile.history[change.history_index :]
        self.rig.recalibrate(self.profile)
        self.message = f"undone: {change.text}"

    def save(self) -> None:
        from ..calibration import is_bundled
        from ..profile import save_profile

        count = len(self.unsaved)
        records = f"{count} record{'s' * (count != 1)}"
        if is_bundled(self.profile):
            # the bundled profile is never written: offer a profile of the user's own instead
            target = self.save_as_path()
            if not self.confirm_save_as:
                self.confirm_save_as = True
                self.message = (f"{self.profile.name} is a bundled profile and is never written: s again saves the "
                                f"{records} as a new profile {target}; any other key keeps them unsaved")
                return
            self.confirm_save_as = False
            self.profile.source, self.profile.digest = None, None
            path = save_profile(self.profile, target)
            self.unsaved.clear()
            self.message = f"saved {records} as a new profile {path}: use it with --profile {path}"
            return
        path = save_profile(self.profile)
        self.unsaved.clear()
        self.message = f"saved {records} to {path} (backup: {path.name}.bak)"

    # --- typing: = target, S save as -------------------------------------
    def _type(self, key: str) -> None:
        """A key while a target or a name is being typed."""
        if key == ESCAPE:
            self.message = f"{'target' if self.typing == 'target' else 'save as'} cancelled"
            self.typing, self.typed = None, ""
        elif key in BACKSPACE:
            self.typed = self.typed[:-1]
        elif key in ENTER:
            what, text = self.typing, self.typed
            self.typing, self.typed = None, ""
            if what == "target":
                self.set_target(text)
            else:
                self.save_as(text)
        elif len(key) == 1 and key.isprintable():
            self.typed += key
        # arrows, Tab and the like mean nothing in a typed value

    def set_target(self, text: str) -> None:
        """Move to a typed target, through the same gate as a nudge; a refusal says why."""
        try:
            kind, value = parse_target(text)
        except BadInput as exc:
            self.message = f"not moved: {exc}"
            return
        q = self.rig.target_of_pulse(self.servo, value, recording_limits=True) if kind == "us" else value
        self.message = ""
        self.move_to(q)  # refused: Refused, shown by handle(); nothing moved
        spec = self.rig.spec(self.servo)
        done = f"{self.name} to q {no_negative_zero(q):+.4f} rad ({spec.us(q):.1f} µs), typed {text.strip()}"
        self.message = f"{done}; {self.message}" if self.message else done  # with the rig's note, if any

    def save_as(self, text: str) -> None:
        """Save the profile, records and all, as a new file; the original stays as it is, and
        later saves (s) go to the new file."""
        from ..errors import NotWritable
        from ..profile import save_profile
        from .common import output_path

        try:
            path = save_as_target(text)
            output_path(path, "save as")
        except BadInput as exc:
            self.message = f"not saved: {exc}"
            return
        if path.exists():
            self.message = f"not saved: {path} already exists; S again and type another name"
            return
        p = self.profile
        before = (p.name, len(p.history), p.source, p.digest)
        origin = f"{p.name} ({p.source})" if p.source else p.name
        count = len(self.unsaved)
        p.record("name", path.stem, note=f"spidercal jog: saved as a new profile, from {origin}")
        p.source, p.digest = None, None
        try:
            written = save_profile(p, path)
        except (Refused, NotWritable) as exc:
            p.name, p.source, p.digest = before[0], before[2], before[3]
            del p.history[before[1]:]
            self.message = f"not saved: {exc}"
            return
        self.unsaved.clear()
        self.message = (f"saved {count} record{'s' * (count != 1)} as a new profile {written} (the original is as it "
                        f"was); s now saves to {written}; use it with --profile {written}")

    def save_as_path(self) -> Path:
        """``NAME.yaml`` in the current folder, or ``NAME-2.yaml``… if that is taken."""
        stem = self.profile.name
        path, k = Path(f"{stem}.yaml"), 1
        while path.exists():
            k += 1
            path = Path(f"{stem}-{k}.yaml")
        return path

    def switch(self, delta: int) -> None:
        i = ALL_SERVOS.index(self.servo)
        self.servo = ALL_SERVOS[(i + delta) % len(ALL_SERVOS)]
        self.readback = None
        self.message = f"now jogging {self.name}"

    def handle(self, key: str) -> None:
        """One key press. Refusals become the message line; device errors propagate."""
        if self.typing is not None:
            try:
                self._type(key)
            except Refused as exc:
                self.message = str(exc)
            return
        if self.confirm_quit and key != "q":
            self.confirm_quit = False
            self.message = "quit cancelled"
        if self.confirm_save_as and key != "s":
            self.confirm_save_as = False
            self.message = "not saved: the records stay unsaved"
        try:
            self._handle(key)
        except Refused as exc:
            self.message = str(exc)

    def _handle(self, key: str) -> None:
        spec = self.rig.spec(self.servo)
        if key in ("right", "l"):
            self.nudge(+1)
        elif key in ("left", "h"):
            self.nudge(-1)
        elif key in ("up", "k"):
            self.step = min(STEPS[-1], round(self.step * 10, 6))
            self.message = f"step {self.step:g} rad"
        elif key in ("down", "j"):
            self.step = max(STEPS[0], round(self.step / 10, 6))
            self.message = f"step {self.step:g} rad"
        elif key == "0":
            self.move_to(0.0)
        elif key == "c":
            self.move_to(spec.assembly_offset)  # σ = 0: the servo's pulse centre
        elif key == "z":
            self.record_here("zero")
        elif key == "[":
            self.record_here("negative-limit")
        elif key == "]":
            self.record_here("positive-limit")
        elif key == "d":
            self.record_here("direction")
        elif key == "tab":
            self.switch(+1)
        elif key == "shift-tab":
            self.switch(-1)
        elif key == " ":
            self.rig.relax([self.servo])
            self.readback = None
            self.message = f"{self.name} relaxed (pulses off)"
        elif key == "u":
            self.undo()
        elif key == "s":
            self.save()
        elif key == "?":
            self.show_help = not self.show_help
        elif key == "=":
            self.typing, self.typed = "target", ""
            self.message = f"target for {self.name}: type {TARGET_EXAMPLES}, enter sets it, esc cancels"
        elif key == "S":
            self.typing, self.typed = "save as", ""
            self.message = "save as: type a name for the new profile (NAME or NAME.yaml), enter saves, esc cancels"
        elif key == "q":
            if self.unsaved and not self.confirm_quit:
                self.confirm_quit = True
                self.message = f"{len(self.unsaved)} unsaved record(s): q again drops them, s saves"
            else:
                self.done = True


def limits_bar(session: JogSession, width: int = 51) -> str:
    """The servo's nominal travel as a bar: ``·`` beyond the limits, ``=`` within, ``●`` here."""
    spec = session.rig.spec(session.servo)
    half = spec.travel / 2
    lo_q, hi_q = sorted((spec.assembly_offset - half, spec.assembly_offset + half))

    def col(q: float) -> int:
        return max(0, min(width - 1, round((q - lo_q) / (hi_q - lo_q) * (width - 1))))

    cells = ["·"] * width
    for i in range(col(spec.lower), col(spec.upper) + 1):
        cells[i] = "="
    cells[col(spec.lower)] = "["
    cells[col(spec.upper)] = "]"
    if session.q is not None:
        cells[col(session.q)] = "●"
    return "|" + "".join(cells) + "|"


def build_view(session: JogSession):
    """The screen for the current state (pure: renders, never moves)."""
    from rich.panel import Panel
    from rich.table import Table
    from rich.text import Text

    spec = session.rig.spec(session.servo)
    q = session.q
    title = Text()
    title.append(f"{session.name}", style="bold")
    title.append(f"  {JOINT_LABELS[session.servo[1]]}   channel {spec.channel}   step {session.step:g} rad   slew {session.speed:g} rad/s")
    grid = Table.grid(padding=(0, 2))
    grid.add_column()
    grid.add_column()
    if q is None:
        grid.add_row("position", Text("off (pulses off): 0 or c powers it", style="yellow"))
    else:
        shown = no_negative_zero(q)
        grid.add_row("position", f"q {shown:+.4f} rad ({math.degrees(shown):+.1f}°)   σ {no_negative_zero(spec.sigma(q)):+.4f} rad   {spec.us(q):.1f} µs")
    grid.add_row("limits", f"negative {spec.lower:+.4f}   positive {spec.upper:+.4f} rad   "
                 f"(travel ±{math.degrees(spec.travel / 2):.1f}° of the servo)")
    grid.add_row("", limits_bar(session))
    if session.readback is not None:
        grid.add_row("read back", Text(f"NOT THERE: {session.readback}", style="bold red"))
    elif q is not None:
        if q <= spec.lower + 1e-9 or q >= spec.upper - 1e-9:
            side = "negative" if q <= spec.lower + 1e-9 else "positive"
            past = q < spec.lower - 1e-9 or q > spec.upper + 1e-9
            grid.add_row("", Text(f"{'PAST' if past else 'AT'} {side.upper()} LIMIT", style="bold red" if past else "bold yellow"))
    direction = "+1" if spec.direction > 0 else "-1"
    assembly = session.profile.joint(*session.servo).assembly_offset
    grid.add_row("calibration", f"direction {direction}   assembly_offset {float(assembly):+.4f} rad")
    if session.unsaved:
        grid.add_row("unsaved", Text(f"{len(session.unsaved)} record(s): " + "; ".join(c.text for c in session.unsaved[-3:]), style="yellow"))
    else:
        grid.add_row("unsaved", "none")
    if session.message:
        grid.add_row("", Text(session.message, style="cyan"))
    if session.typing is not None:
        grid.add_row("= target" if session.typing == "target" else "save as", Text(f"{session.typed}▏", style="bold"))
    grid.add_row("keys", KEYS_HELP if session.show_help else KEYS_SHORT)
    return Panel(grid, title=title, title_align="left")


def run_jog_view(profile: Profile, servo: Servo, rig: Rig, speed: float) -> None:
    """Run the live view until q; Ctrl-C leaves the servos held and exits 130."""
    from rich.live import Live

    from .common import console

    if not sys.stdin.isatty():
        raise BadInput("jog: the live view needs a terminal; give --to, --by or --us to move without one")
    fd = sys.stdin.fileno()
    out = console()
    session = JogSession(profile, rig, servo, speed)
    with rig:
        session.message = rig.identity
        try:
            with cbreak(fd), Live(build_view(session), console=out, auto_refresh=False, transient=False) as live:
                while not session.done:
                    ready, _, _ = select.select([fd], [], [], 0.25)
                    if not ready:
                        continue
                    data = os.read(fd, 64).decode("utf-8", "replace")
                    if not data:
                        break
                    for key in split_keys(data):
                        session.handle(key)
                        if session.done:
                            break
                    live.update(build_view(session), refresh=True)
        except KeyboardInterrupt:
            _dropped(out, session)
            raise
        except SpidercalError:
            _dropped(out, session)
            raise
    if session.unsaved:
        _dropped(out, session)


def _dropped(out, session: JogSession) -> None:
    if session.unsaved:
        out.print(f"{len(session.unsaved)} unsaved record(s) dropped, not written:", style="yellow")
        for change in session.unsaved:
            out.print(f"  {change.text}", soft_wrap=True)
