"""Tests of studies/prior_report.py and the curve helpers of studies/prior_run.py, on
hand-made run results (no simulation)."""

import pytest

from studies.prior_report import MISLEADING_MARGIN_DEG, build_summary, render_report
from studies.prior_run import error_by_evaluation, evaluations_to

BUDGET = 8
SETTINGS = {
    "budget": BUDGET, "method": "best", "rotation": "both", "limits_deg": [-15, 15], "probe": "linear",
    "prior_kind": "gaussian", "n_demonstrations": 8, "min_sd_deg": 1.0, "uniform_weight": 0.05, "beta": 10.0,
    "init_fraction": 1.0, "expert_bias_deg": [1, -1], "expert_spread_deg": 2.0, "misleading_offset_deg": 10.0,
    "misleading_spread_deg": 0.5,
}


def result(errors_from_5, final, prior_error=None, floor=0.0):
    recs = [{"evaluations": 5 + i, "angular_error_deg": e} for i, e in enumerate(errors_from_5)]
    return {
        "angular_error_deg": final, "recommendations": recs, "evaluations": BUDGET, "failed_evaluations": 0,
        "prior": None if prior_error is None else {"mean_error_deg": prior_error}, "error_floor_deg": floor,
        "wall_s": 1.0,
    }


def config(condition, surface="planar", seed=0):
    return {"condition": condition, "surface_name": surface, "seed": seed, "budget": BUDGET}


def test_error_by_evaluation_holds_each_fit_until_the_next():
    res = result([5.0, 2.0], 2.0)
    res["recommendations"].append({"evaluations": 8, "angular_error_deg": 0.5})  # 7 failed: no fit
    assert error_by_evaluation(res, BUDGET) == [None, None, None, None, 5.0, 2.0, 2.0, 0.5]
    curve = error_by_evaluation(res, BUDGET)
    assert evaluations_to(curve, 3.0) == 6 and evaluations_to(curve, 1.0) == 8
    assert evaluations_to(curve, 0.1) is None


def summary_of(runs):
    return build_summary(runs, settings=SETTINGS, surfaces=["planar", "tilted"], seeds=[0, 1], failed=0, command="cmd")


def test_summary_means_censoring_and_checks():
    runs = [
        (config("none", seed=0), result([5, 4, 3, 2], 2.0)),          # never within 1: counts as 9
        (config("none", seed=1), result([5, 0.8, 0.7, 0.6], 0.6)),    # 1 deg at 6
        (config("expert", seed=0), result([0.9, 0.8, 0.7, 0.6], 0.6, 1.2)),
        (config("expert", seed=1), result([2, 0.5, 0.5, 0.5], 0.5, 1.4)),
        (config("misleading", seed=0), result([9, 8, 2, 1.5], 1.5, 10.0)),
        (config("misleading", seed=1), result([9, 8, 0.9, 0.8], 0.8, 9.0)),
    ]
    s = summary_of(runs)
    none = s["conditions"]["none"]
    assert none["evaluations_to_1deg"]["mean"] == 7.5 and none["evaluations_to_1deg"]["reached"] == 1
    assert none["evaluations_to_1deg"]["per_run"] == [None, 6]
    assert none["evaluations_to_3deg"]["mean"] == pytest.approx((7 + 6) / 2)
    assert none["final_error_deg"] == {"mean": 1.3, "sd": pytest.approx(0.99, abs=1e-3)}
    assert none["error_by_evaluation"]["mean_deg"][:5] == [None, None, None, None, 5.0]
    assert s["conditions"]["expert"]["evaluations_to_1deg"]["mean"] == 5.5
    assert s["conditions"]["expert"]["prior_mean_error_deg"]["mean"] == 1.3
    checks = s["must_show"]
    assert checks["expert_fewer_evaluations_to_1deg"]["holds"] is True
    mis = checks["misleading_final_error_within_margin"]
    assert mis["difference_deg"] == pytest.approx(-0.15) and mis["holds"] is True
    assert mis["margin_deg"] == MISLEADING_MARGIN_DEG
    assert s["by_surface"]["planar"]["none"]["runs"] == 2 and s["by_surface"]["tilted"] == {}
    report = render_report(s)
    assert "| expert | 5.5 ± 0.7 | 2/2 |" in report and "**holds**" in report


def test_checks_fail_when_the_numbers_say_so():
    runs = [
        (config("none"), result([0.5, 0.5, 0.5, 0.5], 0.5)),
        (config("expert"), result([3, 2, 0.9, 0.9], 0.9, 1.0)),
        (config("misleading"), result([9, 9, 9, 9], 0.5 + MISLEADING_MARGIN_DEG + 0.01, 10.0)),
    ]
    checks = summary_of(runs)["must_show"]
    assert checks["expert_fewer_evaluations_to_1deg"]["holds"] is False
    assert checks["misleading_final_error_within_margin"]["holds"] is False


def test_the_report_names_a_surface_whose_normal_a_1d_search_cannot_reach():
    runs = [
        (config("none", "planar"), result([0.5] * 4, 0.5)),
        (config("none", "tilted"), result([16.5] * 4, 16.2, floor=16.04)),
        (config("expert", "tilted"), result([16.3] * 4, 16.1, 16.5, floor=16.04)),
    ]
    s = summary_of(runs)
    assert s["error_floor_deg"] == {"planar": 0.0, "tilted": 16.04}
    report = render_report(s)
    assert "outside the searched space on tilted (16.04 deg)" in report
    assert "planar (" not in report.split("outside the searched space")[1]
    # Stored results from before the floor was recorded have none: the column says so, no claim.
    del runs[0][1]["error_floor_deg"]
    s = summary_of(runs[:1])
    assert s["error_floor_deg"]["planar"] is None and "outside the searched space" not in render_report(s)


def test_the_tables_round_the_stored_means_once():
    runs = [(config(c, seed=s), result([5, 4, 3, 2], 0.064901, None if c == "none" else 1.0)) for c in ("none", "expert", "misleading") for s in (0, 1)]
    s = summary_of(runs)
    # At 3 decimals 0.064901 was stored as 0.065 and printed as 0.07.
    assert s["conditions"]["none"]["final_error_deg"]["mean"] == pytest.approx(0.064901, abs=1e-9)
    report = render_report(s)
    assert "0.06" in report and "0.07" not in report
