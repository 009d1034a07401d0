"""Tests of studies/pareto_report.py: summary.json's content from stored results."""

import pytest

from studies.pareto_protocol import Settings
from studies.pareto_report import build_summary, front_of, render_report


def ev(force, image, feasible=True, failed=None, out_plane=0.0):
    values = None if failed else {"force": force, "image": image, "axial_force_n": 5.0, "contact_fraction": 1.0}
    return {"angles_deg": {"in_plane": 0.0, "out_plane": out_plane}, "values": values, "failed": failed, "feasible": feasible and not failed}


SWEEP = {"evaluations": [ev(0.0, 0.2, out_plane=0.0), ev(-0.02, 0.6, out_plane=8.0), ev(-0.05, 0.7, out_plane=12.0), ev(-0.06, 0.1)]}
REF = [-0.1, 0.0]


def run(hv, evaluations, wall=1.0):
    return {"hypervolume": hv, "evaluations": evaluations, "wall_s": wall}


def test_front_of_keeps_feasible_non_dominated_sorted():
    evals = SWEEP["evaluations"] + [ev(0.01, 0.9, feasible=False), ev(0, 0, failed="lost contact")]
    front = front_of(evals)
    assert [(r["force"], r["image"]) for r in front] == [(-0.05, 0.7), (-0.02, 0.6), (0.0, 0.2)]


def test_summary_has_the_contract_keys_and_numbers():
    runs = {
        "qlognehvi": [run([0.01, 0.05, 0.06], [ev(0, 0.2), ev(-0.02, 0.6), ev(-0.05, 0.7)]),
                      run([0.01, 0.04, 0.05], [ev(0, 0.2), ev(-0.03, 0.5), ev(0, 0, failed="x")])],
        "sobol": [run([0.01, 0.01, 0.02], [ev(0, 0.2), ev(-0.06, 0.1), ev(-0.04, 0.3)]),
                  run([0.00, 0.01, 0.01], [ev(-0.09, 0.1), ev(-0.06, 0.1), ev(-0.01, 0.1)])],
    }
    s = build_summary(Settings(budget=3, seeds=2), REF, SWEEP, runs, extra={"runs": {"total": 5}})
    assert s["reference_point"] == {"force": -0.1, "image": 0.0}
    m = s["methods"]["qlognehvi"]
    assert m["hypervolume"] == pytest.approx([0.01, 0.045, 0.055])
    assert m["final_hypervolume"]["mean"] == pytest.approx(0.055)
    assert m["final_hypervolume"]["sd"] == pytest.approx(0.00707107, rel=1e-4)
    assert m["final_hypervolume"]["per_seed"] == [0.06, 0.05]
    assert m["failed_evaluations"] == 1
    assert [(r["force"], r["image"]) for r in m["pareto_front"]] == [(-0.05, 0.7), (-0.02, 0.6), (0.0, 0.2)]
    # Best hypervolume: the pooled front's (the sweep's here), by hand in strips of force.
    assert s["max_hypervolume"] == pytest.approx(0.05 * 0.7 + 0.03 * 0.6 + 0.02 * 0.2)
    c = s["comparisons"]["qlognehvi_vs_sobol"]
    assert c["beats"] and c["seeds_won"] == 2 and c["difference_mean"] == pytest.approx(0.04)
    t = s["trade_off"]
    assert t["real"] and t["best_force_at_deg"]["out_plane"] == 0.0 and t["best_image_at_deg"]["out_plane"] == 12.0
    assert s["runs"] == {"total": 5}
    report = render_report(s, "The protocol.", "python -m studies.pareto --quick", ["pareto.png"])
    assert "| qlognehvi | 0.055 ± 0.0071 | 2 |" in report and "![pareto.png](pareto.png)" in report


def test_one_seed_has_no_sd_and_the_report_says_no_spread():
    # Before, one seed gave an SD of 0 and "0.06 ± 0" in the table: seeds that agreed exactly.
    runs = {"qlognehvi": [run([0.01, 0.05, 0.06], [ev(0, 0.2), ev(-0.02, 0.6), ev(-0.05, 0.7)])]}
    s = build_summary(Settings(budget=3, seeds=1), REF, SWEEP, runs, extra={})
    m = s["methods"]["qlognehvi"]
    assert m["final_hypervolume"] == {"mean": pytest.approx(0.06), "sd": None, "n": 1, "per_seed": [0.06]}
    assert m["hypervolume_sd"] is None and m["hypervolume"] == pytest.approx([0.01, 0.05, 0.06])
    report = render_report(s, "The protocol.", "python -m studies.pareto --quick", [])
    assert "| qlognehvi | 0.06 | 1 |" in report and "±" not in report.split("| qlognehvi |")[1].splitlines()[0]
