"""A relative move on the drive engine (``Drive.go``, :mod:`spidercal.gait.goal`): it ends at rest on
its goal, in the neutral stance, every tick through the walk's checks; and ``walk --engine drive``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from spidercal.gait import checks
from spidercal.gait.drive import Drive
from spidercal.robot import to_body


def errand(profile, robot, dx, dz, phi, limit=3000):
    d = Drive(profile, robot)
    e = d.go(dx, dz, phi)
    ticks = []
    while not e.done:
        assert len(ticks) < limit, "never got there"
        ticks.append(d.next_tick())
    return d, e, ticks


def recheck(robot, ticks):
    hist = checks.History(robot.neutral.q, ticks[0].com)
    checks.check_ticks(robot, ticks, hist, robot.gate, loads_strict=True)


@pytest.fixture(scope="module")
def way_and_turn(profile, robot):
    return errand(profile, robot, 0.0, 25.0, math.radians(-40))


def test_a_move_ends_at_rest_on_its_goal_in_the_neutral_stance(way_and_turn, robot):
    d, e, ticks = way_and_turn
    end = ticks[-1]
    assert np.allclose(e.goal, [0.0, 25.0, math.radians(-40)])
    assert math.hypot(*(end.body[:2] - e.goal[:2])) < 0.2  # cm (at rest: the plan moves it less than 0.05 cm more)
    assert abs(math.degrees(end.body[2] - e.goal[2])) < 0.2
    assert end.planted.all() and d.at_rest
    feet = to_body(end.body, d.feet)
    assert np.abs(feet - robot.centres).max() < 1.0  # every foot on its neutral place there (balance may move one a little)
    assert any(not t.planted.all() for t in ticks)  # it walked


def test_every_tick_of_a_move_passes_the_walks_checks(way_and_turn, robot):
    _, _, ticks = way_and_turn
    recheck(robot, ticks)
    assert min(t.zmp_margin for t in ticks) >= robot.margin - 1e-6
    assert max(float(t.load.max()) for t in ticks) <= 0.95


def test_the_way_comes_first_with_the_heading_held_then_the_turn(way_and_turn):
    _, _, ticks = way_and_turn
    there = next(k for k, t in enumerate(ticks) if math.hypot(t.body[0], t.body[1] - 25.0) < 0.5)
    assert max(abs(t.body[2]) for t in ticks[:there]) < math.radians(2)  # no turning on the way
    assert abs(ticks[-1].body[2]) > math.radians(39)


def test_without_the_goals_reference_the_move_misses_it(profile, robot, monkeypatch):
    """Ablation: a reference that does not head for the goal and a plain stop (where the body comes
    to rest) end centimetres off it — the check above is one that can fail."""
    monkeypatch.setattr(Drive, "head_for", lambda self, pose: None)
    monkeypatch.setattr(Drive, "_stop_at", lambda self, pose: self._command(0.0, 0.0, 0.0))
    d, e, ticks = errand(profile, robot, 0.0, 40.0, 0.0)
    assert math.hypot(*(ticks[-1].body[:2] - e.goal[:2])) > 0.5


def test_nothing_to_do_is_done_at_once_and_a_command_gives_the_move_up(profile, robot):
    d = Drive(profile, robot)
    assert d.go(0.0, 0.0, 0.0).done
    e = d.go(0.0, 30.0, 0.0)
    for _ in range(40):
        d.next_tick()
    d.command(0.0, 0.0, 0.0)  # a person takes over: the move is given up, the robot stops
    assert d.errand is None and d.errand_done
    for _ in range(200):
        d.next_tick()
    assert d.at_rest and not e.done


def test_a_move_that_is_not_a_number_is_refused(profile, robot):
    with pytest.raises(ValueError, match="dz"):
        Drive(profile, robot).go(0.0, float("nan"), 0.0)


def walk(cli, *args, tmp_path):
    return cli("walk", *args, "--state", str(tmp_path / "state.json"))


def test_walk_on_the_drive_engine_ends_on_its_goal_and_traces_every_tick(cli, tmp_path):
    trace = tmp_path / "w.jsonl"
    r = walk(cli, "--dz", "20", "--phi", "-20", "--engine", "drive", "--fast", "--trace", str(trace), tmp_path=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "walking on the drive engine" in r.stdout
    last = r.stdout.strip().splitlines()[-1]
    assert last.startswith("walked 20.00 cm and -20.0°") and "off the goal" in last
    records = [json.loads(line) for line in trace.read_text().splitlines()]
    header, frames = records[0], [x for x in records if x["type"] == "frame"]
    assert header["mode"] == "walk" and header["engine"] == "drive" and header["gait"] == "crawl"
    assert header["command"]["dz"] == 20.0
    end = frames[-1]["body"]
    assert math.hypot(end["x"], end["z"] - 20.0) < 0.2 and abs(math.degrees(end["yaw"]) + 20.0) < 0.2
    assert all("cmd" in f and "compute_ms" in f for f in frames)


def test_walk_on_the_drive_engine_plans_when_asked_and_moves_nothing(cli, tmp_path):
    r = walk(cli, "--dz", "15", "--engine", "drive", "--plan", tmp_path=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("plan: crawl gait on the drive engine,")
    assert not (tmp_path / "state.json").exists()


@pytest.mark.parametrize("args, word", [(("--order", "thesis"), "--order"), (("--no-sag",), "--no-sag"),
                                        (("--animate", "w.gif"), "--animate")])
def test_what_the_drive_engine_cannot_do_is_refused_before_anything(cli, tmp_path, args, word):
    r = walk(cli, "--dz", "10", "--engine", "drive", *args, tmp_path=tmp_path)
    assert r.returncode == 2 and word in r.stderr
    assert not (tmp_path / "state.json").exists()


def test_an_engine_that_is_not_one_is_named(cli, tmp_path):
    r = walk(cli, "--dz", "10", "--engine", "warp", tmp_path=tmp_path)
    assert r.returncode == 2 and "--engine: 'warp' is not an engine (crawl, drive)" in r.stderr


def test_the_engine_in_its_own_process_walks_a_move_to_its_end(profile, robot):
    """LiveDrive keeps ticks made ahead: those made before the move was given do not end it."""
    from spidercal.gait.live import LiveDrive

    with LiveDrive(profile, robot) as live:
        for _ in range(5):
            assert live.next_tick(wait=5.0) is not None  # standing, and more made ahead
        live.go(0.0, 12.0, 0.0)
        assert not live.errand_done
        ticks = []
        while not live.errand_done:
            assert len(ticks) < 2000
            tick = live.next_tick(wait=5.0)
            assert tick is not None
            ticks.append(tick)
    assert any(not t.planted.all() for t in ticks)
    assert math.hypot(ticks[-1].body[0], ticks[-1].body[1] - 12.0) < 0.2


def test_in_its_own_process_a_command_at_rest_waits_behind_few_ticks(profile, robot):
    """Standing idle, the planner's process keeps only AHEAD_IDLE ticks ready (not AHEAD): a command
    given then is in the ticks, moving, after at most those (it used to be 20 and more: 61 ticks,
    1.2 s, behind standing ticks made ahead and a still window planned 10 ticks at a time)."""
    from spidercal.gait.live import AHEAD, AHEAD_IDLE, LiveDrive

    assert AHEAD_IDLE < AHEAD
    with LiveDrive(profile, robot) as live:
        for _ in range(60):
            assert live.next_tick(wait=5.0) is not None
        live.command(10.0, 0.0, 0.0)
        for n in range(1, 40):
            tick = live.next_tick(wait=5.0)
            assert tick is not None
            if tick.phase != "stand":
                break
    assert n <= AHEAD_IDLE + 1, n


def test_a_walk_that_ends_off_its_goal_says_so_and_exits_1(cli, tmp_path, monkeypatch):
    """The walk's own check of where it ended: with the goal's reference taken away (as above), the
    robot stops short or long of it, and the walk says how far, exit 1."""
    monkeypatch.setattr(Drive, "head_for", lambda self, pose: None)
    monkeypatch.setattr(Drive, "_stop_at", lambda self, pose: self._command(0.0, 0.0, 0.0))
    r = walk(cli, "--dz", "40", "--engine", "drive", "--fast", tmp_path=tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "off its goal" in r.stderr and "--engine crawl" in r.stderr


def test_a_stop_that_never_comes_to_rest_ends_the_move_on_four_feet(profile, robot, monkeypatch):
    """A stop that does not settle in MAX_REST ticks ends the move at the next step's end (four feet
    down, balanced) rather than stepping on for ever."""
    from spidercal.gait import goal

    monkeypatch.setattr(goal, "MAX_REST", 30)
    monkeypatch.setattr(Drive, "at_rest", property(lambda self: False))  # never at rest
    d = Drive(profile, robot)
    e = d.go(0.0, 10.0, 0.0)
    n = 0
    while not e.done:
        d.next_tick()
        n += 1
        assert n < 2000, "stepped on for ever"
    assert e.gave_up and d.last_tick.planted.all() and not d.queue
