"""Masses in the profile and the whole robot's centre of mass (spidercal.mass)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from spidercal.kinematics import LEGS, forward
from spidercal.mass import link_centres, robot_com, total_mass
from spidercal.profile import parse_profile
from spidercal.profile.save import dump_profile
from spidercal.validation import validate_profile

from .conftest import edit


def check(text):
    return validate_profile(parse_profile(text, "robot.yaml"), "robot.yaml")


def errors(report):
    return [f.message for f in report.findings if f.severity == "error"]


def test_reference_masses_load(reference):
    assert reference.has_masses
    assert reference.body.mass == 300
    assert all(list(reference.legs[leg].masses) == [28, 26, 8] for leg in LEGS)
    assert total_mass(reference) == pytest.approx(300 + 4 * 62)


def test_link_centres_lie_halfway_along_each_segment(reference):
    """The tibia's centre is halfway between the knee and the tip; the femur's between joints 2 and 3."""
    rng = np.random.default_rng(3)
    for leg in LEGS:
        geo = reference.legs[leg].geometry
        theta = rng.uniform(-1.2, 1.2, size=(20, 3))
        c = link_centres(geo, theta)
        tip = forward(geo, theta)
        # the knee: the tip of a leg with no tibia; joint 2: of a leg with no femur either
        knee = forward(replace(geo, d3=0.0, d3x=0.0), theta)
        np.testing.assert_allclose(c[:, 2], (knee + tip) / 2, atol=1e-9)
        hip2 = forward(replace(geo, d2=0.0, d3=0.0, d3x=0.0), theta)
        np.testing.assert_allclose(c[:, 1], (hip2 + knee) / 2, atol=1e-9)
        np.testing.assert_allclose(c[:, 0], (geo.mount_array + hip2) / 2, atol=1e-9)


def test_robot_com_is_the_mass_weighted_mean(reference):
    theta = reference.calibration().offset + 0.1
    com = robot_com(reference, theta)
    moment = 300 * np.array(reference.body.com, dtype=float)
    for i, leg in enumerate(LEGS):
        c = link_centres(reference.legs[leg].geometry, theta[i])
        moment += np.array([28, 26, 8]) @ c
    np.testing.assert_allclose(com, moment / 548, atol=1e-12)


def test_a_raised_leg_moves_the_com_towards_itself(reference):
    theta = reference.calibration().offset.copy()
    base = robot_com(reference, theta)
    theta[0, 1] -= 0.6  # RF's femur up: its knee and tibia come in and up
    raised = robot_com(reference, theta)
    assert raised[1] > base[1]  # higher
    assert not np.allclose(raised, base)


def test_without_masses_the_com_is_body_com(reference_text):
    text = reference_text.replace("  mass: 300                        # g: the trunk with what it carries\n", "")
    text = text.replace("    masses: [28, 26, 8]            # g: coxa, femur, tibia, each with the servo it carries\n", "")
    p = parse_profile(text, "robot.yaml")
    assert not p.has_masses and total_mass(p) is None
    com = robot_com(p, np.zeros((7, 4, 3)))
    np.testing.assert_allclose(com, np.broadcast_to(np.array(p.body.com, dtype=float), (7, 3)))
    assert check(text).status() == "valid"


def test_masses_are_all_or_nothing(reference_text):
    # leg masses without the trunk's
    no_trunk = reference_text.replace("  mass: 300                        # g: the trunk with what it carries\n", "")
    assert any("need the trunk's too" in m for m in errors(check(no_trunk)))
    # the trunk and three legs
    one_missing = edit(reference_text, "    masses: [28, 26, 8]            # g: coxa, femur, tibia, each with the servo it carries\n", "")
    msgs = errors(check(one_missing))
    assert any("body.mass is given but RF has no masses" in m for m in msgs), msgs


@pytest.mark.parametrize("old, new, words", [
    ("mass: 300 ", "mass: -5 ", "body.mass: -5 g is not a plausible trunk mass"),
    ("masses: [28, 26, 8]", "masses: [28, -1, 8]", "legs.RF.masses: -1 g is not a plausible link mass"),
])
def test_bad_masses_are_caught(reference_text, old, new, words):
    # the loader refuses them, with their line (exit 2), before any check runs
    from spidercal.errors import ProfileError

    with pytest.raises(ProfileError) as info:
        parse_profile(edit(reference_text, old, new), "robot.yaml")
    assert any(words in str(p) for p in info.value.problems)


def test_validate_shows_the_whole_robot_com(reference_text):
    from spidercal.gait.ticks import stance_q

    p = parse_profile(reference_text, "robot.yaml")
    report = check(reference_text)
    assert report.mass == pytest.approx(548)
    expected = robot_com(p, stance_q(p) + p.calibration().offset)  # the neutral stance's
    np.testing.assert_allclose(report.com, expected, atol=1e-9)
    assert report.com[1] < p.body.com[1]  # the legs hang below the trunk's own CoM


def test_foot_radius_loads_saves_and_is_checked(reference_text):
    p = parse_profile(reference_text, "robot.yaml")
    assert p.body.foot_radius is None and p.body.foot == pytest.approx(0.4)
    text = edit(reference_text, "  mass: 300 ", "  foot_radius: 5mm\n  mass: 300 ")
    p = parse_profile(text, "robot.yaml")
    assert p.body.foot == pytest.approx(0.5)
    again = parse_profile(dump_profile(p), "robot.yaml")
    assert again.body.foot_radius == pytest.approx(0.5)
    bad = edit(reference_text, "  mass: 300 ", "  foot_radius: -1\n  mass: 300 ")
    from spidercal.errors import ProfileError

    with pytest.raises(ProfileError, match="body.foot_radius: -1 cm is not a plausible foot radius"):
        parse_profile(bad, "robot.yaml")


def test_validate_prints_the_com(reference_path):
    import json

    from typer.testing import CliRunner

    from spidercal.cli import app

    runner = CliRunner()
    text = runner.invoke(app, ["validate", str(reference_path)], env={"COLUMNS": "200"})
    assert "centre of mass: (+0.00, +2.41, -0.82) cm, the whole robot's, 548 g" in text.output
    out = runner.invoke(app, ["validate", str(reference_path), "--format", "json"])
    com = json.loads(out.output)["profiles"][0]["com"]
    assert com["whole_robot"] is True and com["mass_g"] == pytest.approx(548)


def _by_links(profile, theta):
    """The whole robot's CoM from each link's centre (link_centres), leg by leg: the reference."""
    moment = float(profile.body.mass) * np.array(profile.body.com, dtype=float)
    mass = float(profile.body.mass)
    for i, leg in enumerate(LEGS):
        m = np.array(profile.legs[leg].masses, dtype=float)
        moment = moment + np.einsum("l,...lx->...x", m, link_centres(profile.legs[leg].geometry, theta[..., i, :]))
        mass += float(m.sum())
    return moment / mass


def test_the_robots_com_in_one_pass_is_the_links_mass_weighted_mean(reference, reference_text):
    """:meth:`Robot.com` and :func:`robot_com` (all legs at once, the moments summed in the leg plane)
    against each link's centre, leg by leg, for many poses and for other masses."""
    from spidercal.robot import Robot

    rng = np.random.default_rng(3)
    theta = reference.calibration().offset + rng.normal(0.0, 0.4, (50, 4, 3))
    robot = Robot(reference)
    np.testing.assert_allclose(robot.com(theta), _by_links(reference, theta), atol=1e-12)
    np.testing.assert_allclose(robot.com(theta[0]), _by_links(reference, theta[0]), atol=1e-12)
    heavier = parse_profile(reference_text.replace("masses: [28, 26, 8]", "masses: [28, 60, 8]", 1), "robot.yaml")
    np.testing.assert_allclose(Robot(heavier).com(theta), _by_links(heavier, theta), atol=1e-12)
    np.testing.assert_allclose(robot_com(heavier, theta), _by_links(heavier, theta), atol=1e-12)
    assert not np.allclose(Robot(heavier).com(theta), robot.com(theta))  # (the masses count)
