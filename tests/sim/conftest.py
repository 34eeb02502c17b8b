"""The simulated robot: the bundled profile, and a walk streamed through the Rig into it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from spidercal.gait.ticks import stance_q
from spidercal.gait.walk import plan_walk
from spidercal.kinematics import JOINTS, LEGS
from spidercal.profile import load
from spidercal.rig import Rig
from spidercal.sim import SimBackend, SimReport


@pytest.fixture
def profile():
    return load()


def flipped(leg: str, joint: int):
    """The bundled robot with one servo mounted the other way round (direction flipped)."""
    robot = load()
    jt = robot.joint(leg, joint)
    jt.direction = -jt.direction
    return robot


def tolerance(dx: float, dz: float) -> float:
    """How far a walk may end from its planned pose: 1 cm + 2 % of the distance."""
    return 1.0 + 0.02 * math.hypot(dx, dz)


def stance_target(profile) -> dict:
    q = stance_q(profile)
    return {(leg, j): float(q[i][j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS}


@dataclass
class Walked:
    report: SimReport
    expected: tuple[float, float, float]
    duration: float  # s, the walk's own timing
    backend: SimBackend


def walk(dx: float, dz: float, phi: float, profile=None, robot=None, sag: bool = True, **sim) -> Walked:
    """A walk (plan_walk: the crawl), streamed through the Rig and its safety gate into the
    simulator at the walk's own timing, then held 0.5 s."""
    profile = profile or load()
    planned = plan_walk(profile, dx, dz, phi, sag=sag)
    backend = SimBackend(profile=profile, robot=robot, **sim)
    rig = Rig(profile, backend, realtime=False)
    rig.connect()
    rig.move(stance_target(profile))
    backend.reset_metrics()
    rig.stream(planned.ticks.q)
    expected = planned.final_pose
    return Walked(backend.report(expected=expected), expected, planned.duration, backend)
