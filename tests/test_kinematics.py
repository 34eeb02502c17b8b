"""FK against thesis equation (2.1) written out as matrices; IK round trips; the calibration chain."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spidercal.kinematics import (
    LEGS,
    REACH_INSIDE_D3X,
    REACH_TOO_CLOSE,
    REACH_TOO_FAR,
    forward,
    inverse,
    q_to_sigma,
    q_to_theta,
    sigma_to_q,
    sigma_to_us,
    theta_to_q,
    us_to_sigma,
)
from spidercal.profile import load

PROFILE = load()


def T(x, y, z):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def Ry(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def Rx(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def eq_2_1(leg, t1, t2, t3):
    """p = T(dx,dy,dz)·Ry(θ1)·T(0,0,d1)·Rx(θ2)·T(0,0,d2)·Rx(θ3)·T(d3x,0,d3)·(0,0,0,1)."""
    dx, dy, dz = leg.mount
    m = T(dx, dy, dz) @ Ry(t1) @ T(0, 0, leg.d1) @ Rx(t2) @ T(0, 0, leg.d2) @ Rx(t3) @ T(leg.d3x, 0, leg.d3)
    return (m @ np.array([0, 0, 0, 1.0]))[:3]


def joint_ranges(leg):
    """Kinematic angle ranges (θ) of one leg's joints under the reference calibration."""
    out = []
    for j in (1, 2, 3):
        lo, hi = PROFILE.limits(leg, j)
        off = float(PROFILE.joint(leg, j).offset)
        out.append((off + lo, off + hi))
    return out


def thetas(leg):
    (a1, b1), (a2, b2), (a3, b3) = joint_ranges(leg)
    return st.tuples(
        st.floats(a1, b1, allow_nan=False),
        st.floats(a2, b2, allow_nan=False),
        st.floats(a3, b3, allow_nan=False),
    )


@pytest.mark.parametrize("leg", LEGS)
@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_fk_is_equation_2_1(leg, data):
    t = data.draw(thetas(leg))
    geo = PROFILE.legs[leg].geometry
    assert np.abs(forward(geo, np.array(t)) - eq_2_1(geo, *t)).max() < 1e-9


def test_fk_vectorised_matches_one_by_one():
    geo = PROFILE.legs["RB"].geometry
    rng = np.random.default_rng(7)
    theta = rng.uniform(-2, 2, size=(50, 3))
    many = forward(geo, theta)
    for row, foot in zip(theta, many):
        assert np.abs(foot - eq_2_1(geo, *row)).max() < 1e-12


def test_fk_at_the_zero_pose_points_each_leg_into_its_quadrant():
    # q = 0 for every joint: θ = offset; RF's foot is right-front, LB's left-back, ...
    signs = {"RF": (1, 1), "RB": (1, -1), "LF": (-1, 1), "LB": (-1, -1)}
    for leg in LEGS:
        theta = np.array([float(PROFILE.joint(leg, j).offset) for j in (1, 2, 3)])
        x, y, z = forward(PROFILE.legs[leg].geometry, theta)
        assert (np.sign(x), np.sign(z)) == signs[leg]
        assert y < 0  # the foot is below the body


def _ambiguous(geo, theta, hip_range):
    """True where a second joint solution within joint 1's range reaches the same foot.

    Seen from above the foot is R·u + d3x·u⊥ from the hip axis; the other leg plane
    has R' = −R and θ1' = θ1 + atan2(d3x, R) − atan2(d3x, −R). It is a second answer
    when θ1' is within joint 1's range and the folded two-link arm reaches with R'.
    """
    t1, t2, t3 = theta[..., 0], theta[..., 1], theta[..., 2]
    radial = geo.d1 + geo.d2 * np.cos(t2) + geo.d3 * np.cos(t2 + t3)
    down = geo.d2 * np.sin(t2) + geo.d3 * np.sin(t2 + t3)
    alt = t1 + np.arctan2(geo.d3x, radial) - np.arctan2(geo.d3x, -radial)
    alt = t1 + np.mod(alt - t1 + np.pi, 2 * np.pi) - np.pi
    lo, hi = hip_range
    in_range = (alt >= lo - 1e-6) & (alt <= hi + 1e-6)
    dist = np.hypot(-radial - geo.d1, down)
    reaches = (dist <= geo.d2 + geo.d3 + 1e-9) & (dist >= abs(geo.d2 - geo.d3) - 1e-9)
    return in_range & reaches


@pytest.mark.parametrize("leg", LEGS)
@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_ik_round_trip_over_the_joint_ranges(leg, data):
    t = np.array(data.draw(thetas(leg)))
    geo = PROFILE.legs[leg].geometry
    foot = forward(geo, t)
    sol = inverse(geo, foot, hip_zero=float(PROFILE.joint(leg, 1).offset), hip_range=PROFILE.hip_range(leg))
    assert sol.all_reachable
    # the foot always comes back; the angles too wherever the solution is unique
    assert np.abs(forward(geo, sol.theta) - foot).max() < 1e-9
    if not _ambiguous(geo, t, PROFILE.hip_range(leg)):
        assert np.abs(sol.theta - t).max() < 1e-9


def test_ik_at_the_edge_of_joint_1_keeps_the_leg_plane_pointing_at_the_foot():
    # found by hypothesis: θ1 exactly on RF.1's negative limit, knee folded so that the
    # leg plane's reach R is just above |d3x|; rounding put θ1 a hair outside the range
    geo = PROFILE.legs["RF"].geometry
    t = np.array([0.0, 0.5, 2.125])
    sol = inverse(geo, forward(geo, t), hip_zero=math.pi / 4, hip_range=PROFILE.hip_range("RF"))
    assert np.abs(sol.theta - t).max() < 1e-9


@pytest.mark.parametrize("leg", LEGS)
def test_ik_vectorised_round_trip_many_targets(leg):
    rng = np.random.default_rng(42)
    ranges = np.array(joint_ranges(leg))
    theta = rng.uniform(ranges[:, 0], ranges[:, 1], size=(200_000, 3))
    geo = PROFILE.legs[leg].geometry
    foot = forward(geo, theta)
    sol = inverse(geo, foot, hip_zero=float(PROFILE.joint(leg, 1).offset), hip_range=PROFILE.hip_range(leg))
    assert sol.reachable.all()
    unique = ~_ambiguous(geo, theta, PROFILE.hip_range(leg))
    assert unique.mean() > 0.95
    assert np.abs(sol.theta - theta)[unique].max() < 1e-9
    assert np.abs(forward(geo, sol.theta) - foot).max() < 1e-9


def test_ik_reports_unreachable_targets_instead_of_clipping():
    geo = PROFILE.legs["RF"].geometry
    hip = np.array(geo.mount)
    targets = np.array(
        [
            hip + [30.0, -5.0, 30.0],  # far beyond d1 + d2 + d3
            hip + [0.1, -1.0, 0.1],  # inside the tip-offset circle around the hip axis
            hip + [3.22 * 0.7071 + 0.2, 0.0, 3.22 * 0.7071],  # right at joint 2: nearer than |d2 − d3|
            hip + [8.0, -6.0, 8.0],  # fine
        ]
    )
    sol = inverse(geo, targets, hip_zero=math.pi / 4)
    assert sol.reason.tolist() == [REACH_TOO_FAR, REACH_INSIDE_D3X, REACH_TOO_CLOSE, 0]
    assert sol.reachable.tolist() == [False, False, False, True]
    assert np.isnan(sol.theta[:3]).all() and np.isfinite(sol.theta[3]).all()


def test_ik_keeps_back_legs_angles_continuous_across_180_degrees():
    # RB works around θ1 = 135° .. 180°; LB around −180° .. −90°. Straight back (θ1 = ±π)
    # must come out near the hip zero, not wrapped to the other side.
    for leg, zero in (("RB", 0.75 * math.pi), ("LB", -0.75 * math.pi)):
        geo = PROFILE.legs[leg].geometry
        t = np.array([math.copysign(math.pi, zero) - math.copysign(0.01, zero), -0.4, 1.8])
        sol = inverse(geo, forward(geo, t), hip_zero=zero, hip_range=PROFILE.hip_range(leg))
        assert abs(sol.theta[0] - t[0]) < 1e-9


@given(
    st.floats(-2, 2),
    st.sampled_from([1, -1]),
    st.floats(-0.3, 0.3),
    st.floats(-1.5, 1.5),
    st.floats(1000, 2000),
    st.floats(300, 1000),
)
def test_calibration_chain_round_trips(q, direction, assembly, offset, center, per_rad):
    theta = q_to_theta(q, offset)
    assert theta_to_q(theta, offset) == pytest.approx(q, abs=1e-12)
    sigma = q_to_sigma(q, direction, assembly)
    us = sigma_to_us(sigma, center, per_rad)
    assert sigma_to_q(us_to_sigma(us, center, per_rad), direction, assembly) == pytest.approx(q, abs=1e-9)


def test_calibration_chain_matches_spec_convention():
    # the calibration chain (docs/reference.md): at q = assembly_offset the servo is at its pulse centre; direction flips σ.
    assert sigma_to_us(q_to_sigma(0.02, -1, 0.02), 1500, 636.62) == 1500
    assert q_to_sigma(0.12, -1, 0.02) == pytest.approx(-0.1)
    assert sigma_to_us(math.pi / 2, 1500, 636.62) == pytest.approx(1500 + 1000, abs=0.01)  # 1000 µs per 90°
    cal = PROFILE.calibration()
    assert cal.offset.shape == (4, 3)
    assert cal.channel.tolist() == [[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11]]
    # thesis table 6: RF.2 positive limit 0.34π + 0.02; LB.3 positive 0.34π − 0.2
    assert cal.upper[0, 1] == pytest.approx(0.34 * math.pi + 0.02)
    assert cal.upper[3, 2] == pytest.approx(0.34 * math.pi - 0.2)
    # left out of the file: the servo's edge, assembly_offset − 0.34π
    assert cal.lower[0, 1] == pytest.approx(0.02 - 0.34 * math.pi)


def test_all_four_legs_at_once_agree_with_each_leg_alone():
    """The drive's one-pass IK and FK of every leg (Robot.ik/fk) are :func:`inverse` and
    :func:`forward` leg by leg: the same angles, the same reachability, the same feet."""
    from spidercal.robot import Robot

    profile = load()
    robot = Robot(profile)
    rng = np.random.default_rng(7)
    feet = rng.uniform(-28.0, 28.0, size=(3000, 4, 3))
    feet[:, :, 1] = rng.uniform(-14.0, 2.0, size=(3000, 4))  # mostly below the hips: reachable and not
    theta, ok = robot.ik(feet)
    assert 0.1 < ok.mean() < 0.9  # both kinds in the sample
    for i, leg in enumerate(LEGS):
        geo = profile.legs[leg].geometry
        sol = inverse(geo, feet[:, i], float(profile.joint(leg, 1).offset), profile.hip_range(leg))
        assert np.array_equal(ok[:, i], sol.reachable)
        assert np.array_equal(theta[:, i], sol.theta, equal_nan=True)
        reach = theta[ok[:, i], i]
        assert np.array_equal(robot.fk(theta)[ok[:, i], i], forward(geo, reach))
        assert np.allclose(forward(geo, reach), feet[ok[:, i], i], atol=1e-9)
