"""An MJCF model (MuJoCo's XML) of the robot a profile describes.

The numbers (frames, masses, inertias, joints, sizes) come from
:func:`spidercal.description.describe`, which the URDF (:mod:`spidercal.urdf`) shares;
this module only writes them as MJCF.

**Frames.** MuJoCo's world is REP-103 in metres: x forward, y left, z up, the
floor the plane z = 0. The body frame here is x right, y up, z forward in cm
(docs/reference.md#body-frame-and-names), so a point maps by the reflection ``M``::

    ROS x = our z      ROS y = −our x      ROS z = our y        (and ÷ 100: cm → m)

The trunk is a free body whose frame *is* the body frame (origin at the body
centre seen from above, at the body's lowest point), so every position in the
model is ``M·p`` of a body-frame position ``p``. It starts (``qpos0``) at
height ``(body.height + foot_radius) / 100`` m: with the feet at ``y = −H`` in
the body frame their spheres, centred on the eq. (2.1) tips, just touch the
floor.

**Joints exactly as eq. (2.1).** Per leg a chain of bodies, each at identity
orientation in its parent at ``qpos = 0``::

    <LEG>_coxa   at M·mount        hinge <LEG>_1 about ROS (0, 0, −1)   (our +y: Ry(θ1))
    <LEG>_femur  at M·(0, 0, d1)   hinge <LEG>_2 about ROS (0, 1, 0)    (our +x: Rx(θ2))
    <LEG>_tibia  at M·(0, 0, d2)   hinge <LEG>_3 about ROS (0, 1, 0)    (our +x: Rx(θ3))
    foot         at M·(d3x, 0, d3) a sphere geom <LEG>_foot and a site <LEG>_foot

``M`` is a reflection, so a rotation by θ about our axis ``a`` is a rotation
by −θ about ``M·a``: Ry(θ1) about our +y is θ1 about ROS −z, while Rx (about
our +x = ROS −y) becomes θ about ROS +y. So a joint's ``qpos`` is θ of
eq. (2.1), kinematic radians, with no offset and no sign change; its range is
``offset + [negative_limit, positive_limit]``.

**Masses.** With the profile's masses (:attr:`Profile.has_masses`: ``body.mass``
and ``legs.X.masses``, grams) the trunk's mass sits at ``body.com`` and each
link's at the middle of its segment of eq. (2.1) (:mod:`spidercal.mass`): the
coxa from joint 1's axis to joint 2, the femur from joint 2 to joint 3, the
tibia from joint 3 to the tip. Inertias are those of a solid box (the trunk, the
box drawn below) and of solid rods of the links' drawn radius and length.
Without masses: a 500 g trunk at ``body.com`` (which is then the whole
robot's centre of mass) and links of 3 g each.

**Geometry** is simple and only there for contacts and the eye: the trunk a box
spanning the four mounts (from y = 0, the body's lowest point, up to twice the
mounts' or the centre of mass's height); the links capsules along their
segments, the tibia's stopping 1.5 cm short of the tip and thinner than a
foot, so that on its feet only the feet touch the floor. Every geom collides
with the floor (contype 2 / conaffinity 1 against the floor's 1 / 2), none
with another: a trunk or link geom on the floor is body contact, which the
simulator reports.

**Servos.** One ``position`` actuator per joint, named like the joint:
``kp = servo.stiffness`` (N·m/rad), force limited to ``±servo.torque`` (N·m),
no ctrl range (a target past a joint's range drives it into its stop, as a
real servo would). The joint gets ``damping = torque / max_speed`` — the DC
motor's torque-speed line, so at full torque the joint turns at most
``max_speed`` — and ``armature = servo.rotor_inertia`` (kg·m²). Per-joint
overrides are honoured (:meth:`Profile.servo_for`). A joint's range is a hard
stop (as stiff as the contacts), not MuJoCo's default spongy limit.

**Contacts.** condim 3 (sliding friction, no torsional or rolling friction),
``friction`` on the feet and the floor (MuJoCo takes the larger of the two), a
stiff contact (``solref`` time constant 4 ms, or twice the step if that is
longer: a 4 mm foot must not sink into the floor by millimetres, as MuJoCo's
default 20 ms would let it), and elliptic friction cones with ``impratio`` 10
and MuJoCo's no-slip pass, so that a loaded foot sticks instead of creeping
(static friction) and slides only past the friction limit.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

import numpy as np

# the robot's numbers live in spidercal.description (shared with the URDF); the names
# are kept here for the callers of spidercal.sim.model
from ..description import (  # noqa: F401
    COXA_RADIUS,
    DEFAULT_LINK_MASS,
    DEFAULT_TRUNK_MASS,
    FEMUR_RADIUS,
    TIBIA_GAP,
    TIBIA_RADIUS,
    JointDescription,
    describe,
    initial_height,
    joint_range,
    num as _num,
    stance_theta,
    trunk_box,
    vec as _vec,
)
from ..description import rod_inertia as _rod_inertia  # noqa: F401
from ..profile.model import Profile
from ..rep103 import from_ros, to_ros  # noqa: F401 (from_ros: the sim backend's, through spidercal.sim)

#: the stiffest contact MuJoCo integrates well: time constant ≥ 2 steps, s
CONTACT_TIMECONST = 0.004
#: friction's constraint hardness against the normal's: MuJoCo's soft friction lets a
#: loaded foot creep (0.6 mm/s standing, at 1); 10 is MuJoCo's advice for elliptic cones
IMPRATIO = 10.0
#: and MuJoCo's no-slip pass, which removes the creep that remains: static friction holds
NOSLIP_ITERATIONS = 5

GRAVITY = 9.81  # m/s²


def _inertial(pos_m, mass_kg: float, inertia: np.ndarray) -> str:
    full = (inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2])
    return f'<inertial pos="{_vec(pos_m)}" mass="{_num(mass_kg)}" fullinertia="{_vec(full)}"/>'


def _joint_xml(j: JointDescription, indent: str) -> str:
    """A hinge of eq. (2.1) with its servo's damping (the torque-speed line) and rotor inertia."""
    return (f'{indent}<joint name="{j.name}" type="hinge" axis="{_vec(j.axis)}" range="{_num(j.lower)} {_num(j.upper)}" '
            f'damping="{_num(j.damping)}" armature="{_num(j.armature)}"/>')


def mjcf(profile: Profile, robot: Profile | None = None, *, foot_radius: float = 0.4,
         friction: float = 1.0, timestep: float = 0.001) -> str:
    """The MJCF XML of the robot, as a string (see the module's docstring for every convention).

    ``robot`` is the robot as built when it differs from ``profile`` (default: the
    robot is what ``profile`` says): geometry, masses, joint ranges and servos all
    come from it; ``profile`` names the model. ``foot_radius`` in cm,
    ``friction`` the sliding friction coefficient of feet and floor, ``timestep``
    in s. The ``stance`` keyframe holds the robot's neutral stance
    (:func:`spidercal.gait.ticks.stance_q`), trunk at :func:`initial_height`.

    Needs the whole robot (four legs of three joints); raises ``ValueError`` for
    a non-positive foot radius, friction or time step.
    """
    built = robot if robot is not None else profile
    for name, value in (("foot_radius", foot_radius), ("friction", friction), ("timestep", timestep)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number, got {value!r}")
    robot_d = describe(built, foot_radius=foot_radius)
    timeconst = max(CONTACT_TIMECONST, 2.0 * timestep)
    start = [0.0, 0.0, robot_d.stance_height]

    out: list[str] = []
    w = out.append
    title = f"spidercal {profile.name}" + (f" (built as {built.name})" if robot is not None and built.name != profile.name else "")
    w(f"<mujoco model={quoteattr(title)}>")
    w("  <!-- generated by spidercal (spidercal.sim.model.mjcf): REP-103 axes, metres, kg, N·m;")
    w("       joint positions are the kinematic angles θ of eq. (2.1); see spidercal/sim/model.py -->")
    w('  <compiler angle="radian" autolimits="true"/>')
    w(f'  <option timestep="{_num(timestep)}" gravity="0 0 {_num(-GRAVITY)}" integrator="implicitfast" '
      f'cone="elliptic" impratio="{_num(IMPRATIO)}" noslip_iterations="{NOSLIP_ITERATIONS}"/>')
    w("  <default>")
    w(f'    <geom contype="2" conaffinity="1" condim="3" friction="{_num(friction)} 0 0" '
      f'solref="{_num(timeconst)} 1" rgba="0.7 0.7 0.75 1"/>')
    w(f'    <joint solreflimit="{_num(timeconst)} 1"/>')
    w('    <site size="0.002" rgba="1 0.2 0.2 1"/>')
    w("  </default>")
    w("  <worldbody>")
    w('    <light name="sun" pos="0 0 1.5" dir="0 0 -1" directional="true"/>')
    w(f'    <geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="2" condim="3" '
      f'friction="{_num(friction)} 0 0" solref="{_num(timeconst)} 1" rgba="0.35 0.4 0.45 1"/>')
    w(f'    <body name="trunk" pos="{_vec(start)}">')
    w('      <freejoint name="trunk"/>')
    w("      " + _inertial(robot_d.trunk_com, robot_d.trunk_mass, robot_d.trunk_inertia))
    w(f'      <geom name="trunk" type="box" pos="{_vec(robot_d.box_centre)}" size="{_vec(robot_d.box_half)}" '
      f'rgba="0.3 0.5 0.8 1"/>')
    for leg_d in robot_d.legs:
        # a chain of bodies, each at identity orientation in its parent at qpos = 0
        depth = len(leg_d.links)
        for k, link in enumerate(leg_d.links):
            pad = "      " + "  " * k
            w(f'{pad}<body name="{link.name}" pos="{_vec(link.origin)}">')
            w(_joint_xml(link.joint, pad + "  "))
            w(pad + "  " + _inertial(link.com, link.mass, link.inertia))
            w(f'{pad}  <geom name="{link.name}" type="capsule" fromto="0 0 0 {_vec(link.drawn_end)}" size="{_num(link.radius)}"/>')
        pad = "      " + "  " * depth
        w(f'{pad}<geom name="{leg_d.foot}" type="sphere" pos="{_vec(leg_d.tip)}" size="{_num(robot_d.foot_radius)}" '
          f'rgba="0.15 0.15 0.15 1"/>')
        w(f'{pad}<site name="{leg_d.foot}" pos="{_vec(leg_d.tip)}"/>')
        for k in reversed(range(depth)):
            w("      " + "  " * k + "</body>")
    w("    </body>")
    w("  </worldbody>")
    w("  <actuator>")
    for j in robot_d.joints:
        w(f'    <position name="{j.name}" joint="{j.name}" kp="{_num(j.stiffness)}" '
          f'forcerange="{_num(-j.effort)} {_num(j.effort)}"/>')
    w("  </actuator>")
    stance = robot_d.stance
    qpos = list(start) + [1.0, 0.0, 0.0, 0.0] + [float(v) for v in stance.ravel()]
    w("  <keyframe>")
    w(f'    <key name="stance" qpos="{_vec(qpos)}" ctrl="{_vec(stance.ravel())}"/>')
    w("  </keyframe>")
    w("</mujoco>")
    return "\n".join(out) + "\n"

