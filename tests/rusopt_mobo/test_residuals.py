"""Recommendation from signed residuals: a GP per residual, the zero of their squared norm."""

from __future__ import annotations

import math

import pytest
import torch

from rusopt_mobo import (
    Evaluation,
    InvalidArgumentError,
    SearchSpace,
    centre_of_pressure_objective,
    centre_of_pressure_residuals,
    get_force_objective,
    get_residuals,
    residual_recommendation,
    run_bo,
)
from rusopt_mobo.residuals import NegativeExpectedSquaredResidualNorm, residuals_of
from rusopt_mobo.models import fit_model, multi_output_gp


def _linear_residuals(X: torch.Tensor, x_star: torch.Tensor, noise: float, seed: int) -> torch.Tensor:
    """Two residuals with different slopes that both vanish at x_star (plus noise)."""
    g = torch.Generator().manual_seed(seed)
    d = X.shape[-1]
    A = torch.tensor([[0.02] * d, [-0.05] + [0.03] * (d - 1)], dtype=torch.double)  # k x d
    R = (X - x_star) @ A.T
    return R + noise * torch.randn(R.shape, generator=g, dtype=torch.double)


@pytest.mark.parametrize("d, x_star", [(1, [3.3]), (2, [-4.2, 6.1])])
def test_recovers_the_common_zero_of_noisy_linear_residuals(d, x_star) -> None:
    bounds = torch.tensor([[-15.0] * d, [15.0] * d], dtype=torch.double)
    g = torch.Generator().manual_seed(d)
    X = torch.rand(12 * d, d, generator=g, dtype=torch.double) * 30 - 15
    target = torch.tensor(x_star, dtype=torch.double)
    x, state = residual_recommendation(X, _linear_residuals(X, target, 0.002, d), bounds, seed=0)
    assert x.shape == (d,)
    assert float((x - target).norm()) < 0.3
    # The state warm-starts the next call to the same answer.
    x2, _ = residual_recommendation(X, _linear_residuals(X, target, 0.002, d), bounds, warm_start=state, seed=0)
    assert float((x2 - x).norm()) < 1e-2


def test_acquisition_is_minus_the_expected_squared_norm() -> None:
    bounds = torch.tensor([[-15.0], [15.0]], dtype=torch.double)
    X = torch.linspace(-15, 15, 9, dtype=torch.double).unsqueeze(-1)
    model = fit_model(multi_output_gp(X, _linear_residuals(X, torch.tensor([2.0], dtype=torch.double), 0.0, 0), bounds))
    points = torch.tensor([[[-10.0]], [[2.0]], [[10.0]]], dtype=torch.double)
    with torch.no_grad():
        value = NegativeExpectedSquaredResidualNorm(model)(points)
        posterior = model.posterior(points)
    assert value.shape == (3,)
    assert torch.allclose(value, -(posterior.mean.square() + posterior.variance).sum(-1).squeeze(-1))
    assert int(value.argmax()) == 1
    # Away from the readings the variance term counts: an extrapolated zero is not taken.
    sparse_X = torch.tensor([[-14.0], [-12.0], [-10.0]], dtype=torch.double)
    sparse = fit_model(multi_output_gp(sparse_X, _linear_residuals(sparse_X, torch.tensor([2.0], dtype=torch.double), 0.0, 0), bounds))
    with torch.no_grad():
        far = sparse.posterior(torch.tensor([[[14.0]]], dtype=torch.double))
        assert float(NegativeExpectedSquaredResidualNorm(sparse)(torch.tensor([[[14.0]]], dtype=torch.double))) < -float(far.mean.square().sum())


def _evaluation(i: int, residuals) -> Evaluation:
    info = {} if residuals is None else {"residuals": residuals}
    return Evaluation(i, torch.tensor([float(i)], dtype=torch.double), 0.0, info, None)


def test_residuals_of_rejects_missing_ragged_and_non_finite_residuals() -> None:
    failed = Evaluation(1, torch.tensor([1.0], dtype=torch.double), None, {}, "no contact")
    R = residuals_of([_evaluation(0, [0.1, 0.2]), failed, _evaluation(2, [0.3, 0.4])])
    assert R.shape == (2, 2)  # the failed reading is skipped
    with pytest.raises(InvalidArgumentError, match="evaluation 1 has no 'residuals'"):
        residuals_of([_evaluation(0, [0.1]), _evaluation(1, None)])
    with pytest.raises(InvalidArgumentError, match="evaluation 1 has 1 residuals, earlier ones 2"):
        residuals_of([_evaluation(0, [0.1, 0.2]), _evaluation(1, [0.3])])
    with pytest.raises(InvalidArgumentError, match="finite"):
        residuals_of([_evaluation(0, [math.nan])])


def _noisy_bowl_with_residuals(x_star: float, seed: int):
    g = torch.Generator().manual_seed(seed)

    def objective(x: torch.Tensor):
        r = torch.stack([0.03 * (x[0] - x_star), -0.01 * (x[0] - x_star)]) + 0.004 * torch.randn(2, generator=g, dtype=torch.double)
        return float(-torch.log(r.square().sum() + 1e-6)), {"residuals": r.tolist()}

    return objective


def test_run_bo_recommends_from_residuals_more_precisely_than_from_the_objective() -> None:
    space = SearchSpace("in-plane", (-15.0, 15.0))
    errors = {"posterior": [], "residuals": []}
    for seed in range(4):
        for rule in errors:
            result = run_bo(_noisy_bowl_with_residuals(2.7, seed), space, budget=15, acquisition="logei", recommend=rule, seed=seed)
            errors[rule].append(abs(float(result.x_deg[0]) - 2.7))
    assert sum(errors["residuals"]) / 4 < 0.15
    assert sum(errors["residuals"]) < sum(errors["posterior"])


def test_run_bo_refuses_residuals_from_an_objective_without_them() -> None:
    space = SearchSpace("in-plane", (-15.0, 15.0))
    calls = []

    def objective(x: torch.Tensor) -> float:
        calls.append(x)
        return -float(x[0]) ** 2

    with pytest.raises(InvalidArgumentError, match="no 'residuals'"):
        run_bo(objective, space, budget=4, recommend="residuals")
    assert len(calls) == 1  # at the first reading, not after the budget


def test_residual_parameters_the_objective_does_not_take_are_refused() -> None:
    assert get_residuals("centre-of-pressure", lever_x_m=0.02, floor_deg=0.1) is not None
    with pytest.raises(InvalidArgumentError, match="no parameter.*lever_xm"):
        get_residuals("centre-of-pressure", lever_xm=0.02)
    assert get_residuals("paper") is None


def test_centre_of_pressure_objective_is_minus_log_of_its_residuals_norm() -> None:
    g = torch.Generator().manual_seed(3)
    wrench = torch.randn(20, 6, generator=g, dtype=torch.double) * 0.1
    wrench[:, 2] = 5.0 + torch.rand(20, generator=g, dtype=torch.double)
    r = centre_of_pressure_residuals(wrench, lever_x_m=0.02, lever_y_m=0.005)
    floor2 = math.tan(math.radians(0.1)) ** 2
    expected = -torch.log(r.square().sum(-1) + floor2)
    assert torch.allclose(centre_of_pressure_objective(wrench, lever_x_m=0.02, lever_y_m=0.005), expected)
    # Signs follow the wrench: the force ratios and the centre of pressure x = -my / fz, y = mx / fz.
    assert torch.allclose(r[:, 0], wrench[:, 0] / wrench[:, 2])
    assert torch.all(torch.sign(r[:, 2]) == -torch.sign(wrench[:, 4]))
    assert torch.all(torch.sign(r[:, 3]) == torch.sign(wrench[:, 3]))
    axial = torch.tensor([0.0, 0.0, 5.0, 0.0, 0.0, 0.0], dtype=torch.double)
    assert torch.equal(centre_of_pressure_residuals(axial), torch.zeros(4, dtype=torch.double))


def test_one_axis_keeps_that_axis_terms_and_ignores_the_other() -> None:
    g = torch.Generator().manual_seed(4)
    wrench = torch.randn(10, 6, generator=g, dtype=torch.double) * 0.1
    wrench[:, 2] = 5.0
    params = {"lever_x_m": 0.02, "lever_y_m": 0.005, "cop_weight_deg": 10.0}
    both = centre_of_pressure_residuals(wrench, **params)
    assert torch.equal(centre_of_pressure_residuals(wrench, **params, axes="x"), both[:, [0, 2]])
    assert torch.equal(centre_of_pressure_residuals(wrench, **params, axes="y"), both[:, [1, 3]])
    # Whatever the across-array force and moment, an along-array objective does not move.
    other = wrench.clone()
    other[:, 1] += 1.0
    other[:, 3] += 0.02
    f = get_force_objective("centre-of-pressure", **params, axes="x")
    assert torch.equal(f(other), f(wrench))
    assert not torch.equal(centre_of_pressure_objective(other, **params), centre_of_pressure_objective(wrench, **params))
    assert get_residuals("centre-of-pressure", **params, axes="y")(wrench).shape == (10, 2)


def test_axes_must_be_one_of_the_face_axes() -> None:
    wrench = torch.tensor([0.0, 0.0, 5.0, 0.0, 0.0, 0.0], dtype=torch.double)
    with pytest.raises(InvalidArgumentError, match="axes must be one of 'xy', 'x', 'y'; got 'z'"):
        centre_of_pressure_residuals(wrench, axes="z")
    with pytest.raises(InvalidArgumentError, match="axes=1.0 .* must be a string"):
        get_force_objective("centre-of-pressure", axes=1.0)
    with pytest.raises(InvalidArgumentError, match="lever_x_m='a' .* must be a finite number"):
        get_force_objective("centre-of-pressure", lever_x_m="a")
