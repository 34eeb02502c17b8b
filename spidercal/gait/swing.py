"""A leg in the air: its joints from lift-off to touchdown.

A swing runs in joint space, each joint by the cruise law (:func:`~.timelaw.cruise`): it
leaves the stance at the stance's own speed, blends into a cruise and blends into the
next stance's speed, so nothing jumps and the foot lifts and lands at rest in the
world — and a joint at its top speed spends the swing cruising, which is what makes a
swing short. The lift is the hip pitch's: tilting the femur raises the whole leg, where
raising the foot at a fixed reach would bend the knee, the joint that bounds the
swing's time; the knee shares it only where the femur alone would pass its limit
(:data:`LIFT_MIX`). The foot's height follows eq. (3.1)'s arch along the foot's way
(:func:`arch`), clearing ``step_height`` in the middle and never dipping below the
ground.
"""

from __future__ import annotations

import math

import numpy as np

from ..kinematics import forward, q_to_theta
from ..robot import Robot, to_world
from .timelaw import cruise, quintic

#: the share of a joint's acceleration and jerk limits a swing's cruise law may use (the
#: femur's lift comes on top, and the stance ends it meets move with the body's sway)
SWING_BUDGET = 0.7
#: the stance's speed a swing keeps at its ends, tried in turn: all of it (nothing jumps), then
#: less where keeping it would carry a joint past its limit
BETAS = (1.0, 0.5, 0.0)
#: the knee's share of a swing's lift (an angle: 0 the femur alone), tried in turn
LIFT_MIX = (0.0, 0.3, 0.6, 0.9)
#: the arch ``h·(1 − |2s − 1|^p)`` along the way; eq. (3.1) for p = 2, flatter on top for p = 3
#: (measured in the simulator: planted feet slide least)
SWING_PROFILE = 3.0


def swing_joints(robot: Robot, leg: int, before: np.ndarray, after: np.ndarray, body: np.ndarray) -> np.ndarray:
    """θ (S, 3) of a swing of ``S = len(body) − 2`` ticks in the air.

    ``before`` (3, 3): θ at the last three planted ticks (lift-off last); ``after`` (3, 3):
    θ at the first three planted ticks after it (touchdown first); ``body`` (S + 2, 3):
    the body's poses from lift-off to touchdown (world x, z, yaw).
    """
    dt = robot.dt
    rate = 1.0 / dt
    th0, m1, m2 = before[2], before[1], before[0]
    th1, p1, p2 = after[0], after[1], after[2]
    v0, acc0 = (th0 - m1) * rate, (th0 - 2 * m1 + m2) * rate**2
    v1, acc1 = (p1 - th1) * rate, (p2 - 2 * p1 + th1) * rate**2
    n_air = len(body) - 2
    if n_air <= 0:
        return np.zeros((0, 3))
    tau = np.arange(1, n_air + 1) / (n_air + 1)
    duration = (n_air + 1) * dt
    cal = robot.cal
    lo = q_to_theta(cal.lower[leg], cal.offset[leg])
    hi = q_to_theta(cal.upper[leg], cal.offset[leg])
    lo = np.minimum(lo, np.minimum(th0, th1))
    hi = np.maximum(hi, np.maximum(th0, th1))
    geo = robot.geometry[leg]
    accel = SWING_BUDGET * cal.max_accel[leg]
    jerk = SWING_BUDGET * cal.max_jerk[leg]
    path = None
    for beta in BETAS:
        base = cruise(tau, th0, beta * v0, th1, beta * v1, duration, accel, jerk, beta * acc0, beta * acc1)
        height = arch(robot, geo, base, body, th0, th1, tau)
        mid = base[len(tau) // 2]
        probe = mid.copy()
        probe[2] += 1e-3
        knee_up = 1.0 if forward(geo, probe)[1] > forward(geo, mid)[1] else -1.0
        for mix in LIFT_MIX:
            direction = np.array([0.0, -math.cos(mix), knee_up * math.sin(mix)])
            path = lift(robot, geo, base, height, direction)
            if np.all(path >= lo - 1e-9) and np.all(path <= hi + 1e-9):
                return path
    return path


def arch(robot: Robot, geo, base: np.ndarray, body: np.ndarray, th0, th1, tau) -> np.ndarray:
    """The foot's height above the ground on each tick in the air: ``h·(1 − |2s − 1|^p)`` with
    ``s`` the share of its way (in the world, seen from above) the foot has come.

    Taken along the way rather than in time, the foot is still high where it is still moving
    and comes down only as it slows, with no speed left along the ground when it touches —
    where the arch in time would have it skim the floor at full speed for the last tenth of
    the swing. A foot that hardly moves (< 1 cm) follows the time instead."""
    pts = np.concatenate([th0[None], base, th1[None]])
    fw = to_world(body, forward(geo, pts)[:, [0, 2]])
    step = np.linalg.norm(np.diff(fw, axis=0), axis=1)
    total = float(step.sum())
    s = np.cumsum(step)[:-1] / total if total >= 1.0 else quintic(tau)
    return robot.step_height * (1.0 - np.abs(2.0 * s - 1.0) ** SWING_PROFILE)


def lift(robot: Robot, geo, base: np.ndarray, height: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """``base`` (S, 3) moved along ``direction`` in joint space, on every tick as far as it takes
    to put the foot ``height`` (S,) above the ground (between two far-apart footholds a
    straight line in θ sags a few millimetres below the ground).

    The foot's height along the move is a sum of two sines (eq. (2.1): ``y = mount_y −
    d2·sin θ2 − d3·sin(θ2 + θ3)``, θ moved by ``s·direction``), rising with ``s`` over the
    bracket: halvings put ``s`` near its root, Newton's steps (the derivative is the
    sines' cosines) finish it to round-off, kept inside the bracket."""
    target = -robot.height + height
    t2, t23 = base[:, 1], base[:, 1] + base[:, 2]
    u2, u23 = float(direction[1]), float(direction[1] + direction[2])
    y0 = float(geo.mount[1])
    d2, d3 = float(geo.d2), float(geo.d3)

    def below(s, t2, t23, target):  # the foot's height at s, less the target's
        return y0 - d2 * np.sin(t2 + s * u2) - d3 * np.sin(t23 + s * u23) - target

    def halve(lo, hi, times, *at):  # the bracket halved toward where the foot reaches its height
        for _ in range(times):
            mid = 0.5 * (lo + hi)
            up = below(mid, *at) < 0.0
            lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
        return lo, hi

    at = (t2, t23, target)
    lo = np.full(len(base), -0.6)
    hi = np.full(len(base), 1.6)
    if u23 == u2:  # the femur alone (both angles move alike): one sine, R·sin(θ2 + s·u + φ), solved outright
        R = np.hypot(d2 + d3 * np.cos(base[:, 2]), d3 * np.sin(base[:, 2]))
        phi = np.arctan2(d3 * np.sin(base[:, 2]), d2 + d3 * np.cos(base[:, 2]))
        k = (y0 - target) / R
        # the rising side: the sine's argument in its principal branch, where the height grows with s
        s = (np.arcsin(np.clip(k, -1.0, 1.0)) - t2 - phi) / u2
        if np.all(np.abs(k) <= 1.0) and np.all((s >= lo) & (s <= hi)) and np.all(np.abs(below(s, *at)) <= 1e-9):
            return base + s[:, None] * direction
    lo, hi = halve(lo, hi, 10, *at)  # to 2e-3 rad (the root the halving alone finds, where the height has two)
    s = 0.5 * (lo + hi)
    for _ in range(3):  # quadratic from 1e-3 rad: 1e-6, 1e-12, round-off
        g = below(s, *at)
        slope = -d2 * u2 * np.cos(t2 + s * u2) - d3 * u23 * np.cos(t23 + s * u23)
        step = np.divide(g, slope, out=np.zeros_like(g), where=np.abs(slope) > 1e-12)
        s = np.clip(s - step, lo, hi)
    stray = np.abs(below(s, *at)) > 1e-9  # no root in the bracket (the height out of reach): halving on, as far as it goes
    if stray.any():
        lo, hi = halve(lo[stray], hi[stray], 16, *(a[stray] for a in at))  # to 3e-8 rad
        s[stray] = 0.5 * (lo + hi)
    return base + s[:, None] * direction
