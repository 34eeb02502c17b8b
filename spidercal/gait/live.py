"""The drive engine in a process of its own, a step ahead of the servos.

The engine plans a step in tens of milliseconds (:mod:`.balance`) — longer than a control
period, and a solver in the control process would stall it (a thread does not
help: the interpreter's lock is shared). :class:`LiveDrive` runs :class:`~.drive.Drive` in
a child process that keeps :data:`AHEAD` ticks ready beyond the last one the control loop
took — :data:`AHEAD_IDLE` while the robot stands idle, so that a command given then is not
queued behind 0.4 s of standing; the loop only passes commands on and takes ticks. Should
the planner still fall behind, a tick not ready yet is waited for (at most ``wait``: a
second by default, :data:`STILL_WAIT` while the robot stands still) while the servos hold
the last one — every tick keeps the CoM ``stability_margin`` inside the
feet, so holding is safe — and the ticks after it keep a period apart: the motion slips,
it never catches up (:func:`spidercal.driving.run_drive`). A tick not ready even then is
``None``, and the drive stops, refused.

The same methods as :class:`~.drive.Drive` (``command``, ``next_tick``, ``at_rest``,
``requested``, ``followed``, ``clipped``), so :func:`spidercal.driving.run_drive` takes either.
"""

from __future__ import annotations

import multiprocessing
import time
from collections import deque

from ..robot import Robot
from .goal import finite

AHEAD = 20  # ticks the planner keeps ready (400 ms at 50 Hz): more than a step's planning takes, retries and all
#: … standing idle (nothing to do but hold): fewer, so that a command given then is planned after
#: 100 ms of them rather than 400 (should the start take longer to plan, the servos hold the stance)
AHEAD_IDLE = 5
STILL_WAIT = 10.0  # s a tick is waited for while the robot stands still (1 s while it moves)
SLICE = 0.05  # s: the longest the control loop is ever blocked in one wait for the planner


def _serve(conn, profile, robot=None, envelope=None) -> None:
    """The child: an engine making ticks while fewer than AHEAD are waiting to be taken."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the control loop's to handle
    from .drive import Drive

    try:
        engine = Drive(profile, robot, envelope)
    except Exception as exc:  # noqa: BLE001 - everything goes back to the parent
        conn.send(("error", exc))
        return
    taken = 0
    made = 0
    errand = 0  # the relative moves given so far (go): each tick says which it was made under
    def ready() -> bool:  # ticks enough made ahead (fewer while the engine stands idle)
        return made - taken >= (AHEAD_IDLE if engine.idle else AHEAD)

    while True:
        wait = 0.05 if ready() else 0.0
        while conn.poll(wait):
            kind, value = conn.recv()
            if kind == "cmd":
                engine.command(*value)
            elif kind == "go":
                engine.go(*value)
                errand += 1
            elif kind == "taken":
                taken = value
            elif kind == "quit":
                return
            wait = 0.0
        if ready():  # (a command just read may have ended the idling)
            continue
        try:
            tick = engine.next_tick()
        except Exception as exc:  # noqa: BLE001
            conn.send(("error", exc))
            return
        made += 1
        conn.send(("tick", (tick, engine.at_rest, engine.stats.fallbacks, (errand, engine.errand_done))))
        while engine.notices:
            conn.send(("notice", engine.notices.pop(0)))


class LiveDrive:
    """:class:`~.drive.Drive` in a process of its own (see the module's docstring)."""

    def __init__(self, profile, robot: Robot | None = None, envelope=None):
        from .envelope import Envelope

        self.robot = robot or Robot(profile)
        self.envelope = envelope or Envelope(profile)
        fork = "fork" in multiprocessing.get_all_start_methods()
        ctx = multiprocessing.get_context("fork" if fork else "spawn")
        self._conn, child = ctx.Pipe()
        # forked, the child has the engine's modules, the robot and its gaits already (its first tick
        # comes ~20 ms sooner); spawned, it builds its own rather than unpickle them
        from . import drive  # noqa: F401

        shared = (self.robot, self.envelope) if fork else ()
        self._proc = ctx.Process(target=_serve, args=(child, profile, *shared), daemon=True, name="spidercal-planner")
        self._proc.start()
        child.close()
        self._ready: deque = deque()
        self._taken = 0
        self._rest = True
        self.requested = (0.0, 0.0, 0.0)
        self.followed = (0.0, 0.0, 0.0)
        self.clipped = False
        self.fallbacks = 0
        self.errand_done = True  # no relative move under way (go), or it ended by the last tick taken
        self._errand = 0  # the moves given (a tick made before the last one was, says nothing of it)
        self.notices: list[str] = []  # what the engine would tell a person

    def command(self, vx: float, vz: float, wz: float) -> None:
        self.requested = (float(vx), float(vz), float(wz))
        self.followed, self.clipped = self.envelope.clip(self.requested)
        self._conn.send(("cmd", self.requested))

    def go(self, dx: float, dz: float, phi: float) -> None:
        """A relative move (:meth:`~.drive.Drive.go`): the engine steers itself until :attr:`errand_done`."""
        finite(dx=dx, dz=dz, phi=phi)  # here: the planner's process would only fail on it
        self.errand_done = False
        self._errand += 1
        self._conn.send(("go", (float(dx), float(dz), float(phi))))

    def _drain(self, wait: float = 0.0) -> None:
        deadline = time.monotonic() + wait
        while True:
            left = max(0.0, deadline - time.monotonic())
            # in slices: a Ctrl-C that the kernel hands to another thread (the view's, writing) is only
            # seen by this one when it runs Python again — after one slice, not after the whole wait
            if not self._conn.poll(min(left, SLICE) if not self._ready else 0.0):
                if self._ready or time.monotonic() >= deadline:
                    return
                continue
            kind, value = self._conn.recv()
            if kind == "error":
                raise value
            if kind == "notice":
                self.notices.append(value)
                continue
            tick, rest, fallbacks, done = value
            self._ready.append((tick, rest, done))
            self.fallbacks = fallbacks

    def next_tick(self, wait: float | None = None):
        """The next tick, waiting at most ``wait`` s for it (None when it is not ready). By default a
        second — or, while the robot stands still (the last tick taken was at rest), STILL_WAIT:
        a start from a stand that takes long to plan keeps the servos holding a still stance."""
        if wait is None:
            wait = STILL_WAIT if self._rest else 1.0
        self._drain(0.0)
        if not self._ready:
            self._drain(wait)
        if not self._ready:
            return None
        tick, self._rest, (errand, done) = self._ready.popleft()
        if errand == self._errand:
            self.errand_done = done
        self._taken += 1
        self._conn.send(("taken", self._taken))
        return tick

    @property
    def at_rest(self) -> bool:
        self._drain(0.0)
        return self._rest and all(rest for _, rest, _ in self._ready)

    def close(self) -> None:
        try:
            self._conn.send(("quit", None))
        except (OSError, ValueError):
            pass
        self._proc.join(timeout=2.0)
        if self._proc.is_alive():
            self._proc.terminate()
        self._conn.close()

    def __enter__(self) -> "LiveDrive":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
