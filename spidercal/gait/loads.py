"""What the servos carry: the feet's ground forces, the joints' torques, and how far they give.

A hobby servo is a position loop with a finite gain: under a torque τ it settles
``τ / stiffness`` away from its target, and it cannot give more than its stall
``torque`` — less while it turns, because its motor's back-EMF eats ``torque /
max_speed`` of it per rad/s. A walk that ignores this sags by a few hundredths of
a radian on the loaded legs, by different amounts as the load moves from leg to
leg, and the planted feet, pushed against each other through the floor, slide.

This module works it out for a walk, tick by tick, from the plan alone:

- **ground forces** (:func:`foot_forces`): the planted feet carry the robot's
  weight, its vertical forces placed so that their centre is the zero-moment
  point (that is what the ZMP is), shared among four feet by a weighted least
  norm whose weights fade in after a landing and out before a lift — so a foot
  takes its load over ``LOAD_RAMP`` s instead of at once — and the horizontal
  force ``M·a`` that accelerates the centre of mass, shared in proportion;
- **joint torques** (:func:`joint_torques`): ``τ = Jᵀ·F`` through each leg's
  Jacobian, plus what the legs' own links weigh;
- **sag** (:func:`sag`): ``τ / stiffness``, the angle each servo gives under it.

All in SI inside (N, m, N·m); feet and CoM come in cm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics import LEGS, forward
from ..mass import link_centres, total_mass
from ..profile.model import Profile

G = 9.81  # m/s²
LOAD_RAMP = 0.12  # s over which a foot takes up its load after landing, and sheds it before lifting
SAG_FADE = 0.25  # s over which a walk takes up its servos' aim-off at the start, and gives it up at the end
LEAST_WEIGHT = 1e-3  # the weight of a foot that is just landing or lifting (never quite zero: the solve stays regular)


def robot_mass(profile: Profile) -> float:
    """The robot's mass in kg (the trunk alone when the profile gives no leg masses: 0.5 kg if no mass at all)."""
    m = total_mass(profile)
    if m is None:
        m = float(profile.body.mass) if profile.body.mass is not None else 500.0
    return m / 1000.0


def smoothstep(x: np.ndarray) -> np.ndarray:
    return x * x * (3.0 - 2.0 * x)


def load_weights(planted: np.ndarray, t: np.ndarray, ramp: float = LOAD_RAMP) -> np.ndarray:
    """(T, 4) how much of a share each planted foot takes: 1 in mid-stance, fading smoothly to
    nearly 0 at its landing and its lift-off (``ramp`` s); 0 in the air. A foot planted from the
    first tick (or to the last) has no fade at that end: it stood there before."""
    from .support import stance_runs

    planted = np.asarray(planted, dtype=bool)
    n = len(t)
    w = np.zeros(planted.shape)
    for i, k, last in stance_runs(planted):
        seg = t[k : last + 1]
        up = np.ones(len(seg)) if k == 0 else smoothstep(np.clip((seg - t[k]) / ramp, 0.0, 1.0))
        down = np.ones(len(seg)) if last == n - 1 else smoothstep(np.clip((t[last] - seg) / ramp, 0.0, 1.0))
        w[k : last + 1, i] = np.maximum(np.minimum(up, down), LEAST_WEIGHT)
    return w


def foot_forces(profile: Profile, feet_world: np.ndarray, planted: np.ndarray, zmp: np.ndarray, com_accel: np.ndarray,
                t: np.ndarray | None, weights: np.ndarray | None = None) -> np.ndarray:
    """(T, 4, 3) the ground's force on each foot in the world (N; x, y up, z).

    Vertical: ``Σ f = M·g`` with ``Σ f·(p − zmp) = 0`` (the ZMP is the centre of the
    vertical forces), the least ``Σ f²/w`` for the fading weights of :func:`load_weights`;
    with three feet down that is the unique answer. Horizontal: ``M·a`` shared as the
    vertical load is. ``feet_world`` (T, 4, 2) and ``zmp`` (T, 2) in cm, ``com_accel`` cm/s².
    ``weights`` (T, 4), when given, are the feet's share weights instead of :func:`load_weights`'s
    (the drive engine knows each stance's touchdown and lift-off beyond the ticks at hand).
    """
    M = robot_mass(profile)
    W = M * G
    w = load_weights(planted, t) if weights is None else np.asarray(weights, dtype=float)  # (T, 4)
    p = np.asarray(feet_world, dtype=float) / 100.0  # m
    z = np.asarray(zmp, dtype=float) / 100.0
    A = np.stack([np.ones(p.shape[:2]), p[..., 0] - z[:, None, 0], p[..., 1] - z[:, None, 1]], axis=1)  # (T, 3, 4)
    b = np.array([W, 0.0, 0.0])
    AW = A * w[:, None, :]
    S = np.einsum("tik,tjk->tij", AW, A)  # (T, 3, 3)
    # with fewer than three feet (never in a checked plan) the solve is singular: share evenly
    det = np.linalg.det(S)
    S = np.where(np.abs(det)[:, None, None] > 1e-12, S, np.eye(3))
    lam = np.linalg.solve(S, np.broadcast_to(b, (len(S), 3))[..., None])[..., 0]
    f = np.einsum("tik,ti->tk", AW, lam)
    f = np.maximum(f, 0.0) * planted
    total = f.sum(axis=1, keepdims=True)
    share = np.where(total > 0, f / np.maximum(total, 1e-12), 0.0)
    a = np.asarray(com_accel, dtype=float) / 100.0  # m/s²
    out = np.zeros(p.shape[:2] + (3,))
    out[..., 1] = f
    out[..., 0] = share * M * a[:, None, 0]
    out[..., 2] = share * M * a[:, None, 1]
    return out


def _jacobian(fn, theta: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """∂fn/∂θ (…, K, 3) in metres per rad, fn giving cm (…, K) for θ (…, 3)."""
    base = fn(theta)
    out = np.empty(base.shape + (3,))
    for j in range(3):
        th = theta.copy()
        th[..., j] += eps
        out[..., j] = (fn(th) - base) / eps / 100.0
    return out


def joint_torques(profile: Profile, theta: np.ndarray, forces_body: np.ndarray) -> np.ndarray:
    """(T, 4, 3) N·m the world puts on each joint: the ground's force on the foot through the
    leg's Jacobian, plus the links' weight. ``theta`` (T, 4, 3), ``forces_body`` (T, 4, 3) in
    the body frame (N)."""
    theta = np.asarray(theta, dtype=float)
    out = np.zeros(theta.shape)
    masses = profile.has_masses
    for i, leg in enumerate(LEGS):
        geo = profile.legs[leg].geometry
        th = theta[:, i]
        J = _jacobian(lambda x: forward(geo, x), th)  # (T, 3, 3): foot xyz × θ
        out[:, i] = np.einsum("tkj,tk->tj", J, forces_body[:, i])
        if masses:
            m = np.asarray([float(v) for v in profile.legs[leg].masses]) / 1000.0
            Jl = _jacobian(lambda x: link_centres(geo, x).reshape(x.shape[:-1] + (9,)), th)  # (T, 9, 3)
            Jl = Jl.reshape(len(th), 3, 3, 3)  # link × xyz × θ
            out[:, i] += np.einsum("tlj,l->tj", Jl[:, :, 1, :], -m * G)  # gravity pulls each link down (−y)
    return out


def to_body(forces_world: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """World forces (T, 4, 3) into the body frame (the body turned by ``yaw`` about y)."""
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    fx, fz = forces_world[..., 0], forces_world[..., 2]
    out = forces_world.copy()
    # world = R(yaw)·body with R the turn of crawl.to_world: body = Rᵀ·world
    out[..., 0] = c * fx - s * fz
    out[..., 2] = s * fx + c * fz
    return out


def servo_array(profile: Profile, name: str) -> np.ndarray:
    """(4, 3) one servo property (``stiffness``, ``torque``, ``max_speed``, …) for every joint."""
    return np.array([[float(getattr(profile.servo_for(leg, j), name)) for j in (1, 2, 3)] for leg in LEGS])


def sag(profile: Profile, torques: np.ndarray) -> np.ndarray:
    """(T, 4, 3) rad each servo gives under ``torques``: τ / stiffness (the angle reached is the
    target plus this)."""
    return torques / servo_array(profile, "stiffness")


@dataclass
class Loads:
    """A walk's loads, tick by tick: what each joint carries and how far its servo gives."""

    forces: np.ndarray  # (T, 4, 3) N, the ground's force on each foot, body frame
    torque: np.ndarray  # (T, 4, 3) N·m the world puts on each joint
    sag: np.ndarray  # (T, 4, 3) rad: the angle a servo reaches is its target plus this
    need: np.ndarray  # (T, 4, 3) share of its stall torque each servo needs (load and back-EMF)


def walk_loads(profile: Profile, theta: np.ndarray, body: np.ndarray, feet_world: np.ndarray, planted: np.ndarray,
               com: np.ndarray, zmp_path: np.ndarray, t: np.ndarray) -> Loads:
    """The loads of a walk: θ (T, 4, 3), body poses (T, 3: x, z, yaw), feet (T, 4, 2) and CoM and
    ZMP (T, 2) in the world (cm), ``planted`` (T, 4), tick times ``t`` (T,)."""
    from .zmp import accel

    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    forces = to_body(foot_forces(profile, feet_world, planted, zmp_path, accel(com, dt), t), body[:, 2])
    tau = joint_torques(profile, theta, forces)
    speed = np.gradient(theta, dt, axis=0) if len(t) > 1 else np.zeros_like(theta)
    stall = servo_array(profile, "torque")
    # what the motor must give: the load's torque, and the back-EMF of turning at that speed
    need = np.abs(stall / servo_array(profile, "max_speed") * speed - tau) / stall
    # the robot stands before the walk and after it with its servos aimed at the plain stance
    # (stand, home): the aim-off fades in over the first SAG_FADE s and out over the last
    fade = np.ones(len(t))
    if len(t) > 1:
        fade = smoothstep(np.clip((t - t[0]) / SAG_FADE, 0.0, 1.0)) * smoothstep(np.clip((t[-1] - t) / SAG_FADE, 0.0, 1.0))
    return Loads(forces, tau, sag(profile, tau) * fade[:, None, None], need)


def tick_loads(profile: Profile, robot, theta: np.ndarray, body: np.ndarray, feet_world: np.ndarray, planted: np.ndarray,
               weights: np.ndarray, zmp_path: np.ndarray, com_accel: np.ndarray, theta_seq: np.ndarray, dt: float) -> Loads:
    """The loads of a run of ticks (the drive engine's steps): as :func:`walk_loads`, with the feet's
    share ``weights`` (T, 4) given, the CoM's acceleration ``com_accel`` (T, 2) cm/s² from the plan,
    and the joints' speed from ``theta_seq`` ((T + 3, 4, 3): the three ticks before these, then them)."""
    forces = to_body(foot_forces(profile, feet_world, planted, zmp_path, com_accel, None, weights), body[:, 2])
    tau = joint_torques(profile, theta, forces)
    speed = (theta_seq[3:] - theta_seq[2:-1]) / dt
    stall = robot.servo("torque")
    need = np.abs(stall / robot.servo("max_speed") * speed - tau) / stall
    return Loads(forces, tau, tau / robot.servo("stiffness"), need)
