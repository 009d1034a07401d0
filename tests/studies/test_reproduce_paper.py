"""studies.reproduce_paper: bad input, resume after SIGKILL, the report's logic, --quick end to end."""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from studies.environment import environment
from studies.paper_protocol import PROTOCOL_VERSION, Settings, paper_cells, run_config, samples_to_converge, study_plan
from studies.paper_report import build_summary, trends
from studies.store import ResultStore, run_key

PROG = [sys.executable, "-m", "studies.reproduce_paper"]
ENV = {**os.environ, "PYTHONPATH": os.getcwd()}


def _run(args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(PROG + args, capture_output=True, text=True, env=ENV, timeout=900, **kw)


def _run_in_process(capfd, args) -> subprocess.CompletedProcess:
    """The CLI in this process, through the ``run`` its ``__main__`` calls, as a
    CompletedProcess (a subprocess per bad flag would spend its time importing torch)."""
    from studies.reproduce_paper import run

    try:
        code = run(args)
    except SystemExit as exc:
        code = exc.code
    out = capfd.readouterr()
    return subprocess.CompletedProcess(args, code, out.out, out.err)


def _one_line_exit_2(proc: subprocess.CompletedProcess, needle: str) -> None:
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout and proc.stdout == "", proc.stdout
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m studies.reproduce_paper: error: "), proc.stderr
    assert needle in lines[0]


BAD_FLAGS = {
    "executor": (["--executor", "threads"], "invalid choice: 'threads'"),
    "workers": (["--workers", "0"], "--workers"),
    "budget": (["--budget", "-3"], "--budget"),
    "tables": (["--tables", "table9"], "invalid choice: 'table9'"),
    "address": (["--address", "auto"], "--address needs --executor ray"),
    "seed": (["--seed", "x"], "--seed"),
}


@pytest.mark.parametrize("args, needle", BAD_FLAGS.values(), ids=BAD_FLAGS.keys())
def test_bad_flags(tmp_path, capfd, args, needle) -> None:
    _one_line_exit_2(_run_in_process(capfd, args + ["--out", str(tmp_path / "o")]), needle)
    assert not (tmp_path / "o" / "results.sqlite").exists()


def test_a_bad_flag_as_a_subprocess(tmp_path) -> None:
    # The real ``python -m``: nothing above the entry point prints a traceback.
    args, needle = BAD_FLAGS["address"]
    _one_line_exit_2(_run(args + ["--out", str(tmp_path / "o")]), needle)


def test_unwritable_out(tmp_path, capfd) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    _one_line_exit_2(_run_in_process(capfd, ["--out", str(blocker / "sub"), "--quick"]), "cannot be created")


def test_store_of_another_protocol_version(tmp_path, capfd) -> None:
    out = tmp_path / "o"
    out.mkdir()
    ResultStore(out / "results.sqlite", study="reproduce_paper", protocol_version=PROTOCOL_VERSION + "-old").close()
    _one_line_exit_2(_run_in_process(capfd, ["--out", str(out), "--quick"]), "protocol version")


@pytest.mark.slow  # end to end, 15-35 s: CI's -m slow run keeps it (the default run stays under 10 min)
def test_kill_and_resume_runs_every_run_exactly_once(tmp_path) -> None:
    out = tmp_path / "o"
    args = ["--out", str(out), "--quick", "--tables", "table2", "--budget", "6", "--executor", "serial", "--json"]
    proc = subprocess.Popen(PROG + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)
    store_path = out / "results.sqlite"
    deadline = time.time() + 300
    done = 0
    while time.time() < deadline and proc.poll() is None:
        if store_path.exists():
            with ResultStore(store_path, study="reproduce_paper", protocol_version=PROTOCOL_VERSION) as s:
                done = len(s)
            if done >= 2:
                break
        time.sleep(0.1)
    assert proc.poll() is None, "the study finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    with ResultStore(store_path, study="reproduce_paper", protocol_version=PROTOCOL_VERSION) as s:
        killed_at = len(s)
    assert 2 <= killed_at < 6
    resumed = _run(args)
    assert resumed.returncode == 0, resumed.stderr
    runs = json.loads(resumed.stdout)["runs"]
    assert runs["total"] == 6 and runs["reused_from_store"] == killed_at and runs["ran"] == 6 - killed_at
    again = json.loads(_run(args).stdout)["runs"]
    assert again["ran"] == 0 and again["reused_from_store"] == 6
    with open(out / "runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6 and len({r["key"] for r in rows}) == 6
    assert all(r["status"] == "ok" and float(r["angular_error_deg"]) >= 0 for r in rows)


def test_shared_cells_are_one_run() -> None:
    """Table III's lambda = 0.3 column is Table I's [-15, 15] column: same configuration, one run."""
    plan = study_plan(Settings(), quick=False)
    keys = [run_key(c) for cr in plan for c in cr.configs]
    assert len(keys) == 210 + 60 + 120 + 60
    assert len(set(keys)) == len(keys) - 30


def test_samples_to_converge() -> None:
    recs = [{"evaluations": n, "angles_deg": {"in_plane": a, "out_plane": 0.0}} for n, a in [(3, 9.0), (4, 2.0), (5, 0.6), (6, 0.2), (7, 0.0)]]
    assert samples_to_converge(recs, 1.0) == 5
    assert samples_to_converge(recs, 0.1) == 7
    assert samples_to_converge([], 1.0) is None


def _fake_store(tmp_path, error_of) -> tuple:
    """A store holding fabricated results for every run of the full plan (report logic only)."""
    settings = Settings()
    plan = study_plan(settings, quick=False)
    store = ResultStore(tmp_path / "r.sqlite", study="t", protocol_version="1")
    for cr in plan:
        for c in cr.configs:
            err = error_of(cr.cell)
            recs = [{"evaluations": n, "angles_deg": {"in_plane": 0.0, "out_plane": 0.0 if n > 30 * (1 - 1 / (1 + cr.cell.lam)) else 5.0}, "angular_error_deg": err} for n in range(4, 31)]
            store.put(run_key(c), c, {"angular_error_deg": err, "recommendations": recs})
    return plan, store, settings


def test_trends_follow_the_data(tmp_path) -> None:
    from studies.paper_protocol import load_paper_tables

    def growing(cell):
        return 0.1 * (cell.limits[1] - cell.limits[0]) + (5.0 if cell.lam == 0 else 0.0) - (0.5 if cell.probe == "convex" else 0.0)

    plan, store, settings = _fake_store(tmp_path, growing)
    summary = build_summary(plan, store, settings, load_paper_tables(), quick=False)
    holds = {t["trend"]: t["holds"] for t in summary["trends"]}
    assert all(holds.values()), summary["trends"]
    store.close()
    (tmp_path / "r.sqlite").unlink()

    def shrinking(cell):
        return 10.0 - 0.1 * (cell.limits[1] - cell.limits[0]) + (0.5 if cell.probe == "convex" else 0.0)

    plan, store, settings = _fake_store(tmp_path, shrinking)
    t = trends(build_summary(plan, store, settings, load_paper_tables(), quick=False)["tables"])
    assert t[0]["holds"] is False and t[3]["holds"] is False


def test_the_report_prints_trends_as_rounded_text(tmp_path) -> None:
    from studies.paper_protocol import load_paper_tables
    from studies.paper_report import render_report

    plan, store, settings = _fake_store(tmp_path, lambda cell: 1.0 + (2.0 if cell.lam == 0 else 0.0))
    summary = build_summary(plan, store, settings, load_paper_tables(), quick=False)
    rows = [line for line in render_report(summary, "", []).splitlines() if "Table III)" in line]
    assert len(rows) == 2
    for row in rows:
        # No Python dict reprs, and no float printed with more than two decimals.
        assert "{" not in row and "'" not in row, row
        assert not re.search(r"\d\.\d{3,}", row), row
    # The paper's mean sampled points per lambda (Table III), e.g. (50 + 57 + 63) / 3 at lambda 0.
    assert "samples 0: 56.67, 0.3: 105.33" in rows[1], rows[1]


def test_every_paper_cell_is_in_the_protocol() -> None:
    cells = paper_cells()
    assert sum(c.runs for c in cells if c.table == "table1") == 210
    assert sum(c.runs for c in cells if c.table == "table2") == 60
    assert sum(c.runs for c in cells if c.table == "table3") == 120
    assert sum(c.runs for c in cells if c.table == "bodies") == 60
    assert all(c.paper_mean is not None for c in cells if c.table != "bodies")
    tilted = run_config(next(c for c in cells if c.surface == "tilted" and c.rotation == "in-plane"), 0, Settings())
    lo, hi = tilted["limits_deg"]
    assert lo < tilted["surface"]["tilt_deg"][0] < hi and tilted["surface"]["tilt_deg"][1] == 0.0


@pytest.mark.slow
def test_quick_end_to_end(tmp_path) -> None:
    """The README's main job: every table rendered with all of the paper's values."""
    out = tmp_path / "quick"
    proc = _run(["--quick", "--out", str(out), "--json"])
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert set(summary["tables"]) == {"table1", "table2", "table3", "bodies"}
    t1 = summary["tables"]["table1"]["cells"]
    assert len(t1) == 42 and all(c["paper"]["mean"] is not None for c in t1)
    assert sum(c["status"] == "ran" for c in t1) == 12
    assert all(c["status"].startswith("not run") for c in t1 if c["ours"]["runs"] == 0)
    assert len(summary["trends"]) == 4 and summary["trends"][0]["holds"] in (True, False)
    assert summary["runs"]["failed"] == 0
    assert summary["environment"] == environment()
    for name in ("summary.json", "report.md", "runs.csv", "error_vs_limits.png", "bodies_boxplot.png", "convergence.png", "gp_run.png"):
        assert (out / name).stat().st_size > 0, name
    report = (out / "report.md").read_text()
    assert "Table II" in report and "2.31±0.7" in report and "Termination" in report


def test_runs_csv_counts_the_readings_a_failed_run_kept(tmp_path) -> None:
    from studies.paper_report import write_runs_csv

    settings = Settings(budget=5)
    plan = study_plan(settings, quick=True, tables=("table2",))
    ok_cfg, failed_cfg = [c for cr in plan for c in cr.configs][:2]
    with ResultStore(tmp_path / "r.sqlite", study="reproduce_paper", protocol_version=PROTOCOL_VERSION) as store:
        store.put(run_key(ok_cfg), ok_cfg, {"angular_error_deg": 1.0, "evaluations": 5, "failed_evaluations": 0})
        store.put(run_key(failed_cfg), failed_cfg, None, status="failed", error="RuntimeError: broke", partial={"evaluations": 3, "history": []})
        assert write_runs_csv(str(tmp_path / "runs.csv"), plan, store, settings) == 2
    with open(tmp_path / "runs.csv", newline="") as fh:
        rows = {r["status"]: r for r in csv.DictReader(fh)}
    assert rows["failed"]["readings_before_failure"] == "3" and rows["failed"]["error"] == "RuntimeError: broke"
    assert rows["ok"]["readings_before_failure"] == "" and rows["ok"]["angular_error_deg"] == "1.0"
