"""Planning a walk: footholds and body poses, statically stable, before anything moves.

The command is a relative move ``(dx, dz)`` cm and turn ``phi`` rad in the body
frame at the start — the *world* frame of the walk. The path is a straight line
in the world with the heading turning evenly along it::

    pose(τ) = (τ/k·dx, τ/k·dz, τ/k·phi)        τ from 0 to k steps

Because the line is fixed in the world, the motion direction needs no turning
back after each body rotation (the thesis's heading correction is built in).

**Footholds.** Each leg swings once per step, in :func:`~.planner.step_order`,
a quarter step apart; leg number p (0–3) of step j lifts at τ = j + p/4 and lands
where its sector centre will be half a step later, ``pose(τ + ½)∘C_i`` (the last
landing of each leg is clamped to ``pose(k)∘C_i``: the walk ends in the neutral
stance). So a planted foot travels, relative to the body, from C_i + ½ step to
C_i − ½ step: both ends must lie in the sector, which sets the step count.

**Stability.** Before each lift the body shifts (all four feet down) so that the
centre of mass is ``stability_margin`` inside the triangle of the three feet
that stay down — the smallest shift from the nominal pose that does it, with
every foot still inside its sector. When no shift can, the plan is refused,
naming the step and the shortfall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import BadInput, Refused
from ..kinematics import LEGS
from ..profile.model import Profile
from ..reach import Sector, sectors
from .steps import max_rotation, step_limits, step_order
from .stability import shift_for_margin, support_margin

MAX_STEPS = 10_000


@dataclass(frozen=True)
class Pose:
    """Body pose in the world: position (cm) seen from above and yaw (rad, + = right turn)."""

    x: float
    z: float
    yaw: float

    def to_world(self, xz) -> np.ndarray:
        """A body-frame point ``(x, z)`` in world coordinates."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        x, z = np.asarray(xz, dtype=float)
        # the body's +z axis is (sin yaw, cos yaw) in the world, +x is (cos yaw, −sin yaw)
        return np.array([self.x + c * x + s * z, self.z - s * x + c * z])

    def to_body(self, xz) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dz = np.asarray(xz, dtype=float) - (self.x, self.z)
        return np.array([c * dx - s * dz, s * dx + c * dz])

    def shifted(self, dxz) -> "Pose":
        return Pose(self.x + float(dxz[0]), self.z + float(dxz[1]), self.yaw)


@dataclass
class Phase:
    """One piece of the walk: the body shifting with four feet down, or one leg swinging."""

    kind: str  # "shift" | "swing"
    step: int  # 1-based step the phase belongs to (0: the final settling)
    leg: str | None  # the swinging leg
    body_start: Pose
    body_end: Pose
    feet_start: dict[str, np.ndarray]  # world (x, z)
    feet_end: dict[str, np.ndarray]
    margin: float | None  # cm, the CoM margin over the standing triangle (swings only)

    @property
    def label(self) -> str:
        return f"step {self.step} {self.kind}" + (f" {self.leg}" if self.leg else "")


@dataclass
class Plan:
    command: tuple[float, float, float]  # dx, dz, phi
    steps: int
    step_length: float  # cm per step
    turn_per_step: float  # rad per step
    order: list[str]
    phases: list[Phase] = field(default_factory=list)

    @property
    def min_margin(self) -> float | None:
        margins = [p.margin for p in self.phases if p.margin is not None]
        return min(margins) if margins else None

    @property
    def final_pose(self) -> Pose:
        return self.phases[-1].body_end if self.phases else Pose(0.0, 0.0, 0.0)


def stance_com(profile: Profile) -> np.ndarray:
    """The robot's CoM (x, z) in the body frame in the neutral stance: body.com without masses,
    the whole robot's with them (the legs' share where they stand)."""
    from ..mass import robot_com
    from .ticks import stance_q

    com = robot_com(profile, profile.calibration().theta(stance_q(profile)))
    return np.array([float(com[0]), float(com[2])])


def _pose(dx: float, dz: float, phi: float, k: int, tau: float) -> Pose:
    f = 0.0 if k == 0 else min(max(tau / k, 0.0), 1.0)
    return Pose(f * dx, f * dz, f * phi)


def _strides_fit(secs: dict[str, Sector], dx: float, dz: float, phi: float, k: int) -> bool:
    """Does half a step either way keep every sector centre inside its sector?"""
    half = Pose(0.5 * dx / k, 0.5 * dz / k, 0.5 * phi / k)
    back = Pose(-half.x, -half.z, -half.yaw)
    for s in secs.values():
        # the foot planted at pose(±½)∘C, seen from pose(0) — the world frame itself
        for p in (half, back):
            if not bool(s.contains(p.to_world(s.centre))):
                return False
    return True


def plan_walk(profile: Profile, dx: float, dz: float, phi: float) -> Plan:
    """Plan the walk; :class:`~spidercal.errors.Refused` (nothing moved) when it cannot be done."""
    for name, value in (("dx", dx), ("dz", dz), ("phi", phi)):
        if not math.isfinite(value):
            raise BadInput(f"--{name}: {value} is not a number")
    secs = sectors(profile)
    distance = math.hypot(dx, dz)
    if distance == 0 and phi == 0:
        return Plan((dx, dz, phi), 0, 0.0, 0.0, list(LEGS))
    # the fewest steps whose half strides stay inside every sector
    if distance > 0:
        n = (dx / distance, dz / distance)
        stride = 2 * min(min(step_limits(s, n)) for s in secs.values())
        k = max(1, math.ceil(distance / stride - 1e-12))
    else:
        k = 1
    if phi != 0:
        k = max(k, math.ceil(abs(phi) / (2 * max_rotation(secs)) - 1e-12))
    while not _strides_fit(secs, dx, dz, phi, k):
        k += 1
        if k > MAX_STEPS:
            raise Refused(f"a walk of {distance:.1f} cm and {math.degrees(phi):.1f}° needs more than {MAX_STEPS} steps")
    order = step_order(secs, (dx, dz)) if distance > 0 else ["RF", "LB", "LF", "RB"]
    # Shorter steps leave the feet more room in their sectors for the body shifts:
    # try the fewest steps first, then more, until every lift can be made stable.
    first_error: Refused | None = None
    steps = k
    while steps <= 6 * k + 16:
        if _strides_fit(secs, dx, dz, phi, steps):
            try:
                return _plan_steps(profile, secs, dx, dz, phi, steps, order)
            except Refused as exc:
                first_error = first_error or exc
        steps += max(1, steps // 10)
    assert first_error is not None
    raise first_error


def _plan_steps(profile: Profile, secs, dx: float, dz: float, phi: float, k: int, order: list[str]) -> Plan:
    distance = math.hypot(dx, dz)
    plan = Plan((dx, dz, phi), k, distance / k, phi / k, order)
    com_body = stance_com(profile)
    need = float(profile.gait.stability_margin)
    feet = {leg: secs[leg].centre.copy() for leg in LEGS}  # world = body frame at the start
    body = Pose(0.0, 0.0, 0.0)
    final = _pose(dx, dz, phi, k, k)

    swings: list[tuple[int, str, float, np.ndarray]] = []
    for j in range(k):
        for p, leg in enumerate(order):
            tau = j + p / 4
            landing = final if j == k - 1 else _pose(dx, dz, phi, k, tau + 0.5)
            swings.append((j + 1, leg, tau, landing.to_world(secs[leg].centre)))

    for step, leg, tau, land in swings:
        nominal = _pose(dx, dz, phi, k, tau)
        standing = [other for other in LEGS if other != leg]
        tri = np.array([feet[other] for other in standing])
        target = _stable_pose(secs, nominal, tri, com_body, need, feet, leg, land, standing)
        if target is None:
            best = support_margin(tri, nominal.to_world(com_body))
            raise Refused(
                f"step {step} of {k}, lifting {leg}: no body shift keeps the centre of mass {need:g} cm inside "
                f"the triangle of {', '.join(standing)} with every foot in its sector "
                f"(at the nominal pose it is {best:+.2f} cm); nothing moved"
            )
        plan.phases.append(Phase("shift", step, None, body, target, dict(feet), dict(feet), None))
        margin = float(support_margin(tri, target.to_world(com_body)))
        new_feet = dict(feet)
        new_feet[leg] = land
        plan.phases.append(Phase("swing", step, leg, target, target, dict(feet), new_feet, margin))
        feet, body = new_feet, target
    # settle: the body to the final pose, with all four feet down in the neutral stance
    plan.phases.append(Phase("shift", k, None, body, final, dict(feet), dict(feet), None))
    return plan


def _stable_pose(secs, nominal: Pose, tri, com_body, need, feet, leg, land, standing) -> Pose | None:
    """The body pose nearest ``nominal`` (same yaw) that holds the CoM ``need`` inside
    ``tri`` with every standing foot, and the swing's lift and landing points, in their sectors."""
    com = nominal.to_world(com_body)
    shift = shift_for_margin(tri, com, need)
    if shift is None:
        return None
    # toward the triangle's incentre if the smallest shift pulls a foot out of its sector
    incentre = _incentre(tri)
    for f in np.linspace(0.0, 1.0, 21):
        candidate_com = com + shift + f * (incentre - (com + shift))
        if support_margin(tri, candidate_com) < need - 1e-9:
            continue
        pose = nominal.shifted(candidate_com - com)
        ok = all(bool(secs[l].contains(pose.to_body(feet[l]))) for l in standing)
        ok = ok and bool(secs[leg].contains(pose.to_body(feet[leg]))) and bool(secs[leg].contains(pose.to_body(land)))
        if ok:
            return pose
    return None


def _incentre(tri: np.ndarray) -> np.ndarray:
    a = np.linalg.norm(tri[1] - tri[2])
    b = np.linalg.norm(tri[2] - tri[0])
    c = np.linalg.norm(tri[0] - tri[1])
    return (a * tri[0] + b * tri[1] + c * tri[2]) / (a + b + c)
