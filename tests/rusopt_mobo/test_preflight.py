"""Tests of rusopt_mobo/preflight.py: bad values and broken parts fail before the first reading,
and the trial build leaves a run's results alone."""

import pytest
import torch
from botorch.acquisition import AcquisitionFunction, qUpperConfidenceBound

import rusopt_mobo.loop as loop
from rusopt_mobo import (
    AcquisitionError,
    InvalidArgumentError,
    PluginError,
    PriorGuidance,
    SearchSpace,
    register_acquisition,
    run_bo,
    run_mobo,
)
from rusopt_mobo.priors import fit_gaussian_prior

SPACE = SearchSpace("in-plane", (-15.0, 15.0))


def _variational(X, Y, b):
    from botorch.models import SingleTaskVariationalGP

    return SingleTaskVariationalGP(X, Y)


def _float_gp(X, Y, b):
    from botorch.models import SingleTaskGP

    return SingleTaskGP(X.float(), Y.float())


class _Counting:
    """A parabola that counts its calls: a reading taken is a reading that cost something."""

    def __init__(self, outcomes: int = 1) -> None:
        self.calls, self.outcomes = 0, outcomes

    def __call__(self, x):
        self.calls += 1
        v = -float((x[0] - 4.0) ** 2)
        return v if self.outcomes == 1 else [v, -float((x[0] + 4.0) ** 2)]


@pytest.mark.parametrize(
    "kwargs, error, fragment",
    [
        (dict(acquisition="ucb", acquisition_options={"beta": -1.0}), AcquisitionError, "beta of acquisition 'ucb' must be a finite number >= 0.0"),
        (dict(acquisition="paper_ei", acquisition_options={"xi": float("nan")}), AcquisitionError, "xi of acquisition 'paper_ei'"),
        (dict(model_factory=lambda X, Y, b: None), InvalidArgumentError, "model_factory must return a botorch Model; got NoneType"),
        (dict(model_factory=lambda X, Y, b: 1 / 0), InvalidArgumentError, "model_factory failed on 3 placeholder points: ZeroDivisionError"),
        # Fitted by the exact marginal likelihood in the loop, which an approximate GP does not have.
        (dict(model_factory=_variational), InvalidArgumentError, "cannot fit the model, a SingleTaskVariationalGP"),
    ],
)
def test_run_bo_fails_before_the_first_reading(kwargs, error, fragment):
    objective = _Counting()
    with pytest.raises(error, match=fragment):
        run_bo(objective, SPACE, budget=6, **kwargs)
    assert objective.calls == 0


@pytest.mark.parametrize(
    "kwargs, error, fragment",
    [
        (dict(acquisition_options={"mc_samples": 0}), AcquisitionError, "mc_samples of acquisition 'qlognehvi' must be an integer >= 1"),
        (dict(acquisition="qlognparego", acquisition_options={"weights": [1.0, -1.0]}), AcquisitionError, "weights of acquisition 'qlognparego'"),
        (dict(grid_points=1), InvalidArgumentError, "grid_points must be an integer >= 2"),
        (dict(model_factory=_float_gp), AcquisitionError, "acquisition 'qlognehvi' cannot be built on the model_factory's SingleTaskGP"),
    ],
)
def test_run_mobo_fails_before_the_first_reading(kwargs, error, fragment):
    objective = _Counting(outcomes=2)
    with pytest.raises(error, match=fragment):
        run_mobo(objective, SPACE, outcomes=("a", "b"), budget=6, **kwargs)
    assert objective.calls == 0


def test_a_prior_with_a_signed_plugin_fails_before_the_first_reading(plugin_names):
    plugin_names.append("my_qucb")
    register_acquisition("my_qucb", lambda model, X, Y, bounds: qUpperConfidenceBound(model, beta=0.1))
    prior = PriorGuidance(fit_gaussian_prior(torch.tensor([[4.0], [5.0]]), SPACE.bounds_deg))
    objective = _Counting()
    with pytest.raises(AcquisitionError, match="qUpperConfidenceBound is signed"):
        run_bo(objective, SPACE, budget=6, acquisition="my_qucb", prior=prior)
    assert objective.calls == 0


def test_a_prior_with_a_plugin_that_goes_negative_is_refused(plugin_names):
    """A class piBO does not know: its values are checked at each call. Multiplying a negative
    value by the density would rank the prior's mode worst."""

    class _Shifted(AcquisitionFunction):
        def forward(self, X):
            return self.model.posterior(X).mean.reshape(X.shape[:-2]) - 1.0

    plugin_names.append("shifted_mean")
    register_acquisition("shifted_mean", lambda model, X, Y, bounds: _Shifted(model))
    prior = PriorGuidance(fit_gaussian_prior(torch.tensor([[4.0], [5.0]]), SPACE.bounds_deg))
    with pytest.raises(AcquisitionError, match="_Shifted returned -"):
        run_bo(_Counting(), SPACE, budget=6, acquisition="shifted_mean", prior=prior)


def test_a_plugin_that_breaks_on_the_maximisers_batches_is_a_plugin_error(plugin_names):
    """The contract is probed on 2 and 3 points; the grid then asks for up to 4096 at once."""

    class _SmallBatchesOnly(AcquisitionFunction):
        def forward(self, X):
            if X.shape[0] > 3:
                raise RuntimeError("batch too large\nfor me")
            return X[..., 0, 0]

    class _WrongShapeOnLargeBatches(AcquisitionFunction):
        def forward(self, X):
            return X[..., 0, 0] if X.shape[0] <= 3 else X[:3, 0, 0]

    plugin_names.extend(["small", "shape"])
    register_acquisition("small", lambda model, X, Y, bounds: _SmallBatchesOnly(model))
    register_acquisition("shape", lambda model, X, Y, bounds: _WrongShapeOnLargeBatches(model))
    with pytest.raises(PluginError, match=r"plug-in 'small' failed on a 1001 x 1 x 1 batch: RuntimeError: batch too large for me$"):
        run_bo(_Counting(), SPACE, budget=6, acquisition="small")
    with pytest.raises(PluginError, match=r"plug-in 'shape' returned shape \(3,\) on a 1001 x 1 x 1 batch; expected shape \(1001,\)"):
        run_bo(_Counting(), SPACE, budget=6, acquisition="shape")


@pytest.mark.parametrize(
    "values, message, readings",
    [
        # +inf would win every maximisation: the run would sample there whatever the model says.
        (lambda X: torch.where(X[..., 0, 0] < -13.0, torch.inf, -(X[..., 0, 0] - 4.0) ** 2),
         r"plug-in 'odd' returned \+inf at \d+ of 1001 points of a 1001 x 1 x 1 batch; expected finite values$", 3),
        # bool and complex tensors broke the maximiser's topk with a traceback.
        (lambda X: X[..., 0, 0] > 3.0,
         r"plug-in 'odd' returned a tensor of dtype torch.bool on a 2 x 1 x d batch; expected real floating-point", 0),
        (lambda X: X[..., 0, 0].to(torch.complex128),
         r"plug-in 'odd' returned a tensor of dtype torch.complex128 on a 2 x 1 x d batch; expected real", 0),
        (lambda X: X[..., 0, 0] if X.shape[0] <= 3 else (X[..., 0, 0] > 0).long(),
         r"plug-in 'odd' returned a tensor of dtype torch.int64 on a 1001 x 1 x 1 batch; expected real", 3),
    ],
)
def test_a_plugin_with_values_no_maximiser_can_use_is_a_plugin_error(plugin_names, values, message, readings):
    """Found by the trial build when the contract's 2 points show it, else by the first maximisation."""
    class _Values(AcquisitionFunction):
        def forward(self, X):
            return values(X)

    plugin_names.append("odd")
    register_acquisition("odd", lambda model, X, Y, bounds: _Values(model))
    objective = _Counting()
    with pytest.raises(PluginError, match=message) as info:
        run_bo(objective, SPACE, budget=6, acquisition="odd")
    assert objective.calls == readings == len(getattr(info.value, "partial_history", ()))


def test_the_trial_build_does_not_change_a_run(monkeypatch):
    """It runs under fork_rng: the same seed gives the same history with it and without it."""
    space = SearchSpace("both", (-10.0, 10.0))

    def objective(x):
        return -float(((x - torch.tensor([3.0, -2.0], dtype=torch.double)) ** 2).sum())

    with_trial = run_bo(objective, space, budget=7, acquisition="logei", seed=3)
    monkeypatch.setattr(loop, "preflight", lambda *a, **k: None)
    without = run_bo(objective, space, budget=7, acquisition="logei", seed=3)
    assert with_trial.history == without.history


def test_run_mobo_takes_a_model_list_and_fits_each_member():
    from botorch.models import ModelListGP, SingleTaskGP
    from botorch.models.transforms import Normalize, Standardize

    def model_list(X, Y, b):
        return ModelListGP(*[
            SingleTaskGP(X, Y[:, i : i + 1], input_transform=Normalize(1, bounds=b), outcome_transform=Standardize(1))
            for i in range(Y.shape[-1])
        ])

    result = run_mobo(_Counting(outcomes=2), SPACE, outcomes=("a", "b"), budget=7, model_factory=model_list, seed=0)
    assert isinstance(result.model, ModelListGP) and len(result.history) == 7
    # Fitted: the members' length-scales moved off their common initial value, each its own way.
    scales = [m.covar_module.lengthscale.detach().item() for m in result.model.models]
    init = SingleTaskGP(result.train_X, result.train_Y[:, :1]).covar_module.lengthscale.detach().item()
    assert all(abs(v - init) > 1e-3 for v in scales) and abs(scales[0] - scales[1]) > 1e-6


def test_q2_with_an_acquisition_that_takes_no_pending_points_fails_before_the_first_reading(plugin_names):
    from botorch.acquisition.multi_objective import ExpectedHypervolumeImprovement
    from botorch.utils.multi_objective.box_decompositions import FastNondominatedPartitioning

    def ehvi(model, train_X, train_Y, bounds, *, ref_point, objective, constraints):
        ref = torch.as_tensor(ref_point, dtype=torch.double)
        return ExpectedHypervolumeImprovement(model, ref_point=ref, partitioning=FastNondominatedPartitioning(ref, train_Y))

    register_acquisition("test_analytic_ehvi", ehvi, multi_objective=True)
    plugin_names.append("test_analytic_ehvi")
    objective = _Counting(outcomes=2)
    with pytest.raises(AcquisitionError, match="'test_analytic_ehvi' does not take pending points, which q >= 2 needs"):
        run_mobo(objective, SPACE, outcomes=("a", "b"), budget=8, q=2, acquisition="test_analytic_ehvi")
    assert objective.calls == 0
    # q = 1 never sets pending points: the same plug-in runs.
    assert len(run_mobo(_Counting(outcomes=2), SPACE, outcomes=("a", "b"), budget=6, acquisition="test_analytic_ehvi").history) == 6


def test_q2_with_a_plugin_that_ignores_its_pending_points_is_a_plugin_error(plugin_names):
    from botorch.acquisition import AcquisitionFunction
    from botorch.utils.transforms import t_batch_mode_transform

    class SumOfMeans(AcquisitionFunction):
        """Keeps X_pending (the base class's set_X_pending) but never looks at it."""

        @t_batch_mode_transform()
        def forward(self, X):
            return self.model.posterior(X).mean.sum(dim=(-1, -2))

    register_acquisition("test_sum_of_means", lambda m, X, Y, b, *, ref_point, objective, constraints: SumOfMeans(m), multi_objective=True)
    plugin_names.append("test_sum_of_means")
    with pytest.raises(PluginError, match="'test_sum_of_means' proposed a pending point again .* ignores X_pending"):
        run_mobo(_Counting(outcomes=2), SPACE, outcomes=("a", "b"), budget=8, q=2, acquisition="test_sum_of_means")
