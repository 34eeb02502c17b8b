"""The benchmark entry point runs and reports what the README's Performance table quotes."""

from benchmarks.__main__ import bench_gait, bench_planning


def test_gait_benchmark_reports_speed_and_shift_share():
    rows = bench_gait()
    assert [r["direction"] for r in rows] == ["forward", "sideways", "diagonal"]
    for r in rows:
        assert 0.5 < r["cm_per_s"] < 50 and 0 < r["shift_share"] < 1


def test_planning_benchmark_counts_ticks():
    result = bench_planning(quick=True)
    assert result["ticks"] > 1000 and result["ticks_per_s"] > 0
