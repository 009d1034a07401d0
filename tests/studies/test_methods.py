"""Methods by name: best's composition, its ablation variants, and the recommendation rules."""

from __future__ import annotations

import pytest

from rusopt_mobo import RusoptError
from sim.probes import get_probe
from studies.methods import ABLATIONS, get_method


def _fields(m) -> dict:
    d = m.describe()
    d.pop("name")
    return d


def test_best_recommends_from_its_residuals_and_reports_them() -> None:
    m = get_method("best", dim=1, probe=get_probe("linear"))
    assert m.recommend == "residuals" and m.residual_function() is not None
    assert m.initial_design == "sobol" and get_method("paper").initial_design == "uniform"
    assert get_method("best", recommend="posterior").residual_function() is None
    assert get_method("paper").residual_function() is None


@pytest.mark.parametrize("dim", [1, 2])
def test_each_ablation_changes_one_idea_of_best(dim: int) -> None:
    best = _fields(get_method("best", dim=dim, probe=get_probe("linear")))
    changed = {}
    for name in ABLATIONS:
        variant = get_method(name, dim=dim, probe=get_probe("linear"))
        assert variant.name == name
        changed[name] = {k for k, v in _fields(variant).items() if v != best[k]}
    assert changed["best-posterior"] == {"recommend"}
    assert changed["best-ei"] == {"acquisition"}
    assert changed["best-uniform-start"] == {"initial_design"}
    # Force-only: another objective (so no residuals to recommend from).
    assert changed["best-force-only"] == {"objective", "objective_params", "recommend", "residual_params"}


def test_best_s_residuals_keep_the_1d_levers_in_2d() -> None:
    one, two = (get_method("best", dim=d, probe=get_probe("linear")) for d in (1, 2))
    assert two.objective_params["lever_y_m"] == 0.005 and one.objective_params["lever_y_m"] == 0.00125
    assert two.residual_params == one.residual_params == one.objective_params


def test_residuals_rule_needs_an_objective_with_residuals() -> None:
    with pytest.raises(RusoptError, match="reports no residuals"):
        get_method("paper", recommend="residuals")
    with pytest.raises(RusoptError, match="unknown method 'bestest'"):
        get_method("bestest")
