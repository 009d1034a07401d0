"""Tests of studies/pareto.py: the command line (bad input, plug-ins) and a --quick run end to end."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from studies.environment import environment
from studies.pareto import run
from studies.pareto_protocol import PROTOCOL_VERSION
from studies.store import ResultStore

REPO = Path(__file__).resolve().parents[2]
PREFIX = "python -m studies.pareto: error: "


def one_line_error(capsys, argv) -> str:
    with pytest.raises(SystemExit) as info:
        run(argv)
    assert info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "Traceback" not in captured.err
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(PREFIX), captured.err
    return lines[0][len(PREFIX):]


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--acquisition", "qEHVI"], "unknown acquisition 'qEHVI'; allowed:"),
        (["--acquisition", "logei"], "'logei' is single-objective"),
        (["--constraint", "contact>=0.9"], "--constraint 'contact>=0.9': unknown outcome 'contact'; outcomes: force, image, axial_force_n, contact_fraction"),
        (["--constraint", "axial_force_n=4"], "NAME>=BOUND or NAME<=BOUND; got 'axial_force_n=4'"),
        (["--noise-n", "5"], "--noise-n 5: the sensor noise SD must be below the desired force (5 N)"),
        (["--methods", "qlognehvi", "nsga2"], "--methods nsga2: unknown; allowed: qlognehvi, qlognparego, scalarized, sobol"),
        (["--plugin", "no_such_lab_module"], "plug-in 'no_such_lab_module' not found"),
        (["--budget", "4"], "--budget 4: must exceed the 4 Sobol initial points"),
        (["--limits", "10", "-10"], "--limits 10 -10: limits_deg must satisfy lo < hi; got (10.0, -10.0)"),
        (["--limits", "-50", "10"], "--limits -50 10: limits_deg (-50.0, 10.0) outside the allowed [-45.0, 45.0] degrees"),
        (["--address", "auto"], "--address needs --executor ray"),
        (["--seeds", "0"], "argument --seeds: '0' must be >= 1"),
        (["--constraint", "contact_fraction>=2"], "contact_fraction lies in [0, 1]; give a bound in [0, 1]"),
        (["--quick", "--budget", "3"], "--budget 3: must exceed the 4 Sobol initial points"),  # --quick kept it 12
        # Found only after the reference sweep, with --out written.
        (["--constraint", "axial_force_n>=1e9"], "--constraint 'axial_force_n>=1e9': axial_force_n lies in [0, 50] N; give a bound there"),
        # Named both --acquisition names though only one was a method.
        (["--methods", "qlognehvi", "sobol", "--acquisition", "qlognehvi", "--acquisition", "qlognparego"],
         "--acquisition qlognehvi: already a method (--methods); give it once"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, args, expected):
    assert expected in one_line_error(capsys, ["--out", str(tmp_path / "out"), *args])
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_broken_multi_objective_plugin_is_named(tmp_path, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "lab_mo.py").write_text("raise RuntimeError('licence server down')\n")
    message = one_line_error(capsys, ["--out", str(tmp_path / "out"), "--plugin", "lab_mo", "--acquisition", "x"])
    assert message == "plug-in 'lab_mo' failed to import: RuntimeError: licence server down"


SHAPE_CHECKING_PLUGIN = '''
from rusopt_mobo import register_acquisition
from rusopt_mobo.acquisition import qlognehvi


def checks_shapes(model, train_X, train_Y, bounds, *, ref_point, objective, constraints):
    # Records what the study's check before the runs gave it, then refuses constraints.
    seen.append((train_Y.shape[-1], objective, constraints))
    if constraints:
        raise ValueError("no constraints here")
    return qlognehvi(model, train_X, train_Y, bounds, ref_point=ref_point, objective=objective,
                     constraints=constraints, mc_samples=16)


seen = []
register_acquisition("checks_shapes", checks_shapes, multi_objective=True)
'''


@pytest.fixture
def lab_shapes(tmp_path, monkeypatch):
    """The shape-checking plug-in as module ``lab_shapes``, forgotten (and unregistered) after."""
    from rusopt_mobo import available_acquisitions, unregister_acquisition

    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "lab_shapes.py").write_text(SHAPE_CHECKING_PLUGIN)
    monkeypatch.delitem(sys.modules, "lab_shapes", raising=False)
    yield
    sys.modules.pop("lab_shapes", None)
    if "checks_shapes" in available_acquisitions():
        unregister_acquisition("checks_shapes")


def test_plugin_is_checked_before_the_runs_with_the_runs_constraints(tmp_path, capsys, lab_shapes):
    # The runs model the two objectives and each constrained outcome and pass the constraints;
    # the check before the first run gives the plug-in the same, so a plug-in that cannot take
    # them fails there, not in every run of its method.
    argv = ["--out", str(tmp_path / "out"), "--plugin", "lab_shapes", "--acquisition", "checks_shapes",
            "--constraint", "axial_force_n>=4"]
    message = one_line_error(capsys, argv)
    assert message == "acquisition plug-in 'checks_shapes' failed: ValueError: no constraints here"
    assert not (tmp_path / "out").exists()
    import lab_shapes

    (k, objective, constraints), = lab_shapes.seen
    assert k == 3 and len(constraints) == 1
    assert objective is not None and objective.outcomes.tolist() == [0, 1]


def test_plugin_is_checked_with_pending_points_when_the_runs_take_q_2(tmp_path, capsys, monkeypatch):
    # BoTorch's analytic acquisitions take no pending points; with --q 2 every run would fail.
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "lab_analytic.py").write_text(ANALYTIC_PLUGIN)
    monkeypatch.delitem(sys.modules, "lab_analytic", raising=False)
    from rusopt_mobo import unregister_acquisition

    argv = ["--out", str(tmp_path / "out"), "--plugin", "lab_analytic", "--acquisition", "analytic_ehvi"]
    try:
        message = one_line_error(capsys, [*argv, "--q", "2"])
        assert "'analytic_ehvi' does not take pending points, which q >= 2 needs" in message
        assert not (tmp_path / "out").exists()
    finally:
        sys.modules.pop("lab_analytic", None)
        unregister_acquisition("analytic_ehvi")


ANALYTIC_PLUGIN = '''
from botorch.acquisition.multi_objective.analytic import ExpectedHypervolumeImprovement
from botorch.utils.multi_objective.box_decompositions.non_dominated import FastNondominatedPartitioning
from rusopt_mobo import register_acquisition


def analytic_ehvi(model, train_X, train_Y, bounds, *, ref_point, objective, constraints):
    Y = train_Y if objective is None else objective(train_Y)
    partitioning = FastNondominatedPartitioning(ref_point=ref_point, Y=Y)
    return ExpectedHypervolumeImprovement(model, ref_point=ref_point, partitioning=partitioning)


register_acquisition("analytic_ehvi", analytic_ehvi, multi_objective=True)
'''


LAB_MO_PLUGIN = '''
"""A lab's multi-objective acquisition, outside the package: qLogNEHVI with fewer MC samples."""
from rusopt_mobo import register_acquisition
from rusopt_mobo.acquisition import qlognehvi

print("lab_mo: loaded")  # a chatty plug-in: --json's stdout must stay the one object


def lab_nehvi(model, train_X, train_Y, bounds, *, ref_point, objective, constraints):
    return qlognehvi(model, train_X, train_Y, bounds, ref_point=ref_point, objective=objective,
                     constraints=constraints, mc_samples=32)


register_acquisition("lab_nehvi", lab_nehvi, multi_objective=True)
'''


def run_pareto(tmp_path: Path, *args) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), str(tmp_path)]))
    return subprocess.run([sys.executable, "-m", "studies.pareto", *map(str, args)], cwd=REPO,
                          env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.slow  # end to end, 15-35 s: CI's -m slow run keeps it (the default run stays under 10 min)
def test_small_study_with_a_plugin_writes_every_output_and_resumes(tmp_path):
    (tmp_path / "lab_mo.py").write_text(LAB_MO_PLUGIN)
    out = tmp_path / "out"
    args = ["--out", out, "--budget", "6", "--seeds", "1", "--sweep-points", "7",
            "--methods", "sobol", "--plugin", "lab_mo", "--acquisition", "lab_nehvi",
            "--constraint", "contact_fraction>=0.5", "--executor", "serial", "--json"]
    proc = run_pareto(tmp_path, *args)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout)
    assert "lab_mo: loaded" in proc.stderr
    for name in ("summary.json", "report.md", "runs.csv", "pareto.png", "hypervolume.png", "results.sqlite"):
        assert (out / name).exists(), name
    assert json.loads((out / "summary.json").read_text())["methods"].keys() == summary["methods"].keys()
    assert set(summary["methods"]) == {"sobol", "lab_nehvi"}
    assert summary["environment"] == environment()
    assert set(summary["reference_point"]) == {"force", "image"}
    for m in summary["methods"].values():
        assert len(m["hypervolume"]) == 6
        assert all(a <= b + 1e-12 for a, b in zip(m["hypervolume"], m["hypervolume"][1:]))
        assert set(m["final_hypervolume"]) >= {"mean", "sd"}
        assert m["final_hypervolume"]["mean"] == pytest.approx(m["hypervolume"][-1])
        assert m["pareto_front"] and set(m["pareto_front"][0]) == {"angles_deg", "force", "image"}
        assert m["final_hypervolume"]["mean"] <= summary["max_hypervolume"] + 1e-12
    # The first 4 evaluations are the same Sobol points for both methods (equal starts).
    assert summary["methods"]["sobol"]["hypervolume"][:4] == summary["methods"]["lab_nehvi"]["hypervolume"][:4]
    assert summary["runs"]["ran"] == 3 and summary["runs"]["failed"] == 0
    assert summary["executor"] == "serial" and summary["workers"] == 1  # what ran, not the default asked
    assert "lab_nehvi" in (out / "report.md").read_text()
    assert (out / "pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    again = run_pareto(tmp_path, *args)  # resumes: everything comes from the store
    assert again.returncode == 0, again.stderr[-3000:]
    resumed = json.loads(again.stdout)
    assert resumed["runs"]["ran"] == 0 and resumed["runs"]["reused_from_store"] == 3
    assert resumed["methods"] == summary["methods"]

    # An edited plug-in is other code: its run is computed again, the sweep and Sobol's reused.
    (tmp_path / "lab_mo.py").write_text(LAB_MO_PLUGIN.replace("mc_samples=32", "mc_samples=16"))
    edited = run_pareto(tmp_path, *args)
    assert edited.returncode == 0, edited.stderr[-3000:]
    rerun = json.loads(edited.stdout)
    assert rerun["runs"]["ran"] == 1 and rerun["runs"]["reused_from_store"] == 2
    # (its log hypervolume difference is to the best front any method found, which moved)
    assert rerun["methods"]["sobol"]["hypervolume"] == summary["methods"]["sobol"]["hypervolume"]


FLAKY_PLUGIN = '''
"""A plug-in that breaks once the run has 6 points, unless FIXED is set (a lab fixing its code)."""
import os
from rusopt_mobo import register_acquisition
from rusopt_mobo.acquisition import qlognehvi


def flaky(model, train_X, train_Y, bounds, *, ref_point, objective, constraints):
    if train_X.shape[0] >= 6 and not os.environ.get("FIXED"):
        raise RuntimeError("simulated Cholesky failure")
    return qlognehvi(model, train_X, train_Y, bounds, ref_point=ref_point, objective=objective, constraints=constraints)


register_acquisition("flaky", flaky, multi_objective=True)
'''


@pytest.mark.slow  # end to end, 15-35 s: CI's -m slow run keeps it (the default run stays under 10 min)
def test_a_plugin_that_breaks_mid_run_is_exit_2_after_the_other_results_are_written(tmp_path, monkeypatch):
    (tmp_path / "lab_flaky.py").write_text(FLAKY_PLUGIN)
    out = tmp_path / "out"
    args = ["--out", out, "--budget", "7", "--seeds", "1", "--sweep-points", "5", "--methods", "sobol",
            "--plugin", "lab_flaky", "--acquisition", "flaky", "--executor", "serial", "--json"]
    proc = run_pareto(tmp_path, *args)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    line = proc.stderr.splitlines()[-1]  # after BoTorch's and linear_operator's warnings
    assert line.startswith(PREFIX) and "1 run(s) of plug-in method(s) flaky failed" in line and "--retry-failed" in line
    summary = json.loads((out / "summary.json").read_text())  # written before the error
    assert set(summary["methods"]) == {"sobol"} and summary["failed_runs"][0]["method"] == "flaky"
    assert "simulated Cholesky failure" in (out / "report.md").read_text()
    # The readings the run took before the plug-in broke are in the store, not lost with the run.
    assert summary["failed_runs"][0]["readings_kept"] == 6
    assert "6 readings before the failure are kept" in (out / "report.md").read_text()
    with ResultStore(out / "results.sqlite", study="pareto", protocol_version=PROTOCOL_VERSION) as store:
        (failed,) = [r for r in store.runs() if r.status == "failed"]
    assert [e["index"] for e in failed.partial["history"]] == list(range(6))
    assert all(e["failed"] is None and len(e["x_deg"]) == 1 and "force_n" in e["info"] for e in failed.partial["history"])
    # Fixed: a plain rerun reuses the stored failure; --retry-failed computes it.
    monkeypatch.setenv("FIXED", "1")
    assert run_pareto(tmp_path, *args).returncode == 2
    retried = run_pareto(tmp_path, *args, "--retry-failed")
    assert retried.returncode == 0, retried.stderr[-3000:]
    summary = json.loads(retried.stdout)
    assert set(summary["methods"]) == {"sobol", "flaky"} and summary["failed_runs"] == []
    assert summary["runs"]["ran"] == 1


@pytest.mark.slow
def test_quick_study_end_to_end(tmp_path):
    proc = run_pareto(tmp_path, "--quick", "--out", tmp_path / "q", "--json", "--workers", "2")
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout)
    assert set(summary["methods"]) == {"qlognehvi", "qlognparego", "scalarized", "sobol"}
    assert summary["trade_off"]["real"]
    # The image optimum lies in out-of-plane tilt, the force optimum at the normal.
    assert abs(summary["trade_off"]["best_force_at_deg"]["out_plane"]) < 1.0
    assert abs(summary["trade_off"]["best_image_at_deg"]["out_plane"]) > 5.0


def test_constraints_no_sweep_pose_meets_are_refused_after_the_sweep(tmp_path, capsys):
    # The axial force is held at 5 N: below 1 N never holds, and every method's hypervolume
    # would be 0 (a log difference of -12 at every step, read as perfect convergence).
    out = tmp_path / "out"
    message = one_line_error(capsys, ["--out", str(out), "--budget", "6", "--seeds", "1", "--sweep-points", "3",
                                      "--methods", "sobol", "--executor", "serial", "--json", "--constraint", "axial_force_n<=1"])
    assert "--constraint 'axial_force_n<=1': no pose of the reference sweep (3 readings) meets the constraints" in message
    assert "axial_force_n 4." in message and "loosen them" in message
    assert (out / "results.sqlite").is_file() and not (out / "summary.json").exists()  # the sweep is kept


def test_a_plugins_trial_build_comes_after_the_cheap_checks_and_prints_no_warnings(tmp_path):
    # Before, the plug-in's trial build ran first: torch's and GPyTorch's warnings, then the error.
    import subprocess
    import sys

    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "studies.pareto", "--budget", "4", "--seeds", "1", "--methods", "sobol", "--acquisition", "qlognparego", "--out", str(out)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 2 and proc.stderr.splitlines() == [f"{PREFIX}--budget 4: must exceed the 4 Sobol initial points"], proc.stderr
    assert not out.exists()


def test_the_sweeps_reference_point_is_the_one_run_mobo_infers_from_the_same_rows():
    # A front flat in the image score (one Pareto point): the step is the score's range over
    # every row, as run_mobo infers it; from the front alone it was the point's own size.
    import torch

    from rusopt_mobo import infer_ref_point
    from studies.pareto import _reference_point

    rows = [(1.0, 0.5), (0.2, 0.5), (0.6, 0.1), (0.3, 0.2)]
    sweep = {"evaluations": [{"values": {"force": f, "image": i}, "feasible": True} for f, i in rows]}
    expected = infer_ref_point(torch.tensor(rows, dtype=torch.double)).tolist()
    assert _reference_point(sweep) == pytest.approx(expected)
    assert _reference_point(sweep)[1] == pytest.approx(0.5 - 0.1 * 0.4)
