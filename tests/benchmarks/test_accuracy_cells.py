"""Tests of benchmarks/accuracy_cells.py: it runs the accuracy protocols' cells and prints them."""

import json

import pytest

from studies.accuracy import cell_errors


def test_json_cell_is_the_protocols_runs(capsys, load_benchmark):
    bench = load_benchmark("accuracy_cells")
    flags = ["--surfaces", "tilted", "--rotations", "out-plane", "--probes", "linear", "--seeds", "1", "--json"]
    assert bench.main(flags) == 0
    out = json.loads(capsys.readouterr().out)
    (row,) = out["cells"]
    expected = cell_errors("paper", "tilted", "out-plane", "linear", seeds=range(1))
    assert row["cell"] == "paper tilted out-plane linear"
    assert row["errors_deg"] == [round(e, 4) for e in expected]
    assert row["meets_target"] == (expected[0] <= out["target_deg"])


def test_budget_flag_runs_the_cell_with_that_many_readings(capsys, load_benchmark):
    bench = load_benchmark("accuracy_cells")
    flags = ["--surfaces", "planar", "--rotations", "in-plane", "--probes", "linear", "--seeds", "1", "--budget", "6", "--json"]
    assert bench.main(flags) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["budget"] == 6
    short = cell_errors("paper", "planar", "in-plane", "linear", seeds=range(1), budget=6)
    assert out["cells"][0]["errors_deg"] == [round(e, 4) for e in short]
    # The protocol's 30 readings end elsewhere: the flag is what set the budget.
    assert short != cell_errors("paper", "planar", "in-plane", "linear", seeds=range(1))


def test_table_has_a_row_per_cell(capsys, load_benchmark):
    bench = load_benchmark("accuracy_cells")
    assert bench.main(["--surfaces", "planar", "--rotations", "in-plane", "--probes", "linear", "convex", "--seeds", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(" | ")[0] for line in lines if line.startswith("| paper ")] == ["| paper planar in-plane linear", "| paper planar in-plane convex"]
    assert lines[-1].startswith("2 cells x 1 seeds in ")


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--check", "meshes-2d", "--surfaces", "planar"], "--surfaces planar: not in --check meshes-2d"),
        (["--check", "phantoms-2d", "--surfaces", "planar"], "not in --check phantoms-2d's tilted, rough"),
        (["--seeds", "0"], "argument --seeds: '0' must be >= 1"),
        (["--seeds", "two"], "argument --seeds: 'two' is not an integer"),
        (["--budget", "0"], "argument --budget: '0' must be >= 1"),
    ],
)
def test_bad_flags_exit_2_with_one_line(flags, message, capsys, load_benchmark):
    with pytest.raises(SystemExit) as exc:
        load_benchmark("accuracy_cells").main(flags)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.strip().splitlines()[-1].startswith("python benchmarks/accuracy_cells.py: error:")
