"""The MJCF model: eq. (2.1) exactly, the servos, the masses, what collides (docs/reference.md, Body frame and names)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from spidercal.kinematics import JOINTS, LEGS, forward
from spidercal.mass import robot_com, total_mass
from spidercal.profile import parse_profile
from spidercal.sim import mjcf
from spidercal.sim.model import stance_theta

from ..conftest import edit


def compiled(profile, **kw):
    model = mujoco.MjModel.from_xml_string(mjcf(profile, **kw))
    return model, mujoco.MjData(model)


def ours(ros_m) -> np.ndarray:
    """A MuJoCo (REP-103, m) point in our body-frame axes, cm: x = −ROS y, y = ROS z, z = ROS x."""
    x, y, z = np.asarray(ros_m, dtype=float)
    return np.array([-y, z, x]) * 100.0


def set_theta(model, data, theta) -> None:
    """Trunk at the identity pose at the origin, every joint at θ (4, 3)."""
    data.qpos[:] = 0.0
    data.qpos[3] = 1.0
    for i, leg in enumerate(LEGS):
        for j in JOINTS:
            data.qpos[model.joint(f"{leg}_{j}").qposadr[0]] = theta[i][j - 1]


@pytest.mark.parametrize("leg", LEGS)
def test_foot_sites_are_the_tips_of_eq_2_1(profile, leg):
    model, data = compiled(profile)
    cal = profile.calibration()
    rng = np.random.default_rng(2022)
    i = LEGS.index(leg)
    worst = 0.0
    for _ in range(200):
        theta = cal.offset + rng.uniform(cal.lower, cal.upper)
        set_theta(model, data, theta)
        mujoco.mj_kinematics(model, data)
        site = ours(data.site(f"{leg}_foot").xpos)
        worst = max(worst, float(np.abs(site - forward(profile.legs[leg].geometry, theta[i])).max()))
    assert worst < 1e-9


def test_joints_turn_the_way_theta_does(profile):
    """A positive θ1 turns the leg toward +x (a right turn seen from above), a positive θ2 lowers the foot."""
    model, data = compiled(profile)
    theta = stance_theta(profile)
    set_theta(model, data, theta)
    mujoco.mj_kinematics(model, data)
    before = ours(data.site("RF_foot").xpos)
    theta[0, 0] += 0.1
    theta[0, 1] += 0.1
    set_theta(model, data, theta)
    mujoco.mj_kinematics(model, data)
    after = ours(data.site("RF_foot").xpos)
    bearing = lambda p: math.atan2(p[0] - 5.2462, p[2] - 7.4962)  # from RF's hip, from +z toward +x
    assert bearing(after) > bearing(before)
    assert after[1] < before[1]


def test_joints_ranges_and_servos_come_from_the_profile(reference_text):
    # one joint with its own servo: a stronger, stiffer, slower one
    overrides = "torque: 0.5\n        stiffness: 12\n        max_speed: 4.0\n        rotor_inertia: 3e-4\n        "
    text = edit(reference_text, "- channel: 1 ", "- " + overrides + "channel: 1 ")
    p = parse_profile(text, "robot.yaml")
    assert p.servo_for("RF", 2).torque == 0.5
    model, _ = compiled(p)
    for leg in LEGS:
        for j in JOINTS:
            name = f"{leg}_{j}"
            servo = p.servo_for(leg, j)
            lo, hi = p.limits(leg, j)
            offset = float(p.joint(leg, j).offset)
            jnt = model.joint(name)
            assert jnt.range == pytest.approx([offset + lo, offset + hi], abs=1e-10)
            assert jnt.damping[0] == pytest.approx(servo.torque / servo.max_speed, rel=1e-9)
            assert jnt.armature[0] == pytest.approx(servo.rotor_inertia, rel=1e-9)
            act = model.actuator(name)
            assert act.trnid[0] == jnt.id
            assert act.gainprm[0] == pytest.approx(servo.stiffness, rel=1e-9)
            assert act.forcerange == pytest.approx([-servo.torque, servo.torque], rel=1e-9)
    assert model.joint("RF_2").damping[0] == pytest.approx(0.5 / 4.0)
    assert model.joint("RF_1").damping[0] == pytest.approx(0.304 / 6.54)


def test_masses_and_centre_of_mass_are_the_profiles(profile):
    assert profile.has_masses
    model, data = compiled(profile)
    assert float(np.sum(model.body_mass)) * 1000 == pytest.approx(total_mass(profile))
    assert model.body("trunk").mass[0] * 1000 == pytest.approx(float(profile.body.mass))
    for leg in LEGS:
        links = [model.body(f"{leg}_{link}").mass[0] * 1000 for link in ("coxa", "femur", "tibia")]
        assert links == pytest.approx([float(m) for m in profile.legs[leg].masses])
    # every body has a real inertia (positive, and a triangle inequality holds)
    for b in range(1, model.nbody):
        i = model.body_inertia[b]
        assert (i > 0).all() and i[0] + i[1] >= i[2] and i[1] + i[2] >= i[0] and i[0] + i[2] >= i[1]
    theta = stance_theta(profile)
    set_theta(model, data, theta)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    com = ours(data.subtree_com[model.body("trunk").id])
    assert com == pytest.approx(robot_com(profile, theta[None])[0], abs=1e-9)


def test_without_masses_the_trunk_weighs_500_g_at_body_com(reference_text):
    text = reference_text.replace("  mass: 300", "  # no mass")
    text = "\n".join(line for line in text.splitlines() if not line.strip().startswith("masses:"))
    p = parse_profile(text, "robot.yaml")
    assert not p.has_masses
    model, _ = compiled(p)
    assert model.body("trunk").mass[0] == pytest.approx(0.5)
    assert ours(model.body("trunk").ipos) == pytest.approx([float(v) for v in p.body.com])
    legs = float(np.sum(model.body_mass)) - 0.5
    assert 0 < legs < 0.05  # light links of a few grams


def test_the_stance_keyframe_stands_on_its_feet_and_nothing_but_the_feet_touch(profile):
    radius = 0.4
    model, data = compiled(profile, foot_radius=radius)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stance").id)
    assert data.qpos[2] == pytest.approx((float(profile.body.height) + radius) / 100)
    mujoco.mj_forward(model, data)
    for leg in LEGS:
        assert data.site(f"{leg}_foot").xpos[2] == pytest.approx(radius / 100, abs=1e-12)
    # the coxa capsules overlap the trunk box, yet only the floor collides with anything
    data.qpos[2] -= 1e-4  # press the feet 0.1 mm into the floor
    mujoco.mj_forward(model, data)
    pairs = {tuple(sorted(model.geom(g).name for g in c.geom)) for c in data.contact}
    assert pairs == {("RF_foot", "floor"), ("RB_foot", "floor"), ("LF_foot", "floor"), ("LB_foot", "floor")}


def test_trunk_and_links_collide_with_the_floor(profile):
    """Sunk into the floor, the trunk and the links touch it too: body contact can be seen."""
    model, data = compiled(profile)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stance").id)
    data.qpos[2] = -0.001  # the trunk's bottom 1 mm into the floor
    mujoco.mj_forward(model, data)
    names = {model.geom(g).name for c in data.contact for g in c.geom}
    assert "trunk" in names and any(n.endswith(("_tibia", "_femur")) for n in names)


def test_foot_radius_and_friction_options(profile):
    model, _ = compiled(profile, foot_radius=0.6, friction=0.3, timestep=0.002)
    assert model.geom("RF_foot").size[0] == pytest.approx(0.006)
    assert model.geom("RF_foot").friction[0] == pytest.approx(0.3)
    assert model.geom("floor").friction[0] == pytest.approx(0.3)
    assert model.opt.timestep == pytest.approx(0.002)
    with pytest.raises(ValueError, match="foot_radius"):
        mjcf(profile, foot_radius=0)
