"""``--backend sim``: pulses in, physics out — the Backend contract on a simulated robot."""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest

from spidercal.backends import backend_class, backend_for
from spidercal.errors import DeviceError
from spidercal.gait.ticks import stance_q
from spidercal.kinematics import JOINTS, LEGS
from spidercal.safety import SafetyGate
from spidercal.sim import SimBackend

H = 6.0  # the bundled robot's body height, cm
FOOT = 0.4  # the default foot radius, cm


def stance_pulses(profile) -> dict[int, float]:
    gate = SafetyGate(profile)
    q = stance_q(profile)
    return {gate.joints[(leg, j)].channel: gate.joints[(leg, j)].us(float(q[i][j - 1]))
            for i, leg in enumerate(LEGS) for j in JOINTS}


@pytest.fixture
def standing(profile):
    backend = SimBackend(profile=profile)
    backend.connect()
    yield backend
    backend.close()


def test_registered_and_given_the_profile(profile):
    assert backend_class("sim") is SimBackend
    backend = backend_for("sim", profile)
    assert isinstance(backend, SimBackend) and backend.profile is profile
    assert backend.channels == profile.controller.channel_count


def test_after_connect_it_stands_still_on_its_four_feet(standing):
    r = standing.report(settle=0.5)
    assert r.max_roll < 1.0 and r.max_pitch < 1.0
    assert r.feet_down == list(LEGS)
    assert r.body_contacts == 0 and r.first_body_geom is None
    assert r.max_slip < 0.05
    assert H < r.height < H + FOOT  # on its feet, sagging a little under its own weight
    assert math.hypot(r.pose[0], r.pose[1]) < 0.05 and abs(r.pose[2]) < 1e-3
    assert not standing.moving()


def test_positions_are_where_the_servos_are_not_what_they_were_told(profile, standing):
    told = stance_pulses(profile)
    found = standing.positions(sorted(told))
    off = {ch: found[ch] - us for ch, us in told.items()}
    assert all(abs(d) < 25 for d in off.values())  # within a few tenths of a degree
    femurs = [profile.joint(leg, 2).channel for leg in LEGS]
    assert all(abs(off[ch]) > 1 for ch in femurs)  # the loaded femurs sag: the truth, not an echo

    # told to go 0.3 rad past its negative limit (the femur up), RF.2 stops at the joint's stop
    gate = SafetyGate(profile)
    spec = gate.joints[("RF", 2)]
    standing.set_targets({spec.channel: spec.us(spec.lower - 0.3)})
    standing.hold(1.0)
    assert standing.positions([spec.channel])[spec.channel] == pytest.approx(spec.us(spec.lower), abs=5)


def test_pulses_off_lets_a_joint_fall_and_a_pulse_brings_it_back(profile, standing):
    gate = SafetyGate(profile)
    femur, knee = gate.joints[("RF", 2)], gate.joints[("RF", 3)]
    up = femur.lower + 0.1  # RF's leg lifted well clear of the floor
    standing.set_targets({femur.channel: femur.us(up)})
    standing.hold(1.0)
    held = knee.q_from_us(standing.positions([knee.channel])[knee.channel])

    standing.set_targets({knee.channel: 0})
    standing.hold(0.5)
    assert standing.positions([knee.channel]) == {knee.channel: None}
    standing.set_targets({knee.channel: knee.us(held)})  # power on again, read where it fell to
    fallen = knee.q_from_us(standing.positions([knee.channel])[knee.channel])
    assert abs(fallen - held) > 0.05  # limp: gravity turned it

    standing.hold(0.5)
    back = knee.q_from_us(standing.positions([knee.channel])[knee.channel])
    assert back == pytest.approx(held, abs=0.02)


def test_time_is_ticks_and_runs_are_deterministic(profile):
    frames = [stance_pulses(profile) for _ in range(10)]
    for frame in frames[5:]:
        frame[profile.joint("LF", 1).channel] += 40.0
    results = []
    for _ in range(2):
        backend = SimBackend(profile=profile)
        backend.connect()
        backend.reset_metrics()
        for frame in frames:
            backend.set_targets(frame)
        results.append(backend.positions(range(12)))
        assert backend.report(settle=0).duration == pytest.approx(10 / float(profile.gait.rate_hz))
    assert results[0] == results[1]


def test_set_speed_slews_the_target(profile, standing):
    spec = SafetyGate(profile).joints[("LF", 1)]
    start = standing.positions([spec.channel])[spec.channel]
    standing.set_speed(spec.channel, 100.0)  # µs per second
    standing.set_targets({spec.channel: start + 200.0})
    for _ in range(9):
        standing.set_targets({spec.channel: start + 200.0})
    moved = standing.positions([spec.channel])[spec.channel] - start
    assert 3.0 < moved < 100.0 * 0.2 + 3.0  # at most 0.2 s at 100 µs/s, not the 200 µs asked


@pytest.mark.parametrize("frame, message", [
    ({12: 1500.0}, "channel 12 does not exist"),
    ({0: -5.0}, "not a pulse"),
    ({0: float("nan")}, "not a pulse"),
])
def test_impossible_frames_are_device_errors_and_move_nothing(standing, frame, message):
    before = standing.positions(range(12))
    with pytest.raises(DeviceError, match=message):
        standing.set_targets({1: 1400.0, **frame})
    assert standing.positions(range(12)) == before


def test_not_connected_is_a_device_error(profile):
    with pytest.raises(DeviceError, match="not connected"):
        SimBackend(profile=profile).set_targets({0: 1500.0})


def test_without_mujoco_a_one_line_hint(profile, monkeypatch, capsys):
    from spidercal.cli import main

    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    with pytest.raises(DeviceError, match=r"the sim backend needs MuJoCo: pip install 'spidercal\[sim\]'"):
        SimBackend(profile=profile).connect()
    assert main(["stand", "--backend", "sim"]) == 3
    err = capsys.readouterr().err
    assert err.strip() == "spidercal: error: the sim backend needs MuJoCo: pip install 'spidercal[sim]'"


def test_report_as_plain_json_and_lines(standing):
    r = standing.report(expected=(1.0, 2.0, 0.1), settle=0.1)
    doc = json.loads(json.dumps(r.as_dict()))
    assert set(doc["slip"]) == set(LEGS) and doc["max_slip"] == pytest.approx(r.max_slip)
    assert doc["pose"].keys() == {"x", "z", "yaw"} and doc["expected"] == {"x": 1.0, "z": 2.0, "yaw": 0.1}
    assert doc["position_error"] == pytest.approx(math.hypot(1.0, 2.0), abs=0.05)
    assert doc["yaw_error"] == pytest.approx(-math.degrees(0.1), abs=0.1)
    lines = r.lines()
    assert all(isinstance(line, str) and "\n" not in line for line in lines)
    assert any("slip" in line for line in lines) and any("off by" in line for line in lines)


def test_the_feet_roll_without_slipping_when_the_body_sways(profile, standing):
    """A gentle sway, every foot held on the floor by IK: the sphere feet roll (their centres
    move) but nothing slides at the contact point, so the slip stays near zero."""
    from spidercal.kinematics import inverse
    from spidercal.reach import sectors
    from spidercal.rig import Rig

    rig = Rig(profile, standing, realtime=False)
    rig.read_back()
    secs, cal = sectors(profile), profile.calibration()
    s = np.linspace(0.0, 1.0, 60)
    ease = s * s * (3 - 2 * s)
    sway = np.concatenate([np.stack([2 * ease, 0 * s, 0 * s], 1),  # body 2 cm right,
                           np.stack([2 - 4 * ease, 1.5 * ease, 0 * s], 1),  # 2 cm left and 1.5 cm up,
                           np.stack([-2 + 2 * ease, 1.5 - 1.5 * ease, 0 * s], 1)])  # back
    q = np.empty((len(sway), 4, 3))
    for i, leg in enumerate(LEGS):
        home = np.array([secs[leg].centre[0], secs[leg].ground_y, secs[leg].centre[1]])
        sol = inverse(profile.legs[leg].geometry, home[None] - sway, float(profile.joint(leg, 1).offset), profile.hip_range(leg))
        q[:, i] = sol.theta - cal.offset[i]
    rig.move({(leg, j): float(q[0, i, j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS})
    standing.reset_metrics()
    rolled = {leg: 0.0 for leg in LEGS}
    before = standing.feet()
    for k in range(len(q)):
        rig.stream(q[k:k + 1])
        now = standing.feet()
        for leg in LEGS:
            rolled[leg] += float(np.hypot(*(now[leg] - before[leg])[[0, 2]]))
        before = now
    r = standing.report()
    assert min(rolled.values()) > 0.1  # each foot's centre travelled over a millimetre ...
    assert r.max_slip < 0.05  # ... rolling, not sliding
    assert r.max_roll < 1 and r.max_pitch < 1 and r.body_contacts == 0


def limp(backend, profile, servos) -> None:
    backend.set_targets({profile.joint(leg, j).channel: 0.0 for leg, j in servos})


def test_both_back_femurs_limp_and_the_back_comes_down_on_the_floor(profile, standing):
    standing.reset_metrics()
    limp(standing, profile, [("RB", 2), ("LB", 2)])
    r = standing.report(settle=1.0)
    assert r.max_pitch > 5.0
    assert r.body_contacts >= 1 and r.first_body_contact < 1.0
    assert "trunk" in r.body_geoms
    assert r.height < H / 2


def test_a_limp_leg_tips_a_robot_whose_weight_it_was_carrying(profile):
    """The battery 1 cm further back (the thesis's complaint): the centre of mass then lies
    outside the triangle of RF, LF and LB, so with RB limp the robot falls toward RB;
    with every servo on it stands."""
    profile.body.com = (0.0, 3.0, -2.5)
    backend = SimBackend(profile=profile)
    backend.connect()
    steady = backend.report(settle=0.5)
    assert steady.max_roll < 1.0 and steady.max_pitch < 1.0
    backend.reset_metrics()
    limp(backend, profile, [("RB", 1), ("RB", 2), ("RB", 3)])
    r = backend.report(settle=1.5)
    assert max(r.max_roll, r.max_pitch) > 5.0 or r.body_contacts > 0
    assert "LF" not in r.feet_down  # it tipped over the RF–LB diagonal, LF's foot in the air
