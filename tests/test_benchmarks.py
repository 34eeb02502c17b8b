"""The benchmark entry point runs and reports what the README's Performance table quotes —
each number checked against the plans it was measured on (recorded as the benchmark makes
them) and against a clock of the test's own, not only for being positive."""

import math
import time

import numpy as np
import pytest

import spidercal.gait.walk
from benchmarks.__main__ import bench_gait, bench_planning, bench_sim


@pytest.fixture
def planned(monkeypatch):
    """Every walk the benchmark plans, (dx, dz, phi, gait) → the Walk."""
    walks = {}
    plan = spidercal.gait.walk.plan_walk

    def recording(profile, dx, dz, phi, gait="crawl", **kw):
        w = plan(profile, dx, dz, phi, gait=gait, **kw)
        walks[(dx, dz, phi, gait)] = w
        return w

    monkeypatch.setattr(spidercal.gait.walk, "plan_walk", recording)
    return walks


RATE = 50.0  # the reference robot's gait.rate_hz


def ticked_seconds(w) -> float:
    """The walk's length from its ticks alone: one tick every 1/50 s, the first at 0 (the
    crawl's start at rest)."""
    t = np.asarray(w.ticks.t)
    assert t[0] == 0.0 and np.allclose(np.diff(t), 1 / RATE)
    return t[0] + (len(t) - 1) / RATE


def test_gait_benchmark_reports_the_crawl(planned):
    rows = bench_gait(quick=True)
    assert [r["walk"] for r in rows] == ["forward", "turn 90°"]
    forward, turn = rows
    assert {k for k in forward if k not in ("walk", "command")} == {"crawl"}  # one gait, nothing to compare
    assert {gait for *_, gait in planned} == {"crawl"}
    w = planned[(0.0, 30.0, 0.0, "crawl")]
    seconds = ticked_seconds(w)
    c = forward["crawl"]
    assert c["seconds"] == pytest.approx(seconds, rel=1e-9)
    # the body really ends 30 cm ahead, so cm/s is that distance over the walk's time
    assert w.final_pose[:2] == pytest.approx((0.0, 30.0), abs=1e-6)
    assert c["cm_per_s"] == pytest.approx(30.0 / seconds, rel=1e-9)
    assert c["min_zmp_margin"] == pytest.approx(float(np.min(w.ticks.zmp_margin)), abs=1e-12)
    three_feet = [m for m, st in zip(w.ticks.margin, w.ticks.stance) if len(st) == 3]
    assert c["min_margin"] == pytest.approx(min(three_feet), abs=1e-12)
    assert c["max_torque_share"] == pytest.approx(float(np.max(w.ticks.torque_need)), abs=1e-12)
    t = planned[(0.0, 0.0, math.pi / 2, "crawl")]
    assert t.final_pose[2] == pytest.approx(math.pi / 2, abs=1e-6)
    assert turn["crawl"]["deg_per_s"] == pytest.approx(90.0 / ticked_seconds(t), rel=1e-9)
    # what the README says of the crawl: its ZMP (and its CoM) 1 cm inside the planted feet
    assert c["min_zmp_margin"] >= 1.0 - 1e-6 and c["min_margin"] >= 1.0 - 1e-6


def test_planning_benchmark_counts_ticks(planned):
    started = time.perf_counter()
    result = bench_planning(quick=True)
    wall = time.perf_counter() - started
    assert {k for k in result if k != "walk"} == {"crawl"}
    w = planned[(0.0, 200.0, math.pi, "crawl")]
    g = result["crawl"]
    # every tick counted: one per 1/50 s over the walk's whole time
    assert g["ticks"] == len(w.ticks.t) == round((w.duration - w.ticks.t[0]) * RATE) + 1
    assert w.duration == pytest.approx(ticked_seconds(w))
    # the time measured covers that plan (its own planning) and fits inside ours
    assert w.plan_seconds <= g["seconds"] <= wall
    assert g["ticks_per_s"] == pytest.approx(g["ticks"] / g["seconds"], rel=1e-12)


def test_sim_benchmark_reports_each_walk(planned):
    rows = bench_sim(quick=True)
    forward = rows[0]
    assert forward["walk"] == "forward" and forward["tolerance_cm"] == pytest.approx(1.0 + 0.02 * 30.0)
    assert {gait for *_, gait in planned} == {"crawl"}
    w = planned[(0.0, 30.0, 0.0, "crawl")]
    assert w.ticks.max_sag > 0  # the crawl as it walks: its servos aimed past their sag
    c = forward["crawl"]
    assert c["seconds"] == pytest.approx(ticked_seconds(w), rel=1e-9)
    # the verdict, from the numbers it reports
    assert forward["crawl_within_targets"] is (c["max_slip_cm"] <= 0.5 and c["end_error_cm"] <= forward["tolerance_cm"]
                                               and abs(c["yaw_error_deg"]) <= forward["tolerance_deg"]
                                               and c["max_tilt_deg"] <= 5.0 and c["body_contacts"] == 0)
    assert forward["crawl_within_targets"]
