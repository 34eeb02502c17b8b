"""An MJCF model (MuJoCo's XML) of the robot a profile describes.

**Frames.** MuJoCo's world is REP-103 in metres: x forward, y left, z up, the
floor the plane z = 0. The body frame here is x right, y up, z forward in cm
(SPEC §1.1), so a point maps by the reflection ``M``::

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

from ..kinematics import JOINTS, LEGS, q_to_theta
from ..profile.model import Profile
from ..rep103 import from_ros, to_ros  # noqa: F401 (from_ros: the sim backend's, through spidercal.sim)

#: masses used when the profile gives none, g
DEFAULT_TRUNK_MASS = 500.0
DEFAULT_LINK_MASS = 3.0

#: drawn radii of the links, cm
COXA_RADIUS = 0.6
FEMUR_RADIUS = 0.5
TIBIA_RADIUS = 0.3
#: the tibia's capsule ends this far short of the tip (cm): the foot alone touches
TIBIA_GAP = 1.5

#: the stiffest contact MuJoCo integrates well: time constant ≥ 2 steps, s
CONTACT_TIMECONST = 0.004
#: friction's constraint hardness against the normal's: MuJoCo's soft friction lets a
#: loaded foot creep (0.6 mm/s standing, at 1); 10 is MuJoCo's advice for elliptic cones
IMPRATIO = 10.0
#: and MuJoCo's no-slip pass, which removes the creep that remains: static friction holds
NOSLIP_ITERATIONS = 5

GRAVITY = 9.81  # m/s²


def _num(v: float) -> str:
    # 12 significant digits: lengths below 1 m to 1e-12 m, far finer than eq. (2.1) needs
    v = float(v)
    return "0" if v == 0 else f"{v:.12g}"


def _vec(v) -> str:
    return " ".join(_num(x) for x in np.asarray(v, dtype=float).ravel())


def _rod_inertia(mass_kg: float, length_m: float, radius_m: float, direction) -> np.ndarray:
    """Inertia (3×3, kg·m²) of a solid rod along unit ``direction`` about its centre."""
    axial = mass_kg * radius_m**2 / 2.0
    across = mass_kg * (3.0 * radius_m**2 + length_m**2) / 12.0
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    return across * np.eye(3) + (axial - across) * np.outer(u, u)


def _inertial(pos_m, mass_kg: float, inertia: np.ndarray) -> str:
    full = (inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2])
    return f'<inertial pos="{_vec(pos_m)}" mass="{_num(mass_kg)}" fullinertia="{_vec(full)}"/>'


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


def _joint_xml(profile: Profile, leg: str, j: int, axis: str, indent: str) -> str:
    """A hinge of eq. (2.1) with its servo's damping (the torque-speed line) and rotor inertia."""
    servo = profile.servo_for(leg, j)
    lo, hi = joint_range(profile, leg, j)
    damping = float(servo.torque) / float(servo.max_speed)
    return (f'{indent}<joint name="{leg}_{j}" type="hinge" axis="{axis}" range="{_num(lo)} {_num(hi)}" '
            f'damping="{_num(damping)}" armature="{_num(servo.rotor_inertia)}"/>')


def initial_height(profile: Profile, foot_radius: float) -> float:
    """The trunk origin's height above the floor (m) at which the feet at y = −H touch it."""
    return (float(profile.body.height) + foot_radius) / 100.0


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
    has_masses = built.has_masses
    trunk_mass = float(built.body.mass) if has_masses else DEFAULT_TRUNK_MASS
    timeconst = max(CONTACT_TIMECONST, 2.0 * timestep)
    box_centre, box_size = trunk_box(built)
    size_m = box_size / 100.0
    trunk_inertia = trunk_mass / 1000.0 / 12.0 * np.diag([
        size_m[1] ** 2 + size_m[2] ** 2,  # in our frame: x (across) ...
        size_m[0] ** 2 + size_m[2] ** 2,  # ... y (up) ...
        size_m[0] ** 2 + size_m[1] ** 2,  # ... z (forward)
    ])
    # the box's principal axes in ROS order: ROS x = our z, ROS y = our x, ROS z = our y
    trunk_inertia_ros = np.diag([trunk_inertia[2, 2], trunk_inertia[0, 0], trunk_inertia[1, 1]])
    start = [0.0, 0.0, initial_height(built, foot_radius)]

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
    w("      " + _inertial(to_ros(built.body.com), trunk_mass / 1000.0, trunk_inertia_ros))
    w(f'      <geom name="trunk" type="box" pos="{_vec(to_ros(box_centre))}" size="{_vec(np.abs(to_ros(box_size / 2.0)))}" '
      f'rgba="0.3 0.5 0.8 1"/>')
    for leg in LEGS:
        L = built.legs[leg]
        d1, d2, d3, d3x = (float(v) for v in (L.d1, L.d2, L.d3, L.d3x))
        masses = [float(v) for v in L.masses] if has_masses else [DEFAULT_LINK_MASS] * 3
        # link directions and centres in each link's own frame (ROS, m): eq. (2.1) mapped by M
        coxa_end = to_ros([0.0, 0.0, d1])
        femur_end = to_ros([0.0, 0.0, d2])
        tip = to_ros([d3x, 0.0, d3])
        tibia_len = float(np.linalg.norm(tip))
        tibia_end = tip * max(0.0, 1.0 - TIBIA_GAP / 100.0 / tibia_len)
        r_coxa, r_femur, r_tibia = COXA_RADIUS / 100.0, FEMUR_RADIUS / 100.0, min(TIBIA_RADIUS, foot_radius) / 100.0

        w(f'      <body name="{leg}_coxa" pos="{_vec(to_ros(L.mount))}">')
        w(_joint_xml(built, leg, 1, "0 0 -1", "        "))
        w("        " + _inertial(coxa_end / 2, masses[0] / 1000.0, _rod_inertia(masses[0] / 1000.0, d1 / 100.0, r_coxa, coxa_end)))
        w(f'        <geom name="{leg}_coxa" type="capsule" fromto="0 0 0 {_vec(coxa_end)}" size="{_num(r_coxa)}"/>')
        w(f'        <body name="{leg}_femur" pos="{_vec(coxa_end)}">')
        w(_joint_xml(built, leg, 2, "0 1 0", "          "))
        w("          " + _inertial(femur_end / 2, masses[1] / 1000.0, _rod_inertia(masses[1] / 1000.0, d2 / 100.0, r_femur, femur_end)))
        w(f'          <geom name="{leg}_femur" type="capsule" fromto="0 0 0 {_vec(femur_end)}" size="{_num(r_femur)}"/>')
        w(f'          <body name="{leg}_tibia" pos="{_vec(femur_end)}">')
        w(_joint_xml(built, leg, 3, "0 1 0", "            "))
        w("            " + _inertial(tip / 2, masses[2] / 1000.0, _rod_inertia(masses[2] / 1000.0, tibia_len, r_tibia, tip)))
        w(f'            <geom name="{leg}_tibia" type="capsule" fromto="0 0 0 {_vec(tibia_end)}" size="{_num(r_tibia)}"/>')
        w(f'            <geom name="{leg}_foot" type="sphere" pos="{_vec(tip)}" size="{_num(foot_radius / 100.0)}" '
          f'rgba="0.15 0.15 0.15 1"/>')
        w(f'            <site name="{leg}_foot" pos="{_vec(tip)}"/>')
        w("          </body>")
        w("        </body>")
        w("      </body>")
    w("    </body>")
    w("  </worldbody>")
    w("  <actuator>")
    for leg in LEGS:
        for j in JOINTS:
            s = built.servo_for(leg, j)
            torque = float(s.torque)
            w(f'    <position name="{leg}_{j}" joint="{leg}_{j}" kp="{_num(s.stiffness)}" '
              f'forcerange="{_num(-torque)} {_num(torque)}"/>')
    w("  </actuator>")
    stance = stance_theta(built)
    qpos = list(start) + [1.0, 0.0, 0.0, 0.0] + [float(v) for v in stance.ravel()]
    w("  <keyframe>")
    w(f'    <key name="stance" qpos="{_vec(qpos)}" ctrl="{_vec(stance.ravel())}"/>')
    w("  </keyframe>")
    w("</mujoco>")
    return "\n".join(out) + "\n"


def stance_theta(profile: Profile) -> np.ndarray:
    """θ (4, 3) of the neutral stance (rad, legs in ``LEGS`` order): q of
    :func:`~spidercal.gait.ticks.stance_q` plus each joint's offset."""
    from ..gait.ticks import stance_q

    return profile.calibration().theta(np.asarray(stance_q(profile), dtype=float))
