"""Drive: the crawl steered live, one step at a time, every guarantee kept on every tick.

:class:`Drive` turns a stream of velocity commands (``vx`` cm/s right, ``vz`` cm/s
forward, ``wz`` rad/s of right turn: the body's velocity in its own frame) into control
ticks. It is what ``spidercal drive`` runs for the keyboard, a script or a program, and — given a
relative move instead (:meth:`Drive.go`, :mod:`.goal`) — what ``spidercal walk --engine drive`` runs;
``walk`` by default plans its whole move at once (:mod:`.crawl`).

**A step at a time.** The gait scheduler (after StanfordQuadruped's) knows which leg
swings next and when: the swing order, swing times and four-feet gaps of the command's
direction (:mod:`.envelope`). At every touchdown the engine plans a window of the next
~2.4 s — the next few swings and a stop at rest — with one small convex programme
(:mod:`.balance`): where the centre of mass goes and where the swinging feet land, so
that the CoM and the ZMP stay ``stability_margin`` inside the planted feet, every planted
foot stays in its sector, and the body's acceleration and jerk stay within bounds. It
then keeps only the first step (to the next touchdown) and plans again there, with the
command as it is by then: a change of command is taken up at the next touchdown.

**Never without a way to stop.** Every window ends at rest on four feet, and a plan is
taken only after an exact check of its whole window (the margins with the real
footholds, the sectors). When a new plan cannot be found or fails its check, the
previous one goes on — it stops the robot — and the engine tries again at the next
touchdown; from rest it starts again as from a stand.

**Ticks.** The step's ticks are then made all at once: the body under the planned CoM
(the whole robot's, which the legs move: a few rounds of the fixed point), the planted
feet rolling on their round tips, the swinging leg by the cruise law (:mod:`.swing`),
IK, the loads and each servo's aim past its sag (:mod:`.loads`), and every check on
every tick (:mod:`.checks`).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..errors import Refused, TooFast
from ..kinematics import LEGS
from ..profile.model import Profile
from ..robot import Robot, to_body, to_world, turn
from . import balance, checks, loads
from .envelope import Envelope, Gait, twist_norm
from .goal import Errand, finite
from .swing import swing_joints
from .tuning import DRIVE
from .zmp import G

def _pose(pose, what: str) -> np.ndarray:
    """A body pose (world x, z, yaw) as a new array; ValueError naming ``what`` when it is not one."""
    out = np.array(pose, dtype=float)
    if out.shape != (3,) or not np.isfinite(out).all():
        raise ValueError(f"{what}: {pose!r} is not a pose (x, z, yaw)")
    return out


@dataclass
class Swing:
    """One swing: ``leg`` (index in LEGS) is planted up to tick ``lift`` and again from ``land``."""

    leg: int
    lift: int
    land: int
    foothold: np.ndarray | None = None  # world (x, z) it lands on


@dataclass
class Plan:
    """An accepted window: per-tick arrays for ticks ``origin − 1 … origin + N + 1``."""

    origin: int
    c: np.ndarray  # (S, 2) CoM, world
    a: np.ndarray  # (S, 2)
    yaw: np.ndarray  # (S,)
    c_ref: np.ndarray  # (S, 2) where the command would have taken it
    swings: list[Swing]
    command: tuple[float, float, float]
    yaw_hold: np.ndarray | None = None  # (S,) the heading the command keeps

    def at(self, k: int) -> int:
        """The row of absolute tick ``k``."""
        return k - self.origin + 1

    @property
    def end(self) -> int:
        return self.origin + len(self.c) - 2


@dataclass
class Tick:
    """One control tick: everything a frame of the trace holds. Legs in LEGS order."""

    k: int  # absolute tick; t = k / rate_hz
    t: float
    phase: str
    body: np.ndarray  # (3,) world x, z, yaw
    planted: np.ndarray  # (4,) bool
    feet: np.ndarray  # (4, 3) body frame (tips)
    feet_world: np.ndarray  # (4, 2) the contact points / swinging feet seen from above
    theta: np.ndarray  # (4, 3) where the legs are (θ = offset + q + sag)
    q: np.ndarray  # (4, 3) what the servos are told
    us: np.ndarray  # (4, 3)
    sag: np.ndarray  # (4, 3)
    com: np.ndarray  # (2,) the robot's CoM, world
    zmp: np.ndarray  # (2,)
    com_height: float
    margin: float  # cm, CoM over the planted feet
    zmp_margin: float
    load: np.ndarray  # (4, 3) share of stall torque each servo needs
    cmd: tuple[float, float, float]  # the command followed (after clipping): vx, vz cm/s, wz rad/s
    compute_ms: float = 0.0


@dataclass
class Stats:
    plans: int = 0
    rounds: int = 0
    fallbacks: int = 0
    part_way: int = 0  # steps planned for a command part of the way to a new one no plan reached
    slow_swings: int = 0
    stops: int = 0
    settles: int = 0
    widened: int = 0  # programmes solved again with the kept footholds as free as new ones
    qp_seconds: deque = field(default_factory=lambda: deque(maxlen=2000))  # the programme's last solves, s


class Drive:
    """The crawl, steered live. ``command`` sets the velocity; ``next_tick`` gives the next tick.

    The robot starts standing in the neutral stance with its body frame on the world's
    origin (or ``start``: world x, z, yaw); tick 0 is that stance. Commands beyond what the
    crawl can do are scaled down to it (:attr:`clipped` says so).
    """

    def __init__(self, profile: Profile, robot: Robot | None = None, envelope: Envelope | None = None,
                 start=(0.0, 0.0, 0.0)):
        self.profile = profile
        self.robot = robot or Robot(profile)
        self.envelope = envelope or Envelope(profile)
        r = self.robot
        self.window = balance.Window(DRIVE.window, DRIVE.block, r.dt)
        pose = np.asarray(start, dtype=float)
        self.feet = to_world(np.broadcast_to(pose, (4, 3)), r.centres)  # contact points, world
        self.roll = np.zeros((4, 2))
        com0 = to_world(pose, r.com_stance)
        self.state = np.array([com0, com0, [0.0, 0.0]])  # c_{o−1}, c_o, a_o at the next origin
        self.yaw_hist = np.array([pose[2]] * 3)  # yaw at o − 1, o, o + 1
        self.origin = 0  # the last tick made (tick 0: standing)
        self.queue: deque[Tick] = deque()
        self.plan: Plan | None = None
        self.requested = (0.0, 0.0, 0.0)
        self.followed = (0.0, 0.0, 0.0)
        self.clipped = False
        self.ref_v = np.zeros(3)  # the reference's body-frame velocity at the origin
        self.ref_c: np.ndarray | None = None  # where the reference's CoM is at the origin (None: where the CoM is)
        self.ref_yaw: float | None = None  # … and its heading
        self.last_leg: int | None = None
        self.steps = 0
        self.swing_count = [0, 0, 0, 0]
        self.stats = Stats()
        self.caution: dict = {}  # grid direction → the share of its top speed followed after a stop
        self.stuck_on = None  # a command the crawl could not start from here (standing until it changes)
        self.failed_starts = 0
        self.notices: list[str] = []  # what the engine would tell a person (the drive says each once)
        self.resting = True  # standing (no plan in hand that moves on): the next lift waits DRIVE.lead ticks
        self.first_leg: str | None = None  # from a stand: the leg to lift first (None: the gait's next)
        self.settling = False  # stepping the feet back to their places
        self.settle_pose = None  # standing still: where the body stands (x, z, yaw), once a stop begins
        self.to_settle: set = set()  # … and the legs that still step to their places there
        self.landed = np.zeros(4, dtype=int) - 10**6  # tick each foot last touched down
        self.theta_hist = np.repeat(r.neutral.theta[None], 3, axis=0)  # θ at the last three ticks
        self.com_rel = r.com_stance.copy()
        self.last_tick: Tick | None = None
        self.ticks_made = 0
        self.history = checks.History(r.neutral.q, com0)
        self.strict_loads = True  # no tick asks a servo for more than servo.max_load of its stall torque
        self.goal: np.ndarray | None = None  # stopping with the body at this pose (world x, z, yaw): stop_at
        self.target: np.ndarray | None = None  # … or, moving, slowing to stop there: head_for
        self.errand = None  # a relative move under way (go), which steers the engine
        self.reverse_to = None  # a command against the way it walks: stopping first (_reversing)

    # --- commands --------------------------------------------------------------------
    def command(self, vx: float, vz: float, wz: float) -> None:
        """The body's velocity in its own frame from now on: cm/s right, cm/s forward, rad/s right turn
        (a move under way, :meth:`go`, is given up)."""
        self.errand = None
        self._command(vx, vz, wz)

    def go(self, dx: float, dz: float, phi: float):
        """A relative move from where the robot stands: ``(dx, dz)`` cm in its frame, then ``phi``
        rad of right turn, ending at rest in the neutral stance there (:class:`~.goal.Errand`; its
        ``done`` says when). The engine steers itself, tick by tick, until a command is given."""
        self.errand = Errand(self, dx, dz, phi)
        return self.errand

    @property
    def errand_done(self) -> bool:
        """No move under way (:meth:`go`), or the last one ended at rest on its goal."""
        return self.errand is None or self.errand.done

    def _command(self, vx: float, vz: float, wz: float) -> None:
        finite(vx=vx, vz=vz, wz=wz)
        if (float(vx), float(vz), float(wz)) != self.requested:
            self.ref_c = None  # a new command starts its reference where the robot is: nothing to catch up
            self.ref_yaw = None
            self.stuck_on, self.failed_starts = None, 0
        self.requested = (float(vx), float(vz), float(wz))
        self.goal = self.target = None
        if any(self.requested):
            self.settle_pose, self.to_settle = None, set()  # moving again: the next stop settles afresh
        self._follow()

    def _follow(self) -> None:
        """What the gait follows of the command: clipped to the crawl, at the share of it trusted."""
        share = self.caution.get(self.envelope.key(self.requested), 1.0)
        self.followed, self.clipped = self.envelope.clip(self.requested, share)
        if self.reverse_to is not None:  # stopping first: what is followed from the stand
            self.reverse_to, self.followed = self.followed, (0.0, 0.0, 0.0)

    def head_for(self, pose) -> None:
        """With the command given, slow down to stop at ``pose`` (world x, z, yaw): the command's
        reference heads straight for it and brakes to stay there (the turn's for its heading,
        when the command turns); :meth:`stop_at` then settles the feet there (:mod:`.goal`)."""
        self.target = _pose(pose, "head_for")

    def stop_at(self, pose) -> None:
        """Come to rest with the body at ``pose`` (world x, z, yaw), every foot on its neutral place
        there: the end of a relative move (:mod:`.goal`). The stop's reference is the pose itself,
        so the body goes on to it (or back) while it slows down; the feet step there once each."""
        self.errand = None
        self._stop_at(pose)

    def _stop_at(self, pose) -> None:
        pose = _pose(pose, "stop_at")
        self._command(0.0, 0.0, 0.0)
        self.goal = pose
        self.target = pose.copy()  # (steps part of the way to the stop, when it cannot be made at once, head there too)
        self.settle_pose, self.to_settle = None, set()

    @property
    def idle(self) -> bool:
        """Standing still with nothing to do — no command, no move under way, no foot still to step,
        nothing planned that moves, nothing queued: the next tick holds the last one, unplanned, so
        that a command given now is planned from the very next tick. (Not while a reversal's stop
        is under way: its end is where the new way is taken up — held, it would stand for good.)"""
        return (not self.queue and self.last_tick is not None and not any(self.followed) and self.errand is None
                and self.goal is None and self.target is None and not self.to_settle and self.reverse_to is None
                and self.at_rest)

    @property
    def at_rest(self) -> bool:
        """Standing still on four feet with nothing planned: the ticks still to come (if any) move nothing."""
        if self.queue:
            last = self.queue[-1]
            if not all(t.planted.all() and np.abs(t.q - last.q).max() < DRIVE.still_q for t in self.queue):
                return False
            if self.last_tick is not None and np.abs(self.last_tick.q - last.q).max() > DRIVE.still_q:
                return False
        if self.goal is not None and self.to_settle:
            return False  # stopping at a pose: feet still to step onto their places there
        p = self.plan
        if p is None:
            return True
        row = p.at(self.origin)
        rest = (np.abs(p.c[row:] - p.c[row]).max() < DRIVE.at_rest
                and np.abs(p.yaw[row:] - p.yaw[row]).max() < DRIVE.at_rest / self.envelope.rho) if row < len(p.c) else True
        return rest and not any(s.lift >= self.origin for s in p.swings)

    # --- ticks -----------------------------------------------------------------------
    def next_tick(self) -> Tick:
        """The next control tick (planning a step first when the last is used up)."""
        started = time.perf_counter()
        if not self.queue and self.errand is not None:
            self.errand.before_step()
        if self.idle:
            self._hold()
        if not self.queue:
            self._step()
        tick = self.queue.popleft()
        if self.errand is not None:
            self.errand.after_tick()
        # the command in force at this tick, which the gait steers toward: the latest one given
        # (a step made before it came, or the last plan's step taken while no new one passed,
        # still moves as planned; the next step takes it up)
        tick.cmd = self.followed
        tick.compute_ms += (time.perf_counter() - started) * 1e3
        self.last_tick = tick
        return tick

    def _step(self) -> None:
        """Plan from the current origin and make the step's ticks. When no new plan passes (the
        programme, its exact check, or the ticks' checks), the last plan goes on; when its next
        step does not pass either, the robot stops where it stands — every step ends on four
        feet; where the body cannot come to rest over them, stepping them to where they stand
        better — and the engine follows the command more gently in that direction for a while
        (:attr:`caution`). Only when even stopping fails does it give up
        (:class:`~spidercal.errors.Refused`: the servos hold the last tick, every one of which
        kept the robot balanced)."""
        if self.stuck_on is not None and self.stuck_on == self.requested:
            self._stand_ticks(10)  # this command cannot be followed from here: standing, until it changes
            return
        self._reversing()
        self._walk_on()

    def _reversing(self) -> None:
        """A command against the way the robot walks, or across it (its twist more than 60° from the
        last plan's, DRIVE.turn_away) is taken as a stop first — the feet stepping back under the body where they stand
        badly — and followed from the stand (:attr:`reverse_to` holds it, :attr:`followed` is a stop
        meanwhile). Straight into the new way, the feet placed for the old one ran out of room, no
        plan passed, the last one brought the robot to rest on them and no start or settle passed
        from there (10 cm/s forward, then backward: standing, stuck; sideways, then forward: 4 s of
        fumbling, then 5–7 cm/s with the engine's caution up, where a stop first runs at 11 after 3 s)."""
        if self.reverse_to is not None:
            if self.resting or not any(self.reverse_to):  # at rest, or told to stop anyway: the stop is over
                self.reverse_to = None
                self.settle_pose, self.to_settle = None, set()
                self._follow()
        elif (not self.resting and self.plan is not None and self.goal is None and self.errand is None
              and any(self.plan.command) and any(self.followed)):
            rho = self.envelope.rho
            a, b = (np.array([c[0], c[1], rho * c[2]]) for c in (self.plan.command, self.followed))
            if float(a @ b) < DRIVE.turn_away * float(np.linalg.norm(a) * np.linalg.norm(b)):
                self.reverse_to, self.followed = self.followed, (0.0, 0.0, 0.0)

    def _walk_on(self) -> None:
        """The step from the origin at :attr:`followed` (see :meth:`_step`)."""
        if self._take_step():
            return
        moving = twist_norm(self.followed, self.envelope.rho) > 1e-6
        for _retry in range(DRIVE.start_retries if self.resting and moving else 0):
            # from a stand, a little slower at once: standing a while first only delays the start
            self.stats.fallbacks += 1
            self._distrust(DRIVE.fallback_step)
            if self._take_step():
                return
        if self._part_way():
            return
        self.stats.fallbacks += 1
        self._distrust(DRIVE.fallback_step)  # this direction at this speed was too much: a little less
        plan = self.plan
        if plan is None or plan.end <= self.origin:
            # standing and nothing fits: first put the feet back where they stand best
            if self.resting and twist_norm(self.followed, self.envelope.rho) > 1e-6:
                self._distrust()
                if self._settle():
                    return
                self.failed_starts += 1
                if self.failed_starts >= DRIVE.stuck_after:
                    self.stuck_on = self.requested
                    self.notices.append("the crawl cannot follow this command from where the feet stand: standing "
                                        "until the command changes")
            self._stand_ticks(10)
            return
        try:
            self._commit(*self._make_ticks(plan, self._step_end(plan)), plan)
            # the last plan's step taken: the body moved on, so a stop begun now stands elsewhere
            self.settle_pose, self.to_settle = None, set()
            return
        except Refused as why:
            last = why
        # stop: on the four feet the robot stands on, or else stepping feet to where they stand better
        self.stats.stops += 1
        self._distrust()
        held, self.followed = self.followed, (0.0, 0.0, 0.0)
        try:
            for settle in (False, True):
                taken, why = self._take(lambda stretch: self._new_plan(stretch, settle=settle))
                if taken:
                    return
                last = why or last
        finally:
            self.followed = held
        # the engine's ticks so far all passed every check: the servos can hold the last one
        reason = str(last).removesuffix("; nothing moved")
        raise Refused(f"no step from here passes its checks, not even a stop ({reason})") from last

    def _take_step(self) -> bool:
        """Plan from the origin and take the plan's next step (:meth:`_take`); from a stand, with
        each leg first in turn. True when a step was taken."""
        def make(stretch):
            plan = self._new_plan(stretch)
            if plan is None and self.resting:
                plan = self._any_first_leg(lambda: self._new_plan(stretch))
            return plan

        taken, _ = self._take(make)
        if taken:
            self._trust_more()
            self.failed_starts = 0
        return taken

    def _take(self, make) -> tuple[bool, Refused | None]:
        """Take the next step of ``make(stretch)``'s plan: (True, None), or (False, why the last plan's
        ticks did not pass; None when there was no plan). A swing the ticks find too fast for its
        joints is planned again, longer (up to three tries) — for a stop as for a step on: a stop
        whose swing came out 3 % over its knee's jerk gave the drive up."""
        stretch: dict[tuple[int, int], int] = {}
        last = None
        for _attempt in range(3):
            plan = make(stretch)
            if plan is None:
                return False, last
            try:
                self._commit(*self._make_ticks(plan, self._step_end(plan)), plan)
                return True, None
            except Refused as why:
                last = why
                grow = self._stretch_for(plan, why)
                if grow is None:
                    return False, last
                key, extra = grow
                stretch[key] = stretch.get(key, 0) + extra
        return False, last

    def _part_way(self) -> bool:
        """A new command no plan reaches from here (a stop, a turn or a reversal at speed): a step
        toward it instead — planned for a command part of the way from the last plan's to the new one
        (half, a quarter, a tenth), so that the body changes its pace gradually rather than carrying on
        at the old one. The ticks still say the new command: it is what the gait steers toward. True
        when such a step was taken."""
        prev = self.plan
        if prev is None or self.resting:
            return False
        old, new = np.asarray(prev.command, dtype=float), np.asarray(self.followed, dtype=float)
        if np.allclose(old, new):
            return False
        held = self.followed
        try:
            for share in DRIVE.part_way:
                self.followed = tuple(float(v) for v in old + share * (new - old))
                plan = self._new_plan({})
                if plan is None:
                    continue
                try:
                    self._commit(*self._make_ticks(plan, self._step_end(plan)), plan)
                except Refused:
                    continue
                self.stats.part_way += 1
                return True
        finally:
            self.followed = held
        return False

    def _any_first_leg(self, make):
        """From a stand, a plan that lifts another leg first (a foot near its sector's edge on the
        side the body must sway to can make the gait's own first leg impossible)."""
        gait = self._gait()
        tried = gait.next_leg(None if self.last_leg is None else LEGS[self.last_leg])  # the plan without one did
        try:
            for leg in gait.order:
                if leg == tried:
                    continue
                self.first_leg = leg
                plan = make()
                if plan is not None:
                    return plan
        finally:
            self.first_leg = None
        return None

    def _settle(self) -> bool:
        """Standing: step the feet that are far from their neutral places there (one cycle), the
        command held meanwhile. True when a plan for it was found and its first step taken."""
        held, self.followed = self.followed, (0.0, 0.0, 0.0)
        self.settling = True
        try:
            plan = self._new_plan({}) or self._any_first_leg(lambda: self._new_plan({}))
            if plan is None or not plan.swings:
                return False
            try:
                self._commit(*self._make_ticks(plan, self._step_end(plan)), plan)
            except Refused:
                return False
            self.stats.settles += 1
            return True
        finally:
            self.followed = held
            self.settling = False

    def _distrust(self, step: float = None) -> None:
        """The command's direction was too much: follow it at a smaller share for a while."""
        if not any(self.requested):
            return
        key = self.envelope.key(self.requested)
        self.caution[key] = max(DRIVE.caution_floor, self.caution.get(key, 1.0) * (DRIVE.caution_step if step is None else step))
        self._follow()

    def _trust_more(self) -> None:
        key = self.envelope.key(self.requested)
        if key in self.caution:
            self.caution[key] = min(1.0, self.caution[key] * DRIVE.caution_recover)
            if self.caution[key] >= 1.0:
                del self.caution[key]
            self._follow()

    def _step_end(self, plan: "Plan") -> int:
        upcoming = [s for s in plan.swings if s.lift >= self.origin]
        if upcoming:
            return upcoming[0].land
        return min(self.origin + 10, plan.end)

    def _stretch_for(self, plan: "Plan", why: Refused):
        """The committed swing, when a joint was too fast on one of its ticks: (key, ticks more) —
        a motion n times as long needs 1/n of the speed, 1/n² of the acceleration, 1/n³ of the jerk."""
        swing = next((s for s in plan.swings if s.lift >= self.origin), None)
        if swing is None or not isinstance(why, TooFast) or "swing" not in str(why):  # (the tick's label names its phase)
            return None
        ratio = why.ratio ** (1.0 / why.order)
        air = swing.land - swing.lift
        return (swing.leg, plan.swings.index(swing)), max(1, int(math.ceil(air * (ratio * 1.05 - 1.0))))

    # --- planning --------------------------------------------------------------------
    def _gait(self) -> Gait:
        return self.envelope.gait(self.followed if twist_norm(self.followed, self.envelope.rho) > 1e-9 else (0.0, 1.0, 0.0))

    def _schedule(self, gait: Gait, moving: bool, stretch=None) -> list[Swing]:
        """The swings of the window from the origin: each the next leg in the gait's order."""
        o = self.origin
        N = self.window.N
        out: list[Swing] = []
        last = self.last_leg
        speed = twist_norm(self.followed, self.envelope.rho)
        if not moving and self.plan is not None:
            # a stop begun while walking: the next foot lifts when the walk would have lifted it (its
            # stance was planned for that pace: later, it would run out of its sector). Not after a turn
            # on the spot: there the standing pace's longer gap moves the body first, so that the foot
            # that just landed does not take its whole share at once (a 40°/s turn's stop found no step
            # under servo.max_load at the walk's pace)
            vx, vz, _ = self.plan.command
            speed = twist_norm((vx, vz, 0.0), self.envelope.rho)
        if last is None or self.resting:
            t = o + DRIVE.lead  # from a stand: the centre of mass moves over the first triangle first
        else:
            t = max(o, self.landed[last] + gait.gap_after(LEGS[last], speed))
        if not moving:
            # standing still: only feet that are not where they would stand step there — at a move's end,
            # with the body nearly still, after DRIVE.lead ticks to bring the CoM over the first triangle (as from a
            # stand: the gait's slow gap is too short for that, and the stop found no window step after step)
            if self.goal is not None and np.hypot(*(self.state[1] - self.state[0])) / self.robot.dt < DRIVE.still_speed:
                t = max(t, o + DRIVE.lead)
            return self._settling_swings(gait, t, stretch)
        leg = gait.next_leg(None if last is None else LEGS[last])
        if self.first_leg is not None:
            leg = self.first_leg  # from a stand, tried with each leg first in turn
        while True:
            i = LEGS.index(leg)
            # (a swing's stretch is keyed by its place in the window, not its lift: stretching one moves the lifts after it)
            land = t + gait.swing_of(leg) + 1 + (stretch or {}).get((i, len(out)), 0)
            if land > o + N - DRIVE.settle:
                break
            out.append(Swing(i, t, land))
            t = land + gait.gap_after(leg, speed)
            leg = gait.next_leg(leg)
        return out

    def _settling_swings(self, gait: Gait, t: int, stretch=None) -> list[Swing]:
        """Standing still: the feet far from their neutral place under the resting body, in the
        gait's order, each once."""
        if self.settle_pose is None:  # a stop begins: where it will stand, and which feet must step there
            self.settle_pose = self._rest_pose()
            want = to_world(np.broadcast_to(self.settle_pose, (4, 3)), self.robot.centres)
            feet = self.feet + self.roll
            room = self.robot.sector_set.room(to_body(self.settle_pose, feet)[None])[0]
            # a foot steps to its place only where it stands badly: far from it, or near its sector's edge
            # (it would hold the next start back); the others stay (the robot is at rest sooner)
            far = np.linalg.norm(feet - want, axis=1) > DRIVE.stop_distance
            self.to_settle = {i for i in range(4) if far[i] or room[i] < DRIVE.settle_room}
            if self.settling:  # stepping back to its places from a dead end: every foot off its place
                self.to_settle = {i for i in range(4) if np.linalg.norm(feet[i] - want[i]) > 1.0}
            if self.goal is not None:  # a move's end: the neutral stance there
                self.to_settle = {i for i in range(4) if np.linalg.norm(feet[i] - want[i]) > DRIVE.goal_foot}
        want = to_world(np.broadcast_to(self.settle_pose, (4, 3)), self.robot.centres)
        out = []
        leg = gait.next_leg(None if self.last_leg is None else LEGS[self.last_leg])
        if self.first_leg is not None:
            leg = self.first_leg
        for _ in range(4):
            i = LEGS.index(leg)
            if i in self.to_settle:
                land = t + gait.swing_of(leg) + 1 + (stretch or {}).get((i, len(out)), 0)  # (as _schedule's)
                if land > self.origin + self.window.N - DRIVE.settle:
                    break
                out.append(Swing(i, t, land, want[i].copy()))
                t = land + gait.gap_after(leg, 0.0)
            leg = gait.next_leg(leg)
        return out

    def _rest_pose(self) -> np.ndarray:
        """Where the body comes to stand if it stops now: the CoM carried on by what it moves at
        (the reference slowing at DRIVE.ref_accel, the turn at its filter's pace), the body under it —
        or the pose it was told to stop at."""
        if self.goal is not None:
            return self.goal.copy()
        dt = self.robot.dt
        v = (self.state[1] - self.state[0]) / dt
        speed = float(np.hypot(*v))
        ahead = v * (speed / (2.0 * DRIVE.ref_accel) + 0.1)  # the stopping way, and the lead before the first lift
        rate = (self.yaw_hist[2] - self.yaw_hist[1]) / dt
        yaw = float(self.yaw_hist[1] + rate * 2.0 / DRIVE.yaw_rate_gain)
        body = self.state[1] + ahead - turn(yaw, self.robot.com_stance)
        return np.array([body[0], body[1], yaw])

    def _yaw_plan(self, wz: float, t_stop: int, share: np.ndarray | None = None) -> np.ndarray:
        """Yaw for ticks o − 1 … o + N + 1: the turn rate follows the command's (``share`` of it
        per window tick; a critically damped filter) and comes to rest by ``t_stop``."""
        N, dt = self.window.N, self.robot.dt
        yaw = [float(v) for v in self.yaw_hist] + [0.0] * N  # (in floats: 120 ticks a plan, several plans a step)
        rate = (yaw[2] - yaw[1]) / dt
        rate_dot = (yaw[2] - 2 * yaw[1] + yaw[0]) / dt**2
        K = DRIVE.yaw_rate_gain
        aim = float(self.target[2]) if self.target is not None and wz else None  # a heading to stop on
        shares = share.tolist() if share is not None else None
        for k in range(1, N + 1):  # from tick k to k + 1
            w = wz * (shares[k] if shares is not None else 1.0)
            target = w if k < t_stop - 25 else w * max(0.0, (t_stop - k) / 25.0) ** 2
            if aim is not None:  # slowing (at DRIVE.target_yaw_decel, the filter's lag ahead) to stop on it
                left = max(0.0, (aim - yaw[k + 1] - rate * 2.0 / K) * math.copysign(1.0, wz))
                target = math.copysign(min(abs(target), math.sqrt(2.0 * DRIVE.target_yaw_decel * left)), wz)
            acc = K * K * (target - rate) - 2 * K * rate_dot
            rate_dot += dt * acc
            rate += dt * rate_dot
            if k >= N - 5:
                rate, rate_dot = 0.0, 0.0
            yaw[k + 2] = yaw[k + 1] + dt * rate
            if aim is not None and (yaw[k + 2] - aim) * wz > 0:  # never past it
                yaw[k + 2], rate, rate_dot = aim, 0.0, 0.0
        return np.array(yaw)

    def _stance_room(self, swings: list[Swing], cmd, t_stop: int) -> tuple[float, int]:
        """How much of the command the feet planted now can follow until they lift: the largest
        share (1 at most) of it at which every one of them is still in its sector (less the
        erosion) when its swing begins — from a stand the last legs of the first cycle stand
        longest, and the reference must not outrun them."""
        r = self.robot
        o = self.origin
        lifts = np.full(4, t_stop, dtype=float)
        for s in reversed(swings):
            lifts[s.leg] = s.lift - o
        lifts = np.clip(lifts, 0, self.window.N).astype(int)
        feet = self.feet + self.roll
        free = int(lifts.max())

        def fits(scale: float) -> bool:
            share = self._share(scale, free, cmd)
            yaw = self._yaw_plan(cmd[2], max(t_stop, 1), share)
            c_ref, _ = self._reference(cmd, yaw, 0, share=share)
            rows = lifts + 1
            pose = np.concatenate([c_ref[rows] - turn(yaw[rows], r.com_stance), yaw[rows, None]], axis=1)
            fb = to_body(pose, feet)
            room = r.sector_set.room(fb[None])[0]
            return bool(np.all(room >= DRIVE.erosion))

        if fits(1.0):
            return 1.0, free
        if not fits(0.0):
            # a foot out of room even if the reference stood still from now (the CoM ran ahead of it, or
            # the feet landed off their anchors): holding the reference back cannot help it — only the
            # programme's sector rows can, by how the body moves — and it would stall the walk while the
            # CoM, carried on by its speed, draws further ahead (a diagonal walk slowed to 0.4 of its
            # command, a 20 °/s arc to nothing)
            return 1.0, free
        lo, hi = 0.0, 1.0
        for _ in range(7):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if fits(mid) else (lo, mid)
        return lo, free

    def _reference(self, cmd, yaw: np.ndarray, extra: int, from_com: bool = False,
                   share: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The command's CoM path, ticks o − 1 … o + N + 1 + extra, and the reference's body-frame
        velocity at each: speeding up and slowing down at DRIVE.ref_accel toward ``share`` (per tick) of
        the command. From the persistent reference (:attr:`ref_c`), or ``from_com`` the CoM."""
        N, dt = self.window.N, self.robot.dt
        n = N + 3 + extra
        if self.goal is not None and not any(cmd):  # stopping at a pose: the reference is the pose
            c_goal = to_world(self.goal, self.robot.com_stance)
            return np.repeat(c_goal[None], n, axis=0), np.zeros((n, 2))
        tx, tz = float(cmd[0]), float(cmd[1])
        vx, vz = float(self.ref_v[0]), float(self.ref_v[1])
        step = DRIVE.ref_accel * dt
        shares = share.tolist() if share is not None else [1.0]
        last = len(shares) - 1
        v_body = []
        for k in range(n):  # (in floats: a tick's arithmetic on two numbers, 180 times a plan)
            f = shares[min(k, last)]
            gx, gz = tx * f - vx, tz * f - vz
            size = float(np.hypot(gx, gz))
            if size > step:
                scale = step / size
                gx, gz = gx * scale, gz * scale
            if k >= 1:
                vx, vz = vx + gx, vz + gz
            v_body.append((vx, vz))
        v_body = np.array(v_body)
        yaw_ext = np.concatenate([yaw, np.full(extra, yaw[-1]) + (yaw[-1] - yaw[-2]) * np.arange(1, extra + 1)])
        v_world = turn(yaw_ext, v_body)
        c = np.empty((n, 2))
        start = self.ref_c if self.ref_c is not None and not from_com else self.state[1]
        c[0] = start - v_world[0] * dt
        c[1] = start
        c[2:] = start + np.cumsum(v_world[1:-1] * dt, axis=0)
        if self.target is not None and (cmd[0] or cmd[1]):
            c = self._braked(c, v_world, dt)
            v_body = turn(-yaw_ext, np.gradient(c, dt, axis=0))
        # the CoM sits com_stance from the body's origin: as the body turns, it turns with it
        rel = turn(yaw_ext, self.robot.com_stance) - turn(yaw_ext[1], self.robot.com_stance)
        return c + rel, v_body

    def _braked(self, c: np.ndarray, v_world: np.ndarray, dt: float) -> np.ndarray:
        """The reference's path ``c`` (ticks o − 1 …) headed for :attr:`target` instead: straight at
        it, at the speed the command's would have, less where it must slow down (at DRIVE.target_decel) to
        stop on it — and there it stays."""
        goal = to_world(self.target, self.robot.com_stance)
        out = c.copy()
        pos = c[1].copy()
        for k in range(2, len(c)):
            way = goal - pos
            left = float(np.hypot(*way))
            speed = min(float(np.hypot(*v_world[k - 1])), math.sqrt(2.0 * DRIVE.target_decel * left))
            pos = goal.copy() if speed * dt >= left else pos + way * (speed * dt / left)
            out[k] = pos
        return out

    def _share(self, scale: float, free: int, cmd) -> np.ndarray:
        """Per window tick, the share of the command the reference follows: ``scale`` until tick
        ``free`` (the feet standing now have all lifted), then rising to all of it."""
        n = self.window.N + 3 + 200
        k = np.arange(n) - 1.0
        size = max(math.hypot(cmd[0], cmd[1]) + abs(cmd[2]) * self.envelope.rho, 1e-9)
        rise = DRIVE.ref_accel * self.robot.dt / size  # share per tick
        return np.clip(scale + np.maximum(k - free, 0.0) * rise, scale, 1.0)

    def _new_plan(self, stretch=None, settle: bool = True) -> Plan | None:
        """The next window's plan from the current origin and command, or None when none passes.

        Its swings are timed for the joints at the estimate first; a plan whose swings the
        programme made too fast for them (the footholds and the body moved) is planned again
        with those swings longer."""
        stretch = dict(stretch or {})
        for _attempt in range(3):
            plan, more = self._plan_once(stretch, settle)
            if plan is not None or not more:
                return plan
            for key, extra in more.items():
                stretch[key] = stretch.get(key, 0) + extra
            self.stats.slow_swings += 1
        return None

    def _plan_once(self, stretch: dict, settle: bool = True):
        """One try: (the plan, {}) or (None, the ticks more some swings need, or {} when none passes)."""
        o = self.origin
        S = self.window.rows
        cmd = self.followed
        moving = twist_norm(cmd, self.envelope.rho) > 1e-6
        gait = self._gait()
        swings = self._schedule(gait, moving, stretch) if (moving or settle) else []
        t_stop = (swings[-1].land - o) if swings else 0
        # the reference: the command, held back while the feet standing now cannot follow it
        scale, free = self._stance_room(swings, cmd, t_stop) if moving else (1.0, 0)
        share = self._share(scale, free, cmd) if moving else None
        still = (0.0, 0.0, 0.0)
        yaw_ref = self._yaw_plan(cmd[2] if moving else 0.0, max(t_stop, 1) if moving else 0, share)
        c_ref_ext, _ = self._reference(cmd if moving else still, yaw_ref, gait.cycle, share=share)
        c_lin, a_lin, yaw = self._estimate(c_ref_ext[:S], yaw_ref)
        # footholds on the reference's path, from where the robot is (the reference may be ahead of it)
        c_feet = self._reference(cmd if moving else still, yaw_ref, gait.cycle, from_com=True, share=share)[0]
        pulls, centres, trust, final = self._footholds(swings, gait, c_feet, yaw_ref)
        boxes: list = []
        kept = trust <= DRIVE.trust_kept + 1e-9  # footholds from the last plan: an estimate that held
        more = self._swing_time(swings, centres, c_lin, yaw, boxes=boxes if self.plan is not None else None, kept=kept)
        if more:
            return None, more
        prob = self._problem(swings, centres, trust, pulls, yaw, c_lin, a_lin, c_ref_ext[:S], moving, t_stop)
        # (the planted joints' limits need no rows: the sectors are drawn inside them, spidercal validate proves it)
        prob.joints = boxes
        prob.rates = self._stance_rates(prob.planted, prob.feet, c_lin, yaw, prob.com_rel)
        if self.goal is not None and not moving:  # a move's end: its feet onto their places, unless balance needs
            prob.weights = {"foot": DRIVE.goal_foot_weight, "heading": balance.WEIGHTS["heading"] * DRIVE.goal_hold[1],
                            "pos": balance.WEIGHTS["pos"] * DRIVE.goal_hold[0]}
        elif final.any():  # … and the feet that land on theirs as the body gets there
            prob.foot_weight = np.where(final, DRIVE.goal_foot_weight, balance.WEIGHTS["foot"])
        dt = self.robot.dt
        prob.yaw_state = np.array([self.yaw_hist[0], self.yaw_hist[1],
                                   (self.yaw_hist[2] - 2 * self.yaw_hist[1] + self.yaw_hist[0]) / dt**2])
        rate = np.zeros(S)
        rate[1:-1] = (yaw_ref[2:] - yaw_ref[:-2]) / (2 * dt)
        prob.yaw_rate = rate
        prob.w_yaw = np.zeros(S)
        if moving and t_stop > 1:
            prob.w_yaw[1: t_stop + 1] = 1.0
        if abs(cmd[2]) < 1e-9:  # told not to turn: the heading is held, so it does not drift round
            held = self.yaw_hist[1] if self.ref_yaw is None else self.ref_yaw
            if not moving and self.goal is None:
                # a stop holds it harder: held as walking, the body swung a degree off it as it
                # stopped and crept back for a second after its feet were down
                prob.weights = dict(prob.weights, heading=balance.WEIGHTS["heading"] * DRIVE.stop_hold)
            if self.goal is not None:
                held = float(self.goal[2])
            prob.yaw_hold = np.full(S, held)
            prob.w_yaw = np.where(prob.w_yaw > 0, prob.w_yaw, 1.0)
        path = self._solve(prob, swings, DRIVE.rounds_first if self.plan is None else DRIVE.rounds)
        if path is None:
            return None, {}
        more = self._swing_time(swings, path.foothold, path.c, path.yaw, speed_use=DRIVE.swing_accept, com_rel=prob.com_rel)
        if more:
            return None, more  # a swing of the window would be too fast for its joints
        for j, sw in enumerate(swings):
            sw.foothold = path.foothold[j].copy()
        return Plan(o, path.c, path.a, path.yaw, c_ref_ext[:S], swings, cmd, prob.yaw_hold), {}

    def _estimate(self, c_ref: np.ndarray, yaw_ref: np.ndarray):
        """The CoM path and yaw the programme is linearised at: the last plan's, where it has one."""
        S = self.window.rows
        c_lin, a_lin, yaw = c_ref.copy(), np.zeros((S, 2)), yaw_ref.copy()
        prev = self.plan
        if prev is not None and prev.end > self.origin:
            row = prev.at(self.origin)
            seg_c, seg_a, seg_y = prev.c[row - 1:], prev.a[row - 1:], prev.yaw[row - 1:]
            n = min(len(seg_c), S)
            c_lin[:n], a_lin[:n], yaw[:n] = seg_c[:n], seg_a[:n], seg_y[:n]
            c_lin[n:], yaw[n:] = seg_c[-1], seg_y[-1]
        return c_lin, a_lin, yaw

    def _footholds(self, swings: list[Swing], gait: Gait, c_ref_ext: np.ndarray, yaw: np.ndarray):
        """For each swing of the window: where the gait would put it (``pulls``: the foot at its
        anchor at mid-stance, on the command's path), the centre of its trust region (where the
        last plan had it, else the pull), the trust radius, and whether it lands on its place at
        :attr:`target` (heading for a pose, it stands on there when the reference arrives)."""
        r = self.robot
        o = self.origin
        prev = self.plan
        # the last plan's footholds are where this one starts from — when it followed the same command
        # (for another, they were chosen for a path the body no longer takes)
        same = prev is not None and tuple(prev.command) == tuple(self.followed)
        kept = {(s.leg, s.lift): s.foothold for s in prev.swings if s.foothold is not None} if same else {}
        anchors = gait.anchor_array
        extra = len(c_ref_ext) - len(yaw)
        yaw_ext = np.concatenate([yaw, np.full(extra, yaw[-1])])
        pulls, centres, trust, finals = [], [], [], []
        arrive = self._arrival(c_ref_ext, yaw_ext)
        for s in swings:
            key = (s.leg, s.lift)
            stance = gait.cycle - gait.swing_of(LEGS[s.leg])
            final = s.foothold is None and s.land - o + stance // 2 + 1 >= arrive
            finals.append(final)
            if s.foothold is not None:  # settling: its neutral place
                pull = s.foothold
            elif final:  # heading for a pose, and standing on when the reference gets there: its place there
                pull = to_world(self.target, r.centres[s.leg][None])[0]
            else:
                m = min(s.land - o + stance // 2 + 1, len(c_ref_ext) - 1)
                c_mid = c_ref_ext[m] - turn(yaw_ext[m], r.com_stance)
                pull = to_world(np.array([*c_mid, yaw_ext[m]]), anchors[s.leg])
            # a settling foot's place is new (a moving plan's foothold for the same lift is not it), and only
            # a guess at where the body comes to rest: it may move further
            keep = key in kept and s.foothold is None
            pulls.append(pull)
            centres.append(kept[key] if keep else pull)
            trust.append(DRIVE.trust_kept if keep else DRIVE.trust_settle if s.foothold is not None else DRIVE.trust_new)
        return (np.array(pulls).reshape(-1, 2), np.array(centres).reshape(-1, 2), np.array(trust, dtype=float),
                np.array(finals, dtype=bool))

    def _arrival(self, c_ref_ext: np.ndarray, yaw_ext: np.ndarray) -> float:
        """The row (of the reference's path ``c_ref_ext`` and heading ``yaw_ext``) from which the
        reference stands on :attr:`target` (inf: it does not, or there is none)."""
        if self.target is None or not any(self.followed):
            return math.inf
        there = np.hypot(*(c_ref_ext - to_world(self.target, self.robot.com_stance)).T) < DRIVE.at_rest
        if self.followed[2]:
            turned = np.abs(yaw_ext - self.target[2]) < DRIVE.at_rest / self.envelope.rho
            there = turned if not (self.followed[0] or self.followed[1]) else there & turned
        hit = np.nonzero(there)[0]
        return float(hit[0]) if len(hit) else math.inf

    def _swing_time(self, swings: list[Swing], footholds: np.ndarray, c: np.ndarray, yaw: np.ndarray,
                    speed_use: float | None = None, boxes: list | None = None, kept=None,
                    com_rel: np.ndarray | None = None) -> dict:
        """Ticks more each swing needs for its joints, at the footholds and the body path given.

        Each joint by the cruise law between its stance's speeds at lift-off and touchdown
        (:func:`~.timelaw.cruise_ramp`, within SWING_BUDGET of its acceleration and jerk); its
        peak within ``speed_use`` of the joint's top speed (DRIVE.swing_speed when planning). With
        ``boxes``, the joint boxes that keep each swing's ends within what its timing allows
        are added to it (:class:`~.balance.JointBox`), for the programme.
        """
        from .swing import SWING_BUDGET
        from .timelaw import cruise_ramp

        r = self.robot
        o = self.origin
        dt = r.dt
        S = len(c)
        use = DRIVE.swing_speed if speed_use is None else speed_use
        out = {}
        where = (self.feet + self.roll).copy()  # where each leg lifts from: its foot now, or its last landing
        eps = 1e-3
        # every swing of the window at once: its leg, the rows of its lift-off and touchdown (the two
        # ticks of each), and the feet there (where it lifts from, where it lands)
        todo, rows, ends = [], [], []
        for j, s in enumerate(swings):
            F0, F1 = where[s.leg].copy(), np.asarray(footholds[j], dtype=float)
            where[s.leg] = F1
            rw = [s.lift - o, s.lift - o + 1, s.land - o + 1, s.land - o + 2]
            if max(rw) < S and min(rw) >= 0:
                todo.append(j)
                rows.append(rw)
                ends.append([F0, F0, F1, F1])
        if not todo:
            return out
        legs = np.array([swings[j].leg for j in todo])
        rows = np.array(rows)  # (M, 4)
        rel = np.broadcast_to(self.com_rel, rows.shape + (2,)) if com_rel is None else com_rel[rows]
        pose = np.concatenate([c[rows] - turn(yaw[rows], rel), yaw[rows][..., None]], axis=-1)
        fb = to_body(pose, np.array(ends))
        pts = np.stack([fb[..., 0], np.full(fb.shape[:-1], -r.height), fb[..., 1]], axis=-1)  # (M, 4, 3)
        probe = np.concatenate([pts, pts[:, 1:3] + [eps, 0, 0], pts[:, 1:3] + [0, 0, eps]], axis=1)  # ∂θ/∂fb at lift and touchdown
        M = len(todo)
        feet = np.repeat(r.neutral.feet[None, None], M, axis=0).repeat(probe.shape[1], axis=1)  # the other legs: standing
        feet[np.arange(M), :, legs] = probe
        th_all, ok = r.ik(feet)
        th_all, ok = th_all[np.arange(M), :, legs], ok[np.arange(M), :, legs]  # (M, 8, 3), (M, 8)
        th = th_all[:, :4]
        v0, v1 = (th[:, 1] - th[:, 0]) / dt, (th[:, 3] - th[:, 2]) / dt
        air0 = np.array([swings[j].land - swings[j].lift - 1 for j in todo])
        n = air0[:, None] + np.arange(16)  # (M, 16) the air ticks tried
        T = (n + 1)[..., None] * dt
        _, vc = cruise_ramp((th[:, 2] - th[:, 1])[:, None], v0[:, None], v1[:, None], T,
                            SWING_BUDGET * r.cal.max_accel[legs][:, None], SWING_BUDGET * r.cal.max_jerk[legs][:, None])
        peak = np.maximum(np.abs(vc), np.maximum(np.abs(v0), np.abs(v1))[:, None])  # (M, 16, 3)
        top = r.cal.max_speed[legs]  # (M, 3)
        fine = np.all(peak <= use * top[:, None], axis=2)  # (M, 16)
        for m, j in enumerate(todo):
            if not ok[m].all():
                continue  # the programme's sector rows and the checks say why
            i = legs[m]
            first = int(np.argmax(fine[m])) if fine[m].any() else n.shape[1] - 1
            if first > 0:
                out[(i, j)] = int(first)
            elif boxes is not None and (kept is None or kept[j]):
                # how far each end's joints may still move: the cruise speed moves by about
                # Δθ/((1 − ρ)·T) for an end moved by Δθ
                room = np.clip((DRIVE.swing_accept * top[m] - peak[m, 0]) * 0.7 * T[m, 0, 0], 0.02, 0.3)
                for k, row in ((0, rows[m, 1]), (1, rows[m, 2])):
                    if row <= 1 and k == 0:
                        continue  # lift-off now: its pose is fixed already
                    grad = np.stack([(th_all[m, 4 + k] - th[m, 1 + k]) / eps, (th_all[m, 6 + k] - th[m, 1 + k]) / eps], axis=-1)
                    boxes.append(balance.JointBox(np.array([row]), np.array([i]), th[m, 1 + k][None], grad[None],
                                                  (th[m, 1 + k] - room)[None], (th[m, 1 + k] + room)[None], f"{LEGS[i]} swing"))
        return out

    def _stance_rates(self, planted, feet, c_lin, yaw, com_rel) -> list:
        """Speed rows for the planted legs' joints where the estimate turns one at more than
        DRIVE.rate_near of its top speed (every other tick): the body's way past a foot near full reach
        turns its knee fast."""
        r = self.robot
        S = len(c_lin)
        pose = np.concatenate([c_lin - turn(yaw, com_rel), yaw[:, None]], axis=1)
        fb = to_body(pose[:, None, :], feet)
        pts = np.stack([fb[..., 0], np.full(fb.shape[:-1], -r.height), fb[..., 1]], axis=-1)
        th, ok = r.ik(pts)
        rate = np.zeros_like(th)
        rate[1:-1] = (th[2:] - th[:-2]) / (2 * r.dt)
        both = planted & np.roll(planted, 1, axis=0) & np.roll(planted, -1, axis=0) & ok
        both[:2] = both[-1:] = False
        idx = np.arange(2, S - 1, 2)
        near = (np.abs(rate[idx]) > DRIVE.rate_near * r.cal.max_speed).any(axis=-1) & both[idx]
        kk, legs = np.nonzero(near)
        if not len(kk):
            return []
        rows = idx[kk]
        eps = 1e-3
        p0 = pts[rows, legs]
        probe = np.concatenate([p0, p0 + [eps, 0, 0], p0 + [0, 0, eps]])
        th2, _ = r.ik(np.repeat(probe[:, None, :], 4, axis=1))
        M = len(rows)
        t0 = th2[:M][np.arange(M), legs]
        tx = th2[M:2 * M][np.arange(M), legs]
        tz = th2[2 * M:][np.arange(M), legs]
        grad = np.stack([(tx - t0) / eps, (tz - t0) / eps], axis=-1)
        return [balance.JointRate(rows, legs, grad, DRIVE.stance_speed * r.cal.max_speed[legs])]

    def _problem(self, swings, centres, trust, pulls, yaw, c_lin, a_lin, c_ref, moving, t_stop) -> balance.Problem:
        r = self.robot
        o = self.origin
        S = self.window.rows
        planted = np.ones((S, 4), dtype=bool)
        feet = np.repeat((self.feet + self.roll)[None], S, axis=0)
        var = -np.ones((S, 4), dtype=int)
        for j, s in enumerate(swings):
            a, b = s.lift - o + 1, s.land - o + 1  # rows
            planted[a + 1: b, s.leg] = False
            feet[b:, s.leg] = centres[j]
            var[b:, s.leg] = j
        w_vel = np.zeros(S)
        w_pos = np.zeros(S)
        if moving and t_stop > 1:
            w_vel[1: t_stop + 1] = 1.0
            w_pos[1: t_stop + 1] = 1.0
        elif self.goal is None and not moving:
            # a stop: come to rest where the body's way ends — drawn back to where the stop began (or
            # to where the CoM stood at each plan of it), the body crept for a second or more
            w_vel[1:] = 1.0
        else:
            w_pos[1:] = 1.0  # standing: stay where the reference (the current CoM) is
        com_rel = self._com_model(planted, feet, swings, c_lin, yaw)
        # a foot planted before the window keeps the room it has, if that is less — stopping, on the
        # way the last plan takes the body until the foot lifts: a body still moving carries the foot
        # nearer its sector's edge for a few ticks, as the last plan allowed (from the room now alone,
        # a stop that stepped its feet found no window after its first step: 0.05 cm short at tick 1).
        # Walking, and stopping at a pose, the room now (the walks measured faster so)
        pose = np.array([*(self.state[1] - turn(self.yaw_hist[1], com_rel[1])), self.yaw_hist[1]])
        room_now = r.sector_set.room(to_body(pose, self.feet + self.roll)[None])[0]
        if not moving and self.goal is None:
            way = np.concatenate([c_lin - turn(yaw, com_rel), yaw[:, None]], axis=1)
            room = r.sector_set.room(to_body(way[:, None, :], self.feet + self.roll))  # (S, 4)
            until = np.full(4, S)
            for s in reversed(swings):
                until[s.leg] = max(s.lift - o + 1, 2)
            room_now = np.minimum(room_now, [room[1: until[i] + 1, i].min() for i in range(4)])
        old = np.clip(room_now - 0.02, 0.0, DRIVE.old_erosion if self.settling else DRIVE.erosion)
        return balance.Problem(old_erosion=old,
            window=self.window, origin=o, state=self.state.copy(), planted=planted, feet=feet, foot_var=var,
            foothold=centres, trust=trust, pull=pulls, yaw=yaw, com_rel=com_rel,
            height=np.full(S, r.com_height), c_lin=c_lin, a_lin=a_lin, c_ref=c_ref, w_pos=w_pos, w_vel=w_vel,
            sectors=r.sector_set, margin=r.margin + DRIVE.margin_buffer, erosion=DRIVE.erosion, accel=r.body_accel * 0.95,
            jerk=r.body_jerk * 0.95,
        )

    def _com_model(self, planted, feet, swings, c_lin, yaw) -> np.ndarray:
        """(S, 2) the whole robot's CoM in the body frame over the window, at the estimate: planted
        feet where they stand, a swinging foot between its two footholds (seen from the body), lifted
        by eq. (3.1) — close enough for the legs' share of the mass (the ticks find it exactly)."""
        r = self.robot
        if not r.has_masses:
            return np.broadcast_to(r.com_stance, (len(c_lin), 2)).copy()
        o = self.origin
        S = len(c_lin)
        com_rel = np.broadcast_to(self.com_rel, (S, 2))
        for _round in range(2):
            pose = np.concatenate([c_lin - turn(yaw, com_rel), yaw[:, None]], axis=1)
            fb = to_body(pose[:, None, :], feet)
            y = np.full((S, 4), -r.height)
            for s in swings:
                a, b = s.lift - o + 1, s.land - o + 1
                if b <= 0 or a >= S - 1:
                    continue
                rows = np.arange(max(a + 1, 0), min(b, S))
                if not len(rows):
                    continue
                frac = (rows - a) / max(b - a, 1)
                start = fb[max(min(a, S - 1), 0), s.leg]
                end = fb[min(b, S - 1), s.leg]
                fb[rows, s.leg] = start + (end - start) * frac[:, None]
                y[rows, s.leg] += (1.0 - (2.0 * frac - 1.0) ** 2) * r.step_height
            theta, ok = r.ik(np.stack([fb[..., 0], y, fb[..., 1]], axis=-1))
            theta = np.where(ok[..., None], theta, r.neutral.theta)
            com_rel = r.com(theta)[:, [0, 2]]
        return com_rel

    def _solve(self, prob: balance.Problem, swings: list[Swing], rounds: int) -> balance.Path | None:
        """Rounds of the programme, each linearised at the last answer, until one passes the
        exact check of its whole window."""
        r = self.robot
        S = self.window.rows
        for n in range(rounds):
            started = time.perf_counter()
            path = balance.solve(prob)
            self.stats.qp_seconds.append(time.perf_counter() - started)
            self.stats.rounds += 1
            if path is None and n == 0 and (prob.trust < DRIVE.trust_new).any():
                # footholds kept from the last plan (DRIVE.trust_kept of it) that this one cannot balance on: as
                # far as new ones may move, once — the exact check below says whether the answer holds
                # (an arc's plans failed step after step by a centimetre or two of trust, 25 fallbacks in 10 s)
                prob.trust = np.maximum(prob.trust, DRIVE.trust_new)
                path = balance.solve(prob)
                self.stats.rounds += 1
                self.stats.widened += 1
            if path is None:
                return None
            feet = prob.feet.copy()
            for j, s in enumerate(swings):
                feet[s.land - prob.origin + 1:, s.leg] = path.foothold[j]
            rows = slice(2, S)
            cm, zm = balance.exact_margins(feet[rows], prob.planted[rows], path.c[rows], path.a[rows], prob.height[rows])
            # where the legs put the CoM on this path (the estimate's may be centimetres away)
            com_rel = self._com_model(prob.planted, feet, swings, path.c, path.yaw)
            body = path.c - turn(path.yaw, com_rel)
            pose = np.concatenate([body, path.yaw[:, None]], axis=1)
            fb = to_body(pose[:, None, :], feet)
            room = np.where(prob.planted, r.sector_set.room(fb), np.inf)[rows]
            need = r.margin + DRIVE.exact_spare
            if cm.min() >= need and zm.min() >= need and room.min() >= DRIVE.room_spare:
                self.stats.plans += 1
                return path
            # again, linearised at this answer, the footholds' freedom halved
            prob.c_lin, prob.a_lin, prob.yaw = path.c, path.a, path.yaw
            prob.com_rel = com_rel
            prob.foothold = path.foothold.copy()
            prob.feet = feet
            prob.trust = prob.trust * 0.5
            prob.keep_all = True
        return None

    # --- making ticks ----------------------------------------------------------------
    def _hold(self) -> None:
        """Idle: the next tick is the last one again, a period later (the robot stands still on
        four feet, so its ZMP is its CoM, already checked inside the polygon). Planning a still
        window would cost a programme per step and hold a new command back until its end."""
        last = self.last_tick
        k = self.origin + 1
        tick = dataclasses.replace(last, k=k, t=k * self.robot.dt, phase="stand", zmp=last.com.copy(),
                                   zmp_margin=last.margin, compute_ms=0.0)
        self.queue.append(tick)
        self.history.push(last.q[None], last.com[None])
        self.theta_hist = np.concatenate([self.theta_hist, last.theta[None]])[-3:]
        self.state = np.array([self.state[1], self.state[1], [0.0, 0.0]])
        self.yaw_hist = np.repeat(self.yaw_hist[1], 3)
        self.ref_v = np.zeros(3)
        self.ticks_made += 1
        self.origin = k

    def _stand_ticks(self, n: int) -> None:
        """Ticks of standing still where the robot is (nothing planned, or nothing left to do)."""
        k0 = self.origin
        c0 = self.state[1]
        S = n + 3
        plan = Plan(k0, np.repeat(c0[None], S, axis=0), np.zeros((S, 2)), np.repeat(self.yaw_hist[1], S),
                    np.repeat(c0[None], S, axis=0), [], (0.0, 0.0, 0.0))
        ticks, after = self._make_ticks(plan, k0 + n)
        for t in ticks:
            t.phase = "stand"
        keep = self.plan
        self._commit(ticks, after, plan)
        self.plan = keep if keep is not None and keep.end > self.origin else plan
        self.state = np.array([c0, c0, [0.0, 0.0]])
        self.ref_v = np.zeros(3)

    def _make_ticks(self, plan: Plan, end: int):
        """The ticks origin + 1 … end of ``plan``, checked (:class:`Refused` at the first that
        fails); returns them and what the engine's state becomes (nothing changes here)."""
        r = self.robot
        o = self.origin
        ks = np.arange(o + 1, end + 1)
        T = len(ks)
        rows = np.array([plan.at(k) for k in ks])
        c = plan.c[rows]
        a = plan.a[rows]
        yaw = plan.yaw[rows]
        swing = next((s for s in plan.swings if s.lift >= o and s.lift < end), None)
        planted = np.ones((T, 4), dtype=bool)
        if swing is not None:
            planted[(ks > swing.lift) & (ks < swing.land), swing.leg] = False
        # contact points: planted feet where they stand (rolling), the landing foot from its touchdown
        base = np.repeat(self.feet[None], T, axis=0)
        roll0 = np.repeat(self.roll[None], T, axis=0)
        if swing is not None:
            base[ks >= swing.land, swing.leg] = swing.foothold
            roll0[ks >= swing.land, swing.leg] = 0.0
        com_rel = np.repeat(self.com_rel[None], T, axis=0)
        theta = np.repeat(self.theta_hist[-1][None], T, axis=0)
        roll = roll0.copy()
        for _round in range(3):
            body = np.concatenate([c - turn(yaw, com_rel), yaw[:, None]], axis=1)
            fb = to_body(body[:, None, :], base + roll)
            th, _ = r.ik(np.stack([fb[..., 0], np.full((T, 4), -r.height), fb[..., 1]], axis=-1))
            theta = np.where(planted[..., None], th, theta)
            if swing is not None:
                air = ~planted[:, swing.leg]
                theta[air, swing.leg] = self._swing(plan, swing, ks, theta, body, com_rel)
            roll = self._roll(theta, body, planted, roll0, ks, swing)
            com_rel = r.com(theta)[:, [0, 2]]
        body = np.concatenate([c - turn(yaw, com_rel), yaw[:, None]], axis=1)
        feet = r.fk(theta)
        feet_world = to_world(body[:, None, :], feet[..., [0, 2]])
        tips_world = np.where(planted[..., None], base + roll, feet_world)
        com3 = r.com(theta)
        com = to_world(body, com3[:, [0, 2]])
        height = r.height + com3[:, 1]
        zmp = c - (height / G)[:, None] * a
        # loads: the planted feet carry the weight, its centre at the ZMP; each servo aims past its sag
        weights = self._load_weights(ks, planted, plan, swing)
        ld = loads.tick_loads(self.profile, r, theta, body, tips_world, planted, weights, zmp, a,
                              np.concatenate([self.theta_hist, theta]), r.dt)
        fade = loads.smoothstep(np.clip((self.ticks_made + np.arange(1, T + 1)) * r.dt / loads.SAG_FADE, 0.0, 1.0))
        sag = ld.sag * fade[:, None, None]  # the sag's aim-off comes in over SAG_FADE from the start, as a walk's
        # the aim past the sag never takes a servo past its limit (where the leg stands at a
        # limit — a sector's edge is joint 1's — it is sent to the limit and gives a little)
        q = np.clip(r.q(theta) - sag, r.cal.lower, r.cal.upper)
        sag = r.q(theta) - q
        us = r.cal.us(q)
        margin, zmp_margin = balance.exact_margins(tips_world, planted, com, a, height)
        labels = self._labels(ks, plan, swing)
        ticks = [Tick(int(ks[j]), float(ks[j] * r.dt), labels[j], body[j], planted[j], feet[j], tips_world[j], theta[j],
                      q[j], us[j], sag[j], com[j], zmp[j], float(height[j]), float(margin[j]), float(zmp_margin[j]),
                      ld.need[j], plan.command) for j in range(T)]
        history = copy.deepcopy(self.history)
        checks.check_ticks(r, ticks, history, r.gate, loads_strict=self.strict_loads)
        after = {"end": end, "theta": theta, "com_rel": com_rel[-1], "roll": roll[-1], "swing": swing, "history": history}
        return ticks, after

    def _commit(self, ticks: list[Tick], after: dict, plan: Plan) -> None:
        """Take a step's ticks: queue them, and move the engine's state to their end."""
        r = self.robot
        self.plan = plan
        self.resting = not any(s.lift >= self.origin for s in plan.swings)
        self.queue.extend(ticks)
        end, theta, swing = after["end"], after["theta"], after["swing"]
        self.history = after["history"]
        self.ticks_made += len(ticks)
        self.theta_hist = np.concatenate([self.theta_hist, theta])[-3:]
        self.com_rel = after["com_rel"]
        self.roll = after["roll"]
        if swing is not None and swing.land <= end:
            if self.goal is None or not any(plan.command):  # stopping at a pose, only a stop's step is onto its place
                self.to_settle.discard(swing.leg)
            self.feet[swing.leg] = swing.foothold
            self.roll[swing.leg] = 0.0
            self.landed[swing.leg] = swing.land
            self.last_leg = swing.leg
            self.swing_count[swing.leg] += 1
            self.steps += 1
        e = plan.at(end)
        last = len(plan.c) - 1
        nxt = min(e + 1, last)
        self.state = np.array([plan.c[e - 1], plan.c[e], plan.a[e]])
        self.yaw_hist = np.array([plan.yaw[e - 1], plan.yaw[e], plan.yaw[nxt]])
        dt = r.dt
        v_world = (plan.c_ref[nxt] - plan.c_ref[e - 1]) / ((nxt - e + 1) * dt)
        yaw_e = float(plan.yaw[e])
        v_body = turn(-yaw_e, v_world)
        self.ref_v = np.array([v_body[0], v_body[1], (plan.yaw[nxt] - plan.yaw[e - 1]) / ((nxt - e + 1) * dt)])
        # the reference moves on at the command; a robot that fell behind (or stands) takes it up where it is
        self.ref_c = plan.c_ref[e].copy()
        if np.linalg.norm(self.ref_c - self.state[1]) > DRIVE.reanchor or not plan.swings:
            self.ref_c = None
        hold = plan.yaw_hold
        self.ref_yaw = float(hold[e]) if hold is not None else None
        if self.ref_yaw is not None and abs(self.ref_yaw - self.yaw_hist[1]) > DRIVE.reanchor_yaw:
            self.ref_yaw = None
        self.origin = end

    def _swing(self, plan: Plan, swing: Swing, ks: np.ndarray, theta: np.ndarray, body: np.ndarray,
               com_rel: np.ndarray) -> np.ndarray:
        """θ (air ticks, 3) of the committed swing, from the leg's last three planted ticks to its
        first three after touchdown (the two after the step from the plan's path)."""
        r = self.robot
        i = swing.leg
        hist = np.concatenate([self.theta_hist[:, i], theta[:, i]])  # ticks o − 2 … end
        k0 = self.origin - 2
        before = hist[swing.lift - 2 - k0: swing.lift + 1 - k0]
        land_row = swing.land - k0
        after = [hist[land_row]] if land_row < len(hist) else []
        # the two ticks after the touchdown: the planned body there (the CoM where the legs put it
        # at the touchdown), the foot on its foothold
        rel = com_rel[min(swing.land - (self.origin + 1), len(com_rel) - 1)]
        rows = np.minimum([plan.at(swing.land + 1), plan.at(swing.land + 2)], len(plan.c) - 1)
        y = plan.yaw[rows]
        pose = np.concatenate([plan.c[rows] - turn(y, rel), y[:, None]], axis=1)
        fb = to_body(pose, swing.foothold)
        th, _ = r.ik(np.repeat(np.stack([fb[:, 0], np.full(2, -r.height), fb[:, 1]], axis=-1)[:, None, :], 4, axis=1))
        after = np.array((after + list(th[:, i]))[:3])
        a_row = swing.lift - (self.origin + 1)
        b_row = swing.land - (self.origin + 1)
        bodies = body[max(a_row, 0): b_row + 1]
        if a_row < 0:  # lift-off at the origin itself: its pose is the last tick's
            prev = self.last_tick.body if self.last_tick is not None else body[0]
            bodies = np.concatenate([prev[None], bodies])
        return swing_joints(r, i, before, after, bodies)

    def _roll(self, theta, body, planted, roll0, ks, swing) -> np.ndarray:
        """How far each planted tip has rolled since it touched down (world, cm): the ball turns
        with the tibia about joints 2 and 3's axis by Δ(θ2 + θ3), its centre moving ``r·Δφ``
        along the leg's horizontal radial direction."""
        r = self.robot
        if r.ball <= 0:
            return roll0
        phi = theta[..., 1] + theta[..., 2]
        prev_phi = self.theta_hist[-1][:, 1] + self.theta_hist[-1][:, 2]
        dphi = np.diff(np.concatenate([prev_phi[None], phi]), axis=0)
        radial = np.stack([np.sin(theta[..., 0]), np.cos(theta[..., 0])], axis=-1)
        world = turn(body[:, 2:3], radial)
        step = r.ball * dphi[..., None] * world
        step = np.where(planted[..., None], step, 0.0)
        if swing is not None:  # the landing tick starts a new stance: nothing has rolled yet
            step[ks == swing.land, swing.leg] = 0.0
        acc = np.cumsum(step, axis=0)
        out = roll0 + acc
        if swing is not None:
            after = ks >= swing.land
            if after.any():
                first = int(np.argmax(after))
                out[after, swing.leg] = acc[after, swing.leg] - acc[first, swing.leg]
        return out

    def _load_weights(self, ks, planted, plan: Plan, swing: Swing | None) -> np.ndarray:
        """(T, 4) each planted foot's share weight: fading in over :data:`~.loads.LOAD_RAMP` after touchdown and
        out before lift-off (the plan's next lift of that leg), 1 in mid-stance."""
        dt = self.robot.dt
        landed = np.repeat(self.landed[None], len(ks), axis=0).astype(float)
        if swing is not None:
            landed[ks >= swing.land, swing.leg] = swing.land
        nxt = np.full((len(ks), 4), np.inf)
        for s in plan.swings:
            if s.lift >= self.origin:
                m = (ks <= s.lift) & ~np.isfinite(nxt[:, s.leg])
                nxt[m, s.leg] = s.lift
        since = (ks[:, None] - landed) * dt
        until = (nxt - ks[:, None]) * dt
        up = np.where(self.landed[None] < -10**5, 1.0, loads.smoothstep(np.clip(since / loads.LOAD_RAMP, 0.0, 1.0)))
        if swing is not None:
            up[ks >= swing.land, swing.leg] = loads.smoothstep(np.clip(since[ks >= swing.land, swing.leg] / loads.LOAD_RAMP, 0.0, 1.0))
        down = np.where(np.isfinite(until), loads.smoothstep(np.clip(until / loads.LOAD_RAMP, 0.0, 1.0)), 1.0)
        return np.where(planted, np.maximum(np.minimum(up, down), loads.LEAST_WEIGHT), 0.0)

    def _labels(self, ks, plan: Plan, swing: Swing | None) -> list[str]:
        out = []
        for k in ks:
            if swing is not None and swing.lift < k < swing.land:
                out.append(f"step {self.swing_count[swing.leg] + 1} swing {LEGS[swing.leg]}")
            elif swing is None and plan.swings == []:
                out.append("stand")
            else:
                out.append("walk")
        return out
