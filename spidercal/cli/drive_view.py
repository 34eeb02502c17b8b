"""The live drive view: the robot steered from the keyboard, its state on one screen (80×24).

Keys (:data:`KEYS_HELP`): ↑/↓ forward/backward speed, ←/→ sideways, ``,``/``.`` (or ``a``/``d``)
turn left/right, space stop, ``+``/``-`` the speed step, ``q`` stop on four feet and quit.
Each press changes the command by one step; the command holds until the next.

The view is a pure function of :class:`DriveState` (:func:`build_view`): the command asked
and the one followed (after clipping), the body's actual velocity (over the last second), the
CoM and ZMP margins, the servos' peak load, the tick time (p99) and what was last said. It is
drawn by :class:`ScreenWriter` on a thread of its own, the latest frame only: a slow terminal
costs the control loop nothing.
"""

from __future__ import annotations

import math
import os
import queue
import select
import threading
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..kinematics import LEGS
from ..robot import turn
from ..untrusted import escaped
from .keys import cbreak, split_keys

KEYS_HELP = ("↑/↓ forward/back   ←/→ sideways   , . (a d) turn   space stop   + − speed step   q stop and quit")
SPEED_STEPS = (1.0, 2.0, 5.0)  # cm/s per press (and 5, 10, 25 °/s of turn)
TURN_PER_SPEED = 5.0  # °/s of turn per cm/s of the speed step


@dataclass
class DriveState:
    """What the keyboard asks for and what the drive shows. Velocities: cm/s, °/s."""

    vx: float = 0.0
    vz: float = 0.0
    wz: float = 0.0
    step_index: int = 1
    quit: bool = False
    message: str = ""
    followed: tuple = (0.0, 0.0, 0.0)  # cm/s, cm/s, °/s
    actual: tuple = (0.0, 0.0, 0.0)
    com_margin: float | None = None
    zmp_margin: float | None = None
    min_margin: float | None = None
    load: float = 0.0
    load_joint: str = ""
    p99_ms: float = 0.0
    t: float = 0.0
    phase: str = "stand"
    identity: str = ""
    history: deque = field(default_factory=lambda: deque(maxlen=60))  # (t, x, z, yaw) of the last ticks
    compute: deque = field(default_factory=lambda: deque(maxlen=500))

    @property
    def step(self) -> float:
        return SPEED_STEPS[self.step_index]

    def key(self, key: str) -> None:
        """One key press."""
        s = self.step
        if key == "up":
            self.vz += s
        elif key == "down":
            self.vz -= s
        elif key == "right":
            self.vx += s
        elif key == "left":
            self.vx -= s
        elif key in (".", "d"):
            self.wz += s * TURN_PER_SPEED
        elif key in (",", "a"):
            self.wz -= s * TURN_PER_SPEED
        elif key == " ":
            self.vx = self.vz = self.wz = 0.0
            self.message = "stop"
        elif key in ("+", "="):
            self.step_index = min(self.step_index + 1, len(SPEED_STEPS) - 1)
            self.message = f"speed step {self.step:g} cm/s, {self.step * TURN_PER_SPEED:g}°/s"
        elif key in ("-", "_"):
            self.step_index = max(self.step_index - 1, 0)
            self.message = f"speed step {self.step:g} cm/s, {self.step * TURN_PER_SPEED:g}°/s"
        elif key in ("q", "Q"):
            self.quit = True
            self.vx = self.vz = self.wz = 0.0
            self.message = "stopping on four feet, then quitting"

    @property
    def command(self) -> tuple[float, float, float]:
        """(vx, vz cm/s, wz rad/s) for the engine."""
        return (self.vx, self.vz, math.radians(self.wz))

    def observe(self, tick, engine) -> None:
        """Take what a tick says (called on every tick; cheap)."""
        self.t = tick.t
        self.phase = tick.phase
        self.history.append((tick.t, float(tick.body[0]), float(tick.body[1]), float(tick.body[2])))
        self.compute.append(tick.compute_ms)
        planted = int(np.count_nonzero(tick.planted))
        self.com_margin = tick.margin
        self.zmp_margin = tick.zmp_margin
        if planted == 3:
            self.min_margin = tick.margin if self.min_margin is None else min(self.min_margin, tick.margin)
        i, j = np.unravel_index(int(np.argmax(tick.load)), tick.load.shape)
        self.load = float(tick.load[i, j])
        self.load_joint = f"{LEGS[i]}.{j + 1}"
        f = engine.followed
        self.followed = (f[0], f[1], math.degrees(f[2]))
        if len(self.history) >= 2:
            t0, x0, z0, y0 = self.history[0]
            t1, x1, z1, y1 = self.history[-1]
            dt = max(t1 - t0, 1e-9)
            vx, vz = turn(-y1, np.array([x1 - x0, z1 - z0]) / dt)  # the world velocity seen in the body frame
            self.actual = (float(vx), float(vz), math.degrees((y1 - y0) / dt))
        if self.compute:
            self.p99_ms = float(np.percentile(np.asarray(self.compute), 99))


def _row(label: str, value: str) -> str:
    return f"{label:<14}{value}"


def build_view(state: DriveState):
    """The view (a rich renderable), at most 80 columns wide and 16 rows high."""
    from rich.console import Group
    from rich.panel import Panel
    from rich.text import Text

    def vel(v) -> str:
        return f"vx {v[0]:+5.1f}  vz {v[1]:+5.1f} cm/s   wz {v[2]:+6.1f}°/s"

    def cm(v) -> str:
        return "—" if v is None else f"{v:+.2f} cm"

    lines = [
        _row("asked", vel((state.vx, state.vz, state.wz))),
        _row("followed", vel(state.followed) + ("   (clipped)" if _clipped(state) else "")),
        _row("moving", vel(state.actual)),
        _row("margins", f"CoM {cm(state.com_margin)}   ZMP {cm(state.zmp_margin)}   least on 3 feet {cm(state.min_margin)}"),
        _row("servos", f"peak load {state.load:.0%} of stall ({state.load_joint})"),
        _row("tick", f"{state.t:7.2f} s   {state.phase:<22} compute p99 {state.p99_ms:.2f} ms"),
    ]
    body = Text("\n".join(lines))
    msg = Text(escaped(state.message or " "), style="yellow")
    keys = Text(KEYS_HELP + f"   step {state.step:g}", style="dim")
    return Panel(Group(body, Text(""), msg, keys), title="spidercal drive" + (f" — {escaped(state.identity)}" if state.identity else ""),
                 width=80, expand=False)


def _clipped(state: DriveState) -> bool:
    asked = (state.vx, state.vz, state.wz)
    return any(abs(a) > abs(f) + 1e-3 for a, f in zip(asked, state.followed))


class KeyboardSource:
    """The keyboard as a command source for :func:`spidercal.driving.run_drive`."""

    def __init__(self, state: DriveState, keys):
        self.state = state
        self.keys = keys

    def poll(self, t: float):
        for key in self.keys.read():
            self.state.key(key)
        return self.state.command, self.state.quit, False


class TerminalKeys:
    """Key presses from the terminal in cbreak mode, read without waiting."""

    def __init__(self, fd: int):
        self.fd = fd
        self._mode = cbreak(fd)

    def __enter__(self) -> "TerminalKeys":
        self._mode.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self._mode.__exit__(*exc)

    def read(self) -> list[str]:
        ready, _, _ = select.select([self.fd], [], [], 0)
        if not ready:
            return []
        data = os.read(self.fd, 256).decode("utf-8", "replace")
        return split_keys(data)


class ScreenWriter:
    """Draws the latest view on a thread of its own (a frame waiting to be drawn is replaced by a
    newer one), so that a slow or paused terminal never holds up the control loop."""

    def __init__(self, console, every: float = 0.1):
        from rich.live import Live

        self.every = every
        self._q: queue.Queue = queue.Queue(maxsize=1)
        self._live = Live(console=console, auto_refresh=False, transient=False)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="spidercal-view")
        self._last = 0.0

    def __enter__(self) -> "ScreenWriter":
        self._live.__enter__()
        self._thread.start()
        return self

    def show(self, renderable, now: float, force: bool = False) -> None:
        if not force and now - self._last < self.every:
            return
        self._last = now
        try:
            self._q.get_nowait()
        except queue.Empty:
            pass
        try:
            self._q.put_nowait(renderable)
        except queue.Full:
            pass

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                item = self._q.get(timeout=0.1)
            except queue.Empty:
                continue
            self._live.update(item, refresh=True)

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        if self._thread.is_alive():
            return  # the terminal takes nothing (paused, or nobody reads it): leave it, rather than wait on it
        try:
            item = self._q.get_nowait()
            self._live.update(item, refresh=True)
        except queue.Empty:
            pass
        self._live.__exit__(*exc)
