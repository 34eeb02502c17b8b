"""The robot a profile describes, once, for every model writer (MJCF, URDF).

:func:`describe` turns a profile into a :class:`RobotDescription`: every number a
model file needs — link frames, segment vectors, masses, centres of mass, inertia
tensors, joint axes, ranges and servos, geometry sizes — in REP-103 axes and SI
units (m, kg, kg·m², rad, N·m). :func:`spidercal.sim.model.mjcf` and
:func:`spidercal.urdf.urdf` only format it, so the two files cannot disagree.

**Frames** (:mod:`spidercal.rep103`). The trunk's frame (MJCF ``trunk``, URDF
``base_link``) *is* the body frame mapped by the reflection ``M`` (ROS x = our z,
ROS y = −our x, ROS z = our y, cm → m). Per leg a chain of links, each at identity
orientation in its parent when every θ is 0::

    <LEG>_coxa   at M·mount        joint <LEG>_1 about ROS (0, 0, −1)   (our +y: Ry(θ1))
    <LEG>_femur  at M·(0, 0, d1)   joint <LEG>_2 about ROS (0, 1, 0)    (our +x: Rx(θ2))
    <LEG>_tibia  at M·(0, 0, d2)   joint <LEG>_3 about ROS (0, 1, 0)    (our +x: Rx(θ3))
    <LEG>_foot   at M·(d3x, 0, d3) in the tibia: the eq. (2.1) tip

so a joint's position is θ of eq. (2.1), kinematic radians, with no offset and no
sign change (``M`` is a reflection: a turn by θ about our ``a`` is a turn by −θ about
``M·a``). A joint's range is ``offset + [negative_limit, positive_limit]``.

**Masses.** With the profile's masses (:attr:`Profile.has_masses`) the trunk's mass
sits at ``body.com`` and each link's at the middle of its segment of eq. (2.1)
(:mod:`spidercal.mass`); without them a 500 g trunk and 3 g links. Inertias: a solid
box for the trunk (the drawn box), solid rods of the drawn radius along the links.

**Geometry**, only for contacts and the eye: the trunk a box spanning the four
mounts (from y = 0, the body's lowest point, up to twice the mounts' or the centre
of mass's height); the links rods (capsules in MJCF, cylinders in URDF) along their
segments, the tibia's stopping 1.5 cm short of the tip and no thicker than a foot;
the feet spheres of ``foot_radius`` centred on the tips.

**Servos.** Per joint: ``velocity`` = ``servo.max_speed`` (rad/s), ``effort`` =
``servo.torque`` (N·m), ``stiffness`` (N·m/rad), ``damping = torque / max_speed``
(the motor's torque-speed line) and ``armature = servo.rotor_inertia``; per-joint
overrides honoured (:meth:`Profile.servo_for`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .kinematics import JOINTS, LEGS, q_to_theta
from .profile.model import Profile
from .rep103 import foot_link, joint_name, to_ros

#: masses used when the profile gives none, g
DEFAULT_TRUNK_MASS = 500.0
DEFAULT_LINK_MASS = 3.0

#: drawn radii of the links, cm
COXA_RADIUS = 0.6
FEMUR_RADIUS = 0.5
TIBIA_RADIUS = 0.3
#: the tibia's rod ends this far short of the tip (cm): the foot alone touches
TIBIA_GAP = 1.5

#: the links of a leg, joint 1's child first
LINKS = ("coxa", "femur", "tibia")
#: each joint's axis in its link's frame (ROS): Ry(θ1) about our +y, Rx about our +x
AXES = {1: (0, 0, -1), 2: (0, 1, 0), 3: (0, 1, 0)}



def num(v: float) -> str:
    """A number as a model file writes it: 12 significant digits (lengths below 1 m to
    1e-12 m, far finer than eq. (2.1) needs), ``0`` for zero."""
    v = float(v)
    return "0" if v == 0 else f"{v:.12g}"


def vec(v) -> str:
    """Numbers separated by spaces (:func:`num` each)."""
    return " ".join(num(x) for x in np.asarray(v, dtype=float).ravel())

@dataclass(frozen=True)
class JointDescription:
    """One revolute joint: ``name`` (``RF_2``), its axis (ROS, in the child link's frame)
    and range (θ, rad), and its servo (SI units)."""

    name: str
    leg: str
    number: int
    axis: tuple[int, int, int]
    lower: float
    upper: float
    velocity: float  # rad/s: servo.max_speed
    effort: float  # N·m: servo.torque
    stiffness: float  # N·m/rad: servo.stiffness
    damping: float  # N·m·s/rad: torque / max_speed
    armature: float  # kg·m²: servo.rotor_inertia


@dataclass(frozen=True)
class LinkDescription:
    """One link of a leg, moved by ``joint``. ``origin`` is its frame in the parent link's
    (m), ``segment`` the vector from its origin to the next joint or the tip (m),
    ``drawn_end`` where its drawn rod ends (the tibia's short of the tip), ``radius``
    the rod's (m); ``mass`` (kg) at ``com`` (in the link's frame), ``inertia`` (3×3,
    kg·m², about ``com``), ``length`` the rod's for the inertia (m)."""

    name: str
    joint: JointDescription
    origin: np.ndarray
    segment: np.ndarray
    drawn_end: np.ndarray
    radius: float
    length: float
    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class LegDescription:
    """A leg: its links (coxa, femur, tibia) and the foot (``tip`` in the tibia's frame, m)."""

    leg: str
    links: tuple[LinkDescription, LinkDescription, LinkDescription]
    foot: str
    tip: np.ndarray

    @property
    def joints(self) -> tuple[JointDescription, ...]:
        return tuple(link.joint for link in self.links)


@dataclass(frozen=True)
class RobotDescription:
    """The whole robot in ROS axes and SI units (see the module's docstring).

    ``name`` the profile's name; ``trunk_mass`` (kg) at ``trunk_com`` with
    ``trunk_inertia`` (about it, in the trunk's axes); the trunk's box
    ``box_centre`` and ``box_half`` (half sizes, m); ``foot_radius`` (m);
    ``stance`` θ (4, 3) of the neutral stance and ``stance_height`` (m) the trunk
    origin's height above the floor with the feet touching it."""

    name: str
    has_masses: bool
    trunk_mass: float
    trunk_com: np.ndarray
    trunk_inertia: np.ndarray
    box_centre: np.ndarray
    box_half: np.ndarray
    foot_radius: float
    legs: tuple[LegDescription, ...]
    stance: np.ndarray
    stance_height: float

    @property
    def joints(self) -> tuple[JointDescription, ...]:
        """The twelve joints, legs in ``LEGS`` order, joints 1–3."""
        return tuple(j for leg in self.legs for j in leg.joints)

    def leg(self, leg: str) -> LegDescription:
        return self.legs[LEGS.index(leg)]


def rod_inertia(mass_kg: float, length_m: float, radius_m: float, direction) -> np.ndarray:
    """Inertia (3×3, kg·m²) of a solid rod along unit ``direction`` about its centre."""
    axial = mass_kg * radius_m**2 / 2.0
    across = mass_kg * (3.0 * radius_m**2 + length_m**2) / 12.0
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    return across * np.eye(3) + (axial - across) * np.outer(u, u)


def trunk_box(profile: Profile) -> tuple[np.ndarray, np.ndarray]:
    """The trunk's drawn box: centre and full size, both in the body frame (cm)."""
    mounts = np.array([[float(v) for v in profile.legs[leg].mount] for leg in LEGS])
    half_x = float(np.max(np.abs(mounts[:, 0])))
    half_z = float(np.max(np.abs(mounts[:, 2])))
    top = max(2.0 * float(np.max(mounts[:, 1])), 2.0 * float(profile.body.com[1]), 1.0)
    return np.array([0.0, top / 2.0, 0.0]), np.array([2.0 * half_x, top, 2.0 * half_z])


def joint_range(profile: Profile, leg: str, joint: int) -> tuple[float, float]:
    """θ range of a joint (rad): ``offset + [negative_limit, positive_limit]``."""
    lo, hi = profile.limits(leg, joint)
    offset = float(profile.joint(leg, joint).offset)
    return q_to_theta(lo, offset), q_to_theta(hi, offset)


def initial_height(profile: Profile, foot_radius: float) -> float:
    """The trunk origin's height above the floor (m) at which the feet at y = −H touch it."""
    return (float(profile.body.height) + foot_radius) / 100.0


def stance_theta(profile: Profile) -> np.ndarray:
    """θ (4, 3) of the neutral stance (rad, legs in ``LEGS`` order): q of
    :func:`~spidercal.gait.ticks.stance_q` plus each joint's offset."""
    from .gait.ticks import stance_q

    return profile.calibration().theta(np.asarray(stance_q(profile), dtype=float))


def _joint(profile: Profile, leg: str, j: int) -> JointDescription:
    servo = profile.servo_for(leg, j)
    lo, hi = joint_range(profile, leg, j)
    return JointDescription(
        name=joint_name(leg, j), leg=leg, number=j, axis=AXES[j], lower=lo, upper=hi,
        velocity=float(servo.max_speed), effort=float(servo.torque), stiffness=float(servo.stiffness),
        damping=float(servo.torque) / float(servo.max_speed), armature=float(servo.rotor_inertia),
    )


def describe(profile: Profile, *, foot_radius: float | None = None) -> RobotDescription:
    """The robot ``profile`` describes (needs all four legs of three joints).

    ``foot_radius`` in cm (default: the profile's ``body.foot_radius``); raises
    ``ValueError`` when it is not a positive number."""
    radius = profile.body.foot if foot_radius is None else float(foot_radius)
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"foot_radius must be a positive number, got {foot_radius!r}")
    has_masses = profile.has_masses
    trunk_mass = float(profile.body.mass) if has_masses else DEFAULT_TRUNK_MASS
    box_centre, box_size = trunk_box(profile)
    size_m = box_size / 100.0
    trunk_inertia = trunk_mass / 1000.0 / 12.0 * np.diag([
        size_m[1] ** 2 + size_m[2] ** 2,  # in our frame: x (across) ...
        size_m[0] ** 2 + size_m[2] ** 2,  # ... y (up) ...
        size_m[0] ** 2 + size_m[1] ** 2,  # ... z (forward)
    ])
    # the box's principal axes in ROS order: ROS x = our z, ROS y = our x, ROS z = our y
    trunk_inertia_ros = np.diag([trunk_inertia[2, 2], trunk_inertia[0, 0], trunk_inertia[1, 1]])

    legs = []
    for leg in LEGS:
        L = profile.legs[leg]
        d1, d2, d3, d3x = (float(v) for v in (L.d1, L.d2, L.d3, L.d3x))
        masses = [float(v) for v in L.masses] if has_masses else [DEFAULT_LINK_MASS] * 3
        # each link's segment in its own frame (ROS, m): eq. (2.1) mapped by M
        coxa_end = to_ros([0.0, 0.0, d1])
        femur_end = to_ros([0.0, 0.0, d2])
        tip = to_ros([d3x, 0.0, d3])
        tibia_len = float(np.linalg.norm(tip))
        tibia_end = tip * max(0.0, 1.0 - TIBIA_GAP / 100.0 / tibia_len)
        radii = (COXA_RADIUS / 100.0, FEMUR_RADIUS / 100.0, min(TIBIA_RADIUS, radius) / 100.0)
        origins = (to_ros(L.mount), coxa_end, femur_end)
        segments = (coxa_end, femur_end, tip)
        drawn = (coxa_end, femur_end, tibia_end)
        lengths = (d1 / 100.0, d2 / 100.0, tibia_len)
        links = []
        for k, j in enumerate(JOINTS):
            mass = masses[k] / 1000.0
            links.append(LinkDescription(
                name=f"{leg}_{LINKS[k]}", joint=_joint(profile, leg, j), origin=origins[k],
                segment=segments[k], drawn_end=drawn[k], radius=radii[k], length=lengths[k], mass=mass,
                com=segments[k] / 2, inertia=rod_inertia(mass, lengths[k], radii[k], segments[k]),
            ))
        legs.append(LegDescription(leg=leg, links=tuple(links), foot=foot_link(leg), tip=tip))

    return RobotDescription(
        name=profile.name, has_masses=has_masses, trunk_mass=trunk_mass / 1000.0,
        trunk_com=to_ros(profile.body.com), trunk_inertia=trunk_inertia_ros,
        box_centre=to_ros(box_centre), box_half=np.abs(to_ros(box_size / 2.0)), foot_radius=radius / 100.0,
        legs=tuple(legs), stance=stance_theta(profile), stance_height=initial_height(profile, radius),
    )
