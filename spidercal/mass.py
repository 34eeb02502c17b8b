"""Masses and the whole robot's centre of mass.

A profile may give masses (grams): ``body.mass`` for the trunk (with the
battery, the electronics and the hip servos it carries), and per leg
``masses: [coxa, femur, tibia]``, each link with the servo it carries (the
coxa carries the femur servo, the femur the knee servo). Without them the legs
count as massless and ``body.com`` is the whole robot's centre of mass.

Each link's mass sits at the middle of its segment of eq. (2.1)::

    coxa   from joint 1's axis (the mount) to joint 2       T(mount)·Ry(θ1)·(0, 0, d1/2)
    femur  from joint 2 to joint 3                          … ·T(0,0,d1)·Rx(θ2)·(0, 0, d2/2)
    tibia  from joint 3 to the tip                          … ·T(0,0,d2)·Rx(θ3)·(d3x/2, 0, d3/2)

so the robot's centre of mass moves with the legs: a swinging leg carries its
share, and the gait has to hold the whole robot's centre over the feet, not
the trunk's (:func:`robot_com`). All in the body frame, cm; masses in g.
"""

from __future__ import annotations

import numpy as np

from .kinematics import LEGS, LegGeometry
from .profile.model import Profile


def link_centres(leg: LegGeometry, theta: np.ndarray) -> np.ndarray:
    """Centres of the coxa, femur and tibia (``(..., 3, 3)``: link × xyz, cm) for θ ``(..., 3)``."""
    theta = np.asarray(theta, dtype=float)
    t1, t2, t3 = theta[..., 0], theta[..., 1], theta[..., 2]
    s1, c1 = np.sin(t1), np.cos(t1)
    t23 = t2 + t3

    # In the leg plane: distance out from joint 1's axis (radial) and down from joint 2,
    # then turned about y by θ1; the tibia's d3x/2 sits across the plane.
    def place(radial, down, across):
        out = np.empty(theta.shape, dtype=float)
        out[..., 0] = s1 * radial + c1 * across
        out[..., 1] = -down
        out[..., 2] = c1 * radial - s1 * across
        return out + leg.mount_array

    zero = np.zeros_like(t1)
    coxa = place(zero + leg.d1 / 2, zero, zero)
    femur = place(leg.d1 + leg.d2 / 2 * np.cos(t2), leg.d2 / 2 * np.sin(t2), zero)
    knee_r = leg.d1 + leg.d2 * np.cos(t2)
    knee_down = leg.d2 * np.sin(t2)
    tibia = place(knee_r + leg.d3 / 2 * np.cos(t23), knee_down + leg.d3 / 2 * np.sin(t23), zero + leg.d3x / 2)
    return np.stack([coxa, femur, tibia], axis=-2)


def total_mass(profile: Profile) -> float | None:
    """The robot's mass in g, or None when the profile gives no masses."""
    if not profile.has_masses:
        return None
    return float(profile.body.mass) + sum(float(sum(profile.legs[leg].masses)) for leg in LEGS)


class MassModel:
    """A profile's masses as arrays (legs in ``LEGS`` order), for the whole robot's CoM of every
    leg at once (:meth:`com`): made once, asked every tick."""

    def __init__(self, profile: Profile):
        geo = [profile.legs[leg].geometry for leg in LEGS]
        self.mount = np.array([g.mount_array for g in geo])  # (4, 3)
        self.d1, self.d2, self.d3, self.d3x = (np.array([getattr(g, k) for g in geo], dtype=float)
                                               for k in ("d1", "d2", "d3", "d3x"))
        self.trunk = np.asarray([float(v) for v in profile.body.com])
        self.has_masses = profile.has_masses
        self.links = (np.array([[float(v) for v in profile.legs[leg].masses] for leg in LEGS]) if self.has_masses
                      else np.zeros((4, 3)))  # g: coxa, femur, tibia
        self.trunk_mass = float(profile.body.mass) if self.has_masses else 0.0
        self.mass = self.trunk_mass + float(self.links.sum())

    def com(self, theta: np.ndarray) -> np.ndarray:
        """The whole robot's CoM (..., 3), body frame, cm, for θ (..., 4, 3): each link's mass at the
        middle of its segment (the module's docstring) — the links' moments summed in the leg plane
        (out from joint 1's axis, down from joint 2, across the plane), then turned by θ1 once."""
        theta = np.asarray(theta, dtype=float)
        if not self.has_masses:
            return np.broadcast_to(self.trunk, theta.shape[:-2] + (3,)).copy()
        mc, mf, mt = self.links[:, 0], self.links[:, 1], self.links[:, 2]
        t1, t2 = theta[..., 0], theta[..., 1]
        t23 = t2 + theta[..., 2]
        c2, s2 = np.cos(t2), np.sin(t2)
        radial = mc * self.d1 / 2 + mf * (self.d1 + self.d2 / 2 * c2) + mt * (self.d1 + self.d2 * c2 + self.d3 / 2 * np.cos(t23))
        down = mf * self.d2 / 2 * s2 + mt * (self.d2 * s2 + self.d3 / 2 * np.sin(t23))
        across = mt * self.d3x / 2
        s1, c1 = np.sin(t1), np.cos(t1)
        legs = np.stack([s1 * radial + c1 * across, -down, c1 * radial - s1 * across], axis=-1)
        moment = legs.sum(axis=-2) + self.links.sum(axis=1) @ self.mount + self.trunk_mass * self.trunk
        return moment / self.mass


def robot_com(profile: Profile, theta: np.ndarray) -> np.ndarray:
    """The whole robot's centre of mass in the body frame (cm) for θ ``(..., 4, 3)`` (legs in ``LEGS`` order).

    Without masses in the profile: ``body.com`` on every tick (the legs weigh nothing). Leg by
    leg from each link's centre (:func:`link_centres`); :class:`MassModel` is the same sum, in one
    pass for all four legs (equal to round-off), for the motion path's many calls.
    """
    theta = np.asarray(theta, dtype=float)
    trunk = np.asarray([float(v) for v in profile.body.com])
    if not profile.has_masses:
        return np.broadcast_to(trunk, theta.shape[:-2] + (3,)).copy()
    moment = float(profile.body.mass) * trunk
    mass = float(profile.body.mass)
    for i, leg in enumerate(LEGS):
        m = np.asarray([float(v) for v in profile.legs[leg].masses])
        centres = link_centres(profile.legs[leg].geometry, theta[..., i, :])  # (..., 3, 3)
        moment = moment + np.einsum("l,...lx->...x", m, centres)
        mass += float(m.sum())
    return moment / mass
