"""Tests of benchmarks/collision_runs.py: one body run each way, through the CLI's own path."""

import pytest

pytest.importorskip("anny")


@pytest.mark.slow  # 9-20 s: CI's -m slow run keeps it (the default run stays under 10 min; session 32 measured it at 8 min 20 s)
def test_the_footprint_follows_the_ribs_the_patch_bridges(load_benchmark):
    # H0's lower ribs, convex probe, 2-D, seed 0: the README's 14.39 deg on the fixed patch (its
    # facet bridges the concave skin, 14.73 deg off) and 0.54 on the hull under the footprint.
    bench = load_benchmark("collision_runs")
    patch = bench.run_one("H0", "ribs", "convex", "both", 0, "patch")
    footprint = bench.run_one("H0", "ribs", "convex", "both", 0, "footprint")
    assert patch["angular_error_deg"] > 10.0 and patch["collision_normal_error_deg"] > 10.0, patch["angular_error_deg"]
    assert footprint["angular_error_deg"] < 1.5 and footprint["failed_evaluations"] == 0, footprint["angular_error_deg"]
    assert footprint["scene"]["collision"] == "footprint" and patch["scene"]["collision"] == "patch"


def test_a_refused_run_is_a_row_not_a_crash(load_benchmark):
    bench = load_benchmark("collision_runs")
    assert "unknown region" in bench.run_one("H0", "knee", "linear", "both", 0, "footprint")["error"]
