"""`spidercal walk`: --plan, --json, --gait, --order, --sag — in-process."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from spidercal.cli import app

RUNNER = CliRunner()


def run(*args, state=None):
    extra = ["--state", str(state)] if state is not None else []
    return RUNNER.invoke(app, ["walk", *args, *extra], env={"COLUMNS": "200"})


def test_plan_prints_the_footfalls_and_moves_nothing(tmp_path):
    state = tmp_path / "state.json"
    r = run("--dz", "20", "--plan", state=state)
    assert r.exit_code == 0, r.output
    first = r.output.splitlines()[0]
    assert first.startswith("plan: crawl gait,") and "swing order" in first and "cm/s" in first
    assert "margins: CoM" in first and "ZMP" in first and "(required 1)" in first
    assert "of their stall torque" in first and "aimed up to" in first
    assert "lifts at" in r.output and "lands at" in r.output
    assert len([line for line in r.output.splitlines() if " s " in line and "(" in line]) >= 4  # a row per swing
    assert not state.exists()  # nothing connected


def test_plan_as_json(tmp_path):
    r = run("--dx", "10", "--dz", "10", "--phi", "15", "--plan", "--json", state=tmp_path / "s.json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["spidercal_walk"] == 1 and doc["profile"] == "komaromi-2022"
    plan = doc["plan"]
    assert plan["gait"] == "crawl" and plan["min_zmp_margin"] >= 1.0 - 1e-6
    assert plan["command"] == {"dx": 10.0, "dz": 10.0, "phi": pytest.approx(0.2617993877991494)}
    assert sorted(plan["order"]) == ["LB", "LF", "RB", "RF"] and plan["speed"] > 0
    assert 0 < plan["max_sag"] < 0.06 and plan["max_torque_share"] > 0
    assert len(doc["footfalls"]) == 4 * plan["steps"]
    assert {"step", "leg", "lift", "land", "from", "to"} == set(doc["footfalls"][0])


def test_a_walk_reports_its_result_as_json(tmp_path):
    r = run("--dz", "10", "--fast", "--json", state=tmp_path / "s.json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["result"]["backend"] == "dry-run" and doc["result"]["sim"] is None
    assert doc["result"]["duration"] == pytest.approx(doc["plan"]["duration"])


RETIRED = ("--gait static: the first generation was retired (it balanced only the trunk's centre of mass and "
           "slid its feet); the crawl, the default, keeps the whole robot's ZMP inside the feet: leave --gait out")


@pytest.mark.parametrize("plan", [[], ["--plan"]])
def test_the_static_gait_was_retired(tmp_path, capsys, monkeypatch, plan):
    from spidercal.cli import main
    from spidercal.gait import crawl

    def planned(*args, **kw):
        raise AssertionError("--gait static planned a walk")

    monkeypatch.setattr(crawl, "plan_crawl", planned)
    state = tmp_path / "s.json"
    code = main(["walk", "--dz", "10", "--fast", "--gait", "static", *plan, "--state", str(state)])
    captured = capsys.readouterr()
    assert code == 2, captured.err
    assert captured.err == f"spidercal: error: {RETIRED}\n"  # the whole reason, on one line
    assert captured.out == ""  # no plan printed
    assert not state.exists()  # nothing connected, nothing moved


def test_a_chosen_order(tmp_path):
    r = run("--dz", "10", "--order", "RF,LB,LF,RB", "--plan", "--json", state=tmp_path / "s.json")
    assert r.exit_code == 0 and json.loads(r.output)["plan"]["order"] == ["RF", "LB", "LF", "RB"]
    r = run("--dz", "10", "--order", "thesis", "--plan", state=tmp_path / "s.json")
    assert r.exit_code == 0


@pytest.mark.parametrize("args, words", [
    (["--gait", "trot"], "--gait: 'trot' is not a gait (crawl)"),
    (["--order", "RF,RF,LB,LF"], "--order"),
    (["--order", "RF,LB", "--gait", "crawl"], "--order"),
    (["--phi", "361"], "split it into commands of at most ±360°"),
    (["--gait", "static", "--order", "LB,LF,RB,RF"], "--gait static: the first generation was retired"),
])
def test_bad_walk_options_exit_2_with_one_line(tmp_path, capsys, args, words):
    from spidercal.cli import main

    code = main(["walk", "--dz", "10", "--plan", "--state", str(tmp_path / "s.json"), *args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_no_sag_sends_the_plan_as_it_is(tmp_path):
    trace = tmp_path / "t.jsonl"
    r = run("--dz", "10", "--fast", "--no-sag", "--trace", str(trace), state=tmp_path / "s.json")
    assert r.exit_code == 0, r.output
    frames = [json.loads(line) for line in trace.read_text().splitlines()][1:-1]
    assert all(v == 0.0 for f in frames for leg in f["sag"].values() for v in leg)
