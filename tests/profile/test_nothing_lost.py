"""Nothing is lost: concurrent saves serialise, killed saves leave nothing behind, read-only
places and signals end in one line and the right exit code (issue 10, §4–5)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from spidercal.profile import read_profile


@pytest.fixture
def robot(tmp_path, reference_text):
    path = tmp_path / "robot.yaml"
    path.write_text(reference_text, encoding="utf-8")
    return path


def spidercal(*args: str, env: dict | None = None) -> subprocess.Popen:
    full = {k: v for k, v in os.environ.items() if k != "SPIDERCAL_DEBUG"}
    full.update(env or {})
    return subprocess.Popen([sys.executable, "-m", "spidercal", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=full)


def test_racing_records_both_land_in_order(tmp_path, reference_text):
    # two records on one profile at the same moment: both changes and both history entries
    # remain (before the lock, 25 of 120 such pairs lost one)
    for k in range(6):
        robot = tmp_path / f"robot{k}.yaml"
        robot.write_text(reference_text, encoding="utf-8")
        before = read_profile(robot)
        a = spidercal("record", "RF.2", "direction", "--profile", str(robot))
        b = spidercal("record", "LB.3", "direction", "--profile", str(robot))
        for proc in (a, b):
            out, err = proc.communicate(timeout=60)
            assert proc.returncode == 0, err
        after = read_profile(robot)
        assert after.joint("RF", 2).direction == -before.joint("RF", 2).direction, k
        assert after.joint("LB", 3).direction == -before.joint("LB", 3).direction, k
        flipped = [e.what for e in after.history if e.what.endswith(".direction")]
        assert sorted(flipped) == ["legs.LB.joints[2].direction", "legs.RF.joints[1].direction"], k


def test_a_save_clears_what_a_killed_save_left(robot, cli):
    stale = [robot.with_name(".robot.yaml.k2j3h4.tmp"), robot.with_name(".robot.yaml.bak.x8y9.tmp")]
    for path in stale:
        path.write_text("half a profile", encoding="utf-8")
    r = cli("record", "RF.2", "zero", "--at", "0.01", "--profile", str(robot))
    assert r.returncode == 0, r.stderr
    assert not any(path.exists() for path in stale)
    names = sorted(p.name for p in robot.parent.iterdir())
    assert names == ["robot.yaml", "robot.yaml.bak"]  # the lock is the folder itself: no file left


def test_a_profile_that_cannot_be_written_is_exit_2_and_nothing_changes(robot, capsys, monkeypatch):
    from spidercal import fileio
    from spidercal.cli import main

    before = robot.read_bytes()

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(fileio, "write_temp", refuse)
    code = main(["record", "RF.2", "zero", "--at", "0.01", "--profile", str(robot)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err == [f"spidercal: error: {robot}: cannot write here (Permission denied); nothing was saved, the file is as it was"]
    assert robot.read_bytes() == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders; the monkeypatched test covers the path")
def test_a_read_only_folder_is_exit_2(robot, cli):
    before = robot.read_bytes()
    robot.parent.chmod(0o555)
    try:
        r = cli("record", "RF.2", "zero", "--at", "0.01", "--profile", str(robot))
    finally:
        robot.parent.chmod(0o755)
    assert r.returncode == 2 and "cannot write here" in r.stderr and "Traceback" not in r.stderr
    assert robot.read_bytes() == before


def test_a_dry_run_state_that_cannot_be_written_is_a_warning_not_a_failure(robot, tmp_path, cli):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the state's folder should be", encoding="utf-8")
    r = cli("jog", "RF.2", "--to", "0.1", "--profile", str(robot), "--state", str(blocker / "dry-run.json"))
    assert r.returncode == 0, r.stderr  # the servo moved: not "1, nothing moved"
    assert "RF.2 at q +0.1000 rad" in r.stdout
    (line,) = r.stderr.strip().splitlines()
    assert line.startswith(f"spidercal: warning: {blocker / 'dry-run.json'}: the dry-run state could not be written")


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_sigterm_and_sighup_stop_a_walk_like_ctrl_c(robot, tmp_path, sig, code, cli):
    state = tmp_path / "dry-run.json"
    env = {"SPIDERCAL_STATE": str(state)}
    r = cli("stand", "--profile", str(robot), env=env)  # in this process: its power-up pauses pass at once
    assert r.returncode == 0, r.stderr
    # a real process, a real signal; its trace is written once the walk is planned, just before it streams
    trace = tmp_path / "walk.jsonl"
    walk = spidercal("walk", "--dz", "30", "--profile", str(robot), "--trace", str(trace), env=env)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not trace.exists() and walk.poll() is None:
        time.sleep(0.02)
    assert trace.exists(), walk.communicate(timeout=30)
    time.sleep(0.5)  # streaming (a 30 cm walk takes several seconds)
    walk.send_signal(sig)
    out, err = walk.communicate(timeout=30)
    assert walk.returncode == code, (out, err)
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"spidercal: stopped by {signal.Signals(sig).name}: walk stopped at "), last
    assert last.endswith("the servos hold where they are, powered, and the robot may stand on three legs: "
                         "`spidercal stand` puts it on four, `spidercal relax` turns them off"), last
    assert "Traceback" not in err and "walked" not in out
    import json

    channels = json.loads(state.read_text(encoding="utf-8"))["channels"]
    assert len(channels) == 12 and all(ch["target"] > 0 for ch in channels.values())  # held, not limp


def test_files_of_our_own_that_are_corrupt_are_one_line(robot, tmp_path, cli):
    # a calibration progress file that is not one, a dry-run state nested 100 000 deep, a
    # NaN pulse: each one line naming what, never "internal error"
    progress = robot.with_name("robot.yaml.calibrate.json")
    progress.write_text('{"spidercal_calibrate": 1, "profile_digest": 5, "done": "x", "changes": [1]}', encoding="utf-8")
    r = cli("calibrate", "--profile", str(robot), input="")
    assert r.returncode == 2
    assert r.stderr.strip() == (f"spidercal: error: {progress}: unreadable calibration progress (not the progress of a "
                                "calibration pass); delete it, or run calibrate with --restart")
    deep = tmp_path / "deep.json"
    deep.write_text('{"spidercal_dry_run": 1, "saved_at": 1, "channels": ' + "[" * 100_000 + "]" * 100_000 + "}", encoding="utf-8")
    r = cli("jog", "RF.2", "--to", "0.1", "--profile", str(robot), "--state", str(deep))
    assert r.returncode == 3 and "unreadable dry-run state (nested far too deeply); delete it" in r.stderr
    r = cli("record", "RF.2", "zero", "--at-us", "nan", "--profile", str(robot))
    assert r.returncode == 2 and r.stderr.strip() == "spidercal: error: --at-us: nan is not a pulse width"
    for result in (r,):
        assert "internal error" not in result.stderr


def test_two_dry_run_commands_at_once_keep_both_servos(robot, tmp_path):
    # the dry-run state is read, changed and written by every command: two at once keep both
    import json

    state = tmp_path / "dry-run.json"
    env = {"SPIDERCAL_STATE": str(state)}
    a = spidercal("jog", "RF.1", "--to", "0.2", "--profile", str(robot), env=env)
    b = spidercal("jog", "LB.3", "--to", "0.2", "--profile", str(robot), env=env)
    for proc in (a, b):
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, err
    channels = json.loads(state.read_text(encoding="utf-8"))["channels"]
    rf1, lb3 = read_profile(robot).joint("RF", 1).channel, read_profile(robot).joint("LB", 3).channel
    assert channels[str(rf1)]["target"] > 0 and channels[str(lb3)]["target"] > 0
