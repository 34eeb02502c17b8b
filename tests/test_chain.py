"""The calibration chain θ ↔ q ↔ σ ↔ µs (the calibration chain (docs/reference.md)) is written once, in
:mod:`spidercal.kinematics`, and every part of spidercal that turns a joint angle into a
pulse — the safety gate, the gait's ticks, `fk`, `profile show`, `record`, `jog` — gives
the same answer as that one function: for the bundled profile, and for one edited so
that a wrong answer shows (a flipped direction, a moved assembly offset, a servo with its
own pulse centre and scale)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from spidercal.calibration import record_changes
from spidercal.cli import main
from spidercal.gait.walk import plan_walk
from spidercal.kinematics import JOINTS, LEGS, ServoChain, servo_chain
from spidercal.profile import load
from spidercal.safety import SafetyGate

from .conftest import edit

SERVOS = [(leg, j) for leg in LEGS for j in JOINTS]


def edited_text(text: str) -> str:
    # RF.2 mounted the other way round, its horn a tooth-fraction further on
    text = edit(text, """        direction: -1
        assembly_offset: 0.02      # q at the servo's pulse centre
        positive_limit: 0.34pi+0.02""", """        direction: 1
        assembly_offset: 0.05      # q at the servo's pulse centre
        positive_limit: 0.34pi+0.02""")
    # LB.3: a servo of its own (another centre and scale), and its zero moved
    lb3 = """      - channel: 11                # LB.3 knee (tibia)
        offset: 0.5pi              # θ = offset + q
        direction: 1
        assembly_offset: -0.1      # q at the servo's pulse centre"""
    return edit(text, lb3, lb3.replace("assembly_offset: -0.1 ", "assembly_offset: -0.08 ")
                + "\n        center_us: 1520\n        us_per_rad: 600")


@pytest.fixture(params=["bundled", "edited"])
def profile_path(request, reference_path, reference_text, write_profile):
    if request.param == "bundled":
        return reference_path
    return write_profile(edited_text(reference_text).replace("name: komaromi-2022", "name: robot"))


def test_the_edit_is_what_it_says(reference_text, write_profile):
    p = load(write_profile(edited_text(reference_text)))
    assert (p.joint("RF", 2).direction, float(p.joint("RF", 2).assembly_offset)) == (1, 0.05)
    assert servo_chain(p, "LB", 3) == ServoChain(math.pi / 2, 1, -0.08, 1520.0, 600.0)


def within_limits(p, rng, n=40):
    cal = p.calibration()
    return cal.lower + (cal.upper - cal.lower) * rng.random((n, 4, 3))


def test_the_chain_round_trips_and_is_the_spec_formula(profile_path):
    p = load(profile_path)
    cal = p.calibration()
    q = within_limits(p, np.random.default_rng(1))
    us = cal.us(q)
    # the calibration chain (docs/reference.md), written out once more here, independently of the code
    assert us == pytest.approx(cal.center_us + cal.us_per_rad * cal.direction * (q - cal.assembly_offset), abs=1e-9)
    assert cal.q_from_us(us) == pytest.approx(q, abs=1e-9)
    theta = cal.theta(q)
    assert theta == pytest.approx(q + cal.offset, abs=1e-12)
    assert cal.q(theta) == pytest.approx(q, abs=1e-12)
    assert cal.theta_from_us(cal.us_from_theta(theta)) == pytest.approx(theta, abs=1e-9)
    assert np.array_equal(cal.sigma(q), cal.direction * (q - cal.assembly_offset))
    # the servo's pulse centre is at q = assembly_offset, for every joint
    assert cal.us(cal.assembly_offset) == pytest.approx(cal.center_us, abs=1e-12)
    # the scalar form of each servo is the same arithmetic, bit for bit
    for i, leg in enumerate(LEGS):
        for j in JOINTS:
            chain = servo_chain(p, leg, j)
            for k in range(len(q)):
                x = float(q[k, i, j - 1])
                assert chain.us(x) == us[k, i, j - 1]
                assert chain.q_from_us(chain.us(x)) == cal.q_from_us(us)[k, i, j - 1]
                assert chain.theta(x) == theta[k, i, j - 1]
                assert type(chain.us(x)) is float


def test_the_edited_servos_really_change_their_pulses(reference_path, reference_text, write_profile):
    bundled = load(reference_path).calibration()
    edited = load(write_profile(edited_text(reference_text))).calibration()
    q = np.full((4, 3), 0.3)
    diff = edited.us(q) != bundled.us(q)
    assert diff.tolist() == [[False, True, False], [False] * 3, [False] * 3, [False, False, True]]
    # RF.2 flipped: a positive q is now above the centre, where it was below
    assert bundled.us(q)[0, 1] < 1500 < edited.us(q)[0, 1]


def test_the_gate_and_the_gait_ticks_send_the_chains_pulses(profile_path):
    p = load(profile_path)
    gate = SafetyGate(p)
    q = within_limits(p, np.random.default_rng(2), n=5)
    for i, leg in enumerate(LEGS):
        for j in JOINTS:
            chain = servo_chain(p, leg, j)
            for x in q[:, i, j - 1]:
                assert gate.check_target((leg, j), float(x)) == chain.us(float(x))
                assert gate.joints[(leg, j)].q_from_us(chain.us(float(x))) == chain.q_from_us(chain.us(float(x)))
    for sag in (True, False):  # the crawl aimed past its sag, and sent as planned (--no-sag)
        ticks = plan_walk(p, 4.0, 2.0, 0.1, sag=sag).ticks
        cal = p.calibration()
        assert np.array_equal(ticks.us, cal.us(ticks.q))
        sag = getattr(ticks, "sag", None)
        sag = np.zeros_like(ticks.q) if sag is None else sag
        assert np.allclose(ticks.q, cal.q(ticks.theta) - sag, atol=1e-12)
        # what the rig streams for a tick (Rig._send: gate.pulses) is the tick's µs
        for t in (0, len(ticks.t) // 2, len(ticks.t) - 1):
            frame = {(leg, j): float(ticks.q[t, i, j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS}
            sent = gate.pulses(frame)
            for i, leg in enumerate(LEGS):
                for j in JOINTS:
                    assert sent[p.joint(leg, j).channel] == ticks.us[t, i, j - 1]


def test_fk_and_profile_show_print_the_chains_pulses(profile_path, capsys):
    p = load(profile_path)
    theta = {"RF": (0.9, -0.2, 1.4), "LB": (-2.2, -0.4, 1.1)}
    for leg, angles in theta.items():
        assert main(["fk", leg, *map(str, angles), "--profile", str(profile_path)]) == 0
        out = capsys.readouterr().out
        for j in JOINTS:
            chain = servo_chain(p, leg, j)
            q = chain.q(angles[j - 1])
            row = re.search(rf"^{leg}\.{j}\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)", out, re.M)
            assert row, out
            assert row.group(2) == f"{q:+.4f}"
            assert row.group(3) == f"{chain.sigma(q):+.4f}"
            assert row.group(4) == f"{chain.us(q):.1f}"
    assert main(["profile", "show", str(profile_path)]) == 0
    out = capsys.readouterr().out
    for leg, j in SERVOS:
        chain = servo_chain(p, leg, j)
        us = [chain.us(q) for q in p.limits(leg, j)]
        row = re.search(rf"^{leg}\.{j} .*\s(\d+)–(\d+)\s*$", out, re.M)
        assert row, out
        assert row.group(0).rstrip().endswith(f"{min(us):.0f}–{max(us):.0f}")


def test_record_and_jog_use_the_chain(profile_path, tmp_path, capsys):
    p = load(profile_path)
    for leg, j in SERVOS:
        chain = servo_chain(p, leg, j)
        q = -0.4321
        (change,) = record_changes(p, leg, j, "negative-limit", chain.us(q))
        assert change.value == pytest.approx(q, abs=1e-12)
        zero = record_changes(p, leg, j, "zero", chain.us(0.0))[0]
        assert zero.value == pytest.approx(chain.assembly_offset, abs=1e-12)
    state = tmp_path / "dry-run.json"
    for leg, j, q in (("RF", 2, 0.3), ("LB", 3, -0.25)):
        rc = main(["jog", f"{leg}.{j}", "--to", str(q), "--profile", str(profile_path), "--state", str(state)])
        out = capsys.readouterr().out
        assert rc == 0, out
        chain = servo_chain(p, leg, j)
        assert f"(σ {chain.sigma(q):+.4f} rad, {chain.us(q):.1f} µs, read back)" in out
