"""The robot in ROS's terms (REP-103): axes, units and the names every export shares.

**Axes.** ROS is x forward, y left, z up, in metres, yaw counter-clockwise seen from
above. The body frame here (docs/reference.md#body-frame-and-names) is x right, y up,
z forward, in cm, and a positive turn is clockwise. A point maps by the reflection ``M``::

    ROS x = our z      ROS y = −our x      ROS z = our y        (and ÷ 100: cm → m)

``M`` is a reflection, so a rotation by θ about our axis ``a`` is a rotation by −θ
about ``M·a``: joint 1 (θ1 about our +y) turns by θ1 about ROS −z, joints 2 and 3 (about
our +x = ROS −y) by θ about ROS +y. So a joint's position in ROS *is* θ of eq. (2.1),
kinematic radians, with no offset and no sign change.

**Names** (the same in the URDF, the MJCF and an MCAP trace;
docs/reference.md#body-frame-and-names): ``base_link`` at the body frame's origin; per
leg the joints ``<LEG>_1``, ``<LEG>_2``, ``<LEG>_3`` and the link ``<LEG>_foot`` at the
eq. (2.1) tip; the world frame of a walk is ``world`` (the body frame at the start, on
the ground: the body stands ``body.height`` above it).
"""

from __future__ import annotations

import math

import numpy as np

from .kinematics import JOINTS, LEGS

BASE_LINK = "base_link"
WORLD = "world"


def joint_name(leg: str, joint: int) -> str:
    """``RF_2``: the joint of leg ``leg``, number ``joint`` (1 hip yaw, 2 hip pitch, 3 knee)."""
    return f"{leg}_{joint}"


def foot_link(leg: str) -> str:
    """``RF_foot``: the link at the leg's eq. (2.1) tip."""
    return f"{leg}_foot"


#: the twelve joints in the order of every array here: legs as ``LEGS``, joints 1–3
JOINT_NAMES = tuple(joint_name(leg, j) for leg in LEGS for j in JOINTS)


def to_ros(p) -> np.ndarray:
    """Body-frame point(s) ``(..., 3)`` in cm → ROS coordinates in m (the reflection M)."""
    p = np.asarray(p, dtype=float)
    return np.stack([p[..., 2], -p[..., 0], p[..., 1]], axis=-1) / 100.0


def from_ros(p) -> np.ndarray:
    """ROS point(s) ``(..., 3)`` in m → body-frame coordinates in cm (M⁻¹)."""
    p = np.asarray(p, dtype=float)
    return np.stack([-p[..., 1], p[..., 2], p[..., 0]], axis=-1) * 100.0


def body_pose(x: float, z: float, yaw: float, height: float) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """``world → base_link`` for a body pose of a walk (x right, z forward, cm; yaw rad,
    + clockwise; the body ``height`` cm above the ground): ROS translation (m) and
    quaternion ``(x, y, z, w)`` — a turn about ROS +z by −yaw."""
    translation = tuple(float(v) for v in to_ros([x, height, z]))
    half = -0.5 * yaw
    return translation, (0.0, 0.0, math.sin(half), math.cos(half))
