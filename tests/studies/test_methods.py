"""Methods by name: best's composition, its ablation variants, and the recommendation rules."""

from __future__ import annotations

import math

import pytest

from rusopt_mobo import RusoptError
from sim.probes import get_probe
from studies.methods import ABLATIONS, get_method


def _fields(m) -> dict:
    d = m.describe()
    d.pop("name")
    return d


def test_best_returns_the_friction_circle_s_centre() -> None:
    m = get_method("best", dim=1, probe=get_probe("linear"))
    assert m.recommend == "friction-circle" and m.residual_function() is None
    assert m.initial_design == "sobol" and get_method("paper").initial_design == "uniform"
    # The residual rule (the best-residuals ablation) still has the objective's residuals.
    assert get_method("best", recommend="residuals").residual_function() is not None
    assert get_method("best-residuals").residual_function() is not None
    assert get_method("paper").residual_function() is None
    # The centre-of-pressure bracket only along the face's flat axes: the convex tip is curved
    # along its array.
    assert m.recommend_options == {"flat_face_axes": ("x", "y")}
    assert get_method("best", dim=2, probe=get_probe("convex")).recommend_options == {"flat_face_axes": ("y",)}


@pytest.mark.parametrize("probe", ["linear", "convex"])
def test_every_variant_and_override_gives_run_bo_options_its_recommendation_takes(probe) -> None:
    # The friction circle's options must not ride along to another rule: run_bo refuses them
    # before the first reading, which once failed best-residuals and best-posterior outright.
    from rusopt_mobo.loop import RECOMMENDATIONS, check_recommend_options

    p = get_probe(probe)
    methods = [get_method(name, dim=dim, probe=p) for name in ("best", *ABLATIONS) for dim in (1, 2)]
    methods += [get_method("best", dim=2, probe=p, recommend=r) for r in RECOMMENDATIONS]
    for m in methods:
        assert check_recommend_options(m.recommend, m.recommend_options) == m.recommend_options, m.name
    assert {m.recommend for m in methods} == set(RECOMMENDATIONS)


@pytest.mark.parametrize("dim", [1, 2])
def test_each_ablation_changes_one_idea_of_best(dim: int) -> None:
    best = _fields(get_method("best", dim=dim, probe=get_probe("linear")))
    changed = {}
    for name in ABLATIONS:
        variant = get_method(name, dim=dim, probe=get_probe("linear"))
        assert variant.name == name
        changed[name] = {k for k, v in _fields(variant).items() if v != best[k]}
    assert changed["best-unbracketed"] == {"recommend"}
    assert changed["best-posterior"] == {"recommend", "recommend_options"}
    assert changed["best-residuals"] == {"recommend", "recommend_options"}
    assert changed["best-ei"] == {"acquisition"}
    assert changed["best-uniform-start"] == {"initial_design"}
    # Force-only: another objective (which has no residuals); the same friction-circle rule.
    assert changed["best-force-only"] == {"objective", "objective_params", "residual_params"}


def test_best_s_residuals_keep_the_1d_levers_in_2d() -> None:
    one, two = (get_method("best", dim=d, probe=get_probe("linear")) for d in (1, 2))
    assert two.objective_params["lever_y_m"] == 0.005 and one.objective_params["lever_y_m"] == 0.00125
    assert two.residual_params == one.residual_params == one.objective_params


def test_residuals_rule_needs_an_objective_with_residuals() -> None:
    with pytest.raises(RusoptError, match="reports no residuals"):
        get_method("paper", recommend="residuals")
    with pytest.raises(RusoptError, match="unknown method 'bestest'"):
        get_method("bestest")


def test_best_counts_only_the_searched_axis_in_1d() -> None:
    probe = get_probe("linear")
    assert get_method("best", dim=1, probe=probe, rotation="in-plane").objective_params["axes"] == "x"
    assert get_method("best", dim=1, probe=probe, rotation="out-plane").residual_params["axes"] == "y"
    assert get_method("best", dim=2, probe=probe, rotation="both").objective_params["axes"] == "xy"
    assert get_method("best", dim=1, probe=probe).objective_params["axes"] == "xy"  # rotation unknown
    variant = get_method("best-both-axes", dim=1, probe=probe, rotation="in-plane")
    assert variant.objective_params["axes"] == variant.residual_params["axes"] == "xy"
    light = get_method("best-cop-weight-3", dim=1, probe=probe, rotation="in-plane")
    assert light.objective_params["cop_weight_deg"] == light.residual_params["cop_weight_deg"] == 3.0
    assert light.objective_params["axes"] == "x"


def test_convex_lever_gives_the_rolling_offset_the_force_ratio_s_slope() -> None:
    convex = get_probe("convex")
    m = get_method("best", dim=1, probe=convex, rotation="in-plane")
    w = math.tan(math.radians(m.objective_params["cop_weight_deg"]))
    # Rolling on a plane the centre of pressure is R sin(theta) off the tip: residual sin(theta).
    assert math.isclose(m.objective_params["lever_x_m"], convex.tip_radius_m * w)
    two = get_method("best", dim=2, probe=convex, rotation="both")
    assert two.residual_params["lever_y_m"] == convex.face_width_m / 2


def test_rotation_must_match_the_dimension() -> None:
    with pytest.raises(RusoptError, match="rotation 'both' searches 2 angle"):
        get_method("best", dim=1, rotation="both")
    with pytest.raises(RusoptError, match="unknown rotation 'sideways'"):
        get_method("best", dim=1, rotation="sideways")


def test_bo_options_are_run_bo_keywords_with_the_method_s_values() -> None:
    import inspect

    from rusopt_mobo import run_bo

    params = inspect.signature(run_bo).parameters
    for m in (get_method("paper"), get_method("best", dim=2, probe=get_probe("convex"))):
        options = m.bo_options()
        assert set(options) <= set(params), set(options) - set(params)
        described = m.describe()
        assert {k: described[k] for k in options} == {k: v for k, v in options.items()}
    assert get_method("best", dim=1, probe=get_probe("linear")).bo_options()["recommend"] == "friction-circle"
