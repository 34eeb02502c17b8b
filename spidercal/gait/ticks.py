"""A walk's control ticks (:class:`Ticks`) and the neutral stance's joint angles (:func:`stance_q`).

The crawl (:mod:`.crawl`) and the drive (:mod:`.drive`, via :func:`.walk.drive_walk`) fill
a :class:`Ticks` — body poses, feet, θ, q, µs and the margins, tick by tick — which the
CLI, the trace (:mod:`.trace`), the plot and the benchmarks read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..profile.model import Profile


@dataclass
class Ticks:
    """The whole walk, tick by tick. Arrays have a leading tick axis ``T``."""

    t: np.ndarray  # (T,) s from the start of the walk
    phase: list[str]  # (T,) phase label
    body: np.ndarray  # (T, 3) world x, z, yaw
    stance: list[list[str]]  # (T,) legs on the ground
    feet: np.ndarray  # (T, 4, 3) body frame, legs in LEGS order
    theta: np.ndarray  # (T, 4, 3)
    q: np.ndarray  # (T, 4, 3)
    us: np.ndarray  # (T, 4, 3)
    margin: np.ndarray  # (T,) CoM margin over the support polygon, cm
    com: np.ndarray | None = None  # (T, 2) the robot's CoM ground point, world
    zmp: np.ndarray | None = None  # (T, 2) its zero-moment point (docs/reference.md#what-every-tick-keeps), world
    zmp_margin: np.ndarray | None = None  # (T,) the ZMP's margin over the support polygon, cm
    sag: np.ndarray | None = None  # (T, 4, 3) rad each servo gives under its load: theta = offset + q + sag
    torque_need: np.ndarray | None = None  # (T, 4, 3) share of its stall torque each servo needs

    @property
    def max_sag(self) -> float | None:
        """The largest aim-off of any servo, rad."""
        return float(np.max(np.abs(self.sag))) if self.sag is not None and self.sag.size else None

    @property
    def max_torque_share(self) -> float | None:
        """The largest share of its stall torque any servo needs (load and back-EMF; above 1 it lags)."""
        return float(np.max(self.torque_need)) if self.torque_need is not None and self.torque_need.size else None

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    @property
    def min_margin(self) -> float | None:
        """The smallest margin while a foot is in the air (three feet down), cm."""
        lifted = [m for m, st in zip(self.margin, self.stance) if len(st) == 3]
        return float(min(lifted)) if lifted else None

    @property
    def min_zmp_margin(self) -> float | None:
        """The ZMP's smallest margin over the planted feet, on any tick, cm."""
        if self.zmp_margin is None or not len(self.zmp_margin):
            return None
        return float(np.min(self.zmp_margin))

    @property
    def max_body_accel(self) -> float | None:
        """The CoM's largest horizontal acceleration, cm/s²."""
        if self.com is None or len(self.com) < 2:
            return None
        from .zmp import accel

        dt = float(self.t[1] - self.t[0])
        return float(np.max(np.linalg.norm(accel(np.concatenate([self.com[:1], self.com]), dt)[1:], axis=1)))


def joint_angles(profile: Profile, feet: np.ndarray, label) -> np.ndarray:
    """θ (T, 4, 3) for feet (T, 4, 3); Refused naming the first unreachable tick."""
    from ..stance import foot_angles

    return foot_angles(profile, feet, label)


def stance_q(profile: Profile) -> np.ndarray:
    """q (4, 3) of the neutral stance: every foot at its sector centre on the ground."""
    from ..stance import neutral_stance

    return neutral_stance(profile).q

