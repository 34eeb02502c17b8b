"""A walk, whichever gait planned it: ticks, footfalls, margins, and a summary.

Two gaits plan a walk command:

- ``crawl`` (the default, :mod:`.crawl`): the continuous crawl — the body keeps
  moving, the zero-moment point stays ``stability_margin`` inside the planted
  feet on every tick;
- ``static`` (:mod:`.static`, :mod:`.ticks`): the first generation — the body shifts
  with all four feet down before every lift and stands still while a leg swings.

:func:`plan_walk` returns a :class:`Walk`; the CLI, the trace, the plot and the
benchmarks use nothing else. Every tick carries the robot's centre of mass and
its ZMP (SPEC §6: ``c − (h/g)·a``), and both margins over the support polygon —
for either gait, so that they can be compared.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..kinematics import LEGS
from ..mass import robot_com
from ..profile.model import Profile
from . import support, zmp
from .ticks import Ticks

GAITS = ("crawl", "static")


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
              sag: bool = True) -> Walk:
    """Plan and check a walk; :class:`~spidercal.errors.Refused` (nothing moved) when it cannot be walked.

    ``order``: None (the fastest for the direction), ``"thesis"`` (the thesis's rule,
    SPEC §2.7), or four legs. ``sag``: aim each servo past its planned angle by what it
    gives under its load (:mod:`.loads`: τ / ``servo.stiffness``), so that the loaded legs
    reach the plan; the ticks' ``q`` and ``us`` are then what is sent, ``theta`` and
    ``feet`` where the legs are, and ``theta = offset + q + sag``.
    """
    from ..errors import BadInput

    if gait not in GAITS:
        raise BadInput(f"--gait: {gait!r} is not a gait (crawl or static)")
    started = time.perf_counter()
    if gait == "static":
        walk = _static(profile, dx, dz, phi, order, sag)
    else:
        walk = _crawl(profile, dx, dz, phi, order, sag)
    walk.plan_seconds = time.perf_counter() - started
    return walk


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
        support.margins(cp.support, cp.com), durations=[],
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
               np.array([tk.margin for tk in ticks]), [])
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
    ticks = Ticks(np.zeros(0), [], np.zeros((0, 3)), [], z, z, z, z, np.zeros(0), [])
    ticks.com, ticks.zmp, ticks.zmp_margin = np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)
    return Walk(gait, command, list(order), 0, ticks, [], _neutral(profile), (0.0, 0.0, 0.0))


def _static(profile: Profile, dx: float, dz: float, phi: float, order, sag: bool = True) -> Walk:
    """The first generation, with the same per-tick CoM and ZMP figures as the crawl."""
    from .static import plan_walk as plan_static
    from .ticks import build_ticks

    plan = plan_static(profile, dx, dz, phi)
    legs = _parse_order(profile, dx, dz, order)
    if legs is not None and legs != list(plan.order):
        from ..errors import BadInput

        raise BadInput("--order: the static gait keeps the thesis's order; use --gait crawl to choose one")
    ticks = build_ticks(profile, plan)
    if not len(ticks.t):
        return _empty(profile, "static", (dx, dz, phi), plan.order)
    feet_w = _static_feet(plan, ticks)
    annotate(profile, ticks, plan_feet=feet_w)
    _aim_off(profile, ticks, feet_w, sag)
    footfalls = []
    t_now = 0.0
    k = 0
    for phase, dur in zip(plan.phases, ticks.durations):
        if phase.kind == "swing" and dur > 0:
            footfalls.append(Footfall(phase.leg, phase.step, t_now, t_now + dur, phase.feet_start[phase.leg].copy(),
                                      phase.feet_end[phase.leg].copy()))
        t_now += dur
        k += 1
    end = plan.final_pose
    return Walk("static", (dx, dz, phi), list(plan.order), plan.steps, ticks, footfalls, _neutral(profile),
                (end.x, end.z, end.yaw))


def _aim_off(profile: Profile, ticks: Ticks, feet_w: np.ndarray, sag: bool = True) -> None:
    """The static gait's loads; with ``sag`` its servos aimed past the plan by their sag, and the
    commanded ticks checked again."""
    from .loads import walk_loads
    from .ticks import check_ticks, stance_q

    planted = np.array([[leg in st for leg in LEGS] for st in ticks.stance])
    # the walk starts at rest at the neutral stance: one tick of it before the first
    t = np.concatenate([[ticks.t[0] - (ticks.t[1] - ticks.t[0]) if len(ticks.t) > 1 else 0.0], ticks.t])
    cal = profile.calibration()
    theta0 = cal.theta(stance_q(profile))[None]
    body0 = np.array([[0.0, 0.0, 0.0]])
    loads = walk_loads(profile, np.concatenate([theta0, ticks.theta]), np.concatenate([body0, ticks.body]),
                       np.concatenate([feet_w[:1], feet_w]), np.concatenate([np.ones((1, 4), dtype=bool), planted]),
                       np.concatenate([ticks.com[:1], ticks.com]), np.concatenate([ticks.com[:1], ticks.zmp]), t)
    ticks.sag = loads.sag[1:] if sag else np.zeros_like(ticks.theta)
    ticks.torque_need = loads.need[1:]
    if not sag:
        return
    ticks.q = cal.q(ticks.theta) - ticks.sag
    ticks.us = cal.us(ticks.q)
    check_ticks(profile, ticks, start_q=stance_q(profile))


def _static_feet(plan, ticks: Ticks) -> np.ndarray:
    """World (x, z) of every foot on every tick, from the body pose and the feet in the body frame."""
    c, s = np.cos(ticks.body[:, 2]), np.sin(ticks.body[:, 2])
    x, z = ticks.feet[..., 0], ticks.feet[..., 2]
    return np.stack([ticks.body[:, None, 0] + c[:, None] * x + s[:, None] * z,
                     ticks.body[:, None, 1] - s[:, None] * x + c[:, None] * z], axis=-1)


def annotate(profile: Profile, ticks: Ticks, plan_feet: np.ndarray) -> None:
    """Add the robot's CoM, its ZMP and both margins to ticks (the static gait's, which has none)."""
    theta = ticks.theta
    com3 = robot_com(profile, theta)
    yaw = ticks.body[:, 2]
    c, s = np.cos(yaw), np.sin(yaw)
    com = np.stack([ticks.body[:, 0] + c * com3[:, 0] + s * com3[:, 2], ticks.body[:, 1] - s * com3[:, 0] + c * com3[:, 2]], axis=-1)
    height = float(profile.body.height) + com3[:, 1]
    dt = float(ticks.t[1] - ticks.t[0]) if len(ticks.t) > 1 else 1.0 / float(profile.gait.rate_hz)
    # the walk starts and ends at rest: the CoM before the first tick is where it stood
    path = np.concatenate([com[:1], com])
    z = zmp.zmp(path, np.concatenate([height[:1], height]), dt)[1:]
    planted = np.array([[leg in st for leg in LEGS] for st in ticks.stance])
    hp = support.hull_halfplanes(plan_feet, planted)
    ticks.com = com
    ticks.zmp = z
    ticks.margin = support.margins(hp, com)
    ticks.zmp_margin = support.margins(hp, z)
