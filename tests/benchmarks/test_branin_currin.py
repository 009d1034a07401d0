"""Tests of benchmarks/branin_currin.py: the MOBO sanity benchmark runs and orders the methods."""

import pytest
import torch


def test_objective_is_botorchs_branin_currin_on_the_mapped_square(load_benchmark):
    bench = load_benchmark("branin_currin")
    objective = bench.BraninCurrinObjective(noisy=False, seed=0)
    values, info = objective(torch.tensor([-15.0, 15.0], dtype=torch.double))  # u = (0, 1)
    expected = bench.PROBLEM(torch.tensor([[0.0, 1.0]], dtype=torch.double))[0]
    assert [values["branin"], values["currin"]] == pytest.approx(expected.tolist())
    assert values["branin"] < 0 and values["currin"] < 0  # negate=True: both maximised


@pytest.mark.slow
def test_bo_beats_sobol_at_equal_budget(capsys, load_benchmark):
    import json

    assert load_benchmark("branin_currin").main(["--budget", "14", "--seeds", "1", "--q", "2", "--grid", "21", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    m = summary["methods"]
    assert summary["ordering_holds"]
    assert m["qlognehvi"]["final_hypervolume"]["mean"] > m["sobol"]["final_hypervolume"]["mean"] + 10
    assert len(m["qlognparego"]["hypervolume"]) == 14
