"""The neutral stance: every foot at its sector's centre C_i, on the ground.

It is where a walk starts and ends, what ``spidercal stand`` goes to, what the
validator checks the standing robot at, and where the models (URDF, MJCF) put their
joints. Worked out here once, from the profile's sectors (:mod:`spidercal.reach`) and
the inverse kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import Refused
from .kinematics import LEGS, inverse
from .profile.model import Profile


@dataclass(frozen=True)
class NeutralStance:
    """Legs in ``LEGS`` order: ``feet`` (4, 3) cm in the body frame, ``theta`` (4, 3) the
    kinematic angles of eq. (2.1), ``q`` (4, 3) the joint commands."""

    feet: np.ndarray
    theta: np.ndarray
    q: np.ndarray


def foot_angles(profile: Profile, feet: np.ndarray, label) -> np.ndarray:
    """θ (T, 4, 3) for feet (T, 4, 3) in the body frame; :class:`Refused` naming the first
    tick (``label(k)``) a leg cannot reach."""
    theta = np.empty_like(feet)
    for i, leg in enumerate(LEGS):
        sol = inverse(profile.legs[leg].geometry, feet[:, i, :], float(profile.joint(leg, 1).offset), profile.hip_range(leg))
        if not sol.all_reachable:
            bad = int(np.argmin(sol.reachable))
            x, y, z = feet[bad, i]
            raise Refused(f"{label(bad)}: {leg} cannot reach ({x:+.2f}, {y:+.2f}, {z:+.2f}) cm; nothing moved")
        theta[:, i, :] = sol.theta
    return theta


def neutral_stance(profile: Profile) -> NeutralStance:
    """The neutral stance of ``profile`` (:class:`Refused` when a leg cannot reach its C_i)."""
    from .reach import sectors

    secs = sectors(profile)
    feet = np.array([[secs[leg].centre[0], secs[leg].ground_y, secs[leg].centre[1]] for leg in LEGS])
    theta = foot_angles(profile, feet[None], lambda k: "the neutral stance")[0]
    return NeutralStance(feet, theta, profile.calibration().q(theta))
