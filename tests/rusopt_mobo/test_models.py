"""Tests of rusopt_mobo/models.py: the paper's RBF + white GP and its L-BFGS fit."""

import pytest
import torch
from botorch.models import SingleTaskGP
from botorch.models.transforms.input import Normalize
from botorch.models.transforms.outcome import Standardize
from gpytorch.kernels import RBFKernel, ScaleKernel
from gpytorch.likelihoods import GaussianLikelihood

import rusopt_mobo.models as models
from rusopt_mobo import fit_model, paper_gp

BOUNDS_1D = torch.tensor([[-15.0], [15.0]], dtype=torch.double)


def parabola_data(n=9, noise=0.0, seed=0):
    X = torch.linspace(-12, 12, n, dtype=torch.double).unsqueeze(-1)
    Y = -((X - 4.2) ** 2) / 10
    g = torch.Generator().manual_seed(seed)
    return X, Y + noise * torch.randn(Y.shape, generator=g, dtype=torch.double)


def test_paper_gp_structure():
    X, Y = parabola_data()
    model = paper_gp(X, Y, BOUNDS_1D)
    assert isinstance(model, SingleTaskGP)
    assert isinstance(model.covar_module, ScaleKernel)
    assert isinstance(model.covar_module.base_kernel, RBFKernel)
    assert isinstance(model.likelihood, GaussianLikelihood)
    assert model.likelihood.noise_covar.raw_noise.requires_grad  # the white noise is learned
    assert model.likelihood.noise_covar.raw_noise_constraint.lower_bound == pytest.approx(1e-6)
    assert isinstance(model.input_transform, Normalize)
    assert torch.equal(model.input_transform.bounds, BOUNDS_1D)
    assert isinstance(model.outcome_transform, Standardize)
    assert all(p.dtype == torch.double for p in model.parameters())


@pytest.mark.parametrize("factory", [paper_gp, models.multi_output_gp])
def test_outcomes_in_small_units_are_standardised_too(factory):
    # BoTorch's Standardize leaves a spread below 1e-8 unscaled; the default models scale that
    # threshold with the outcomes below 1, and keep it at 1e-8 from 1 up.
    X, Y = parabola_data()
    for scale in (1e-9, 1e-15):
        model = factory(X, Y * scale, BOUNDS_1D)
        assert float(model.outcome_transform.stdvs.flatten()[0]) == pytest.approx(float((Y * scale).std()))
    assert models.scaled_min_stdv(Y * 100.0) == models.scaled_min_stdv(Y) == 1e-8 == models.BOTORCH_MIN_STDV
    constant = factory(X, torch.zeros_like(Y), BOUNDS_1D)  # nothing to scale: unit stdv, not 0
    assert float(constant.outcome_transform.stdvs.flatten()[0]) == 1.0


def test_a_run_does_not_depend_on_the_objectives_units():
    from rusopt_mobo import SearchSpace, run_bo

    space = SearchSpace("in-plane", (-15.0, 15.0))
    returned = [
        float(run_bo(lambda x: -float(((x - 4.0) / 10) ** 2) * scale, space, budget=12, acquisition="logei",
                     recommend="posterior", seed=0).x_deg[0])
        for scale in (1e-6, 1e-9, 1e-12)  # 1e-9 went -15, 15, -15, ... and returned 15 deg
    ]
    assert returned[1] == pytest.approx(returned[0], abs=1e-3) and returned[2] == pytest.approx(returned[0], abs=1e-3)
    assert abs(returned[0] - 4.0) < 1.0


def test_fit_interpolates_noiseless_data_with_small_noise():
    X, Y = parabola_data()
    model = fit_model(paper_gp(X, Y, BOUNDS_1D))
    assert not model.training
    with torch.no_grad():
        mean = model.posterior(X).mean
    span = float(Y.max() - Y.min())
    assert float((mean - Y).abs().max()) < 1e-2 * span
    # Noise variance is in standardised units: far below the data's unit variance.
    assert float(model.likelihood.noise.detach()) < 1e-2


def test_fit_learns_more_noise_from_noisy_data():
    X, Y = parabola_data(n=25)
    clean = fit_model(paper_gp(X, Y, BOUNDS_1D))
    X, Y_noisy = parabola_data(n=25, noise=1.0)
    noisy = fit_model(paper_gp(X, Y_noisy, BOUNDS_1D))
    assert float(noisy.likelihood.noise.detach()) > 10 * float(clean.likelihood.noise.detach())


def test_fit_works_in_2d():
    g = torch.Generator().manual_seed(1)
    X = -15 + 30 * torch.rand(15, 2, generator=g, dtype=torch.double)
    Y = -((X - torch.tensor([-3.0, 6.0], dtype=torch.double)) ** 2).sum(-1, keepdim=True)
    bounds = torch.tensor([[-15.0, -15.0], [15.0, 15.0]], dtype=torch.double)
    model = fit_model(paper_gp(X, Y, bounds))
    assert model.covar_module.base_kernel.lengthscale.shape == (1, 2)  # one per angle
    with torch.no_grad():
        assert torch.allclose(model.posterior(X).mean, Y, atol=0.05 * float(Y.std()))


def test_warm_start_copies_hyper_parameters_not_data_buffers(monkeypatch):
    X, Y = parabola_data()
    previous = fit_model(paper_gp(X, Y, BOUNDS_1D))
    warm = previous.state_dict()

    seen = {}

    def record(mll, **kwargs):  # stands in for the L-BFGS fit: what does it start from?
        seen.update({k: v.detach().clone() for k, v in mll.model.named_parameters()})
        return True

    # Both fitting routes (fit_model tries the analytic one first) start from the warm state.
    monkeypatch.setattr(models, "analytic_map_fit", record)
    X2, Y2 = parabola_data(n=12, noise=0.1)
    fresh = paper_gp(X2, 5 * Y2, BOUNDS_1D)
    own_means = fresh.outcome_transform.means.clone()
    fit_model(fresh, warm_start=warm)
    for name, value in previous.named_parameters():
        assert torch.equal(seen[name], value.detach()), name
    # The outcome transform still standardises the new data, not the old.
    assert torch.equal(fresh.outcome_transform.means, own_means)
    assert not torch.equal(fresh.outcome_transform.means, previous.outcome_transform.means)


def test_warm_start_skips_mismatched_shapes():
    X, Y = parabola_data()
    one_d = fit_model(paper_gp(X, Y, BOUNDS_1D))
    g = torch.Generator().manual_seed(2)
    X2 = -15 + 30 * torch.rand(8, 2, generator=g, dtype=torch.double)
    Y2 = -(X2**2).sum(-1, keepdim=True)
    bounds = torch.tensor([[-15.0, -15.0], [15.0, 15.0]], dtype=torch.double)
    two_d = fit_model(paper_gp(X2, Y2, bounds), warm_start=one_d.state_dict())
    assert two_d.covar_module.base_kernel.lengthscale.shape == (1, 2)


def test_warm_start_fit_reaches_a_comparable_likelihood():
    from gpytorch.mlls import ExactMarginalLogLikelihood

    X, Y = parabola_data(n=10, noise=0.05)
    cold = fit_model(paper_gp(X, Y, BOUNDS_1D))
    X2, Y2 = parabola_data(n=11, noise=0.05, seed=1)
    warm = fit_model(paper_gp(X2, Y2, BOUNDS_1D), warm_start=cold.state_dict())
    cold2 = fit_model(paper_gp(X2, Y2, BOUNDS_1D))

    def mll(m):
        m.train()
        out = ExactMarginalLogLikelihood(m.likelihood, m)(m(*m.train_inputs), m.train_targets)
        m.eval()
        return float(out.detach())

    assert mll(warm) == pytest.approx(mll(cold2), abs=0.05)


def test_multi_output_gp_is_a_batch_of_independent_gps():
    from rusopt_mobo import multi_output_gp

    g = torch.Generator().manual_seed(0)
    X = -15 + 30 * torch.rand(12, 1, generator=g, dtype=torch.double)
    Y = torch.cat([torch.sin(X / 5), 100 * torch.cos(X / 3)], dim=-1)
    bounds = torch.tensor([[-15.0], [15.0]], dtype=torch.double)
    model = fit_model(multi_output_gp(X, Y, bounds))
    assert model.num_outputs == 2
    # One length-scale per outcome, fitted separately (the outcomes vary on different scales).
    lengthscales = model.covar_module.lengthscale.detach().reshape(-1)
    assert lengthscales.shape == (2,) and not torch.isclose(lengthscales[0], lengthscales[1])
    with torch.no_grad():
        mean = model.posterior(X).mean
    assert mean.shape == (12, 2)
    assert torch.allclose(mean, Y, atol=0.05 * Y.abs().max(0).values.max())


class _FullyBayesianStandIn(SingleTaskGP):
    """BoTorch's fully Bayesian GPs need JAX; this carries their mark and fitted-check only."""

    _is_fully_bayesian = True

    def __init__(self, *args, fitted: bool, **kwargs):
        super().__init__(*args, **kwargs)
        self.fitted = fitted

    def _check_if_fitted(self):
        if not self.fitted:
            raise RuntimeError("Model has not been fitted. You need to call `fit_fully_bayesian_model_nuts` to fit the model.")


def test_a_fully_bayesian_model_is_kept_as_its_factory_fitted_it():
    from rusopt_mobo.errors import InvalidArgumentError

    X = torch.linspace(-10, 10, 6, dtype=torch.double).unsqueeze(-1)
    Y = -(X / 10) ** 2
    fitted = _FullyBayesianStandIn(X, Y, fitted=True)
    before = {k: v.clone() for k, v in fitted.state_dict().items()}
    assert fit_model(fitted) is fitted and not fitted.training
    assert all(torch.equal(before[k], v) for k, v in fitted.state_dict().items())  # not refitted
    with pytest.raises(InvalidArgumentError, match="must be fitted by its model factory"):
        fit_model(_FullyBayesianStandIn(X, Y, fitted=False))
