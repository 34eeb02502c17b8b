"""From a plan to control ticks: trajectories, IK, the calibration chain, checks (the trace: :mod:`.trace`).

Every phase of a :class:`~.static.Plan` becomes a smooth motion sampled at
``gait.rate_hz``:

- a **shift** moves the body (all feet down) from its start pose to its end pose;
- a **swing** carries one foot in a straight line (seen from above) from where it
  stood to its new foothold, at height ``y = −H + (1 − (2t − 1)²)·h`` (eq. 3.1).

Both use a smoothstep in time (zero speed at the ends). A phase lasts just long
enough that no joint turns faster than ``servo.max_speed`` (found by sampling
the phase finely in joint space), and a phase that moves nothing gets no ticks.
IK runs once per leg over the whole walk (numpy), then the calibration chain
gives q and µs. Before anything moves, every tick is checked: every foot
reachable, every q within its limits, every joint's change per tick within
``max_speed / rate_hz`` — else :class:`~spidercal.errors.Refused`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import Refused
from ..kinematics import JOINTS, LEGS
from ..profile.model import Profile
from .static import Phase, Plan
from .stability import support_margin

SAMPLES_PER_PHASE = 64  # for finding each phase's fastest joint
SPEED_HEADROOM = 1.02  # 2 % below max_speed, for the sampling


def _smooth(s: np.ndarray) -> np.ndarray:
    return s * s * (3.0 - 2.0 * s)


@dataclass
class Ticks:
    """The whole walk, tick by tick. Arrays have a leading tick axis ``T``."""

    t: np.ndarray  # (T,) s from the start of the walk
    phase: list[str]  # (T,) phase label
    body: np.ndarray  # (T, 3) world x, z, yaw
    stance: list[list[str]]  # (T,) legs on the ground
    feet: np.ndarray  # (T, 4, 3) body frame, legs in LEGS order
    theta: np.ndarray  # (T, 4, 3)
    q: np.ndarray  # (T, 4, 3)
    us: np.ndarray  # (T, 4, 3)
    margin: np.ndarray  # (T,) CoM margin over the support polygon, cm
    durations: list[float] = field(default_factory=list)  # per phase, s
    com: np.ndarray | None = None  # (T, 2) the robot's CoM ground point, world
    zmp: np.ndarray | None = None  # (T, 2) its zero-moment point (SPEC §6), world
    zmp_margin: np.ndarray | None = None  # (T,) the ZMP's margin over the support polygon, cm
    sag: np.ndarray | None = None  # (T, 4, 3) rad each servo gives under its load: theta = offset + q + sag
    torque_need: np.ndarray | None = None  # (T, 4, 3) share of its stall torque each servo needs

    @property
    def max_sag(self) -> float | None:
        """The largest aim-off of any servo, rad."""
        return float(np.max(np.abs(self.sag))) if self.sag is not None and self.sag.size else None

    @property
    def max_torque_share(self) -> float | None:
        """The largest share of its stall torque any servo needs (load and back-EMF; above 1 it lags)."""
        return float(np.max(self.torque_need)) if self.torque_need is not None and self.torque_need.size else None

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    @property
    def min_margin(self) -> float | None:
        """The smallest margin while a foot is in the air (three feet down), cm."""
        lifted = [m for m, st in zip(self.margin, self.stance) if len(st) == 3]
        return float(min(lifted)) if lifted else None

    @property
    def min_zmp_margin(self) -> float | None:
        """The ZMP's smallest margin over the planted feet, on any tick, cm."""
        if self.zmp_margin is None or not len(self.zmp_margin):
            return None
        return float(np.min(self.zmp_margin))

    @property
    def max_body_accel(self) -> float | None:
        """The CoM's largest horizontal acceleration, cm/s²."""
        if self.com is None or len(self.com) < 2:
            return None
        from .zmp import accel

        dt = float(self.t[1] - self.t[0])
        return float(np.max(np.linalg.norm(accel(np.concatenate([self.com[:1], self.com]), dt)[1:], axis=1)))


def _phase_samples(profile: Profile, phase: Phase, s: np.ndarray):
    """Body poses (S, 3) and feet in the body frame (S, 4, 3) at phase fractions ``s``."""
    H = float(profile.body.height)
    h = float(profile.gait.step_height)
    e = _smooth(s)
    b0, b1 = phase.body_start, phase.body_end
    body = np.stack([b0.x + (b1.x - b0.x) * e, b0.z + (b1.z - b0.z) * e, b0.yaw + (b1.yaw - b0.yaw) * e], axis=-1)
    feet = np.empty((len(s), 4, 3))
    for i, leg in enumerate(LEGS):
        start, end = phase.feet_start[leg], phase.feet_end[leg]
        world = start[None, :] + (end - start)[None, :] * e[:, None]
        lift = np.zeros(len(s))
        if phase.kind == "swing" and leg == phase.leg:
            lift = (1.0 - (2.0 * s - 1.0) ** 2) * h  # eq. (3.1), over the phase's own time
        # world → body frame (seen from above), per sample
        c, sn = np.cos(body[:, 2]), np.sin(body[:, 2])
        dx, dz = world[:, 0] - body[:, 0], world[:, 1] - body[:, 1]
        feet[:, i, 0] = c * dx - sn * dz
        feet[:, i, 2] = sn * dx + c * dz
        feet[:, i, 1] = -H + lift
    return body, feet


def _joint_angles(profile: Profile, feet: np.ndarray, label) -> np.ndarray:
    """θ (T, 4, 3) for feet (T, 4, 3); Refused naming the first unreachable tick."""
    from ..stance import foot_angles

    return foot_angles(profile, feet, label)


def _margin(profile: Profile, body: np.ndarray, feet_world: dict[str, np.ndarray], stance: list[str], com=None) -> float:
    if com is None:
        from .static import stance_com

        com = stance_com(profile)
    c, s = math.cos(body[2]), math.sin(body[2])
    com_w = np.array([body[0] + c * com[0] + s * com[1], body[1] - s * com[0] + c * com[1]])
    pts = np.array([feet_world[leg] for leg in stance])
    if len(pts) == 3:
        return float(support_margin(pts, com_w))
    # four feet: the convex quadrilateral, corners ordered around its centroid; the
    # margin is the smallest signed distance to its edges (positive inside)
    centre = pts.mean(axis=0)
    quad = pts[np.argsort(np.arctan2(pts[:, 1] - centre[1], pts[:, 0] - centre[0]))]
    edges = np.roll(quad, -1, axis=0) - quad
    rel = com_w - quad
    lengths = np.linalg.norm(edges, axis=1)
    return float(np.min((edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]) / lengths))


def build_ticks(profile: Profile, plan: Plan) -> Ticks:
    """Every control tick of the walk, checked. Refused (nothing moved) if any tick fails."""
    cal = profile.calibration()
    rate = float(profile.gait.rate_hz)
    bodies, feet_all, labels, stances, margins, times, durations = [], [], [], [], [], [], []
    t_now = 0.0
    fine = np.linspace(0.0, 1.0, SAMPLES_PER_PHASE + 1)
    from .static import stance_com

    com_body = stance_com(profile)
    for phase in plan.phases:
        body_f, feet_f = _phase_samples(profile, phase, fine)
        theta_f = _joint_angles(profile, feet_f, lambda i, p=phase: p.label)
        # the fastest joint sets the phase's length
        rate_per_s = np.abs(np.diff(theta_f, axis=0)) * SAMPLES_PER_PHASE  # rad per unit phase
        need = float(np.max(rate_per_s / cal.max_speed)) * SPEED_HEADROOM if len(rate_per_s) else 0.0
        ticks = math.ceil(need * rate - 1e-9)
        durations.append(ticks / rate)
        if ticks == 0:
            continue  # nothing moves: no idle ticks
        s = np.arange(1, ticks + 1) / ticks
        body_t, feet_t = _phase_samples(profile, phase, s)
        stance = [leg for leg in LEGS if not (phase.kind == "swing" and leg == phase.leg)]
        for k in range(ticks):
            t_now += 1.0 / rate
            times.append(t_now)
            labels.append(phase.label)
            stances.append(stance)
            # feet on the ground are where the plan put them (world)
            world = {leg: phase.feet_start[leg] for leg in stance}
            margins.append(_margin(profile, body_t[k], world, stance, com_body))
        bodies.append(body_t)
        feet_all.append(feet_t)
    if not bodies:
        empty = np.zeros((0, 4, 3))
        return Ticks(np.zeros(0), [], np.zeros((0, 3)), [], empty, empty, empty, empty, np.zeros(0), durations)
    body = np.concatenate(bodies)
    feet = np.concatenate(feet_all)
    theta = _joint_angles(profile, feet, lambda i: f"tick {i} ({labels[i]})")
    q = cal.q(theta)
    us = cal.us(q)
    ticks = Ticks(np.array(times), labels, body, stances, feet, theta, q, us, np.array(margins), durations)
    check_ticks(profile, ticks)
    return ticks


def check_ticks(profile: Profile, ticks: Ticks, start_q: np.ndarray | None = None) -> None:
    """Every q within its limits, every pulse within the controller, every step within max_speed."""
    cal = profile.calibration()
    rate = float(profile.gait.rate_hz)
    lo_us, hi_us = profile.controller.pulse_range
    names = [[f"{leg}.{j}" for j in JOINTS] for leg in LEGS]
    below = ticks.q < cal.lower - 1e-9
    above = ticks.q > cal.upper + 1e-9
    if below.any() or above.any():
        t, i, j = np.argwhere(below | above)[0]
        side = "negative_limit" if below[t, i, j] else "positive_limit"
        raise Refused(f"{ticks.phase[t]}: {names[i][j]} q {ticks.q[t, i, j]:+.4f} rad passes its {side}; nothing moved")
    out = (ticks.us < lo_us - 1e-6) | (ticks.us > hi_us + 1e-6)
    if out.any():
        t, i, j = np.argwhere(out)[0]
        raise Refused(f"{ticks.phase[t]}: {names[i][j]} needs {ticks.us[t, i, j]:.0f} µs, outside the controller's {lo_us:g}–{hi_us:g} µs; nothing moved")
    q = ticks.q if start_q is None else np.concatenate([start_q[None], ticks.q])
    if len(q) > 1:
        step = np.abs(np.diff(q, axis=0)) * rate
        fast = step > cal.max_speed * (1 + 1e-9)
        if fast.any():
            t, i, j = np.argwhere(fast)[0]
            raise Refused(f"{ticks.phase[t]}: {names[i][j]} would turn {step[t, i, j]:.2f} rad/s, above its {cal.max_speed[i, j]:g}; nothing moved")


def stance_q(profile: Profile) -> np.ndarray:
    """q (4, 3) of the neutral stance: every foot at its sector centre on the ground."""
    from ..stance import neutral_stance

    return neutral_stance(profile).q

