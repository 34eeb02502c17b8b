"""The robot a profile describes, worked out once: what the gait reads on every tick.

A :class:`Robot` holds the profile's numbers as arrays in the one layout every
part of the motion path uses — legs in ``LEGS`` order (RF, RB, LF, LB) by joints
1, 2, 3, i.e. ``(4, 3)``, and a frame of the whole robot as ``(..., 4, 3)`` (after
StanfordQuadruped's joint × leg array): the calibration chain's parameters and
limits, the servos' speed, torque and stiffness, the legs' geometry, the reach
sectors, the neutral stance and the centre of mass it puts the robot's weight at.
Nothing here reads the profile again.
"""

from __future__ import annotations


import numpy as np

from .kinematics import LEGS, Legs, forward_legs, inverse_legs
from .mass import robot_com
from .profile.model import Profile
from .reach import SectorSet, sectors
from .stance import neutral_stance


class Robot:
    """Everything about one profile's robot that the motion path needs, as arrays."""

    def __init__(self, profile: Profile):
        self.profile = profile
        self.cal = profile.calibration()
        self.geometry = [profile.legs[leg].geometry for leg in LEGS]
        self.hip_zero = [float(profile.joint(leg, 1).offset) for leg in LEGS]
        self.hip_range = [profile.hip_range(leg) for leg in LEGS]
        self.legs = Legs.of(self.geometry, self.hip_zero, self.hip_range)  # all four, for one-pass IK and FK
        self.sectors = sectors(profile)
        self.sector_set = SectorSet(self.sectors)
        self.height = float(profile.body.height)  # H, cm: ground to the belly
        self.step_height = float(profile.gait.step_height)
        self.ball = float(profile.body.foot)  # radius of the round tips, cm
        self.margin = float(profile.gait.stability_margin)
        self.rate = float(profile.gait.rate_hz)
        self.dt = 1.0 / self.rate
        self.body_accel = float(profile.gait.max_body_accel)
        self.body_jerk = float(profile.gait.max_body_jerk)
        self.neutral = neutral_stance(profile)
        self.has_masses = profile.has_masses
        com = robot_com(profile, self.neutral.theta)
        self.com_stance = np.array([float(com[0]), float(com[2])])  # the whole robot's CoM, body frame (x, z)
        self.com_height = self.height + float(com[1])  # h of the ZMP standing, cm
        self.centres = np.array([self.sectors[leg].centre for leg in LEGS])  # C_i (4, 2)
        self._servo = {}
        # the masses as arrays, for the whole robot's CoM in one pass (com): (4, 3) link masses, legs × coxa/femur/tibia
        self._link_mass = np.array([[float(v) for v in profile.legs[leg].masses] for leg in LEGS]) if self.has_masses else None
        self._trunk = np.asarray([float(v) for v in profile.body.com])
        self._trunk_mass = float(profile.body.mass) if self.has_masses else 0.0
        self._mass = self._trunk_mass + (float(self._link_mass.sum()) if self.has_masses else 0.0)
        from .safety import SafetyGate

        self.gate = SafetyGate(profile)  # the joint rules every frame passes

    @property
    def max_load(self) -> np.ndarray:
        """(4, 3) the share of its stall torque no tick may ask of each joint (``servo.max_load``)."""
        return self.servo("max_load")

    def servo(self, name: str) -> np.ndarray:
        """(4, 3) one servo property (``torque``, ``stiffness``, ``max_speed``…) for every joint."""
        if name not in self._servo:
            self._servo[name] = np.array([[float(getattr(self.profile.servo_for(leg, j), name)) for j in (1, 2, 3)]
                                          for leg in LEGS])
        return self._servo[name]

    # --- kinematics of all four legs at once -------------------------------------------
    def ik(self, feet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """θ (..., 4, 3) and reachable (..., 4) of feet (..., 4, 3) in the body frame."""
        return inverse_legs(self.legs, feet)

    def fk(self, theta: np.ndarray) -> np.ndarray:
        """Feet (..., 4, 3) of θ (..., 4, 3)."""
        return forward_legs(self.legs, theta)

    def com(self, theta: np.ndarray) -> np.ndarray:
        """The whole robot's CoM (..., 3) in the body frame for θ (..., 4, 3): :func:`~.mass.robot_com`
        (each link's mass at the middle of its segment), all four legs at once — the links' moments
        summed in the leg plane first, then turned by θ1 once."""
        theta = np.asarray(theta, dtype=float)
        if self._link_mass is None:
            return np.broadcast_to(self._trunk, theta.shape[:-2] + (3,)).copy()
        g = self.legs
        mc, mf, mt = self._link_mass[:, 0], self._link_mass[:, 1], self._link_mass[:, 2]
        t1, t2 = theta[..., 0], theta[..., 1]
        t23 = t2 + theta[..., 2]
        c2, s2 = np.cos(t2), np.sin(t2)
        # mass-weighted distance out from joint 1's axis, down from joint 2, and across the leg plane
        radial = mc * g.d1 / 2 + mf * (g.d1 + g.d2 / 2 * c2) + mt * (g.d1 + g.d2 * c2 + g.d3 / 2 * np.cos(t23))
        down = mf * g.d2 / 2 * s2 + mt * (g.d2 * s2 + g.d3 / 2 * np.sin(t23))
        across = mt * g.d3x / 2
        s1, c1 = np.sin(t1), np.cos(t1)
        legs = np.stack([s1 * radial + c1 * across, -down, c1 * radial - s1 * across], axis=-1)
        moment = legs.sum(axis=-2) + self._link_mass.sum(axis=1) @ g.mount + self._trunk_mass * self._trunk
        return moment / self._mass

    def q(self, theta: np.ndarray) -> np.ndarray:
        """q (..., 4, 3) the servos are told for θ (..., 4, 3): the calibration chain's first link."""
        return self.cal.q(theta)


def to_world(pose: np.ndarray, xz: np.ndarray) -> np.ndarray:
    """Body-frame points ``(..., 2)`` seen from body poses ``(..., 3)`` (x, z, yaw) → world ``(..., 2)``.

    The body's +z is ``(sin ψ, cos ψ)`` in the world and its +x ``(cos ψ, −sin ψ)``: a
    positive yaw turns +z toward +x, a right turn (SPEC §1.1)."""
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    x, z = xz[..., 0], xz[..., 1]
    return np.stack([pose[..., 0] + c * x + s * z, pose[..., 1] - s * x + c * z], axis=-1)


def to_body(pose: np.ndarray, xz: np.ndarray) -> np.ndarray:
    """World points ``(..., 2)`` seen in the body frame of poses ``(..., 3)`` (the inverse of :func:`to_world`)."""
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    dx, dz = xz[..., 0] - pose[..., 0], xz[..., 1] - pose[..., 1]
    return np.stack([c * dx - s * dz, s * dx + c * dz], axis=-1)


def turn(yaw, v: np.ndarray) -> np.ndarray:
    """Body-frame vectors ``v`` (..., 2) as world vectors at ``yaw`` (no translation)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1]], axis=-1)
