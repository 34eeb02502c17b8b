"""A relative move as a drive: the command that takes the body to a goal, and the stop on it.

``walk --dx --dz --phi`` asks for a pose relative to where the robot stands: ``(dx, dz)`` cm
in its body frame at the start, then ``phi`` of right turn. An :class:`Errand`, given to the
:class:`~.drive.Drive` engine (:meth:`~.drive.Drive.go`), steers it there in up to two legs,
each at the crawl's top speed in its direction (the engine follows straight lines and
turns on the spot at full pace; arcs it keeps slower):

1. **the way** — a straight line, the heading held;
2. **the turn** — on the spot, about the body's origin.

On each leg the command's reference heads for the leg's end and brakes to stop on it
(:meth:`~.drive.Drive.head_for`), so the steps shorten as the body slows. Once the body is
within :data:`STOP_FROM` of the end, :meth:`~.drive.Drive.stop_at` takes it the rest of the
way: the stop's reference *is* the end, and every foot steps once onto its neutral place
there. The next leg begins when the robot is at rest.

Every tick is the engine's own, every guarantee kept; the move ends standing on four feet
in the neutral stance, the body on the goal (to within the engine's rest, ~0.05 cm).
"""

from __future__ import annotations

import math

import numpy as np

from ..robot import to_world, turn

FAST = 1e3  # cm/s or rad/s asked on a leg: the engine clips it to the crawl's top speed in its direction
NEAR, NEAR_YAW = 3.0, math.radians(5.0)  # cm, rad: a leg this short is its stop alone (the stop's steps take the body)
STOP_FROM = 5.0  # cm (and its share of ρ in rad): a leg's stop is given this close to its end
MAX_LEG = 50 * 60 * 10  # planning ticks a leg may take to its stop (ten minutes at 50 Hz), then the stop is given
MAX_REST = 50 * 12  # ticks a stop may take to come to rest before the next leg begins anyway


def finite(**values: float) -> None:
    """ValueError naming the first of ``values`` (a command's or a move's numbers) that is not a number."""
    for name, v in values.items():
        if not math.isfinite(v):
            raise ValueError(f"{name}: {v!r} is not a number")


class Errand:
    """Take the engine by ``(dx, dz)`` cm in the body's frame, then ``phi`` rad of right turn, from
    where it stands. The engine calls :meth:`before_step` whenever it is about to plan; :attr:`done`
    once the robot is at rest on the goal (:attr:`goal`, world x, z, yaw)."""

    def __init__(self, drive, dx: float, dz: float, phi: float):
        finite(dx=dx, dz=dz, phi=phi)
        self.drive = drive
        start = self.pose()
        way = np.array([dx, dz], dtype=float)
        mid = np.array([*to_world(start, way[None])[0], start[2]])
        self.legs: list[tuple[str, np.ndarray]] = []
        if float(np.hypot(*way)) > 1e-9:
            self.legs.append(("way", mid))
        if abs(phi) > 1e-12:
            self.legs.append(("turn", np.array([mid[0], mid[1], start[2] + phi])))
        self.goal = self.legs[-1][1].copy() if self.legs else start
        self.leg = 0  # the leg under way
        self.stopping = False  # its stop given
        self.ticks = 0  # ticks of this leg (or its stop)
        self.started = False
        self.gave_up = False  # the last leg's stop did not come to rest in MAX_REST ticks

    @property
    def done(self) -> bool:
        """At rest after the last leg — or, when its stop gave up, at the next step's end (four feet
        down, balanced; the walk then says how far off the goal it stands)."""
        d = self.drive
        if self.leg < len(self.legs):
            return False
        if self.gave_up:
            return not d.queue and (d.last_tick is None or bool(d.last_tick.planted.all()))
        return d.at_rest

    def pose(self) -> np.ndarray:
        """Where the body is (world x, z, yaw) by the engine's state."""
        d = self.drive
        return np.array([*(d.state[1] - turn(d.yaw_hist[1], d.robot.com_stance)), d.yaw_hist[1]])

    def before_step(self) -> None:
        """The engine plans its next step at this tick: the leg's command, its stop, or the next leg."""
        d = self.drive
        while self.leg < len(self.legs):
            kind, end = self.legs[self.leg]
            if not self.started:
                self._start(kind, end)
                self.started = True
            if self.stopping:
                if d.at_rest or self.ticks > MAX_REST:
                    self.gave_up = not d.at_rest
                    self.leg, self.stopping, self.started, self.ticks = self.leg + 1, False, False, 0
                    continue
                return
            c_end = to_world(end, d.robot.com_stance)  # where the CoM stands at the end
            if kind == "way":
                near = float(np.hypot(*(c_end - d.state[1]))) <= STOP_FROM
            else:
                near = abs(end[2] - d.yaw_hist[1]) <= STOP_FROM / d.envelope.rho
            if near or not any(d.requested) or self.ticks > MAX_LEG:
                d._stop_at(end)
                self.stopping, self.ticks = True, 0
            return

    def after_tick(self) -> None:
        self.ticks += 1

    def _start(self, kind: str, end: np.ndarray) -> None:
        d = self.drive
        start = self.pose()
        if kind == "way":
            way = turn(-start[2], end[:2] - start[:2])  # in the body's frame, which holds its heading
            size = float(np.hypot(*way))
            if size > NEAR:
                d._command(*(way / size * FAST), 0.0)
        elif abs(end[2] - start[2]) > NEAR_YAW:
            d._command(0.0, 0.0, math.copysign(FAST, float(end[2] - start[2])))
        if any(d.requested):
            d.head_for(end)
