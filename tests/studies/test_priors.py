"""Tests of studies/priors.py: the CLI's errors (exit 2, one line naming the row) and a tiny,
resumable end-to-end study (slow: a subprocess and 3 simulated BO runs)."""

import json
import os
import subprocess
import sys

import pytest

from studies.environment import environment
from studies.priors import run

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HEADER = "scene,region,in_plane_deg,out_plane_deg,force_n,quality\n"


def cli(*args):
    env = dict(os.environ, PYTHONPATH=REPO)
    return subprocess.run([sys.executable, "-m", "studies.priors", *args], capture_output=True, text=True, cwd=REPO, env=env, timeout=120)


CASES = [
    ("scene,region,in_plane_deg\nplanar,contact,1\n", "header (line 1): missing column 'out_plane_deg'"),
    (HEADER + "planar,contact,1,2,5,1\nplanar,contact,21,2,5,1\n", "row 2 (line 3): in_plane_deg 21 outside the search limits [-15, 15] deg"),
    (HEADER + "planar,contact,nan,2,5,1\n", "row 1 (line 2): in_plane_deg is nan; a finite number is required"),
]


@pytest.mark.parametrize("body, expected", CASES, ids=["missing-column", "angle-outside-limits", "nan"])
def test_malformed_demonstrations_exit_2_with_one_line_naming_the_row(tmp_path, capsys, body, expected):
    path = tmp_path / "demos.csv"
    path.write_text(body)
    with pytest.raises(SystemExit) as info:
        run(["--demonstrations", str(path), "--out", str(tmp_path / "out")])
    assert info.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m studies.priors: error: ")
    assert expected in lines[0]
    assert not (tmp_path / "out").exists()  # refused before any work


@pytest.mark.slow
def test_the_command_line_exits_2_on_a_malformed_file(tmp_path):
    body, expected = CASES[1]
    path = tmp_path / "demos.csv"
    path.write_text(body)
    proc = cli("--demonstrations", str(path), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and expected in proc.stderr


def test_bad_flags_and_uncovered_surfaces_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        run(["--surfaces", "moon"])
    assert info.value.code == 2 and "'moon' is not a surface" in capsys.readouterr().err
    path = tmp_path / "demos.csv"
    path.write_text(HEADER + "tilted,contact,1,2,,\n")
    with pytest.raises(SystemExit) as info:
        run(["--demonstrations", str(path), "--surfaces", "planar", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "no demonstrations for scene 'planar'" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    "flags, said",
    [
        (["--misleading-offset-deg", "1e308"], "--misleading-offset-deg 1e+308: at most the search window's width (30 deg for --limits -15 15)"),
        (["--misleading-offset-deg", "21", "--limits", "0", "20"], "--misleading-offset-deg 21: at most the search window's width (20 deg for --limits 0 20)"),
        (["--expert-bias-deg", "1", "-31"], "--expert-bias-deg 31: at most the search window's width (30 deg"),
        (["--expert-spread-deg", "301"], "--expert-spread-deg 301: at most 10 times the search window's width (300 deg for --limits -15 15)"),
        (["--misleading-spread-deg", "1e300"], "--misleading-spread-deg 1e+300: at most 10 times"),
        (["--min-sd-deg", "1e308"], "--min-sd-deg 1e+308: at most 10 times the search window's width (300 deg"),
    ],
)
def test_experts_and_priors_wider_than_the_window_are_refused_before_any_run(flags, said, tmp_path, capsys):
    # Before, a 1e308 deg offset was clipped to a limit in silence, and a 1e308 deg SD floor
    # overflowed in the fit of every run after the store was made.
    with pytest.raises(SystemExit) as info:
        run([*flags, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1 and said in err, err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_tiny_study_writes_its_outputs_and_resumes(tmp_path, capsys):
    out = tmp_path / "priors"
    args = ["--surfaces", "planar", "--seeds", "1", "--budget", "6", "--executor", "serial", "--out", str(out), "--json"]
    assert run(args) == 0
    summary = json.loads(capsys.readouterr().out)
    for name in ("summary.json", "report.md", "runs.csv", "convergence.png", "results.sqlite"):
        assert (out / name).exists(), name
    assert set(summary["conditions"]) == {"none", "expert", "misleading"}
    for entry in summary["conditions"].values():
        assert entry["runs"] == 1
        assert {"error_by_evaluation", "evaluations_to_1deg", "evaluations_to_3deg", "final_error_deg"} <= entry.keys()
        assert {"mean", "sd"} <= entry["final_error_deg"].keys()
        assert len(entry["error_by_evaluation"]["mean_deg"]) == 6
    assert summary["conditions"]["misleading"]["prior_mean_error_deg"]["mean"] > 8.0
    assert summary["conditions"]["expert"]["prior_mean_error_deg"]["mean"] < 3.0
    assert summary["error_floor_deg"] == {"planar": 0.0}  # the 2-D search reaches the normal
    assert summary["store"] == {"reused": 0, "ran": 3, "failed": 0}
    assert summary["environment"] == environment()
    # Rerun: everything from the store, the same numbers.
    assert run(args) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["store"] == {"reused": 3, "ran": 0, "failed": 0}
    assert again["conditions"] == summary["conditions"]
