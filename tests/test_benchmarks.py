"""The benchmark entry point runs and reports what the README's Performance table quotes."""

from benchmarks.__main__ import bench_gait, bench_planning, bench_sim


def test_gait_benchmark_compares_the_crawl_with_the_first_generation():
    rows = bench_gait(quick=True)
    assert [r["walk"] for r in rows] == ["forward", "turn 90°"]
    forward = rows[0]
    assert forward["crawl"]["cm_per_s"] > forward["static"]["cm_per_s"] > 0.5
    assert forward["crawl"]["min_zmp_margin"] >= 1.0 - 1e-6 > forward["static"]["min_zmp_margin"]
    assert forward["ratio"] > 1 and rows[1]["crawl"]["deg_per_s"] > 0


def test_planning_benchmark_counts_ticks():
    result = bench_planning(quick=True)
    for gait in ("crawl", "static"):
        assert result[gait]["ticks"] > 1000 and result[gait]["ticks_per_s"] > 0


def test_sim_benchmark_reports_each_walk():
    rows = bench_sim(quick=True)
    forward = rows[0]
    assert forward["walk"] == "forward" and forward["crawl_within_targets"]
    assert forward["static"]["max_slip_cm"] > forward["crawl"]["max_slip_cm"]
