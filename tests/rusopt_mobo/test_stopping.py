"""Tests of rusopt_mobo/stopping.py."""

import pytest
import torch

from rusopt_mobo import (
    BOState,
    ConvergenceStop,
    InvalidArgumentError,
    SearchSpace,
    StoppingRule,
    run_bo,
)


def state_with(recommendations):
    return BOState(
        iteration=len(recommendations),
        history=(),
        train_X=torch.empty(0, 1, dtype=torch.double),
        train_Y=torch.empty(0, 1, dtype=torch.double),
        model=None,
        recommendations=[torch.tensor(r, dtype=torch.double) for r in recommendations],
    )


def test_convergence_stop_needs_patience_plus_one_recommendations():
    rule = ConvergenceStop(tol_deg=0.25, patience=3)
    assert rule(state_with([[1.0]] * 3)) is None
    reason = rule(state_with([[1.0]] * 4))
    assert reason is not None and reason.startswith("converged")
    assert "0.25 deg" in reason and "3 iterations" in reason


def test_convergence_stop_measures_movement_from_the_latest():
    rule = ConvergenceStop(tol_deg=0.25, patience=2)
    assert rule(state_with([[5.0], [1.0], [1.2], [1.1]])) is not None  # old jump is forgiven
    assert rule(state_with([[1.0], [1.1], [1.1]])) is not None
    assert rule(state_with([[1.0], [1.3], [1.4]])) is None  # 0.4 deg from the latest
    # 2-D: Euclidean distance, 0.2 on each axis is 0.28 deg.
    assert rule(state_with([[0.0, 0.0], [0.2, 0.2], [0.2, 0.2]])) is None
    assert rule(state_with([[0.1, 0.1], [0.2, 0.2], [0.2, 0.2]])) is not None


def test_convergence_stop_without_recommendations():
    assert ConvergenceStop()(state_with([])) is None


@pytest.mark.parametrize(
    "kwargs",
    [
        {"tol_deg": 0.0},
        {"tol_deg": -1.0},
        {"patience": 0},
        {"patience": 1.5},
        # These raised a bare TypeError, or (True) were taken as patience 1.
        {"tol_deg": "0.1"},
        {"tol_deg": None},
        {"tol_deg": float("nan")},
        {"patience": True},
        {"patience": "2"},
    ],
)
def test_convergence_stop_validates(kwargs):
    with pytest.raises(InvalidArgumentError, match=r"^(tol_deg must be a finite number > 0|patience must be an integer >= 1); got "):
        ConvergenceStop(**kwargs)


def test_convergence_stop_takes_numpy_numbers():
    import numpy as np

    rule = ConvergenceStop(tol_deg=np.float32(0.5), patience=np.int64(2))
    assert rule.patience == 2 and type(rule.patience) is int and rule.tol_deg == 0.5


@pytest.mark.parametrize("reason", [True, {"why": 1}, 1])
def test_a_rule_returning_neither_a_reason_nor_none_is_refused_with_the_readings_kept(reason):
    space = SearchSpace("in-plane", (-10, 10))
    with pytest.raises(InvalidArgumentError, match=r"stopping rule function returned .*; expected a reason string \(stop\) or None") as info:
        run_bo(lambda x: -float(x.square().sum()), space, budget=8, n_init=3, stopping=lambda state: reason, seed=0)
    assert len(info.value.partial_history) == 3


def test_convergence_stop_is_a_stopping_rule():
    assert isinstance(ConvergenceStop(), StoppingRule)


def test_convergence_stop_ends_an_easy_run_early():
    space = SearchSpace("in-plane", (-15, 15))
    opt = torch.tensor([4.2], dtype=torch.double)

    def objective(x_deg):
        return -float(((x_deg - opt) ** 2).sum()) / 25

    result = run_bo(objective, space, budget=40, stopping=ConvergenceStop(0.25, 4), seed=0,
                    recommend="posterior")
    assert result.stopped.startswith("converged")
    assert len(result.history) < 20
    # Settled is not the same as right, but on this problem it is close.
    assert abs(float(result.x_deg) - 4.2) < 1.0
    assert result.model is not None
    assert torch.equal(result.x_deg, result.recommended_x_deg)


def test_custom_rule_sees_the_state_and_stops_the_loop():
    seen = []

    def after_two(state: BOState):
        seen.append((state.iteration, len(state.history), state.train_X.shape[0], state.model))
        return "two iterations" if state.iteration == 2 else None

    space = SearchSpace("both", (-10, 10))
    result = run_bo(lambda x: -float(x.square().sum()), space, budget=20, n_init=3,
                    stopping=after_two, seed=0)
    assert result.stopped == "two iterations"
    assert len(result.history) == 5  # 3 initial + 2 BO proposals, then the rule fired
    assert [s[:3] for s in seen] == [(0, 3, 3), (1, 4, 4), (2, 5, 5)]
    assert all(s[3] is not None for s in seen)
