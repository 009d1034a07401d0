"""``python -m studies.body_replica`` (studies/body_replica.py): outputs and their contract."""

from __future__ import annotations

import json

import pytest

from studies.environment import environment
from studies.body_replica import main, summarise

pytest.importorskip("anny")


def test_summarise_counts_the_share_below_3_degrees():
    s = summarise([1.0, 2.0, 4.0, 2.9])
    assert s == {"runs": 4, "failed": 0, "mean_deg": 2.475, "sd_deg": 1.279, "share_below_3deg": 0.75, "max_deg": 4.0}
    # A failed run (None) is counted, not averaged.
    assert summarise([1.0, None, 4.0, 2.9, 2.0]) == {**s, "failed": 1}
    assert summarise([None]) == {"runs": 0, "failed": 1, "mean_deg": None, "sd_deg": None, "share_below_3deg": None, "max_deg": None}
    # One run has no SD (studies.sample_stats), where it used to be 0.0.
    assert summarise([2.5, None]) == {"runs": 1, "failed": 1, "mean_deg": 2.5, "sd_deg": None, "share_below_3deg": 1.0, "max_deg": 2.5}


@pytest.mark.slow  # 9-20 s: CI's -m slow run keeps it (the default run stays under 10 min; session 32 measured it at 8 min 20 s)
def test_runs_that_fail_are_stored_and_every_run_failing_exits_2_after_the_outputs(tmp_path, monkeypatch, capsys):
    import studies.body_replica as body_replica
    from sim.errors import MeasurementError

    def fails(*args, **kwargs):
        raise MeasurementError("every one of the 4 force readings failed")

    monkeypatch.setattr(body_replica, "run_normalization", fails)  # in this process: --executor serial
    out = tmp_path / "br"
    argv = ["--bodies", "H0", "--seeds", "1", "--budget", "4", "--executor", "serial", "--out", str(out), "--json"]
    with pytest.raises(SystemExit) as info:
        body_replica.cli(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1
    assert "every one of the 2 runs failed (the first: every one of the 4 force readings failed" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed"] == 2 and summary["all"]["runs"] == 0 and summary["store"] == {"reused": 0, "ran": 2}
    assert summary["environment"] == environment()
    assert "| H0/in-plane | 0 (1 failed) | n/a |" in (out / "report.md").read_text()


def test_a_friction_out_of_range_is_refused_before_anything_is_written(tmp_path, capsys):
    import studies.body_replica as body_replica

    out = tmp_path / "br"
    with pytest.raises(SystemExit) as info:
        body_replica.cli(["--bodies", "H0", "--seeds", "1", "--budget", "4", "--friction", "5", "--out", str(out)])
    err = capsys.readouterr().err
    # Before: every run failed on it, after the progress bar and the outputs were written.
    assert info.value.code == 2 and err.count("\n") == 1 and "argument --friction: '5' must be in [0, 2]" in err
    assert not out.exists()


@pytest.mark.slow
def test_a_quick_run_writes_the_summary_the_table_and_the_plot(tmp_path):
    out = tmp_path / "br"
    assert main(["--bodies", "H0", "--quick", "--budget", "6", "--out", str(out), "--json"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["cells"]) == {"H0/in-plane", "H0/out-plane"}
    assert summary["all"]["runs"] == 4 and summary["paper"]["mean_deg"] == 2.1
    assert (out / "runs.csv").read_text().count("\n") == 5
    assert (out / "errors.png").stat().st_size > 10_000
    assert "| H0/in-plane | 2 |" in (out / "report.md").read_text()


@pytest.mark.slow  # 9-20 s: CI's -m slow run keeps it (the default run stays under 10 min; session 32 measured it at 8 min 20 s)
def test_a_region_alias_is_taken_as_studies_normalize_takes_it(tmp_path):
    out = tmp_path / "br"
    assert main(["--bodies", "H0", "--region", "llq", "--seeds", "1", "--budget", "4", "--out", str(out), "--json"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["region"] == "left-lower-quadrant" and summary["all"]["runs"] == 2


def test_quick_shortens_only_the_seeds_not_given():
    from studies.body_replica import build_parser, run_seeds

    seeds = lambda *argv: run_seeds(build_parser().parse_args(list(argv)))
    assert seeds() == list(range(10)) and seeds("--quick") == [0, 1]
    # An explicit --seeds stands (--quick --seeds 5 ran 2 seeds).
    assert seeds("--quick", "--seeds", "5", "--seed", "3") == [3, 4, 5, 6, 7]
