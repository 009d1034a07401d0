"""The sensor-noise study (studies.noise_sweep): the grid, its outputs, the CLI's bad input."""

from __future__ import annotations

import csv
import json

import pytest

from sim.sensing import NoiseModel
from studies.noise_sweep import cli, main, noise_model


def test_the_moment_noise_scales_with_the_force_noise_as_the_cli_s() -> None:
    default = NoiseModel()
    assert noise_model(default.force_sd_n) == default
    twenty = noise_model(0.2)
    assert (twenty.force_sd_n, twenty.torque_sd_nm) == pytest.approx((0.2, 20 * default.torque_sd_nm))
    assert noise_model(0.0).torque_sd_nm == 0.0


@pytest.mark.slow  # 9 s; the default run keeps the sweep's CLI path in tests/studies/test_study_cli.py
def test_cli_writes_its_outputs_and_noise_hurts_the_replica_more_than_best(tmp_path, capsys) -> None:
    out = tmp_path / "ns"
    argv = ["--noise-n", "0", "0.2", "--probe", "linear", "--rotation", "in-plane", "--surface", "planar", "--seeds", "2", "--budget", "12"]
    assert main([*argv, "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert {"noise_sweep.png", "runs.csv", "summary.json", "report.md"} <= {p.name for p in out.iterdir()}
    assert summary["failed"] == 0
    cells = {(c["method"], c["noise_n"]): c for c in summary["cells"]}
    assert set(cells) == {("paper", 0.0), ("paper", 0.2), ("best", 0.0), ("best", 0.2)}
    assert all(c["runs"] == 2 for c in cells.values())
    # The runs of a cell have the same seeds at every noise level: the cells differ by the noise.
    with open(out / "runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    seeds: dict[tuple[str, str], list[str]] = {}
    for r in rows:
        seeds.setdefault((r["method"], r["noise_n"]), []).append(r["seed"])
    assert len(seeds) == 4 and all(v == ["0", "1"] for v in seeds.values())
    # Eq. 6's value is a ratio of forces the noise enters directly; the default method's centre of
    # the friction circle averages the readings.
    assert cells[("paper", 0.2)]["mean_deg"] > cells[("paper", 0.0)]["mean_deg"] + 2.0
    assert cells[("best", 0.2)]["mean_deg"] < cells[("paper", 0.2)]["mean_deg"] - 2.0


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--noise-n", "0.6"], "--noise-n"),
        (["--noise-n", "-0.1"], "--noise-n"),
        (["--noise-n", "nan"], "--noise-n"),
        (["--limits", "5", "5"], "--limits"),
        (["--limits", "-50", "10"], "--limits"),
        (["--friction", "3"], "friction"),
        (["--seeds", "0"], "--seeds"),
        (["--budget", "3"], "--budget"),
        (["--surface", "mesh"], "--surface"),
        # Reported the 1-deg gap to the nearest limit as the methods' error.
        (["--limits", "-5", "-1", "--surface", "planar"], "--limits -5 -1 leave out the planar phantom's normal (0 deg on the searched axis)"),
        (["--limits", "1", "5", "--surface", "tilted", "rough"], "leave out the rough phantom's normal"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(refused_in_one_line, argv, named) -> None:
    refused_in_one_line(cli, argv, named)
