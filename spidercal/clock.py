"""Where bring-up's time comes from: one clock object for the rig's pacing and the dry-run servos.

:class:`~spidercal.rig.Rig` paces frames, pauses between servos powering up, waits for
readback and checks the controller's liveness by :meth:`Clock.now` and :meth:`Clock.sleep`;
the dry-run servos move by :meth:`Clock.wall` (their state file keeps ``time.time()``).
:data:`REAL` is real time (``time.monotonic``, ``time.sleep``, ``time.time``), and what
everything uses unless told otherwise: :func:`default` returns the clock in use, and tests
put in one whose sleeps pass at once (``spidercal.clock.DEFAULT = ...``, through
pytest's monkeypatch). Nothing else changes: the same code waits, only not for real.
"""

from __future__ import annotations

import time


class Clock:
    """Real time."""

    def now(self) -> float:
        """Seconds, monotonic (for deadlines and pacing)."""
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)

    def wall(self) -> float:
        """Seconds since the epoch (what the dry-run state saves)."""
        return time.time()


REAL = Clock()

#: the clock Rig and the dry-run backend take when none is given
DEFAULT: Clock = REAL


def default() -> Clock:
    return DEFAULT
