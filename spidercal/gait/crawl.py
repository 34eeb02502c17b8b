"""The continuous crawl: the body never stops, the ZMP never leaves the feet.

The command is a relative move ``(dx, dz)`` cm and turn ``phi`` rad, walked
along a straight line in the world with the heading turning evenly along it
(:class:`Motion`), the body moving all the while.

**Timing.** Each leg swings once per cycle in a fixed order (:func:`choose_order`:
the fastest family for the direction, e.g. the lateral sequence walking
forward), each leg's swing as short as its slowest joint allows at its speed,
acceleration and jerk limits (:func:`_joint_demand`), and a four-feet gap after
each swing where the centre of mass has to cross from one support triangle to
the next (:func:`cycle_gaps`). The duty factor is at least 0.75. The stride
comes from the sectors and a whole number of cycles; a bolder timing (another
number of cycles) is planned first when it looks quicker (:func:`initial_timings`).

**Footholds and body, together.** Given the timing, a short sequence of convex
programmes (:mod:`.bodypath`) places every foothold and shapes the centre of
mass's path: the CoM and the zero-moment point at least ``stability_margin``
inside the planted feet, every planted foot in its reach sector, the body's
acceleration and jerk bounded, the joints of every swing and every planted
leg within what they can do, start and stop at rest in the neutral stance.
The robot sways several centimetres toward each support triangle, and each
foot's stance is placed for the sway it will see.

**Ticks and checks.** The plan is then sampled at ``gait.rate_hz`` (:func:`build`):
the body under the CoM (with masses in the profile, under the whole robot's
CoM: the legs move it), the planted feet rolling on their round tips, swings in
joint space by a cruise law lifted to eq. (3.1)'s arch along the foot's way,
IK, the loads and each servo's sag (:mod:`.loads`), and every check on every
tick (:func:`check_plan`). When a check fails the failing part is slowed down
and planned again; when nothing works the walk is refused before anything
moves, naming what failed.
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import BadInput, Refused
from ..kinematics import LEGS, forward, inverse
from ..mass import robot_com
from ..profile.model import Profile
from ..reach import SectorSet, sectors
from ..robot import to_body, to_world
from . import bodypath, support, zmp
from .loads import Loads, servo_array, walk_loads
from .swing import SWING_BUDGET, swing_joints
from .timelaw import cruise, quintic, raised_cosine_progress
from .tuning import CRAWL

LEG_INDEX = {leg: i for i, leg in enumerate(LEGS)}
_DEBUG = bool(os.environ.get("SPIDERCAL_CRAWL_DEBUG"))  # the planner's rounds, logged at DEBUG
_log = logging.getLogger("spidercal.gait")
MAX_TURN = 2 * math.pi  # one command turns at most a full circle

#: the cyclic swing orders (the first leg is the one that starts); every order
#: of four legs is a rotation of one of these six
CYCLES = [
    ("RF", "LB", "LF", "RB"),  # the lateral sequence walking forward
    ("RF", "LF", "LB", "RB"),  # fastest sideways
    ("RF", "RB", "LB", "LF"),
    ("RF", "LB", "RB", "LF"),
    ("RF", "LF", "RB", "LB"),
    ("RF", "RB", "LF", "LB"),
]


# --- the command as a path ----------------------------------------------------------


@dataclass(frozen=True)
class Motion:
    """``pose(u) = u·(dx, dz, phi)``: world x, z (cm) and yaw (rad) at progress u."""

    dx: float
    dz: float
    phi: float

    @property
    def distance(self) -> float:
        return math.hypot(self.dx, self.dz)

    def pose(self, u) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        return u[..., None] * np.array([self.dx, self.dz, self.phi])

    def relative(self, yaw: float) -> np.ndarray:
        """The walk's translation per unit progress seen in the body frame at ``yaw`` (cm)."""
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([c * self.dx - s * self.dz, s * self.dx + c * self.dz])


def stance_path(anchor: np.ndarray, shift: np.ndarray, turn: float, delta: np.ndarray) -> np.ndarray:
    """Where a world-fixed foot is in the body frame after ``delta`` progress.

    The foot is at ``anchor`` (``(..., 2)``, body frame) at delta 0; per unit
    progress the body moves by ``shift`` (cm, in its frame at delta 0) and turns
    by ``turn`` (rad). Broadcasts ``anchor (..., 2)`` against ``delta (...)``.
    """
    d = np.asarray(delta, dtype=float)
    pose = np.stack(np.broadcast_arrays(d * shift[0], d * shift[1], d * turn), axis=-1)
    return to_body(pose, anchor)


# --- anchors: the longest stance through each sector --------------------------------


@dataclass
class Anchors:
    """Per leg (``LEGS`` order): the anchor (4, 2), the progress half-span a stance
    centred on it may cover (4,), and the sector's room around the neutral stance
    C_i for the first and the last stance (4,) each."""

    point: np.ndarray
    half_span: np.ndarray
    start_room: np.ndarray  # progress the body may make with a foot planted at C_i
    end_room: np.ndarray  # progress the body may still have to make when a foot lands on C_i


def anchors(ss: SectorSet, secs, shift: np.ndarray, turn: float, erosion: float, end_erosion: float | None = None,
            sway: float = 0.0) -> Anchors:
    """Search each sector, shrunk by ``erosion`` cm, for the longest stance path.

    Candidates form a grid over the sector in its (φ, r) coordinates; for each,
    the stance path is followed out both ways in progress until it leaves the
    shrunk sector. The candidate that goes furthest both ways (the smaller of
    the two) wins; among equals, the one nearest C_i.
    """
    reach = np.hypot(*shift)
    # how far in progress a path could possibly run: across the sector and back
    cap = np.inf
    if reach > 0:
        cap = 40.0 / reach
    if turn != 0:
        cap = min(cap, math.pi / abs(turn))
    steps = 48
    delta = np.linspace(0.0, cap, steps + 1)[1:]
    legs = [secs[leg] for leg in LEGS]
    n_phi, n_r = 9, 7
    grid = []
    for s in legs:
        lo, hi = s.phi_range
        margin_phi = min(erosion / max(s.r_centre, 1e-9), (hi - lo) / 4)
        phi = np.linspace(lo + margin_phi, hi - margin_phi, n_phi)
        r = np.linspace(s.r_inner + min(erosion, (s.r_outer - s.r_inner) / 4), s.r_outer - min(erosion, (s.r_outer - s.r_inner) / 4), n_r)
        P, R = np.meshgrid(phi, r, indexing="ij")
        grid.append(s.foot(P.ravel(), R.ravel()))
    cands = np.stack(grid, axis=1)  # (C, 4, 2)
    centre = np.array([s.centre for s in legs])  # (4, 2)
    both = np.concatenate([delta, -delta])
    pts = stance_path(np.concatenate([cands, centre[None]], axis=0)[:, None, :, :], shift, turn, both[None, :, None])
    room = ss.room(pts) - sway
    ok = room >= erosion  # (C + 1, 2S, 4)
    # the first and last stances (on C_i) keep more room: the body sways most as it starts and stops
    ok[-1] = room[-1] >= (erosion if end_erosion is None else end_erosion)
    fwd, bwd = ok[:, :steps], ok[:, steps:]

    def run_length(inside):  # how many leading samples are inside, (C, 4)
        return np.where(inside.all(axis=1), steps, np.argmin(inside, axis=1))

    f, b = run_length(fwd), run_length(bwd)
    reach_f = np.where(f > 0, delta[np.maximum(f - 1, 0)], 0.0)
    reach_b = np.where(b > 0, delta[np.maximum(b - 1, 0)], 0.0)
    sym = np.minimum(reach_f, reach_b)[:-1]  # candidates only
    inside_now = ss.room(cands) >= erosion
    sym = np.where(inside_now, sym, -1.0)
    dist = np.linalg.norm(cands - centre, axis=-1)
    # the widest symmetric span; ties (within one sample) to the candidate nearest C_i
    best = sym.max(axis=0)
    score = np.where(sym >= best - 1e-12, -dist, -np.inf)
    pick = np.argmax(score, axis=0)
    point = cands[pick, np.arange(4)]
    half = sym[pick, np.arange(4)]
    return Anchors(point=point, half_span=half, start_room=reach_f[-1], end_room=reach_b[-1])


# --- the plan -----------------------------------------------------------------------


@dataclass
class Timing:
    """When the legs swing. Seconds.

    The cruise pattern is ``swing`` per swing (``leg_swing`` where a leg's own is
    shorter: walking diagonally, the legs that move along their sectors' arcs swing
    faster than the ones that move along their radii) and ``gaps[j]`` of four feet down
    after the ``j``-th leg of ``order``; single swings may take longer
    (``stretch``: swing index in time order → factor, where that swing's joints
    need it) and single gaps more (``extra``: swing index → added seconds).
    ``lead`` is the time before the first lift (the robot stands still for
    ``CRAWL.timing.hold`` s, then the centre of mass moves over the first triangle),
    ``tail`` the time after the last landing.
    """

    order: tuple[str, str, str, str]
    swing: float
    gaps: tuple[float, float, float, float]
    cycles: int
    lead: float
    tail: float
    stretch: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)
    blend: float = 0.2  # how the programme models a swinging foot's progress (timelaw.blended): close to the cruise law
    tick: float = 0.02  # s: every lift and landing falls on a control tick
    leg_swing: tuple | None = None  # s per leg (LEGS order) where the legs' swings differ; ``swing`` is the longest
    widened: int = 0  # the gaps were widened once since the last change of cycles (the programme found no path)

    def swing_of(self, leg: str) -> float:
        return float(self.leg_swing[LEG_INDEX[leg]]) if self.leg_swing is not None else self.swing

    @property
    def cycle(self) -> float:
        return sum(self.swing_of(leg) for leg in self.order) + sum(self.gaps)

    @property
    def duty(self) -> float:
        return 1.0 - max(self.swing_of(leg) for leg in self.order) / self.cycle

    def events(self) -> list[tuple[str, float, float]]:
        """(leg, lift, land) of every swing in time order."""
        snap = self._snap
        out, t, k = [], snap(self.lead), 0
        for _ in range(self.cycles):
            for j, leg in enumerate(self.order):
                length = max(self.tick, snap(self.swing_of(leg) * self.stretch.get(k, 1.0)))
                out.append((leg, t, t + length))
                t = t + length + snap(self.gaps[j] + self.extra.get(k, 0.0))
                k += 1
        return out

    def _snap(self, seconds: float) -> float:
        return round(seconds / self.tick) * self.tick

    @property
    def total(self) -> float:
        ev = self.events()
        return (ev[-1][2] if ev else self._snap(self.lead)) + self._snap(self.tail)


@dataclass
class Swing:
    leg: str
    cycle: int  # 1-based
    lift: float  # s
    land: float  # s
    start: np.ndarray  # world (x, z) where the foot lifts
    end: np.ndarray  # world (x, z) where it lands


@dataclass
class CrawlPlan:
    command: tuple[float, float, float]
    timing: Timing
    swings: list[Swing]
    rate_hz: float
    t: np.ndarray  # (T,) s, tick 0 at rest at the start
    body: np.ndarray  # (T, 3) world x, z, yaw
    feet: np.ndarray  # (T, 4, 3) body frame
    planted: np.ndarray  # (T, 4) bool
    theta: np.ndarray  # (T, 4, 3)
    com: np.ndarray  # (T, 2) the robot's CoM ground point, world
    com_height: np.ndarray  # (T,) h of the ZMP: body.height + the CoM's height, cm
    zmp: np.ndarray  # (T, 2) world
    support: np.ndarray  # (T, 4, 3) half-planes of the planted feet
    label: list[str] = field(default_factory=list)
    attempts: int = 1
    lp_rounds: int = 0
    loads: "Loads | None" = None  # what the joints carry, and how far each servo is aimed past the plan

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    @property
    def sag(self) -> np.ndarray:
        """(T, 4, 3) rad each servo is aimed past the plan for what it gives under its load (its target is
        θ − offset − sag; zero where the plan is sent as it is)."""
        return self.loads.sag if self.loads is not None else np.zeros_like(self.theta)


class Designer:
    """Everything that stays fixed while the timing is searched."""

    def __init__(self, profile: Profile, motion: Motion, sag: bool = True):
        self.p = profile
        self.motion = motion
        self.compensate = sag
        self.rate = float(profile.gait.rate_hz)
        self.dt = 1.0 / self.rate
        self.H = float(profile.body.height)
        self.step_h = float(profile.gait.step_height)
        self.height, self.step_height = self.H, self.step_h  # what the swing law reads (a Robot's names)
        self.foot_radius = float(profile.body.foot)  # the round tips the planted feet roll on
        self.need = float(profile.gait.stability_margin)
        self.accel = float(profile.gait.max_body_accel)
        self.jerk = float(profile.gait.max_body_jerk)
        self.max_load = servo_array(profile, "max_load")  # (4, 3) share of stall torque a joint may be asked
        self.secs = sectors(profile)
        self.ss = SectorSet(self.secs)
        self.cal = profile.calibration()
        self.centre = np.array([self.secs[leg].centre for leg in LEGS])
        from .ticks import stance_q

        self.q_stance = stance_q(profile)
        com = robot_com(profile, self.cal.theta(self.q_stance))
        self.com_stance = com[[0, 2]]
        self.com_height = self.H + float(com[1])
        self.hip_zero = [float(profile.joint(leg, 1).offset) for leg in LEGS]
        self.hip_range = [profile.hip_range(leg) for leg in LEGS]
        self.geometry = [profile.legs[leg].geometry for leg in LEGS]
        self._anchor_cache: dict = {}

    # anchors per heading (the body-frame direction of the walk turns with the body)
    def headings(self) -> np.ndarray:
        if self.motion.phi == 0 or self.motion.distance == 0:
            return np.array([0.0])
        n = int(math.ceil(abs(self.motion.phi) / (math.pi / 4))) + 1
        return np.linspace(0.0, self.motion.phi, n)

    def anchors_at(self, yaw: float, erosion: float) -> Anchors:
        key = (round(yaw, 9), round(erosion, 6))
        if key not in self._anchor_cache:
            self._anchor_cache[key] = anchors(self.ss, self.secs, self.motion.relative(yaw), self.motion.phi, erosion)
        return self._anchor_cache[key]

    def com_model(self, feet: np.ndarray) -> np.ndarray:
        """The whole robot's CoM in the body frame (x, z) for feet (S, 4, 3) (stance θ where unreachable)."""
        theta, _ = self.ik(feet)
        theta = np.where(np.isnan(theta), self.cal.theta(self.q_stance), theta)
        return robot_com(self.p, theta)[:, [0, 2]]

    def ground_joints(self, fb: np.ndarray, legs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """θ (N, 3) of feet ``fb`` (N, 2: x, z in the body frame) on the ground, and ∂θ/∂(x, z) (N, 3, 2)."""
        fb = np.asarray(fb, dtype=float)
        theta = np.full((len(fb), 3), np.nan)
        grad = np.full((len(fb), 3, 2), np.nan)
        eps = 1e-3  # cm
        for i in range(4):
            sel = np.nonzero(legs == i)[0]
            if not len(sel):
                continue
            pts = np.stack([fb[sel, 0], np.full(len(sel), -self.H), fb[sel, 1]], axis=-1)
            probe = np.concatenate([pts, pts + [eps, 0, 0], pts + [0, 0, eps]])
            th = inverse(self.geometry[i], probe, self.hip_zero[i], self.hip_range[i]).theta.reshape(3, len(sel), 3)
            theta[sel] = th[0]
            grad[sel, :, 0] = (th[1] - th[0]) / eps
            grad[sel, :, 1] = (th[2] - th[0]) / eps
        return theta, grad

    def swing_budget(self, legs: np.ndarray, durations: np.ndarray, ramp: float, fb: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """What each joint's cruise may use in swings of ``durations`` s: its speed (N, 3) rad/s —
        CRAWL.timing.joint_headroom of its top speed, the femur less what lifting the foot by ``step_height``
        takes (eq. 3.1's bump rises at up to 3.6/T of its height; tilting the femur by δ raises a
        foot ``ℓ`` out from joint 2 by about ℓ·δ, ℓ from ``fb`` (N, 2), the foot halfway in the
        body frame, or the sector's middle) — and the speed change (N, 3) rad/s a blend of ``ramp``
        share of the swing can make within SWING_BUDGET of the joint's acceleration and jerk
        (``π·Δv/(2ρT) ≤ a``, ``π²·Δv/(2ρ²T²) ≤ j``, timelaw.cruise)."""
        legs = np.asarray(legs, dtype=int)
        T = np.maximum(np.asarray(durations, dtype=float), 1e-3)[:, None]
        top = self.cal.max_speed[legs] * CRAWL.timing.joint_headroom
        if fb is None:
            reach = np.array([float(self.secs[leg].r_centre) for leg in LEGS])[legs]
        else:
            reach = np.hypot(*(np.asarray(fb, dtype=float) - self.ss.hip[legs]).T)
        out = np.maximum(reach - np.array([g.d1 for g in self.geometry])[legs], 4.0)
        lift = 3.6 * (self.step_h / out) / T[:, 0]
        top[:, 1] = np.maximum(top[:, 1] - lift, 0.3 * self.cal.max_speed[legs, 1])
        blend = ramp * T
        dv = np.minimum(2.0 * blend * SWING_BUDGET * self.cal.max_accel[legs] / math.pi,
                        2.0 * blend**2 * SWING_BUDGET * self.cal.max_jerk[legs] / math.pi**2)
        return top, dv

    def ik(self, feet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """θ (..., 4, 3) and reachability (..., 4) of feet (..., 4, 3)."""
        theta = np.empty(feet.shape)
        ok = np.empty(feet.shape[:-1], dtype=bool)
        for i in range(4):
            sol = inverse(self.geometry[i], feet[..., i, :], self.hip_zero[i], self.hip_range[i])
            theta[..., i, :] = sol.theta
            ok[..., i] = sol.reachable
        return theta, ok


def _gap_speed(designer: Designer) -> float:
    """How fast the ZMP reference may cross between triangles in a four-feet gap (cm/s).

    A kink of Δv in a piecewise-linear ZMP reference asks ``ω0·Δv/2`` of the
    CoM's acceleration (ω0 = √(g/h)); a gap crossing has two, at 70 % of the bound.
    """
    omega0 = math.sqrt(zmp.G / designer.com_height)
    return 0.7 * 2.0 * designer.accel / omega0


SWING_CANDIDATES = np.round(np.arange(0.14, 0.9001, 0.02), 3)  # s
TAU = np.linspace(0.0, 1.0, 25)  # samples of a swing, for the joints' demand


def _joint_demand(d: Designer, an: Anchors, heading: float, rate_u: float, cycle_u: float) -> np.ndarray:
    """Per swing-time candidate: the worst ratio of joint speed, acceleration and jerk to their limits.

    The swing modelled is the cruise's, as :func:`_swing_joints` makes it: the foot lifts
    at the end of a stance centred on its anchor and lands where the next one starts, a
    stride (``cycle_u`` progress) further on, while the body moves at ``rate_u`` progress
    per second; in between the joints move by the cruise law matched to the stance's
    joint speeds, the femur tilting up to lift the foot by ``step_height``.
    Returns (len(SWING_CANDIDATES), 4) ratios per leg (≤ 1: fine).
    """
    shift = d.motion.relative(heading)
    turn = d.motion.phi
    ts = SWING_CANDIDATES[:, None]  # (C, 1)
    stance_u = np.maximum(cycle_u - rate_u * ts, 0.0)
    half = stance_u / 2  # (C, 1)
    a = an.point[None, :, :]  # (1, 4, 2)
    eps = 1e-3  # s

    def planted(delta):
        xz = stance_path(a, shift, turn, delta)  # (C, 4, 2)
        return np.stack([xz[..., 0], np.full(xz.shape[:-1], -d.H), xz[..., 1]], axis=-1)

    th_lift, ok0 = d.ik(planted(half))
    th_before, _ = d.ik(planted(half - rate_u * eps))
    th_land, ok1 = d.ik(planted(-half))
    th_after, _ = d.ik(planted(-half + rate_u * eps))
    v0 = (th_lift - th_before) / eps
    v1 = (th_after - th_land) / eps
    tau = TAU
    dur = SWING_CANDIDATES[:, None, None]  # (C, 1, 1)
    cal = d.cal
    theta = cruise(tau, th_lift, v0, th_land, v1, dur, SWING_BUDGET * cal.max_accel, SWING_BUDGET * cal.max_jerk)
    theta = np.moveaxis(theta, 0, 1)  # (C, S, 4, 3)
    # the lift by the femur: k from the foot height's sensitivity to θ2 in the middle of the swing
    bump = 1.0 - (2.0 * quintic(tau) - 1.0) ** 2
    mid = theta[:, len(tau) // 2]  # (C, 4, 3)
    y0 = np.stack([forward(d.geometry[i], mid[:, i])[:, 1] for i in range(4)], axis=1)
    probe = mid.copy()
    probe[..., 1] -= 0.01
    y1 = np.stack([forward(d.geometry[i], probe[:, i])[:, 1] for i in range(4)], axis=1)
    k = np.clip((d.step_h - (y0 + d.H)) / np.maximum((y1 - y0) / 0.01, 1e-6), 0.0, 2.0)  # (C, 4)
    theta[..., 1] -= k[:, None, :] * bump[None, :, None]
    dtau = tau[1] - tau[0]
    dt = (ts * dtau)[..., None, None]  # (C, 1, 1, 1)
    vel = np.diff(theta, axis=1) / dt
    acc = np.diff(vel, axis=1) / dt
    jer = np.diff(acc, axis=1) / dt
    cal = d.cal
    r = np.maximum.reduce([
        np.nanmax(np.abs(vel) / cal.max_speed, axis=(1, 3)),
        np.nanmax(np.abs(acc) / cal.max_accel, axis=(1, 3)),
        np.nanmax(np.abs(jer) / cal.max_jerk, axis=(1, 3)),
    ])  # (C, 4)
    return np.where(ok0 & ok1, r, np.inf)


def cycle_gaps(d: Designer, order, an: Anchors, heading: float, swings, gaps, rate_u: float, inset: float) -> np.ndarray:
    """The four-feet gap each transition of ``order`` needs (s), from one cruise cycle.

    Lays out one steady cycle at ``heading`` (footholds from the anchors), finds
    where the ZMP reference must be at each lift and landing, and gives every
    transition the time to move between its two triangles at :func:`_gap_speed`.
    """
    shift = d.motion.relative(heading)
    turn = d.motion.phi
    sw = {leg: float(swings[LEG_INDEX[leg]]) for leg in LEGS}  # per leg
    cycle = sum(sw.values()) + sum(gaps)
    off = np.cumsum([0.0] + [sw[order[j]] + gaps[j] for j in range(3)])
    pose_at = lambda u: np.array([u * shift[0], u * shift[1], u * turn])  # noqa: E731
    com = d.com_stance
    speed = _gap_speed(d)
    # two cycles, so that every swing of the second has its neighbours laid out
    lifts = [(order[j], c * cycle + off[j]) for c in range(3) for j in range(4)]

    def foothold(leg, t_land):
        u_mid = rate_u * (t_land + (cycle - sw[leg]) / 2)  # the middle of its stance
        return to_world(pose_at(u_mid), an.point[LEG_INDEX[leg]])

    need = np.zeros(4)
    refs = []
    for k in range(4, 9):
        leg, t_lift = lifts[k]
        feet = []
        for other in LEGS:
            if other == leg:
                continue
            # its last landing before this lift
            lands = [tl + sw[other] for (lg, tl) in lifts if lg == other and tl + sw[other] <= t_lift + 1e-12]
            feet.append(foothold(other, lands[-1]))
        tri = np.array(feet)
        feet4 = np.zeros((2, 4, 2))
        planted = np.ones((2, 4), dtype=bool)
        idx = [LEG_INDEX[o] for o in LEGS if o != leg]
        feet4[:, idx] = tri
        planted[:, LEG_INDEX[leg]] = False
        hp = support.hull_halfplanes(feet4, planted)
        nominal = np.array([to_world(pose_at(rate_u * t_lift), com), to_world(pose_at(rate_u * (t_lift + sw[leg])), com)])
        pts, _ = support.project(hp, nominal, inset)
        refs.append((t_lift, pts))
    for k in range(4):
        (t0, a), (t1, b) = refs[k], refs[k + 1]
        j = order.index(lifts[4 + k][0])
        gap_time = t1 - (t0 + sw[lifts[4 + k][0]])
        nominal_move = np.array([rate_u * gap_time * shift[0], rate_u * gap_time * shift[1]])
        extra = np.linalg.norm((b[0] - a[1]) - nominal_move)
        need[j] = extra / speed
    return need


# --- the linear programme's problem, and the ticks ---------------------------------




def _yaw_of(d: Designer, total: float):
    ramp = min(CRAWL.timing.yaw_ramp, total / 3.0)

    def yaw(t):
        return raised_cosine_progress(np.asarray(t, dtype=float), total, ramp, ramp)[0] * d.motion.phi

    return yaw


def _problem(d: Designer, timing: Timing, total: float, margin: float, erosion: float) -> tuple[bodypath.Problem, list]:
    """The stances (first and last on C_i, fixed; the others estimated at their anchors) and the rest."""
    m = d.motion
    ramp = min(CRAWL.timing.yaw_ramp, total / 3.0)
    events = timing.events()
    per_leg: dict[str, list[tuple[float, float]]] = {leg: [] for leg in LEGS}
    for leg, a, b in events:
        per_leg[leg].append((a, b))
    heads = d.headings()
    stances = []
    for leg in LEGS:
        i = LEG_INDEX[leg]
        seq = per_leg[leg]
        stances.append(bodypath.Stance(i, 0.0, seq[0][0], d.centre[i].copy(), True))
        for k in range(len(seq) - 1):
            a, b = seq[k][1], seq[k + 1][0]
            u = float(raised_cosine_progress(np.array([0.5 * (a + b)]), total, ramp, ramp)[0][0])
            h = heads[int(np.argmin(np.abs(heads - u * m.phi)))]
            guess = to_world(m.pose(u), d.anchors_at(h, 0.3).point[i])
            stances.append(bodypath.Stance(i, a, b, guess, False))
        stances.append(bodypath.Stance(i, seq[-1][1], total, to_world(m.pose(1.0), d.centre[i]), True))
    prob = bodypath.Problem(
        total=total, stances=stances, yaw=_yaw_of(d, total), com_rel=d.com_stance, height=d.com_height,
        margin=margin, erosion=erosion, accel=d.accel, jerk=d.jerk,
        start=to_world(m.pose(0.0), d.com_stance), end=to_world(m.pose(1.0), d.com_stance), sectors=d.ss,
        swings=[(LEG_INDEX[leg], a, b) for leg, a, b in events], blend=timing.blend,
        com_model=d.com_model if d.p.has_masses else None, ground=-d.H, lift=d.step_h,
        joints=d.ground_joints, joint_budget=d.swing_budget, stance_speed=CRAWL.timing.stance_headroom * d.cal.max_speed,
    )
    return prob, events


def _contacts_per_tick(d: Designer, sol: bodypath.Solution, t: np.ndarray):
    """At each tick which legs stand, on which of their stances, and where (its foothold); the
    swings between stances, and their spans in ticks (leg, its stance before, last planted tick,
    first planted tick), side by side."""
    n = len(t) - 1
    per_leg = {i: sorted((st for st in sol.stances if st.leg == i), key=lambda s: s.start) for i in range(4)}
    planted = np.ones((n + 1, 4), dtype=bool)
    stance_of = np.zeros((n + 1, 4), dtype=int)
    footholds = np.empty((n + 1, 4, 2))
    swings: list[Swing] = []
    spans = []
    for i in range(4):
        seq = per_leg[i]
        points = np.array([st.point for st in seq])
        starts = np.array([st.start for st in seq])
        ends = np.array([st.end for st in seq])
        k = np.clip(np.searchsorted(starts, t + 1e-9, side="right") - 1, 0, len(seq) - 1)
        air = (t > ends[k] + 1e-9) & (k + 1 < len(seq))
        stance_of[:, i] = k
        planted[air, i] = False
        footholds[:, i] = points[k]  # swinging feet are filled in later
        for j in range(len(seq) - 1):
            a_k, b_k = int(round(ends[j] * d.rate)), int(round(starts[j + 1] * d.rate))
            spans.append((i, j, a_k, b_k))
            swings.append(Swing(LEGS[i], j + 1, float(ends[j]), float(starts[j + 1]), points[j].copy(), points[j + 1].copy()))
    return planted, stance_of, footholds, swings, spans


def _body_on_the_path(d: Designer, com_path, yaw, planted, stance_of, footholds, spans, n: int):
    """The body where the whole robot's CoM (the legs' poses move it) is on the planned path —
    a fixed point, reached in a few rounds (the legs weigh less than the rest) — with the
    planted feet rolled on their round tips and the swinging legs' joints: (body, feet in the
    body frame, feet in the world, θ, reachable)."""
    rot = np.stack([np.zeros_like(yaw), np.zeros_like(yaw), yaw], axis=-1)
    com_rel = np.broadcast_to(d.com_stance, (n + 1, 2))
    theta = reach = body = None
    feet = np.empty((n + 1, 4, 3))
    feet_w = footholds.copy()
    runs = support.stance_runs(planted, stance_of)
    for _ in range(CRAWL.programme.com_rounds if d.p.has_masses else 1):
        body = np.concatenate([com_path - to_world(rot, com_rel), yaw[:, None]], axis=1)
        # a planted foot rolls on its round tip as its tibia tilts: a few rounds of the fixed
        # point (the roll is a few millimetres and barely moves the joints that make it)
        roll = np.zeros_like(feet_w)
        for _r in range(CRAWL.programme.roll_rounds if d.foot_radius > 0 else 1):
            feet_w = footholds + roll
            fb = to_body(body[:, None, :], feet_w)  # planted feet; swinging ones are replaced below
            feet[..., 0] = fb[..., 0]
            feet[..., 2] = fb[..., 1]
            feet[..., 1] = -d.H
            theta, reach = d.ik(feet)
            if d.foot_radius <= 0:
                break
            new_roll = _rolling(d.foot_radius, theta, body, runs)
            moved = float(np.max(np.abs(new_roll - roll)))
            roll = new_roll
            if moved < 1e-10:
                break
        for i, j, a_k, b_k in spans:
            if b_k - a_k < 2:
                continue
            ks = np.arange(a_k + 1, b_k)
            swing = _swing_joints(d, i, theta[:, i], a_k, b_k, n, body)
            theta[ks, i] = swing
            reach[ks, i] = True
            feet[ks, i] = forward(d.geometry[i], swing)
        if not d.p.has_masses:
            break
        new_rel = robot_com(d.p, np.where(np.isnan(theta), d.cal.theta(d.q_stance), theta))[:, [0, 2]]
        change = float(np.max(np.abs(new_rel - com_rel)))
        com_rel = new_rel
        if change < 1e-6:
            break
    return body, feet, feet_w, theta, reach


def build(d: Designer, timing: Timing, sol: bodypath.Solution, events) -> tuple[CrawlPlan, np.ndarray]:
    """Every control tick of a solved plan: CoM, body, feet, IK. Unchecked."""
    m = d.motion
    total = sol.spline.total
    n = int(round(total * d.rate))
    t = np.arange(n + 1) * d.dt
    com_path = sol.spline.evaluate(sol.coef, np.minimum(t, total))
    yaw = _yaw_of(d, total)(t)
    planted, stance_of, footholds, swings, spans = _contacts_per_tick(d, sol, t)
    body, feet, feet_w, theta, reach = _body_on_the_path(d, com_path, yaw, planted, stance_of, footholds, spans, n)
    hp = support.hull_halfplanes(feet_w, planted)  # the rolled contact points
    for (i, _, a_k, b_k), sw in zip(spans, swings):
        sw.start = feet_w[a_k, i].copy()  # a foot lifts off where it has rolled to
        sw.end = feet_w[b_k, i].copy()  # and touches down where its stance starts rolling
    swings = sorted(swings, key=lambda sw: sw.lift)
    # the swinging feet in the world, for plots and the trace
    air = ~planted
    feet_w[air] = to_world(np.broadcast_to(body[:, None, :], (n + 1, 4, 3))[air], feet[..., [0, 2]][air])
    com3 = robot_com(d.p, np.where(np.isnan(theta), d.cal.theta(d.q_stance), theta))
    com_actual = to_world(body, com3[:, [0, 2]])
    height = d.H + com3[:, 1]
    plan = CrawlPlan(
        command=(m.dx, m.dz, m.phi), timing=timing, swings=swings, rate_hz=d.rate, t=t, body=body, feet=feet,
        planted=planted, theta=theta, com=com_actual, com_height=height, zmp=zmp.zmp(com_actual, height, d.dt), support=hp,
        lp_rounds=sol.rounds,
    )
    plan.loads = walk_loads(d.p, theta, body, feet_w, planted, com_actual, plan.zmp, t)
    if not d.compensate:
        plan.loads.sag = np.zeros_like(theta)  # sent as planned: the servos will give under their loads
    plan.label = _labels(plan)
    return plan, reach




def _rolling(radius: float, theta: np.ndarray, body: np.ndarray, runs) -> np.ndarray:
    """(T, 4, 2) how far each planted foot's tip has rolled (world, cm) since it touched down.

    The tip of eq. (2.1) is the centre of a ball of ``radius`` that rolls on the floor
    without slipping. The ball turns with the tibia: about the vertical (joint 1 and the
    body's yaw: a spin, no roll) and about joints 2 and 3's axis ``a`` (horizontal, across
    the leg) by ``θ2 + θ3``. Rolling, its centre moves by ``r·ω × ŷ`` — ``r·Δ(θ2 + θ3)``
    along the leg's horizontal radial direction ``(sin θ1, cos θ1)``, turned into the world
    by the yaw. A foot held still while its ball turned would have to slide that far.
    A stance rolls from where it touched down, except the last, which rolls onto its
    foothold (the neutral stance the walk ends in).
    """
    phi = theta[..., 1] + theta[..., 2]
    radial = np.stack([np.sin(theta[..., 0]), np.cos(theta[..., 0])], axis=-1)  # body frame
    c, s = np.cos(body[:, 2])[:, None], np.sin(body[:, 2])[:, None]
    world = np.stack([c * radial[..., 0] + s * radial[..., 1], -s * radial[..., 0] + c * radial[..., 1]], axis=-1)
    out = np.zeros(theta.shape[:-1] + (2,))
    last = len(theta) - 1
    for i, k0, k1 in runs:
        if k1 <= k0:
            continue
        dphi = np.diff(phi[k0 : k1 + 1, i])
        dphi = np.where(np.isfinite(dphi), dphi, 0.0)
        mid = 0.5 * (world[k0:k1, i] + world[k0 + 1 : k1 + 1, i])
        mid = np.where(np.isfinite(mid), mid, 0.0)
        path = np.concatenate([np.zeros((1, 2)), np.cumsum(radius * dphi[:, None] * mid, axis=0)])
        if k1 == last and k0 > 0:
            path = path - path[-1]  # the last stance rolls onto the neutral foothold: the walk ends in the stance
        out[k0 : k1 + 1, i] = path
    return out


def _swing_joints(d: Designer, leg: int, theta: np.ndarray, a_k: int, b_k: int, n: int, body: np.ndarray) -> np.ndarray:
    """θ (b_k − a_k − 1, 3) of a swing from its last planted tick ``a_k`` to its first ``b_k``
    (:func:`~.swing.swing_joints`: the cruise law in joint space, the femur's lift to eq. 3.1's
    arch along the foot's way)."""
    before = theta[[max(a_k - 2, 0), max(a_k - 1, 0), a_k]]
    after = theta[[b_k, min(b_k + 1, n), min(b_k + 2, n)]]
    return swing_joints(d, leg, before, after, body[a_k : b_k + 1])


def _labels(plan: CrawlPlan) -> list[str]:
    out = ["walk"] * len(plan.t)
    t = plan.t
    for sw in plan.swings:
        for k in np.nonzero((t > sw.lift) & (t < sw.land))[0]:
            out[k] = f"step {sw.cycle} swing {sw.leg}"
    return out


# --- checks ------------------------------------------------------------------------




@dataclass
class Failure:
    kind: str  # reach | sector | limit | joint_speed | joint_accel | joint_jerk | zmp | com | body_accel | body_jerk | load
    ticks: np.ndarray  # every failing tick
    message: str  # about the first


def check_plan(d: Designer, plan: CrawlPlan, reach: np.ndarray | None = None) -> list[Failure]:
    """Everything a plan must satisfy, on every tick: one :class:`Failure` per kind that fails.

    Planted feet stay in their sectors; every foot, planted or swinging, is
    reachable and within its joints' limits, speed, acceleration and jerk (from
    rest at the neutral stance, to rest at the end); the ZMP and the CoM stay
    ``stability_margin`` inside the planted feet; the body's acceleration and jerk
    stay within ``max_body_accel`` and ``max_body_jerk``; no joint needs more than
    ``servo.max_load`` of its stall torque (its load and the back-EMF of its speed).
    """
    out: list[Failure] = []
    names = [f"{leg}.{j}" for leg in LEGS for j in (1, 2, 3)]

    def fail(mask, kind, message):
        mask = np.asarray(mask)
        if mask.any():
            hit = np.argwhere(mask)
            idx = tuple(hit[0])
            ticks = np.unique(hit[:, 0])
            out.append(Failure(kind, ticks, message(idx)))

    if reach is not None:
        fail(~reach, "reach", lambda i: f"{plan.label[i[0]]}: {LEGS[i[1]]} cannot reach its foot")
    room = d.ss.room(plan.feet[..., [0, 2]])
    fail((room < -1e-6) & plan.planted, "sector",
         lambda i: f"{plan.label[i[0]]}: {LEGS[i[1]]}'s planted foot is {-room[i]:.2f} cm outside its sector")
    reached = d.cal.q(plan.theta)  # where the joints are under their loads
    q = reached - plan.sag  # what the servos are told
    if np.isfinite(q).all():
        for what, val in (("q", q), ("under its load q", reached)):
            below = val < d.cal.lower - 1e-9
            above = val > d.cal.upper + 1e-9
            fail(below | above, "limit", lambda i, what=what, val=val, below=below: (
                f"{plan.label[i[0]]}: {LEGS[i[1]]}.{i[2] + 1} {what} {val[i]:+.4f} rad passes its "
                + ("negative_limit" if below[i] else "positive_limit")))
        qq = q.reshape(len(q), 12)
        seq = np.concatenate([d.q_stance.reshape(1, 12), qq])  # from rest at the neutral stance
        dt = d.dt
        vel = np.diff(seq, axis=0) / dt
        acc = zmp.accel(seq, dt)[1:]
        jer = zmp.jerk(seq, dt)
        for kind, val, lim, unit in (
            ("joint_speed", vel, d.cal.max_speed.reshape(12), "rad/s"),
            ("joint_accel", acc, d.cal.max_accel.reshape(12), "rad/s²"),
            ("joint_jerk", jer, d.cal.max_jerk.reshape(12), "rad/s³"),
        ):
            bad = np.abs(val) > lim * (1 + 1e-9)
            fail(bad, kind, lambda i, val=val, lim=lim, unit=unit: (
                f"{plan.label[min(i[0], len(plan.label) - 1)]}: {names[i[1]]} would need {abs(val[i]):.3g} {unit}, above its {lim[i[1]]:g}"))
    need = d.need
    zm = support.margins(plan.support, plan.zmp)
    cm = support.margins(plan.support, plan.com)
    fail(zm < need - 1e-6, "zmp", lambda i: f"{plan.label[i[0]]}: the ZMP is {zm[i]:+.2f} cm inside the support polygon (stability_margin {need:g})")
    fail(cm < need - 1e-6, "com", lambda i: f"{plan.label[i[0]]}: the centre of mass is {cm[i]:+.2f} cm inside the support polygon (stability_margin {need:g})")
    if plan.loads is not None:
        # planned with CRAWL.checks.load_spare to spare: a 1e-3 change in the plan never flips it across the cap
        load = plan.loads.need
        fail(load > d.max_load - CRAWL.checks.load_spare, "load", lambda i: (
            f"{plan.label[i[0]]}: {names[i[1] * 3 + i[2]]} would need {load[i]:.1%} of its stall torque (a plan keeps "
            f"{CRAWL.checks.load_spare:.0%} below servo.max_load {d.max_load[i[1], i[2]]:.0%}; footholds nearer the hips, a smaller "
            "gait.r_off + r_reach, ask less of the femur)"))
    a = np.linalg.norm(zmp.accel(plan.com, d.dt), axis=1)
    j = np.linalg.norm(zmp.jerk(plan.com, d.dt), axis=1)
    fail(a > d.accel * (1 + 1e-9), "body_accel", lambda i: f"{plan.label[i[0]]}: the body would accelerate at {a[i]:.0f} cm/s² (max_body_accel {d.accel:g})")
    fail(j > d.jerk * (1 + 1e-9), "body_jerk", lambda i: f"{plan.label[i[0]]}: the body's jerk would be {j[i]:.0f} cm/s³ (max_body_jerk {d.jerk:g})")
    return out


def _swing_at(events, times: np.ndarray) -> np.ndarray:
    """Index (time order) of the swing each time falls in, or of the next one after it."""
    lifts = np.array([e[1] for e in events])
    lands = np.array([e[2] for e in events])
    k = np.searchsorted(lifts, times, side="right") - 1
    inside = (k >= 0) & (times <= lands[np.maximum(k, 0)])
    return np.where(inside, k, np.minimum(k + 1, len(events) - 1))


def choose_order(d: Designer, erosion: float = 0.3) -> tuple[str, str, str, str]:
    """The cyclic order whose cruise cycle is shortest for this walk, started by the leg with the
    least room behind its neutral foothold (it lifts before the body has moved much)."""
    heads = d.headings()
    best, best_len = None, math.inf
    ans = [d.anchors_at(h, erosion) for h in heads]
    swing = 0.35
    span = 2.0 * min(float(a.half_span.min()) for a in ans)
    for cyc in CYCLES:
        rate_u = span / (4 * swing + 0.4 - swing)
        gaps = np.max([cycle_gaps(d, cyc, a, h, np.full(4, swing), (0.1,) * 4, rate_u, d.need + CRAWL.programme.lp_buffer) for a, h in zip(ans, heads)], axis=0)
        length = 4 * swing + float(np.sum(gaps))
        if length < best_len - 1e-9:
            best, best_len = cyc, length
    start = ans[0].start_room
    first = int(np.argmin([start[LEG_INDEX[leg]] for leg in best]))
    return tuple(best[first:] + best[:first])


def cycle_timing(d: Designer, order, ans, heads, rate_u: float, cycle: float, gaps) -> tuple[np.ndarray, tuple]:
    """One round of a cycle's timing at progress ``rate_u`` per second: each leg's fastest
    swing for a cycle of ``cycle`` s, then the gaps the triangles need between them (for every
    anchor set and heading in ``ans``/``heads``), padded so the duty factor never drops below
    :data:`CRAWL.timing.min_duty`. Returns (per-leg swings, gaps), s."""
    swings = _fastest_swing(d, ans, heads, rate_u, cycle)
    need = np.max([cycle_gaps(d, order, a, h, swings, gaps, rate_u, d.need + CRAWL.programme.lp_buffer) for a, h in zip(ans, heads)], axis=0)
    gaps = tuple(float(g) for g in need)
    cycle = float(np.sum(swings)) + sum(gaps)
    longest = float(np.max(swings))
    if cycle < longest / (1 - CRAWL.timing.min_duty):  # one leg in the air at a time: the duty factor never below 0.75
        pad = (longest / (1 - CRAWL.timing.min_duty) - cycle) / 4
        gaps = tuple(g + pad for g in gaps)
    return swings, gaps


def initial_timings(d: Designer, order, erosion: float = 0.3) -> list[Timing]:
    """Timings to plan from: swing times from the joints, gaps from the triangles, cycles from the
    stride the sectors allow.

    First the longest stride the anchors allow sets how many cycles the walk needs; then,
    with that many cycles, each stride is a little shorter than the longest (the walk is
    a whole number of cycles), and the swing times and gaps are found again for it. That is
    the cautious timing, always first; a bolder one with fewer cycles follows when its
    estimate is quicker.
    """
    heads = d.headings()
    ans = [d.anchors_at(h, erosion) for h in heads]
    span = 2.0 * min(float(a.half_span.min()) for a in ans) * CRAWL.timing.stride_use

    def settle(stride_of, swings, gaps):
        """(per-leg swings, gaps) for strides ``stride_of(cycle)`` (progress per cycle), a few fixed-point rounds."""
        for _ in range(3):
            cycle = float(np.sum(swings)) + sum(gaps)
            stride = stride_of(cycle)
            rate_u = stride / cycle
            swings, gaps = cycle_timing(d, order, ans, heads, rate_u, cycle, gaps)
        return swings, gaps

    # the longest stride: the stance covers the anchors' span, the stride is that stretched by cycle / stance
    swings, gaps = settle(lambda cycle: span * cycle / (cycle - 0.35), np.full(4, 0.35), (0.1, 0.1, 0.1, 0.1))
    cycle = float(np.sum(swings)) + sum(gaps)
    longest = float(np.max(swings))
    per_cycle = span * cycle / (cycle - longest)
    steps = max(1, int(math.ceil(1.0 / per_cycle - 1e-9)))
    # a whole number of cycles, each stride 1/N: the anchors' span is a cautious bound (the body's
    # sway and the free footholds often fit a longer stance), so fewer cycles with longer strides
    # are weighed, and one more with shorter strides (a shorter swing, where the joints bound it):
    # the one whose estimate is quickest is planned too (the programme says whether it fits)
    cautious = settle(lambda cycle: 1.0 / steps, swings, gaps) if steps > 1 or per_cycle > 1.0 else (swings, gaps)
    c0 = float(np.sum(cautious[0])) + sum(cautious[1])
    if (c0 - float(np.max(cautious[0]))) / c0 / steps > span + 1e-9:
        cautious = (swings, gaps)  # the refitted stance would not fit the anchors' span
    out = [_timing(d, order, steps, *cautious)]
    best = None
    fewest = max(1, int(math.ceil(1.0 / (per_cycle * CRAWL.timing.stride_stretch) - 1e-9)))
    for n in [steps + 1] + list(range(steps - 1, fewest - 1, -1)):  # one more (shorter, quicker swings) or fewer
        cand = settle(lambda cycle, n=n: 1.0 / n, swings, gaps)
        c = float(np.sum(cand[0])) + sum(cand[1])
        if (c - float(np.max(cand[0]))) / c / n > span * CRAWL.timing.stride_stretch + 1e-9:
            continue  # the stance would be longer than even the stretched span
        estimate = out[0].total * (1.0 - CRAWL.repairs.bolder_gain) if best is None else best.total
        tm = _timing(d, order, n, *cand)
        if tm.total < estimate - 1e-9:
            best = tm
    if best is not None:
        out.append(best)
    return out


def _timing(d: Designer, order, cycles: int, swings, gaps) -> Timing:
    lead = CRAWL.timing.hold + max(0.2, max(gaps))
    return Timing(tuple(order), float(np.max(swings)), tuple(gaps), cycles, lead, lead, tick=d.dt,
                  leg_swing=tuple(float(v) for v in swings))




def _fastest_swing(d: Designer, ans, heads, rate_u: float, cycle: float) -> np.ndarray:
    """Per leg (LEGS order) the shortest swing time whose joints stay within speed, acceleration and jerk."""
    demand = np.max([_joint_demand(d, a, h, rate_u, rate_u * cycle) for a, h in zip(ans, heads)], axis=0)  # (C, 4)
    fine = demand <= CRAWL.timing.joint_headroom
    first = np.where(fine.any(axis=0), np.argmax(fine, axis=0), len(SWING_CANDIDATES) - 1)
    return SWING_CANDIDATES[first].astype(float)




def plan_crawl(profile: Profile, dx: float, dz: float, phi: float, order=None, max_attempts: int = 6,
               sag: bool = True) -> CrawlPlan:
    """The continuous crawl for a move ``(dx, dz)`` cm and turn ``phi`` rad; every check passed.

    ``order`` is a sequence of the four legs (the swing order), or None for the
    fastest for the direction. With ``sag`` each servo is told to aim past the planned
    angle by what it gives under its load (:mod:`.loads`), and the checks hold for what
    it is told and for where it ends up. :class:`~spidercal.errors.BadInput` for values
    that are not numbers or turns beyond a full circle; :class:`~spidercal.errors.Refused`
    (nothing moved) when no plan passes the checks.
    """
    for name, value in (("dx", dx), ("dz", dz), ("phi", phi)):
        if not math.isfinite(value):
            raise BadInput(f"--{name}: {value} is not a number")
    if abs(phi) > MAX_TURN + 1e-9:
        raise BadInput(
            f"--phi: {math.degrees(phi):+.1f}° is more than one full turn; split it into commands of at most ±360°"
        )
    motion = Motion(float(dx), float(dz), float(phi))
    if motion.distance == 0 and motion.phi == 0:
        raise Nothing()
    d = Designer(profile, motion, sag=sag)
    _check_neutral_lifts(d)
    order = tuple(order) if order else choose_order(d)
    # the cautious timing, and where another number of cycles looks quicker, that one too —
    # first: when it passes as it stands, it is the walk; else the quicker plan that passes
    timings = initial_timings(d, order)
    found: list[CrawlPlan] = []
    failures: list[Failure] = []
    for k, tm in reversed(list(enumerate(timings))):
        plan, why = _search(d, tm, max_attempts if k == 0 else CRAWL.repairs.alternative_attempts)
        if plan is not None:
            found.append(plan)
            if k > 0 and plan.attempts == 1:
                break
        elif k == 0 or not failures:
            failures = why
    if found:
        return min(found, key=lambda p: p.duration)
    worst = failures[0]
    raise Refused(f"{worst.message}; no plan passed every check after {max_attempts} tries; nothing moved")




def _search(d: Designer, tm: Timing, max_attempts: int) -> tuple[CrawlPlan | None, list[Failure]]:
    """Plan, check and repair from timing ``tm``: the first plan that passes every check, or the failures."""
    margin, erosion = d.need + CRAWL.programme.lp_buffer, CRAWL.programme.lp_erosion
    failures: list[Failure] = []
    previous: tuple[bodypath.Solution, CrawlPlan] | None = None
    for attempt in range(1, max_attempts + 1):
        total = math.ceil(tm.total * d.rate - 1e-9) / d.rate
        prob, events = _problem(d, tm, total, margin, erosion)
        if previous is not None:  # a repair of the last plan: start from it
            _warm_start(prob, previous[0])
            sol = bodypath.solve(prob, rounds=CRAWL.programme.warm_rounds, coef=_resample(previous[0], total), first_trust=CRAWL.body_path.trust)
        else:
            sol = bodypath.solve(prob)
        for _ in range(CRAWL.repairs.excess_rounds):
            # the programme could not keep some swings' joints within their speed: those swings
            # get the time it says they need, and the programme runs again from where it was
            grow = {k: f for k, f in (sol.joint_excess or {}).items() if f > 1.01}
            if sol.status != "ok" or not grow:
                break
            stretch = dict(tm.stretch)
            for k, f in grow.items():
                stretch[k] = stretch.get(k, 1.0) * (1.0 + CRAWL.repairs.excess_share * (f - 1.0))
            tm = replace(tm, stretch=stretch)
            total = math.ceil(tm.total * d.rate - 1e-9) / d.rate
            previous_sol = sol
            prob, events = _problem(d, tm, total, margin, erosion)
            _warm_start(prob, previous_sol)
            sol = bodypath.solve(prob, rounds=CRAWL.programme.warm_rounds, coef=_resample(previous_sol, total), first_trust=CRAWL.body_path.trust)
        plan = None
        if sol.status != "ok" or sol.shortfall > 1e-6:
            failures = [Failure("stance", np.zeros(1, dtype=int),
                                f"no body path keeps the centre of mass and the ZMP {d.need:g} cm inside the support "
                                f"triangles with every planted foot in its sector ({sol.status})")]
        else:
            plan, reach = build(d, tm, sol, events)
            failures = check_plan(d, plan, reach)
            if not failures:
                plan.attempts = attempt
                return plan, []
            previous = (sol, plan)
        if _DEBUG:
            _log.debug(f"attempt {attempt}: {tm.order} swing {tm.swing:.2f} gaps {np.round(tm.gaps, 2)} N {tm.cycles} "
                  f"lp {sol.status} rounds {sol.rounds} shortfall {sol.shortfall:.3f}: "
                  + "; ".join(f"{f.kind}×{len(f.ticks)}: {f.message}" for f in failures))
        tm, margin, erosion = _repair(d, tm, plan, failures, margin, erosion)
    return None, failures


def _check_neutral_lifts(d: Designer) -> None:
    """Refuse at once when even from the neutral stance a leg cannot be lifted: no body position
    keeps the CoM ``stability_margin`` inside the other three feet with every one in its sector."""
    from .stability import shift_for_margin, support_margin

    for i, leg in enumerate(LEGS):
        standing = [j for j in range(4) if j != i]
        tri = d.centre[standing]
        shift = shift_for_margin(tri, d.com_stance, d.need)
        ok = shift is not None and all(bool(d.secs[LEGS[j]].contains(d.centre[j] - shift)) for j in standing)
        if not ok:
            have = float(support_margin(tri, d.com_stance))
            raise Refused(
                f"lifting {leg} from the neutral stance: no body position keeps the centre of mass {d.need:g} cm inside "
                f"the triangle of {', '.join(LEGS[j] for j in standing)} with every foot in its sector (standing, it is "
                f"{have:+.2f} cm); check body.com and the masses (spidercal validate); nothing moved"
            )


def _warm_start(prob: bodypath.Problem, sol: bodypath.Solution) -> None:
    """Start the stances where the last solution had them (same leg and order: same timing family)."""
    old = {}
    for st in sol.stances:
        old.setdefault(st.leg, []).append(st)
    new = {}
    for st in prob.stances:
        new.setdefault(st.leg, []).append(st)
    for leg, seq in new.items():
        prev = sorted(old.get(leg, []), key=lambda s: s.start)
        cur = sorted(seq, key=lambda s: s.start)
        if len(prev) == len(cur):
            for a, b in zip(cur, prev):
                if not a.fixed:
                    a.point = b.point.copy()


def _resample(sol: bodypath.Solution, total: float) -> np.ndarray | None:
    """The last CoM path as spline coefficients on a new duration (stretched in time)."""
    n = max(4, int(math.ceil(total / CRAWL.body_path.knot)))
    spline = bodypath.Spline(total, n)
    # coefficient j sits near time (j − 1)·h
    tj = np.clip((np.arange(spline.count) - 1) * spline.h, 0.0, total) * (sol.spline.total / total)
    return sol.spline.evaluate(sol.coef, np.clip(tj, 0.0, sol.spline.total))


def _stretch_needed(d: Designer, plan: CrawlPlan) -> dict[int, float]:
    """Per swing (index in time order): how much longer it must be for its joints' speed,
    acceleration and jerk (a time scale s divides them by s, s², s³)."""
    q = (d.cal.q(plan.theta) - plan.sag).reshape(len(plan.t), 12)
    if not np.isfinite(q).all():
        return {}
    seq = np.concatenate([d.q_stance.reshape(1, 12), q])
    vel = np.abs(np.diff(seq, axis=0)) * d.rate / d.cal.max_speed.reshape(12)
    acc = np.abs(zmp.accel(seq, d.dt)[1:]) / d.cal.max_accel.reshape(12)
    jer = np.abs(np.concatenate([zmp.jerk(seq, d.dt), np.zeros((0, 12))]))[: len(q)] / d.cal.max_jerk.reshape(12)
    ratio = np.maximum(np.maximum(vel.max(axis=1), np.sqrt(acc.max(axis=1))), np.cbrt(jer.max(axis=1)))
    return _over_by_swing(plan, ratio)


def _over_by_swing(plan: CrawlPlan, ratio: np.ndarray) -> dict[int, float]:
    """Per swing (index in time order, :func:`_swing_at`): the largest ``ratio`` (T,) of its ticks,
    where that is above 1."""
    which = _swing_at(plan.timing.events(), plan.t)
    out: dict[int, float] = {}
    for k, r in zip(which.tolist(), ratio.tolist()):
        if r > 1.0:
            out[k] = max(out.get(k, 1.0), r)
    return out


def _repair(d: Designer, tm: Timing, plan: CrawlPlan | None, failures, margin: float, erosion: float):
    """Slow down where the checks failed."""
    kinds = {f.kind for f in failures}
    if plan is None:
        # the programme found no body path: first a little more time to cross between the
        # triangles; the second time, shorter strides as well
        if not tm.widened:
            return replace(tm, gaps=tuple(g + 0.03 for g in tm.gaps), widened=1), margin, erosion
        return replace(tm, cycles=tm.cycles + 1, gaps=tuple(g + 0.02 for g in tm.gaps), widened=0), margin, erosion
    events = tm.events()
    stretch = dict(tm.stretch)
    need = _stretch_needed(d, plan)
    if kinds & {"joint_speed", "joint_accel", "joint_jerk", "reach", "limit"}:
        # each swing that needs more time gets what it needs (the first and the last of a leg,
        # from and to the neutral stance, differ from the cruise's); the neighbours of a swing
        # that failed by its limits or reach get a little more too
        grow: dict[int, float] = dict(need)
        for f in failures:
            if f.kind in ("reach", "limit"):
                for k in set(_swing_at(events, plan.t[np.minimum(f.ticks, len(plan.t) - 1)]).tolist()):
                    if k >= 0:
                        grow[k] = max(grow.get(k, 1.0), 1.1)
        for k, r in grow.items():
            if 0 <= k < len(events):
                stretch[k] = stretch.get(k, 1.0) * r * 1.03
    if "load" in kinds:
        budget = d.max_load - CRAWL.checks.load_spare
        over = plan.loads.need / budget  # (T, 4, 3): above 1 where a joint is short of torque
        swinging = ~plan.planted
        # a swinging leg short of torque is turning too fast (its motor's back-EMF eats the torque):
        # its swing gets the time that brings it within the cap, as for speed
        air = np.where(swinging[..., None], over, 0.0).max(axis=(1, 2))
        for k, r in _over_by_swing(plan, air).items():
            if 0 <= k < len(events):
                stretch[k] = max(stretch.get(k, 1.0), tm.stretch.get(k, 1.0) * r * 1.02)
        if (np.where(swinging[..., None], 0.0, over) > 1.0).any():
            # a planted leg short of torque carries too much weight too far out: the ZMP further
            # inside (the feet opposite take more) and the feet further from their sectors' edges
            # (the outer edge is the femur's longest lever)
            margin += 0.1
            erosion += 0.2
    if kinds & {"zmp", "com", "body_accel", "body_jerk"}:
        margin += 0.1  # between the programme's samples the margin dipped: keep more
    if "sector" in kinds:
        erosion += 0.1
    return replace(tm, stretch=stretch), margin, erosion


class Nothing(Exception):
    """A command that moves nothing."""
