"""A walk: ticks, footfalls, margins, and a summary.

One gait plans a walk command: ``crawl`` (the default, :mod:`.crawl`), the continuous
crawl — the body keeps moving, and the centre of mass and the zero-moment point stay
``stability_margin`` inside the planted feet on every tick. The first generation
(``static``: the body shifted with four feet down, then stood still while a leg swung)
was retired: it balanced only the trunk's centre of mass, not the whole robot's, and
slid its ball tips instead of rolling them; ``--gait static`` says so.

:func:`plan_walk` returns a :class:`Walk`; the CLI, the trace, the plot and the
benchmarks use nothing else. Every tick carries the robot's centre of mass and
its ZMP (``c − (h/g)·a``: docs/reference.md#what-every-tick-keeps), and both margins
over the support polygon.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..kinematics import LEGS
from ..profile.model import Profile
from . import support
from .ticks import Ticks

GAITS = ("crawl",)
ENGINES = ("crawl", "drive")  # who plans a walk: the crawl, whole and then walked; or the live engine, a step at a time
MAX_DRIVE_S = 600.0  # s a walk on the drive engine may take before it is given up on (10 000 cm at ~17 cm/s)


@dataclass
class Footfall:
    """One swing: the leg leaves ``start`` at ``lift`` s and stands on ``end`` from ``land`` s (world x, z)."""

    leg: str
    step: int
    lift: float
    land: float
    start: np.ndarray
    end: np.ndarray


@dataclass
class Walk:
    gait: str
    command: tuple[float, float, float]  # dx, dz cm; phi rad
    order: list[str]
    steps: int
    ticks: Ticks
    footfalls: list[Footfall]
    start_feet: dict[str, np.ndarray]  # world (x, z) of the neutral stance at the start
    final_pose: tuple[float, float, float]  # world x, z, yaw
    plan_seconds: float = 0.0  # how long planning and checking took
    swing: float | None = None  # s, the crawl's cruise swing
    cycle: float | None = None  # s, the crawl's cruise cycle
    attempts: int = 1
    extras: dict = field(default_factory=dict)
    engine: str = "crawl"  # who planned it: the crawl, whole; or the drive engine, a step at a time

    @property
    def distance(self) -> float:
        return math.hypot(self.command[0], self.command[1])

    @property
    def duration(self) -> float:
        return self.ticks.duration

    @property
    def speed(self) -> float:
        """cm/s over the whole walk, start and stop included."""
        return self.distance / self.duration if self.duration else 0.0

    @property
    def turn_rate(self) -> float:
        """rad/s over the whole walk."""
        return abs(self.command[2]) / self.duration if self.duration else 0.0

    def summary(self) -> dict:
        """The plan in plain JSON types (what `walk --plan --json` prints)."""
        t = self.ticks
        return {
            "gait": self.gait,
            "engine": self.engine,
            "command": {"dx": self.command[0], "dz": self.command[1], "phi": self.command[2]},
            "order": list(self.order),
            "steps": self.steps,
            "ticks": int(len(t.t)),
            "rate_hz": float(1.0 / (t.t[1] - t.t[0])) if len(t.t) > 1 else None,
            "duration": self.duration,
            "speed": self.speed,
            "turn_rate_deg": math.degrees(self.turn_rate),
            "swing": self.swing,
            "cycle": self.cycle,
            "min_margin": t.min_margin,
            "min_zmp_margin": t.min_zmp_margin,
            "max_body_accel": t.max_body_accel,
            "max_torque_share": t.max_torque_share,
            "max_sag": t.max_sag,
            "end": {"x": self.final_pose[0], "z": self.final_pose[1], "yaw": self.final_pose[2]},
            "plan_seconds": self.plan_seconds,
            "attempts": self.attempts,
        }


def plan_walk(profile: Profile, dx: float, dz: float, phi: float, gait: str = "crawl", order=None,
              sag: bool = True, engine: str = "crawl") -> Walk:
    """Plan and check a walk; :class:`~spidercal.errors.Refused` (nothing moved) when it cannot be walked.

    ``order``: None (the fastest for the direction), ``"thesis"`` (the thesis's rule,
    ``--order thesis`` in the README's Walking), or four legs. ``sag``: aim each servo
    past its planned angle by what it gives under its load (:mod:`.loads`: τ /
    ``servo.stiffness``), so that the loaded legs reach the plan; the ticks' ``q`` and
    ``us`` are then what is sent, ``theta`` and ``feet`` where the legs are, and
    ``theta = offset + q + sag``.
    """
    check_gait(gait, engine)
    started = time.perf_counter()
    walk = _crawl(profile, dx, dz, phi, order, sag) if engine == "crawl" else plan_drive_walk(profile, dx, dz, phi)
    walk.plan_seconds = time.perf_counter() - started
    return walk


MAX_MOVE = 10_000.0  # cm one command may ask each way (100 m)


def check_move(dx: float, dz: float, phi: float) -> None:
    """:class:`~spidercal.errors.BadInput` for a relative move one command should not ask: more
    than :data:`MAX_MOVE` each way, or more than a full turn (before anything is planned)."""
    import math

    from ..errors import BadInput
    from .crawl import MAX_TURN

    for name, value in (("--dx", dx), ("--dz", dz)):
        if abs(value) > MAX_MOVE:
            raise BadInput(f"{name}: {value:g} cm is more than one command should ask (at most {MAX_MOVE:g} cm)")
    if abs(phi) > MAX_TURN + 1e-9:
        raise BadInput(f"--phi: {math.degrees(phi):+.1f}° is more than one full turn; split it into commands of at most ±360°")


def check_gait(gait: str, engine: str = "crawl") -> None:
    """:class:`~spidercal.errors.BadInput` for a gait or an engine there is not (before anything is planned)."""
    from ..errors import BadInput

    if gait == "static":
        raise BadInput("--gait static: the first generation was retired (it balanced only the trunk's centre of "
                       "mass and slid its feet); the crawl, the default, keeps the whole robot's ZMP inside the "
                       "feet: leave --gait out")
    if gait not in GAITS:
        raise BadInput(f"--gait: {gait!r} is not a gait ({', '.join(GAITS)})")
    if engine not in ENGINES:
        raise BadInput(f"--engine: {engine!r} is not an engine ({', '.join(ENGINES)})")


def plan_drive_walk(profile: Profile, dx: float, dz: float, phi: float, robot=None) -> Walk:
    """The walk as the drive engine makes it (:meth:`~.drive.Drive.go`: the way, then the turn, each
    to rest on its end), all of it, before anything moves — what ``walk --engine drive --plan`` shows;
    on the robot the same engine runs a step ahead of the servos instead."""
    from ..errors import Refused
    from ..robot import Robot
    from .drive import Drive

    d = Drive(profile, robot or Robot(profile))
    errand = d.go(dx, dz, phi)
    ticks = []
    limit = int(MAX_DRIVE_S * d.robot.rate)
    while not errand.done:
        if len(ticks) >= limit:
            raise Refused(f"the drive engine did not reach the goal in {MAX_DRIVE_S:g} s; nothing moved")
        ticks.append(d.next_tick())
    order = drive_order(d.envelope, (dx, dz, phi))
    if not ticks:
        w = _empty(profile, "crawl", (dx, dz, phi), order)
        w.engine = "drive"
        return w
    return as_walk(profile, ticks, (dx, dz, phi), order)


def drive_order(envelope, command) -> list[str]:
    """The swing order a walk on the drive engine takes on its first leg: the way's, else the turn's."""
    dx, dz, phi = command
    return list(envelope.gait((dx, dz, 0.0) if (dx or dz) else (0.0, 0.0, phi or 1.0)).order)


def as_walk(profile: Profile, ticks, command, order) -> Walk:
    """A walk the drive engine made (its ticks, in order): the crawl's gait, the command asked."""
    w = drive_walk(profile, ticks)
    w.gait, w.engine, w.command, w.order = "crawl", "drive", tuple(float(v) for v in command), list(order)
    return w


def _thesis_order(profile: Profile, dx: float, dz: float) -> list[str]:
    from ..reach import sectors
    from .steps import step_order

    if math.hypot(dx, dz) == 0:
        return ["RF", "LB", "LF", "RB"]
    return step_order(sectors(profile), (dx, dz))


def _parse_order(profile: Profile, dx: float, dz: float, order) -> list[str] | None:
    from ..errors import BadInput

    if order is None or order == "auto":
        return None
    if order == "thesis":
        return _thesis_order(profile, dx, dz)
    legs = [leg.strip().upper() for leg in (order.split(",") if isinstance(order, str) else order)]
    if sorted(legs) != sorted(LEGS):
        raise BadInput(f"--order: {order!r}: give auto, thesis, or all four legs once, e.g. RF,LB,LF,RB")
    return legs


def _crawl(profile: Profile, dx: float, dz: float, phi: float, order, sag: bool = True) -> Walk:
    from . import crawl

    legs = _parse_order(profile, dx, dz, order)
    try:
        cp = crawl.plan_crawl(profile, dx, dz, phi, order=legs, sag=sag)
    except crawl.Nothing:
        return _empty(profile, "crawl", (dx, dz, phi), legs or ["RF", "LB", "LF", "RB"])
    cal = profile.calibration()
    q = cal.q(cp.theta) - cp.sag
    us = cal.us(q)
    stance = [[leg for i, leg in enumerate(LEGS) if cp.planted[k, i]] for k in range(len(cp.t))]
    ticks = Ticks(
        cp.t.copy(), _phases(cp), cp.body.copy(), stance, cp.feet.copy(), cp.theta.copy(), q, us,
        support.margins(cp.support, cp.com),
    )
    ticks.com = cp.com.copy()
    ticks.zmp = cp.zmp.copy()
    ticks.zmp_margin = support.margins(cp.support, cp.zmp)
    if cp.loads is not None:
        ticks.sag = cp.sag.copy()
        ticks.torque_need = cp.loads.need.copy()
    footfalls = [Footfall(sw.leg, sw.cycle, sw.lift, sw.land, sw.start.copy(), sw.end.copy()) for sw in cp.swings]
    secs = _neutral(profile)
    final = tuple(float(v) for v in cp.body[-1])
    tm = cp.timing
    return Walk(
        "crawl", (dx, dz, phi), list(tm.order), tm.cycles, ticks, footfalls, secs, final,
        swing=tm.swing, cycle=tm.cycle, attempts=cp.attempts,
    )



def drive_walk(profile: Profile, ticks) -> Walk:
    """A drive's ticks (:class:`~spidercal.gait.drive.Tick`, in order) as a :class:`Walk`, for
    the trace and the plot: its command is where it ended (dx, dz, phi from its start), its
    footfalls the swings it finished."""
    from ..robot import to_body

    t = np.array([tk.t for tk in ticks])
    body = np.array([tk.body for tk in ticks])
    planted = np.array([tk.planted for tk in ticks], dtype=bool)
    stance = [[leg for i, leg in enumerate(LEGS) if tk.planted[i]] for tk in ticks]
    tt = Ticks(t, [tk.phase for tk in ticks], body, stance, np.array([tk.feet for tk in ticks]),
               np.array([tk.theta for tk in ticks]), np.array([tk.q for tk in ticks]), np.array([tk.us for tk in ticks]),
               np.array([tk.margin for tk in ticks]))
    tt.com = np.array([tk.com for tk in ticks])
    tt.zmp = np.array([tk.zmp for tk in ticks])
    tt.zmp_margin = np.array([tk.zmp_margin for tk in ticks])
    tt.sag = np.array([tk.sag for tk in ticks])
    tt.torque_need = np.array([tk.load for tk in ticks])
    tt.cmd = [tk.cmd for tk in ticks]
    tt.compute_ms = [tk.compute_ms for tk in ticks]
    world = np.array([tk.feet_world for tk in ticks])
    footfalls = []
    for i, leg in enumerate(LEGS):
        down = planted[:, i]
        lifts = np.nonzero(down[:-1] & ~down[1:])[0]  # the last planted tick before each swing
        lands = np.nonzero(~down[:-1] & down[1:])[0] + 1  # the first planted tick after one
        lands = lands[lands > lifts[0]] if lifts.size else lands[:0]  # from then on they alternate
        for step, (a, b) in enumerate(zip(lifts, lands), 1):  # (a last swing not landed has no pair)
            footfalls.append(Footfall(leg, step, float(t[a]), float(t[b]), world[a, i].copy(), world[b, i].copy()))
    footfalls.sort(key=lambda f: f.lift)
    start, end = body[0], body[-1]
    dx, dz = (float(v) for v in to_body(start, end[:2]))
    return Walk("drive", (dx, dz, float(end[2] - start[2])), [], len(footfalls), tt, footfalls, _neutral(profile),
                tuple(float(v) for v in end))

def _phases(cp) -> list[str]:
    """'step k swing LEG' while a leg is in the air; with four feet down 'step k' (the step of
    the last swing), 'start' before the first and 'end' after the last."""
    out = []
    current = None
    last_swing = max((k for k, lab in enumerate(cp.label) if lab.startswith("step ")), default=-1)
    for k, lab in enumerate(cp.label):
        if lab.startswith("step "):
            current = int(lab.split()[1])
            out.append(lab)
        elif current is None:
            out.append("start")
        elif k > last_swing:
            out.append("end")
        else:
            out.append(f"step {current}")
    return out


def _neutral(profile: Profile) -> dict[str, np.ndarray]:
    from ..reach import sectors

    secs = sectors(profile)
    return {leg: secs[leg].centre.copy() for leg in LEGS}


def _empty(profile: Profile, gait: str, command, order) -> Walk:
    z = np.zeros((0, 4, 3))
    ticks = Ticks(np.zeros(0), [], np.zeros((0, 3)), [], z, z, z, z, np.zeros(0))
    ticks.com, ticks.zmp, ticks.zmp_margin = np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)
    return Walk(gait, command, list(order), 0, ticks, [], _neutral(profile), (0.0, 0.0, 0.0))

