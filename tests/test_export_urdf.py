"""`spidercal export urdf|mjcf`: the URDF read by a real URDF parser (yourdfpy) is eq. (2.1)
in REP-103 axes, holds the profile's limits and a ros2_control block, and agrees with the
MJCF number for number (docs/reference.md, Body frame and names)."""

from __future__ import annotations

import io
import re
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest
import yourdfpy

from spidercal.description import describe
from spidercal.kinematics import JOINTS, LEGS, forward
from spidercal.profile import parse_profile
from spidercal.rep103 import BASE_LINK, JOINT_NAMES, foot_link, joint_name, to_ros
from spidercal.sim.model import mjcf
from spidercal.urdf import MOCK_PLUGIN, urdf

from .conftest import edit

#: one joint (RF.2) with its own servo, and one (LB.3) with its own limit
OVERRIDES = "torque: 0.5\n        stiffness: 12\n        max_speed: 4.0\n        rotor_inertia: 3e-4\n        "


@pytest.fixture
def overridden(reference_text):
    text = edit(reference_text, "- channel: 1 ", "- " + OVERRIDES + "channel: 1 ")
    p = parse_profile(text, "robot.yaml")
    assert p.servo_for("RF", 2).torque == 0.5 and p.servo_for("RF", 2).max_speed == 4.0
    assert p.servo_for("RF", 3).torque != 0.5
    return p


@pytest.fixture
def massless(reference_text):
    text = reference_text.replace("  mass: 300", "  # no mass")
    text = "\n".join(line for line in text.splitlines() if not line.strip().startswith("masses:"))
    p = parse_profile(text, "robot.yaml")
    assert not p.has_masses
    return p


def load_urdf(text: str) -> yourdfpy.URDF:
    robot = yourdfpy.URDF.load(io.StringIO(text), load_meshes=False, build_collision_scene_graph=False)
    assert robot.validate(), robot.errors
    return robot


def random_theta(profile, n: int, seed: int = 12) -> np.ndarray:
    """``n`` draws of θ (n, 4, 3), every joint uniformly within its limits."""
    cal = profile.calibration()
    rng = np.random.default_rng(seed)
    return cal.offset + rng.uniform(cal.lower, cal.upper, size=(n, *np.shape(cal.lower)))


def worst_fk_error(text: str, profile, n: int = 100) -> float:
    """The largest distance (m) over ``n`` random poses between a ``<LEG>_foot`` link of the
    URDF ``text`` (yourdfpy's forward kinematics) and eq. (2.1) mapped to ROS."""
    robot = load_urdf(text)
    worst = 0.0
    for theta in random_theta(profile, n):
        robot.update_cfg({joint_name(leg, j): theta[i, j - 1] for i, leg in enumerate(LEGS) for j in JOINTS})
        for i, leg in enumerate(LEGS):
            got = robot.get_transform(foot_link(leg), BASE_LINK)[:3, 3]
            want = to_ros(forward(profile.legs[leg].geometry, theta[i]))
            worst = max(worst, float(np.abs(got - want).max()))
    return worst


def test_the_urdf_parses_with_base_link_at_the_root_and_twelve_named_joints(reference):
    robot = load_urdf(urdf(reference))
    assert robot.base_link == BASE_LINK
    assert robot.actuated_joint_names == list(JOINT_NAMES)
    assert all(robot.joint_map[name].type == "revolute" for name in JOINT_NAMES)
    for leg in LEGS:
        assert foot_link(leg) in robot.link_map
    # KDL (robot_state_publisher) refuses a root link with an inertia
    assert robot.link_map[BASE_LINK].inertial is None


def test_foot_links_are_the_tips_of_eq_2_1_in_ros_axes(reference):
    assert worst_fk_error(urdf(reference), reference, n=300) < 1e-9


def test_joint_positions_are_theta_so_a_trace_drives_them_as_is(reference):
    """A positive θ1 turns RF toward the robot's right (ROS −y), a positive θ2 lowers its foot."""
    robot = load_urdf(urdf(reference))
    theta = describe(reference).stance
    cfg = {joint_name(leg, j): theta[i, j - 1] for i, leg in enumerate(LEGS) for j in JOINTS}
    robot.update_cfg(cfg)
    before = robot.get_transform("RF_foot", BASE_LINK)[:3, 3]
    robot.update_cfg({**cfg, "RF_1": cfg["RF_1"] + 0.1, "RF_2": cfg["RF_2"] + 0.1})
    after = robot.get_transform("RF_foot", BASE_LINK)[:3, 3]
    hip = to_ros(reference.legs["RF"].mount)
    bearing = lambda p: np.arctan2(p[1] - hip[1], p[0] - hip[0])  # counter-clockwise from ROS +x
    assert bearing(after) < bearing(before)
    assert after[2] < before[2]


@pytest.mark.parametrize("joint, axis, flipped", [
    ("RF_1", "0 0 -1", "0 0 1"),
    ("LB_2", "0 1 0", "0 -1 0"),
    ("RB_3", "0 1 0", "1 0 0"),
])
def test_a_wrong_joint_axis_is_caught(reference, joint, axis, flipped):
    text = urdf(reference)
    block = re.search(rf'<joint name="{joint}" type="revolute">.*?</joint>', text, re.S).group(0)
    assert f'<axis xyz="{axis}"/>' in block
    broken = text.replace(block, block.replace(f'<axis xyz="{axis}"/>', f'<axis xyz="{flipped}"/>'))
    assert worst_fk_error(broken, reference, n=20) > 1e-3


def test_a_wrong_segment_is_caught(reference):
    text = urdf(reference)
    block = re.search(r'<joint name="LF_foot_fixed" type="fixed">.*?</joint>', text, re.S).group(0)
    origin = re.search(r'xyz="([^"]+)"', block).group(1)
    x, y, z = (float(v) for v in origin.split())
    broken = text.replace(block, block.replace(origin, f"{x} {-y} {z}"))  # d3x on the wrong side
    assert worst_fk_error(broken, reference, n=5) > 1e-3


@pytest.mark.parametrize("which", ["reference", "overridden"])
def test_limits_are_the_profiles(which, request):
    profile = request.getfixturevalue(which)
    robot = load_urdf(urdf(profile))
    for leg in LEGS:
        for j in JOINTS:
            limit = robot.joint_map[joint_name(leg, j)].limit
            lo, hi = profile.limits(leg, j)
            offset = float(profile.joint(leg, j).offset)
            servo = profile.servo_for(leg, j)
            assert limit.lower == pytest.approx(offset + lo, abs=1e-10)
            assert limit.upper == pytest.approx(offset + hi, abs=1e-10)
            assert limit.velocity == pytest.approx(float(servo.max_speed), rel=1e-11)
            assert limit.effort == pytest.approx(float(servo.torque), rel=1e-11)
    if which == "overridden":
        assert robot.joint_map["RF_2"].limit.effort == pytest.approx(0.5)
        assert robot.joint_map["RF_2"].limit.velocity == pytest.approx(4.0)
        assert robot.joint_map["RF_3"].limit.effort == pytest.approx(0.304)


def test_the_thesis_limits_come_through(reference):
    """RF.1: offset 0.25π, limits ±0.25π → θ1 in [0, 0.5π]; RF.2: offset −0.16π, limits
    [0.02 − 0.34π (the default: assembly offset − range), 0.34π + 0.02] (thesis table 6)."""
    robot = load_urdf(urdf(reference))
    assert robot.joint_map["RF_1"].limit.lower == pytest.approx(0.0, abs=1e-12)
    assert robot.joint_map["RF_1"].limit.upper == pytest.approx(0.5 * np.pi, abs=1e-10)
    assert robot.joint_map["RF_2"].limit.lower == pytest.approx(-0.5 * np.pi + 0.02, abs=1e-10)
    assert robot.joint_map["RF_2"].limit.upper == pytest.approx(0.18 * np.pi + 0.02, abs=1e-10)


def test_the_ros2_control_block_lists_every_joint_with_its_interfaces(overridden):
    root = ET.fromstring(urdf(overridden).split("\n", 1)[1])
    (block,) = root.findall("ros2_control")
    assert block.get("type") == "system" and block.get("name")
    assert block.find("hardware/plugin").text == MOCK_PLUGIN
    joints = block.findall("joint")
    assert [j.get("name") for j in joints] == list(JOINT_NAMES)
    robot = load_urdf(urdf(overridden))
    for j in joints:
        (command,) = j.findall("command_interface")
        assert command.get("name") == "position"
        params = {p.get("name"): float(p.text) for p in command.findall("param")}
        limit = robot.joint_map[j.get("name")].limit
        assert params == {"min": pytest.approx(limit.lower, abs=1e-12), "max": pytest.approx(limit.upper, abs=1e-12)}
        states = j.findall("state_interface")
        assert [s.get("name") for s in states] == ["position", "velocity"]
        start = float(states[0].find("param[@name='initial_value']").text)
        assert limit.lower <= start <= limit.upper


def test_another_hardware_plugin(reference):
    root = ET.fromstring(urdf(reference, plugin="spider_hardware/MaestroSystem").split("\n", 1)[1])
    assert root.find("ros2_control/hardware/plugin").text == "spider_hardware/MaestroSystem"
    with pytest.raises(ValueError):
        urdf(reference, plugin="  ")


def _urdf_links(robot: yourdfpy.URDF) -> dict:
    """Per link: the joint that moves it (origin, axis, limits) and its inertial."""
    out = {}
    for joint in robot.joint_map.values():
        out[joint.child] = joint
    return out


@pytest.mark.parametrize("which", ["reference", "massless", "overridden"])
def test_urdf_and_mjcf_hold_the_same_numbers(which, request):
    """Both are written from spidercal.description: every frame, mass, inertia, axis, range,
    servo and size agrees between the two files."""
    profile = request.getfixturevalue(which)
    robot = load_urdf(urdf(profile, foot_radius=0.4))
    model = mujoco.MjModel.from_xml_string(mjcf(profile, foot_radius=0.4))
    by_child = _urdf_links(robot)

    def inertial(link):
        i = robot.link_map[link].inertial
        return i.mass, i.origin[:3, 3], i.inertia

    # the trunk: MuJoCo's trunk body is URDF's trunk link, fixed to base_link at identity
    mass, com, inertia = inertial("trunk")
    assert np.allclose(by_child["trunk"].origin, np.eye(4))
    assert model.body("trunk").mass[0] == pytest.approx(mass, rel=1e-10)
    assert model.body("trunk").ipos == pytest.approx(com, abs=1e-12)
    assert np.sort(model.body("trunk").inertia) == pytest.approx(np.sort(np.linalg.eigvalsh(inertia)), rel=1e-8)
    box = robot.link_map["trunk"].collisions[0]
    assert model.geom("trunk").size == pytest.approx(np.asarray(box.geometry.box.size) / 2, abs=1e-12)
    assert model.geom("trunk").pos == pytest.approx(box.origin[:3, 3], abs=1e-12)

    for leg in LEGS:
        for j, link in zip(JOINTS, ("coxa", "femur", "tibia")):
            name = f"{leg}_{link}"
            joint = by_child[name]
            mj = model.joint(joint_name(leg, j))
            assert joint.name == joint_name(leg, j) and mj.bodyid[0] == model.body(name).id
            assert model.body(name).pos == pytest.approx(joint.origin[:3, 3], abs=1e-12)
            assert np.allclose(joint.origin[:3, :3], np.eye(3)) and np.allclose(model.body(name).quat, [1, 0, 0, 0])
            assert mj.axis == pytest.approx(joint.axis, abs=1e-12)
            assert mj.range == pytest.approx([joint.limit.lower, joint.limit.upper], abs=1e-12)
            assert mj.damping[0] == pytest.approx(float(joint.dynamics.damping), rel=1e-10)
            actuator = model.actuator(joint_name(leg, j))
            assert actuator.forcerange == pytest.approx([-joint.limit.effort, joint.limit.effort], rel=1e-10)
            mass, com, inertia = inertial(name)
            assert model.body(name).mass[0] == pytest.approx(mass, rel=1e-10)
            assert model.body(name).ipos == pytest.approx(com, abs=1e-12)
            assert np.sort(model.body(name).inertia) == pytest.approx(np.sort(np.linalg.eigvalsh(inertia)), rel=1e-7)
            rod = robot.link_map[name].collisions[0]
            assert model.geom(name).size[0] == pytest.approx(rod.geometry.cylinder.radius, abs=1e-12)
            # the capsule's segment is the cylinder's: the same centre and length
            assert model.geom(name).pos == pytest.approx(rod.origin[:3, 3], abs=1e-12)
            assert 2 * model.geom(name).size[1] == pytest.approx(rod.geometry.cylinder.length, abs=1e-12)
        foot = by_child[foot_link(leg)]
        assert foot.type == "fixed" and foot.parent == f"{leg}_tibia"
        assert model.site(foot_link(leg)).pos == pytest.approx(foot.origin[:3, 3], abs=1e-12)
        sphere = robot.link_map[foot_link(leg)].collisions[0].geometry.sphere
        assert model.geom(foot_link(leg)).size[0] == pytest.approx(sphere.radius, abs=1e-12)

    total_urdf = sum(link.inertial.mass for link in robot.link_map.values() if link.inertial is not None)
    assert float(np.sum(model.body_mass)) == pytest.approx(total_urdf, rel=1e-10)
    if which == "massless":
        assert robot.link_map["trunk"].inertial.mass == pytest.approx(0.5)


def test_the_link_rods_lie_along_their_segments(reference):
    """Each cylinder's axis (its +z, turned by its rpy) points from the link's joint to the next."""
    robot = load_urdf(urdf(reference))
    for leg in LEGS:
        for link, child in (("coxa", f"{leg}_femur"), ("femur", f"{leg}_tibia"), ("tibia", foot_link(leg))):
            rod = robot.link_map[f"{leg}_{link}"].collisions[0]
            nxt = _urdf_links(robot)[child].origin[:3, 3]
            assert rod.origin[:3, 2] == pytest.approx(nxt / np.linalg.norm(nxt), abs=1e-10)


# --- the command line -----------------------------------------------------------------

def test_export_urdf_writes_a_file(cli, tmp_path, reference):
    out = tmp_path / "robot.urdf"
    r = cli("export", "urdf", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert str(out) in r.stdout and "URDF" in r.stdout
    assert out.read_text(encoding="utf-8") == urdf(reference)
    assert worst_fk_error(out.read_text(encoding="utf-8"), reference, n=5) < 1e-9


def test_export_urdf_to_standard_output_by_argument_or_option(cli, reference_path, reference):
    a = cli("export", "urdf", str(reference_path))
    b = cli("export", "urdf", "--profile", str(reference_path))
    assert a.returncode == b.returncode == 0, a.stderr + b.stderr
    assert a.stdout == b.stdout == urdf(reference)
    c = cli("export", "urdf", "--plugin", "my_robot/System", "--foot-radius", "5mm")
    assert c.returncode == 0, c.stderr
    root = ET.fromstring(c.stdout.split("\n", 1)[1])
    assert root.find("ros2_control/hardware/plugin").text == "my_robot/System"
    assert float(root.find("link[@name='RF_foot']/collision/geometry/sphere").get("radius")) == pytest.approx(0.005)


@pytest.mark.parametrize("cmd", ["urdf", "mjcf"])
@pytest.mark.parametrize("args, message", [
    (["-o", "{tmp}/no/such/folder/robot.model"], "does not exist"),
    (["-o", "{tmp}"], "is a folder"),
    (["--foot-radius", "0"], "--foot-radius"),
    (["--foot-radius", "-2mm"], "--foot-radius"),
    (["no-such-profile"], "no-such-profile"),
    (["komaromi-2022", "--profile", "other.yaml"], "two profiles"),
])
def test_export_errors_are_one_line_and_exit_2(cli, tmp_path, cmd, args, message):
    r = cli("export", cmd, *(a.replace("{tmp}", str(tmp_path)) for a in args))
    assert r.returncode == 2, r.stdout
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("spidercal: error:") and message in lines[0], r.stderr
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]


def test_export_urdf_empty_plugin_is_bad_input(cli):
    r = cli("export", "urdf", "--plugin", " ")
    assert r.returncode == 2 and "--plugin" in r.stderr


def test_export_under_a_file_is_exit_2(cli, tmp_path):
    (tmp_path / "robot.urdf").write_text("x", encoding="utf-8")
    r = cli("export", "urdf", "-o", str(tmp_path / "robot.urdf" / "robot.urdf"))
    assert r.returncode == 2 and "is not a folder" in r.stderr


def test_a_failed_write_is_exit_2_and_leaves_the_old_file(cli, tmp_path, monkeypatch):
    import errno

    import spidercal.fileio

    def refuse(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    out = tmp_path / "robot.urdf"
    out.write_text("old", encoding="utf-8")
    monkeypatch.setattr(spidercal.fileio, "atomic_write", refuse)
    r = cli("export", "urdf", "-o", str(out))
    assert r.returncode == 2
    assert r.stderr.strip() == f"spidercal: error: --output {out}: cannot write it (Read-only file system)"
    assert out.read_text(encoding="utf-8") == "old"


def test_export_mjcf_is_sim_export(cli, tmp_path, reference_path):
    a = cli("export", "mjcf", "--foot-radius", "5mm", "--friction", "0.8")
    b = cli("sim", "export", "--foot-radius", "5mm", "--friction", "0.8")
    assert a.returncode == b.returncode == 0, a.stderr + b.stderr
    assert a.stdout == b.stdout and a.stdout.startswith("<mujoco")
    mujoco.MjModel.from_xml_string(a.stdout)
    one, two = tmp_path / "one.xml", tmp_path / "two.xml"
    assert cli("export", "mjcf", "--profile", str(reference_path), "-o", str(one)).returncode == 0
    r = cli("sim", "export", str(reference_path), "-o", str(two))
    assert r.returncode == 0, r.stderr
    assert "foot radius 0.4 cm" in r.stdout
    assert one.read_bytes() == two.read_bytes()
