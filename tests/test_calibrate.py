"""A whole `spidercal calibrate` pass against the Maestro emulator, answered by a script."""

import re

import pytest

from spidercal.backends.emulators import MaestroEmulator, start_pty_thread
from spidercal.kinematics import JOINTS, LEGS
from spidercal.profile import read_profile

SERVOS = [(leg, j) for leg in LEGS for j in JOINTS]


@pytest.fixture
def maestro(fake_clock):
    log = []
    # the in-process CLI's clock: the bytes flow in real time, the waits pass at once
    path, stop = start_pty_thread(MaestroEmulator(channels=12, min_us=500, max_us=2500, clock=fake_clock.now), log=log.append)
    yield path, log
    stop()


@pytest.fixture
def robot(tmp_path, reference_text):
    path = tmp_path / "robot.yaml"
    path.write_text(reference_text.replace("name: komaromi-2022", "name: robot"))
    return path


def answers_for(servo, flip=False):
    """channel ok; direction (n flips it); zero 0.03 past q 0; limits at ∓0.5."""
    return ["y", "n" if flip else "y", "+0.03", "", "=-0.5", "", "=0.5", ""]


def run(cli, robot, port, lines, *extra):
    return cli(
        "calibrate", "--profile", str(robot), "--backend", "maestro", "--port", port, "--speed", "6", *extra,
        input="\n".join(lines) + "\n",
    )


def test_a_full_pass_records_exactly_what_was_jogged(cli, robot, maestro):
    port, log = maestro
    before = read_profile(robot)
    original = robot.read_bytes()
    lines = []
    for servo in SERVOS:
        lines += answers_for(servo, flip=servo == ("RB", 2))
    lines += ["y"]  # write the changes
    r = run(cli, robot, port, lines)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "saved" in r.stdout and "Traceback" not in r.stderr
    after = read_profile(robot)
    for leg, j in SERVOS:
        old, new = before.joint(leg, j), after.joint(leg, j)
        # zero recorded 0.03 rad past the old zero: that position is q = 0 now
        assert new.assembly_offset == pytest.approx(round(float(old.assembly_offset) - 0.03, 4), abs=1e-12), (leg, j)
        assert (new.negative_limit, new.positive_limit) == (-0.5, 0.5)
        assert new.direction == (-old.direction if (leg, j) == ("RB", 2) else old.direction)
    # one save: a backup of the original, and a history entry per change
    assert (robot.parent / "robot.yaml.bak").read_bytes() == original
    notes = [e.note for e in after.history]
    assert sum("calibrate" in (n or "") for n in notes) == 12 * 3 + 1
    assert not (robot.parent / "robot.yaml.calibrate.json").exists()
    # every pulse the controller got stayed within the servos' nominal travel (±72.5°)
    pulses = maestro_pulses(bytes.fromhex(" ".join(line[3:] for line in log if line.startswith("rx "))))
    assert len(pulses) > 12 * 8
    assert all(abs(us - 1500) <= 636.62 * 1.2654 + 0.5 for us in pulses if us)


def maestro_pulses(stream: bytes) -> list[float]:
    """The µs of every Set Target (0x84) and Set Multiple Targets (0x9F) in a compact stream."""
    out, i = [], 0
    sizes = {0x84: 3, 0x87: 3, 0x89: 3, 0x90: 1, 0x93: 0, 0xA1: 0, 0xA2: 0}
    while i < len(stream):
        cmd = stream[i]
        if cmd == 0x9F:
            n = stream[i + 1]
            data = stream[i + 3 : i + 3 + 2 * n]
            out += [(data[k] | data[k + 1] << 7) / 4 for k in range(0, 2 * n, 2)]
            i += 3 + 2 * n
            continue
        if cmd == 0x84:
            out.append((stream[i + 2] | stream[i + 3] << 7) / 4)
        i += 1 + sizes[cmd]
    return out


def test_an_interrupted_pass_resumes_where_it_stopped(cli, robot, maestro):
    port, _ = maestro
    first = answers_for(SERVOS[0]) + answers_for(SERVOS[1]) + ["q"]
    r = run(cli, robot, port, first)
    assert r.returncode == 0  # q: the person quit, on purpose
    assert "quit at RF.3's channel check; progress kept in" in r.stdout
    progress = robot.parent / "robot.yaml.calibrate.json"
    assert progress.exists()
    original = robot.read_bytes()
    assert read_profile(robot).history == []  # nothing written yet
    rest = []
    for servo in SERVOS[2:]:
        rest += answers_for(servo)
    r = run(cli, robot, port, rest + ["y"])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "resuming: 2 servo(s) done (RF.1, RF.2)" in r.stdout
    after = read_profile(robot)
    assert all(after.joint(leg, j).negative_limit == -0.5 for leg, j in SERVOS)
    assert (robot.parent / "robot.yaml.bak").read_bytes() == original


def test_declining_the_save_writes_nothing(cli, robot, maestro):
    port, _ = maestro
    original = robot.read_bytes()
    r = run(cli, robot, port, answers_for(SERVOS[0]) + ["n"], "--servo", "RF.1")
    assert r.returncode == 1
    assert robot.read_bytes() == original
    assert "nothing written; progress kept" in r.stdout


def test_a_wrong_channel_is_fixed_in_the_pass(cli, robot, maestro):
    port, _ = maestro
    # RF.1 "did not move": it is really on channel 0 anyway; the answer is recorded
    lines = ["n", "0", "y", "y", "k", "k", "k", "y"]
    r = run(cli, robot, port, lines, "--servo", "RF.1")
    assert r.returncode == 0, r.stdout + r.stderr
    assert re.search(r"which channel is RF\.1 plugged into\?", r.stdout)


def test_calibrate_refuses_the_bundled_profile(cli):
    r = cli("calibrate", input="")
    assert r.returncode == 1 and "bundled profile" in r.stderr


def test_a_channel_another_servo_uses_is_swapped_or_refused(cli, robot, maestro):
    port, _ = maestro
    # RF.1 "did not move"; the user says channel 4, which is RB.2's: declined, nothing changes
    lines = ["n", "4", "n", "y", "y", "k", "k", "k", "y"]
    r = run(cli, robot, port, lines, "--servo", "RF.1")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "channel 4 is RB.2's: swap them (RF.1 on 4, RB.2 on 0)?" in r.stdout
    assert "not changed: RF.1 stays on channel 0" in r.stdout
    assert read_profile(robot).joint("RF", 1).channel == 0
    # accepted: the two servos trade channels, never share one
    lines = ["n", "4", "y", "y", "y", "k", "k", "k", "y"]
    r = run(cli, robot, port, lines, "--servo", "RF.1")
    assert r.returncode == 0, r.stdout + r.stderr
    after = read_profile(robot)
    assert (after.joint("RF", 1).channel, after.joint("RB", 2).channel) == (4, 0)
    channels = [after.joint(leg, j).channel for leg, j in SERVOS]
    assert len(set(channels)) == 12


def test_answers_that_end_early_are_short_input_not_an_interrupt(cli, robot, maestro):
    port, _ = maestro
    r = run(cli, robot, port, answers_for(SERVOS[0]) + ["y", "y"])
    assert r.returncode == 2, r.stdout + r.stderr  # bad input: the script was short
    (line,) = r.stderr.strip().splitlines()
    assert line.startswith("spidercal: error: calibrate: the answers ended at RF.2's zero, before the pass did; "
                           "progress kept in "), line
    assert "(1 of 12 servos done, " in line and "interrupted" not in line
    assert (robot.parent / "robot.yaml.calibrate.json").exists()
