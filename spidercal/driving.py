"""A drive on the rig: commands in, the crawl's ticks out to the servos, paced at ``rate_hz``.

:func:`run_drive` is what ``spidercal drive`` runs, whatever steers it (a file, a program
on standard input, the keyboard). Each control period it

1. takes the command due (``source.poll(t)``: a :mod:`~spidercal.gait.commands` reader, or
   the keyboard's state) and hands it to the engine (:class:`~spidercal.gait.drive.Drive`,
   or :class:`~spidercal.gait.live.LiveDrive` a step ahead in its own process);
2. takes the engine's next tick and sends it (:meth:`Rig.send_live`: the gate checks it
   against the frame before);
3. tells the caller (``on_tick``: the live view, the trace), which must not block.

**Time is a budget.** Frames leave one period apart. A tick that is not ready on time is
sent when it is, and the ones after it keep a period apart from it: the motion slips,
never catches up in a burst; late ticks are counted. The end of the input (or a stop
asked for) sets the command to zero; the drive ends when the robot stands still on four
feet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import clock as clocks
from .errors import Refused
from .gait.commands import DEADMAN
from .rig import MIN_GAP


@dataclass
class DriveResult:
    """What a drive did."""

    ticks: list = field(default_factory=list)  # every tick sent, in order
    how: str = "ended"  # "input ended", "quit", …
    start_ns: int = 0
    late: int = 0  # ticks that were not ready when due
    #: … of which not counted as late: due while the robot stood still (the servos held a still stance
    #: while a start was planned — the start came later, nothing was sent out of its time)
    waited_still: int = 0
    worst_late_ms: float = 0.0
    notices: list = field(default_factory=list)  # what the user was told (clipping, deadman)

    @property
    def duration(self) -> float:
        return self.ticks[-1].t if self.ticks else 0.0


class Notices:
    """Things worth saying, each once (until its condition changes)."""

    def __init__(self, say: Callable[[str], None] | None):
        self.say = say
        self.said: list[str] = []
        self._clip_for = None

    def clipped(self, engine, requested) -> None:
        if engine.clipped and requested != self._clip_for:
            self._clip_for = requested
            f = engine.followed
            self.emit(f"command vx {requested[0]:g} vz {requested[1]:g} cm/s, wz {_deg(requested[2]):g}°/s is beyond "
                       f"the crawl in that direction: following vx {f[0]:.1f} vz {f[1]:.1f} cm/s, wz {_deg(f[2]):.1f}°/s")
        elif not engine.clipped:
            self._clip_for = None

    def emit(self, text: str) -> None:
        self.said.append(text)
        if self.say is not None:
            self.say(text)


class Errand:
    """The source of a relative move (``walk --engine drive``): no commands — the engine steers
    itself to the goal it was given (:meth:`~spidercal.gait.drive.Drive.go`, before the drive
    begins: a step ahead in its own process, its first ticks are ready by then) — and the end
    when it stands there."""

    steers = True

    def __init__(self, engine):
        self.engine = engine

    def poll(self, t: float):
        return None, self.engine.errand_done, False


def _deg(rad: float) -> float:
    return round(math.degrees(rad), 3)


def run_drive(rig, engine, source, realtime: bool = True, on_tick: Callable | None = None,
              say: Callable[[str], None] | None = None, clock=None, start_ns: int | None = None,
              stop: Callable[[], bool] | None = None) -> DriveResult:
    """Drive until the input ends (or ``stop()`` says so) and the robot stands still.

    ``source.poll(t)`` → ``(command (vx, vz, wz) or None, ended, quiet)``: the latest command
    due by ``t`` s, whether the input has ended, and whether it has been quiet too long (the
    deadman: the robot slows to a stop until the next command). Raises what the rig raises
    (:class:`~spidercal.errors.DeviceError`, a gate's :class:`~spidercal.errors.Refused`) and what
    the engine raises when it cannot go on; KeyboardInterrupt stops at once (servos hold).
    """
    from .gait.trace import start_ns as now_ns

    clk = clock or clocks.default()
    period = 1.0 / float(engine.robot.rate)
    result = DriveResult(start_ns=now_ns() if start_ns is None else start_ns)
    notices = Notices(say)
    result.notices = notices.said
    rig.begin_live()
    steers = getattr(source, "steers", False)  # the engine steers itself (a relative move): no commands to pass on
    requested = (0.0, 0.0, 0.0)
    ending = False
    quiet_before = False
    t0 = clk.now()
    last_sent = None
    last_q, still = None, False
    k = 0
    while True:
        t = k * period
        cmd, ended, quiet = source.poll(t)
        if cmd is not None:
            requested = tuple(cmd)
        stopping = stop is not None and stop()
        if (ended or stopping) and not ending:
            ending = True
            result.how = "quit" if stopping else "input ended"
        want = (0.0, 0.0, 0.0) if (ending or quiet) else requested
        if quiet and not quiet_before and not ending and not steers:
            notices.emit(f"no command for {DEADMAN:g} s: slowing to a stop until the next one")
        quiet_before = quiet
        if not steers:
            if want != engine.requested:
                engine.command(*want)
            notices.clipped(engine, want)
        for text in _drain(getattr(engine, "notices", None)):
            notices.emit(text)
        if ending and engine.at_rest:
            break
        tick = engine.next_tick()
        if tick is None:
            raise Refused(f"the planner fell behind: no tick ready at {t:.2f} s")
        if not steers:
            tick.cmd = tuple(engine.followed)  # the command in force now (the gait takes it up at the next touchdown)
        if realtime:
            due = (t0 + k * period) if last_sent is None else max(t0 + k * period, last_sent + period * MIN_GAP)
            rig.wait_live(max(0.0, due - clk.now()))  # the controller's last answer, taken while the tick is not due
            wait = due - clk.now()
            if wait > 0:
                clk.sleep(wait)
            elif last_sent is not None and -wait > period * 0.5:
                if still:
                    result.waited_still += 1
                else:
                    result.late += 1
                    result.worst_late_ms = max(result.worst_late_ms, -wait * 1e3)
                t0 -= wait  # the motion slips: the next ticks keep a period from this one
        rig.send_live(tick.q, label=f"{tick.t:.2f} s ({tick.phase})")
        last_sent = clk.now()
        still = last_q is not None and np.array_equal(last_q, tick.q)  # the servos hold what they held
        last_q = tick.q
        result.ticks.append(tick)
        if on_tick is not None:
            on_tick(tick, engine)
        k += 1
    rig.end_live()
    return result


def _drain(items) -> list:
    if not items:
        return []
    out = list(items)
    items.clear()
    return out


class Fixed:
    """A source from a list of commands (:class:`~spidercal.gait.commands.Script`)."""

    def __init__(self, script):
        self.script = script

    def poll(self, t: float):
        cmd, ended = self.script.due(t)
        return (None if cmd is None else cmd.velocity), ended, False


class Stream:
    """A source from a stream reader (standard input)."""

    def __init__(self, reader):
        self.reader = reader

    def poll(self, t: float):
        cmd, ended, quiet = self.reader.due(t)
        return (None if cmd is None else cmd.velocity), ended, quiet

