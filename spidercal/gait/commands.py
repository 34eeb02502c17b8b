"""Drive commands: the body's velocity as a person or a program asks for it, in time.

The input of ``spidercal drive --input FILE|-`` is JSON Lines, one command a line::

    {"t": 1.5, "vx": 0, "vz": 10, "wz": 0}

- ``vx`` cm/s to the right, ``vz`` cm/s forward, ``wz`` °/s of turn (+ = right): the
  body's velocity in its own frame; a field left out is 0;
- ``t`` s since the drive began (t = 0 is the first tick, the robot standing and ready);
  from a file, non-decreasing; from standard input it may be left out or null: the line
  takes effect when it is read;
- a command holds until the next line; the end of the input stops the robot on four feet
  and ends the drive; from standard input, no line for :data:`DEADMAN` s slows the robot to
  a stop, and the next line goes on;
- a line that is not such an object is an error naming the line (the robot is stopped).

:func:`read_file` checks a whole file before anything moves; :class:`StreamReader` reads
standard input on its own thread, so that the control loop never waits on it.
"""

from __future__ import annotations

import json
import math
import queue
import threading
from dataclasses import dataclass
from pathlib import Path

from ..errors import BadInput

DEADMAN = 0.5  # s without a line from standard input before the robot slows to a stop
FIELDS = ("t", "vx", "vz", "wz")
MAX_FILE = 50_000_000  # bytes of a command file
MAX_SPEED = 1000.0  # cm/s or °/s: beyond this a value is surely a mistake (the gait clips far below)


@dataclass(frozen=True)
class Command:
    """One line: from ``t`` (s; None: when read) the body's velocity ``vx``, ``vz`` cm/s, ``wz`` rad/s."""

    t: float | None
    vx: float
    vz: float
    wz: float
    line: int = 0

    @property
    def velocity(self) -> tuple[float, float, float]:
        return (self.vx, self.vz, self.wz)


def parse_line(text: str, line: int, where: str, timed: bool) -> Command | None:
    """One line of input as a :class:`Command` (None for a blank line); :class:`BadInput` naming
    ``where:line`` otherwise. ``timed``: ``t`` is required (a file)."""
    stripped = text.strip()
    if not stripped:
        return None
    try:
        doc = json.loads(stripped)
    except ValueError as exc:
        raise BadInput(f"{where}:{line}: not a JSON object ({exc.msg}): {_short(stripped)}") from None
    if not isinstance(doc, dict):
        raise BadInput(f"{where}:{line}: a command is a JSON object like {{\"t\": 0, \"vz\": 10}}, not {_short(stripped)}")
    unknown = sorted(set(doc) - set(FIELDS))
    if unknown:
        raise BadInput(f"{where}:{line}: unknown field {unknown[0]!r} (a command has t, vx, vz, wz)")
    values = {}
    for name in ("vx", "vz", "wz"):
        v = doc.get(name, 0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise BadInput(f"{where}:{line}: {name}: {json.dumps(v)} is not a number")
        if abs(v) > MAX_SPEED:
            unit = "°/s" if name == "wz" else "cm/s"
            raise BadInput(f"{where}:{line}: {name}: {v:g} {unit} is beyond any crawl (at most {MAX_SPEED:g})")
        values[name] = float(v)
    t = doc.get("t")
    if t is None:
        if timed:
            raise BadInput(f"{where}:{line}: t is missing (a command file says when each command starts, in s)")
    elif isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or t < 0:
        raise BadInput(f"{where}:{line}: t: {json.dumps(t)} is not a time in seconds (0 or more)")
    return Command(None if t is None else float(t), values["vx"], values["vz"], math.radians(values["wz"]), line)


def _short(text: str, n: int = 40) -> str:
    return text if len(text) <= n else text[: n - 1] + "…"


def read_file(path: Path, where: str | None = None) -> list[Command]:
    """Every command of a file, checked (times non-decreasing); :class:`BadInput` names the line."""
    where = where or str(path)
    from ..untrusted import NotRead, read_regular

    try:
        raw = read_regular(path, MAX_FILE)  # never more than the bound; a FIFO or a device: refused
    except NotRead as exc:
        if exc.kind == "too-big":
            raise BadInput(f"--input: {path} is {exc.size / 1e6:.0f} MB; a command file is at most {MAX_FILE / 1e6:.0f} MB") from None
        if exc.kind == "special":
            raise BadInput(f"--input: {path}: {exc.reason} (--input - reads standard input)") from None
        reason = exc.reason.removeprefix("cannot read: ")
        raise BadInput(f"--input: cannot read {path}: {reason}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BadInput(f"{where}: not UTF-8 text (byte {exc.start})") from None
    out: list[Command] = []
    last = 0.0
    for n, line in enumerate(text.splitlines(), start=1):
        cmd = parse_line(line, n, where, timed=True)
        if cmd is None:
            continue
        if cmd.t < last - 1e-12:
            raise BadInput(f"{where}:{n}: t {cmd.t:g} s is before the line above ({last:g} s); times go forward")
        last = cmd.t
        out.append(cmd)
    if not out:
        raise BadInput(f"{where}: no commands (JSON Lines: {{\"t\": 0, \"vz\": 10}} one a line)")
    return out


class Script:
    """Commands from a file, taken in order as their times come."""

    def __init__(self, commands: list[Command]):
        self.commands = commands
        self.next = 0

    def due(self, t: float) -> tuple[Command | None, bool]:
        """The latest command due by ``t`` (None: none new) and whether the input has ended
        (the last line has taken effect)."""
        latest = None
        while self.next < len(self.commands) and self.commands[self.next].t <= t + 1e-9:
            latest = self.commands[self.next]
            self.next += 1
        return latest, self.next >= len(self.commands)


class StreamReader:
    """Commands from a stream (standard input), read on a thread of their own.

    :meth:`due` gives the latest line read (untimed lines take effect at once, timed ones at
    their ``t``), whether the input has ended, and whether the deadman has run out (no line
    for :data:`DEADMAN` s). A bad line is raised (:class:`BadInput`) by :meth:`due`.
    """

    def __init__(self, stream, clock, where: str = "stdin"):
        self.where = where
        self.clock = clock
        self._q: queue.Queue = queue.Queue()
        self.pending: list[Command] = []
        self.ended = False
        self.last_read = clock()
        self._started = False
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True, name="spidercal-input")
        self._thread.start()

    def _read(self, stream) -> None:
        n = 0
        try:
            for raw in stream:
                n += 1
                text = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else raw
                try:
                    cmd = parse_line(text, n, self.where, timed=False)
                except BadInput as exc:
                    self._q.put(exc)
                    return
                if cmd is not None:
                    self._q.put(cmd)
        except (OSError, ValueError) as exc:
            self._q.put(BadInput(f"{self.where}: reading failed: {exc}"))
            return
        self._q.put(None)  # the end

    def due(self, t: float) -> tuple[Command | None, bool, bool]:
        latest = None
        if not self._started:  # the drive begins: what was read while it stood up counts from now
            self._started = True
            self.last_read = self.clock()
        while True:
            try:
                item = self._q.get_nowait()
            except queue.Empty:
                break
            if isinstance(item, BadInput):
                raise item
            if item is None:
                self.ended = True
                continue
            self.last_read = self.clock()
            self.pending.append(item)
        keep = []
        for cmd in self.pending:
            if cmd.t is None or cmd.t <= t + 1e-9:
                latest = cmd
            else:
                keep.append(cmd)
        self.pending = keep
        quiet = (self.clock() - self.last_read) > DEADMAN and not self.pending
        return latest, self.ended and not self.pending, quiet
