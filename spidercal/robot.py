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
from .mass import MassModel, robot_com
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
        self.masses = MassModel(profile)  # the whole robot's CoM, every leg at once (com)
        com = robot_com(profile, self.neutral.theta)
        self.com_stance = np.array([float(com[0]), float(com[2])])  # the whole robot's CoM, body frame (x, z)
        self.com_height = self.height + float(com[1])  # h of the ZMP standing, cm
        self.centres = np.array([self.sectors[leg].centre for leg in LEGS])  # C_i (4, 2)
        self._servo = {}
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
        """The whole robot's CoM (..., 3) in the body frame for θ (..., 4, 3) (:class:`~.mass.MassModel`)."""
        return self.masses.com(theta)

    def q(self, theta: np.ndarray) -> np.ndarray:
        """q (..., 4, 3) the servos are told for θ (..., 4, 3): the calibration chain's first link."""
        return self.cal.q(theta)


def to_world(pose: np.ndarray, xz: np.ndarray) -> np.ndarray:
    """Body-frame points ``(..., 2)`` seen from body poses ``(..., 3)`` (x, z, yaw) → world ``(..., 2)``.

    The body's +z is ``(sin ψ, cos ψ)`` in the world and its +x ``(cos ψ, −sin ψ)``: a
    positive yaw turns +z toward +x, a right turn (docs/reference.md#body-frame-and-names)."""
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
