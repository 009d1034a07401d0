"""studies.benchmark: bad input, the plan, the summary's logic, and a small run end to end (resumed)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from studies.environment import environment
from studies.benchmark_protocol import QUICK, Settings, peer_config, study_plan, tilt_for_run
from studies.benchmark_report import WHY_PEERS_WIN, must_show, render_report
from studies.methods import ABLATIONS, ONE_D_ABLATIONS
from studies.store import run_key

PROG = [sys.executable, "-m", "studies.benchmark"]
ENV = {**os.environ, "PYTHONPATH": os.getcwd()}


def _run(args) -> subprocess.CompletedProcess:
    return subprocess.run(PROG + args, capture_output=True, text=True, env=ENV, timeout=900)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--peers", "cmaes"], "invalid choice: 'cmaes'"),
        (["--budgets", "0"], "--budgets"),
        (["--budgets", "100000"], "'100000' is more than 1000 readings"),  # as reproduce_paper refuses it
        (["--headline-budget", "5000"], "'5000' is more than 1000 readings"),
        (["--budgets", "5", "10", "--headline-budget", "15"], "--headline-budget 15 is not one of the budgets [5, 10]"),
        (["--address", "ray://x:1"], "--address needs --executor ray"),
        (["--overhead-repeats", "-1"], "--overhead-repeats must be >= 0"),
        (["--sections", "everything"], "invalid choice: 'everything'"),
        (["--quick", "--sections", "main", "bodies"], "--sections bodies does not run with --quick"),
        # Every skopt and Optuna run failed on such a seed, and the study ended 0.
        (["--quick", "--seed", str(2**32)], "skopt takes seeds below 4294967296 (numpy's RandomState)"),
        (["--quick", "--seed", str(2**32), "--peers", "optuna-tpe", "random"], "optuna-tpe takes seeds below 4294967296"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, needle) -> None:
    # In process, through the same run_cli as ``python -m studies.benchmark`` (a subprocess per
    # case would spend its time importing torch); the slow end-to-end test runs the real CLI.
    from rusopt_mobo import RusoptError
    from sim.cli import run_cli
    from sim.errors import SimError
    from studies.benchmark import PROG as NAME, main
    from studies.errors import StudyError

    with pytest.raises(SystemExit) as exc:
        run_cli(NAME, main, ["--out", str(tmp_path / "o"), *args], errors=(SimError, RusoptError, StudyError))
    assert exc.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m studies.benchmark: error: "), lines
    assert needle in lines[0]
    assert not os.path.exists(tmp_path / "o")


def test_plan_is_every_peer_on_every_scenario_and_keys_are_distinct() -> None:
    s = Settings(runs=2, table1_runs=1)
    configs = study_plan(s, quick=False, sections=("main",))
    assert len(configs) == 3 * 2 * 3 * 2 * 9
    assert len({run_key(c) for c in configs}) == len(configs)
    # Every peer sees the same scene and seed in a run.
    tilts = {(c["seed"], c["rotation"], str(c["surface"])) for c in configs if c["surface_name"] == "tilted" and c["probe"] == "linear"}
    assert len(tilts) == 2 * 3


def test_an_unknown_surface_is_refused_not_taken_for_rough() -> None:
    from studies.errors import StudyConfigError

    with pytest.raises(StudyConfigError, match="unknown benchmark surface 'sphere'"):
        peer_config("best", "sphere", "linear", "in-plane", 0, Settings())


def test_quick_plan_and_sections() -> None:
    configs = study_plan(QUICK, quick=True)
    sections = {c["section"] for c in configs}
    assert sections == {"main", "robustness", "table1", "ablation"}
    assert {c["peer"] for c in configs if c["section"] == "robustness"} == {"best", "paper"}
    t1 = [c for c in configs if c["section"] == "table1"]
    assert {c["paper_config"]["method"]["name"] for c in t1} == {"best"}
    assert {c["paper_config"]["method"]["recommend"] for c in t1} == {None}  # best's own rule
    # The ablation runs every variant on exactly the main section's scenarios and seeds.
    ablation = [c for c in configs if c["section"] == "ablation"]
    assert {c["peer"] for c in ablation} == set(ABLATIONS)
    scenario = lambda c: (str(c["surface"]), c["probe"], c["rotation"], c["seed"])
    main_best = {scenario(c) for c in configs if c["section"] == "main" and c["peer"] == "best"}
    assert {scenario(c) for c in ablation} == main_best
    # A 1-D-only variant skips the 2-D scenarios, every other variant runs them all.
    for v in ABLATIONS:
        runs = {scenario(c) for c in ablation if c["peer"] == v}
        want = {s for s in main_best if s[2] != "both"} if v in ONE_D_ABLATIONS else main_best
        assert runs == want, v
    assert not [c for c in study_plan(QUICK, quick=True, peers=("paper",)) if c["section"] == "ablation"]
    assert {c["paper_config"]["budget"] for c in t1} == {15}
    assert not study_plan(QUICK, quick=True, sections=("table1",), peers=("paper",))


def test_2d_tilts_lie_inside_the_limits_on_both_axes() -> None:
    for seed in range(20):
        a, b = tilt_for_run((-15.0, 15.0), "both", seed)
        assert -9.0 <= a <= 9.0 and -9.0 <= b <= 9.0 and (a, b) != (0.0, 0.0)
    assert tilt_for_run((-15.0, 15.0), "in-plane", 3)[1] == 0.0
    assert peer_config("best", "tilted", "linear", "both", 0, QUICK)["n_init"] == 5


def _summary(best: dict, peer: dict, t1_mean: float) -> dict:
    def by(curve):
        return {"by_budget": {str(b): {"mean_error_deg": e} for b, e in curve.items()}}

    return {
        "headline_budget": 15,
        "table1": {"mean_error_deg": t1_mean, "max_evaluations": 15, "share_below_3deg": 1.0, "runs": 42, "max_error_deg": 2.0},
        "by_search": {"1-D": {"best": by(best), "grid": by(peer)}, "2-D": {"best": by({30: 1.0})}},
        "overhead_at_50_points": {"ours_ms": 20.0, "botorch_default_ms": 150.0, "speedup": 7.5},
        "robustness": {"noise-3x": {"best": by({15: 1.0}), "paper": by({15: 2.0})}},
    }


def test_must_show_reports_a_peer_win_and_passes_otherwise() -> None:
    win = must_show(_summary({5: 3.0, 10: 1.0, 15: 0.5}, {5: 2.0, 10: 0.9, 15: 0.6}, 0.7))
    assert [c["holds"] for c in win] == [True, True, False, True, True]
    assert "grid 1-D at 10 (0.9 vs 1.0)" in win[2]["measured"]
    ok = must_show(_summary({5: 3.0, 10: 1.0, 15: 0.5}, {5: 2.0, 10: 1.1, 15: 0.6}, 0.9))
    assert [c["holds"] for c in ok] == [False, True, True, True, True]  # a budget of 5 does not count
    # With the bodies section, the same target on its pooled curves too.
    bodies = _summary({10: 2.0}, {10: 1.9}, 0.9)["by_search"]
    checks = {c["claim"]: c for c in must_show({**_summary({10: 1.0}, {10: 1.1}, 0.9), "bodies": bodies})}
    body = checks["on the bodies too: best has the lowest mean error at every budget >= 10 (1-D and 2-D pooled over bodies)"]
    assert body["holds"] is False and "grid 1-D at 10 (1.9 vs 2.0)" in body["measured"]


@pytest.mark.slow
def test_small_benchmark_end_to_end_and_resumed(tmp_path) -> None:
    out = str(tmp_path / "bm")
    args = ["--quick", "--out", out, "--peers", "best", "grid", "force-direction", "--sections", "main", "--budgets", "5", "10", "--overhead-repeats", "1", "--executor", "serial", "--json"]
    first = _run(args)
    assert first.returncode == 0, first.stderr
    summary = json.loads(first.stdout)
    assert set(summary["methods"]) == {"best", "grid", "force-direction"}
    assert summary["environment"] == environment()  # the subprocess's, on this machine
    for m in summary["methods"].values():
        assert {"mean_error_deg", "sd_error_deg", "share_below_3deg", "evaluations_to_1deg", "evaluations_to_3deg", "ms_per_iteration", "ms_per_evaluation", "by_budget"} <= set(m)
        assert set(m["by_budget"]) == {"5", "10"}
    assert summary["headline_budget"] == 10 and summary["overhead_ratio_vs_botorch_default"] > 0
    for f in ("summary.json", "report.md", "runs.csv", "error_vs_budget.png", "overhead.png"):
        assert os.path.getsize(os.path.join(out, f)) > 0
    again = _run(args)
    assert again.returncode == 0, again.stderr
    runs = json.loads(again.stdout)["runs"]
    assert runs["ran"] == 0 and runs["reused_from_store"] == runs["total"] == 12
    assert json.loads(again.stdout)["methods"]["best"]["by_budget"] == summary["methods"]["best"]["by_budget"]


def test_report_says_why_each_winning_peer_wins() -> None:
    wins = [
        {"scenario": "planar/convex/in-plane", "peer": p, "budget": b, "peer_error_deg": 0.1, "best_error_deg": 0.2}
        for p, b in (("force-model", 10), ("force-model", 15), ("grid", 10), ("newcomer", 20))
    ]
    summary = {"headline_budget": 15, "headline_note": "n", "methods": {}, "by_search": {}, "peer_wins": wins,
               "robustness": {}, "ablation": None, "must_show": [], "settings": {"budgets": [10, 15]}}
    report = render_report(summary, "protocol", "peers", [])
    why = report.split("Why:", 1)[1]
    assert f"- `force-model` (2 scenario-budgets): {WHY_PEERS_WIN['force-model']}." in why
    assert f"- `grid` (1 scenario-budgets): {WHY_PEERS_WIN['grid']}." in why
    assert "- `newcomer` (1 scenario-budgets): not analysed." in why
    assert why.index("force-model") < why.index("grid")  # most wins first
    assert "Why:" not in render_report({**summary, "peer_wins": []}, "protocol", "peers", [])


def test_bodies_section_runs_every_peer_on_every_body_and_search() -> None:
    from studies.benchmark_protocol import BODIES, ROTATIONS, bodies_available, study_plan
    from studies.peers import PEERS

    if not bodies_available():
        pytest.skip("the bodies extra (anny) is not installed")
    settings = Settings()
    configs = study_plan(settings, False, ("bodies",))
    assert len(configs) == len(BODIES) * len(ROTATIONS) * settings.body_runs * len(PEERS)
    assert {c["surface"]["body"] for c in configs} == set(BODIES)
    # A 1-D search holds its unsearched axis aligned with the normal; a 2-D one starts vertical.
    assert all(c["surface"]["align"] == (None if c["rotation"] == "both" else c["rotation"]) for c in configs)
    assert study_plan(settings, True, ("bodies",)) == []  # not in --quick


def test_the_body_ablations_run_on_the_bodies_beside_best_and_are_reported_apart(monkeypatch) -> None:
    from studies import benchmark_protocol
    from studies.benchmark_protocol import BODIES, ROTATIONS, study_plan
    from studies.methods import ABLATIONS, BODY_ABLATIONS

    monkeypatch.setattr(benchmark_protocol, "bodies_available", lambda: True)
    settings = Settings()
    on_bodies = [c for c in study_plan(settings, False, ("ablation", "bodies")) if c["section"] == "ablation" and c["surface"]["kind"] == "body"]
    assert set(BODY_ABLATIONS) <= set(ABLATIONS)
    assert {c["peer"] for c in on_bodies} == set(BODY_ABLATIONS)
    assert len(on_bodies) == len(BODIES) * len(ROTATIONS) * settings.body_runs * len(BODY_ABLATIONS)
    # Only with the bodies section: an ablation asked for alone stays on the phantoms.
    assert all(c["surface"]["kind"] != "body" for c in study_plan(settings, False, ("ablation",)))
    assert all(c["surface"]["kind"] != "body" for c in study_plan(settings, True, ("ablation", "bodies")))
    stats = {"runs": 1, "by_budget": {"10": {"mean_error_deg": 1.2}}}
    summary = {"headline_budget": 15, "headline_note": "n", "methods": {}, "by_search": {}, "peer_wins": [],
               "robustness": {}, "ablation": {"1-D": {"best": stats}}, "must_show": [], "settings": {"budgets": [10]},
               "ablation_bodies": {"2-D": {"best": stats, "best-unbracketed": {"runs": 1, "by_budget": {"10": {"mean_error_deg": 2.5}}}}}}
    report = render_report(summary, "protocol", "peers", [])
    assert "## Ablation: best with one idea taken out (mean error, deg, the bodies section's scenarios)" in report
    assert "| best-unbracketed | 2.5 |" in report.split("the bodies section's scenarios")[1]


def test_report_gives_where_peers_win_and_what_the_probe_can_feel_on_each_body() -> None:
    stats = {"runs": 1, "by_budget": {"10": {"mean_error_deg": 1.2}}}
    summary = {"headline_budget": 15, "headline_note": "n", "methods": {}, "by_search": {}, "peer_wins": [],
               "robustness": {}, "ablation": None, "must_show": [], "settings": {"budgets": [10]},
               "bodies": {"1-D": {"best": stats, "grid": stats, "paper": {"runs": 1, "by_budget": {"10": {"mean_error_deg": 9.0}}}}},
               "bodies_collision_normal_error_deg": {"1-D": {"body-H0 in-plane": 0.62, "body-H2 out-plane": 2.5}}}
    report = render_report(summary, "protocol", "peers", [])
    assert "leans H0 in-plane 0.62, H2 out-plane 2.50 deg from the ray-cast ground truth" in report
    assert "At or below best here: `grid` at 10 readings (per body, where and why: below)." in report  # a tie counts; paper is above
    del summary["bodies_collision_normal_error_deg"]
    assert "ray-cast ground truth" not in render_report(summary, "protocol", "peers", [])
    # Per body, too: every scenario-budget where a peer is at or below best, with why.
    assert "on one body" not in report
    summary["bodies_peer_wins"] = [{"scenario": "body-H1/linear/out-plane", "peer": "optuna-gp", "budget": 10, "peer_error_deg": 1.06, "best_error_deg": 1.69}]
    report = render_report(summary, "protocol", "peers", [])
    assert "| body-H1/linear/out-plane | optuna-gp | 10 | 1.06 | 1.69 |" in report
    assert "In `optuna-gp` 1 scenario-budgets. Why: each body scenario-budget" in report


def test_bodies_asked_for_without_anny_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch) -> None:
    from rusopt_mobo import RusoptError
    from sim.cli import run_cli
    from sim.errors import SimError
    from studies import benchmark_protocol
    from studies.benchmark import PROG as NAME, main
    from studies.errors import StudyError

    monkeypatch.setattr(benchmark_protocol, "bodies_available", lambda: False)
    with pytest.raises(SystemExit) as exc:
        run_cli(NAME, main, ["--out", str(tmp_path / "o"), "--sections", "bodies", "--overhead-repeats", "0"], errors=(SimError, RusoptError, StudyError))
    assert exc.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "--sections bodies needs the anny bodies" in lines[0], lines


def test_error_figure_has_a_panel_per_section_and_search_with_runs(tmp_path) -> None:
    from studies.benchmark_plots import error_panels, plot_error_vs_budget

    def methods(*names):
        return {n: {"runs": 3, "by_budget": {"5": {"mean_error_deg": 2.0}, "10": {"mean_error_deg": 1.0}}} for n in names}

    bodies_only = {"by_search": {}, "bodies": {"1-D": methods("best", "grid"), "2-D": methods("best", "grid")}}
    assert [(s, d) for s, d, _ in error_panels(bodies_only)] == [("bodies H0-H2", "1-D"), ("bodies H0-H2", "2-D")]
    both = {"by_search": {"1-D": methods("best", "paper")}, "bodies": bodies_only["bodies"]}
    assert [(s, d) for s, d, _ in error_panels(both)] == [("main section", "1-D"), ("bodies H0-H2", "1-D"), ("bodies H0-H2", "2-D")]
    assert plot_error_vs_budget(both, str(tmp_path / "e.png")) and os.path.getsize(tmp_path / "e.png") > 0
    # A run with neither section (robustness only) writes no empty figure.
    assert not plot_error_vs_budget({"by_search": {}, "bodies": None}, str(tmp_path / "none.png"))
    assert not (tmp_path / "none.png").exists()


def test_a_method_keeps_its_colour_whichever_methods_a_run_has() -> None:
    from studies.benchmark_plots import method_colours
    from studies.peers import PEERS

    everyone = method_colours(PEERS)
    subset = method_colours(["grid", "force-model", "my-lab-peer"])
    assert subset["grid"] == everyone["grid"] and subset["force-model"] == everyone["force-model"]
    # The paper's red (C3) is the paper's alone; best and paper keep their own style.
    assert "C3" not in everyone.values() and {"best", "paper"}.isdisjoint(everyone)
    assert len({everyone[n] for n in PEERS if n not in ("best", "paper")}) == len(PEERS) - 2
    assert "my-lab-peer" in subset
