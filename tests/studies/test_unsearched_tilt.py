"""The unsearched-tilt study (studies.unsearched_tilt): eq. 6's shifted optimum, the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from rusopt_mobo.objectives import paper_force_objective
from sim.control import ControlConfig
from sim.probes import get_probe
from sim.scenes import TiltedPhantom
from sim.sensing import NOISELESS
from sim.simulator import ProbeSimulator
from sim.tissue import TissueContact
from studies.environment import environment
from studies.unsearched_tilt import cli, main, predicted_error_deg

LAMBDA = 0.3
TILT = 5.0  # the searched axis's normal, deg
GRID = np.arange(-6.0, 16.01, 0.5)


def eq6_argmax(probe: str, delta: float, force_n: float = 5.0) -> tuple[float, float]:
    """Noise-free, frictionless in-plane sweep: eq. 6's maximiser (deg) and f_y there (N)."""
    scene = TiltedPhantom(tilt_deg=(TILT, delta), tissue=TissueContact(friction=0.0))
    with ProbeSimulator(scene, get_probe(probe), control=ControlConfig(force_n=force_n), noise=NOISELESS) as sim:
        f = np.array([sim.measure(float(t), 0.0).true_force_n for t in GRID])
    k = int(torch.argmax(paper_force_objective(torch.as_tensor(f), lam=LAMBDA)))
    return float(GRID[k]), float(f[k, 1])


@pytest.mark.parametrize("probe", ["linear", "convex"])
def test_eq6_maximiser_moves_by_the_unsearched_force_over_lambda(probe) -> None:
    # Statics give f_y = f_d tan(delta); eq. 6's 1-D maximiser sits f_y / lambda rad off the normal.
    up, fy_up = eq6_argmax(probe, 0.5)
    down, fy_down = eq6_argmax(probe, -0.5)
    assert abs(fy_up) == pytest.approx(5.0 * math.tan(math.radians(0.5)), rel=0.05)
    assert up == pytest.approx(TILT + math.degrees(fy_up / LAMBDA), abs=0.75)
    assert down == pytest.approx(TILT + math.degrees(fy_down / LAMBDA), abs=0.75)
    # Mirrored unsearched tilts move the optimum by mirrored amounts, 8 deg each way.
    assert up - TILT == pytest.approx(-(down - TILT), abs=0.5)
    assert abs(up - TILT) > 7.0


def test_the_shift_scales_with_the_desired_force() -> None:
    # f_y = f_d tan(delta): eq. 6 adds f_x f_y (N^2) to lambda ||f|| (N), so its optimum depends on
    # the force's size, 3.3 deg at 2 N against 8.4 deg at 5 N for delta = 0.5 deg.
    at_2, fy_2 = eq6_argmax("linear", 0.5, force_n=2.0)
    at_5, _ = eq6_argmax("linear", 0.5, force_n=5.0)
    assert fy_2 == pytest.approx(-2.0 * math.tan(math.radians(0.5)), rel=0.05)
    assert at_2 - TILT == pytest.approx(math.degrees(fy_2 / LAMBDA), abs=0.5)
    assert abs(at_2 - TILT) < 0.5 * abs(at_5 - TILT)


def test_without_an_unsearched_tilt_the_maximiser_is_the_normal() -> None:
    at, _ = eq6_argmax("linear", 0.0)
    assert at == pytest.approx(TILT, abs=0.5)


def test_predicted_error_grows_with_the_tilt_and_the_force() -> None:
    assert predicted_error_deg(0.0, 5.0, LAMBDA) == 0.0
    assert predicted_error_deg(0.25, 5.0, LAMBDA) == pytest.approx(math.degrees(5.0 * math.tan(math.radians(0.25)) / LAMBDA), abs=0.01)
    assert predicted_error_deg(-0.25, 5.0, LAMBDA) == predicted_error_deg(0.25, 5.0, LAMBDA)
    values = [predicted_error_deg(d, 5.0, LAMBDA) for d in (0.1, 0.25, 0.5)]
    assert values == sorted(values) and predicted_error_deg(0.25, 10.0, LAMBDA) > values[1]


def test_cli_writes_its_outputs_and_a_1d_search_cannot_beat_the_unsearched_tilt(tmp_path, capsys) -> None:
    out = tmp_path / "ut"
    argv = ["--unsearched-deg", "0", "0.5", "--method", "best", "--probe", "linear", "--rotation", "in-plane"]
    assert main([*argv, "--seeds", "2", "--budget", "6", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert {"unsearched_tilt.png", "runs.csv", "summary.json", "report.md"} <= {p.name for p in out.iterdir()}
    cells = {c["unsearched_deg"]: c for c in summary["cells"]}
    assert set(cells) == {0.0, 0.5} and summary["failed"] == 0
    assert summary["environment"] == environment() and "reused_from_other_environments" not in summary
    assert all(c["runs"] == 2 for c in cells.values())
    # The unsearched axis keeps its tilt whatever the 1-D search returns: no run beats its floor,
    # asin(sin(delta) cos(searched tilt)) here, and best lands on it.
    assert cells[0.0]["floor_deg"] == 0.0 and 0.45 < cells[0.5]["floor_deg"] <= 0.5
    assert cells[0.5]["mean_deg"] >= cells[0.5]["floor_deg"] - 1e-6
    assert cells[0.5]["mean_deg"] < cells[0.5]["floor_deg"] + 0.1


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--unsearched-deg", "12"], "--unsearched-deg"),
        (["--unsearched-deg", "nan"], "--unsearched-deg"),
        (["--limits", "5", "5"], "--limits"),
        (["--limits", "-50", "10"], "--limits"),
        (["--lambda", "0"], "--lambda"),
        (["--lambda", "1e308"], "--lambda"),  # 100 replica runs stored as failed, exit 0
        (["--method", "best", "--lambda", "0"], "--lambda"),
        (["--friction", "3"], "friction"),
        (["--force", "60"], "force"),
        (["--seeds", "0"], "--seeds"),
        (["--method", "grid"], "--method"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(refused_in_one_line, argv, named) -> None:
    refused_in_one_line(cli, argv, named)


def test_a_grid_whose_every_run_failed_exits_2_after_writing_its_outputs(tmp_path, capsys) -> None:
    # 1 mN cannot hold contact: each reading fails, so each run does; a table of n/a is no result.
    out = tmp_path / "ut"
    argv = ["--unsearched-deg", "1", "--method", "best", "--probe", "linear", "--rotation", "in-plane",
            "--seeds", "1", "--budget", "4", "--force", "0.001", "--out", str(out), "--json"]
    with pytest.raises(SystemExit) as info:
        cli(argv)
    captured = capsys.readouterr()
    assert info.value.code == 2 and captured.out == "" and captured.err.count("\n") == 1
    assert "every one of the 1 runs failed (the first: every one of the 4 force readings failed" in captured.err
    assert json.loads((out / "summary.json").read_text())["failed"] == 1  # written before the refusal
