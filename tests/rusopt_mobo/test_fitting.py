"""The lean fits: BoTorch's objective and gradient, and BoTorch's optimum."""

from __future__ import annotations

import pytest
import torch
from botorch.models import SingleTaskGP
from botorch.models.transforms.input import Normalize
from botorch.models.transforms.outcome import Standardize
from botorch.optim.closures import get_loss_closure_with_grads
from botorch.optim.utils import get_parameters
from botorch.fit import fit_gpytorch_mll
from gpytorch.kernels import MaternKernel, ScaleKernel
from gpytorch.means import LinearMean
from gpytorch.mlls import ExactMarginalLogLikelihood

from rusopt_mobo import fit_model, paper_gp
from rusopt_mobo.fitting import analytic_map_fit, lean_mll_closure


def _data(n: int, d: int, seed: int):
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(n, d, generator=g, dtype=torch.double) * 30 - 15
    Y = torch.sin(X.sum(-1, keepdim=True) / 5) + 0.1 * torch.randn(n, 1, generator=g, dtype=torch.double)
    bounds = torch.tensor([[-15.0] * d, [15.0] * d], dtype=torch.double)
    return X, Y, bounds


def _mll(model):
    mll = ExactMarginalLogLikelihood(model.likelihood, model)
    mll.train()
    return mll


@pytest.mark.parametrize("n, d, seed", [(4, 1, 0), (30, 1, 1), (25, 2, 2), (50, 2, 3)])
def test_value_and_gradient_match_botorch(n, d, seed) -> None:
    X, Y, bounds = _data(n, d, seed)
    mll = _mll(paper_gp(X, Y, bounds))
    g = torch.Generator().manual_seed(seed)
    params = get_parameters(mll, requires_grad=True)
    with torch.no_grad():
        for p in params.values():  # away from the initial values, where priors and constraints matter
            p.add_(0.5 * torch.rand(p.shape, generator=g, dtype=p.dtype))
    ref_value, ref_grads = get_loss_closure_with_grads(mll, params)()
    ref_grads = [gr.clone() for gr in ref_grads]
    value, grads = lean_mll_closure(mll)()
    assert torch.allclose(value, ref_value, rtol=1e-10, atol=1e-12)
    for a, b in zip(grads, ref_grads):
        assert torch.allclose(a, b, rtol=1e-8, atol=1e-10)


def test_fit_reaches_botorch_s_hyper_parameters() -> None:
    X, Y, bounds = _data(30, 2, 4)
    lean = fit_model(paper_gp(X, Y, bounds), lean=True)
    reference = fit_model(paper_gp(X, Y, bounds), lean=False)
    for (name, a), (_, b) in zip(lean.named_parameters(), reference.named_parameters()):
        assert torch.allclose(a, b, rtol=1e-6, atol=1e-8), name


def test_models_it_does_not_cover_get_none() -> None:
    X, Y, bounds = _data(10, 2, 5)
    two_outputs = SingleTaskGP(X, torch.cat([Y, -Y], -1), input_transform=Normalize(2, bounds=bounds), outcome_transform=Standardize(2))
    matern = SingleTaskGP(X, Y, covar_module=ScaleKernel(MaternKernel()), outcome_transform=Standardize(1))
    fixed_noise = SingleTaskGP(X, Y, train_Yvar=torch.full_like(Y, 0.01), outcome_transform=Standardize(1))
    for model in (two_outputs, matern, fixed_noise):
        assert lean_mll_closure(_mll(model)) is None
    assert lean_mll_closure(_mll(SingleTaskGP(X, Y, outcome_transform=Standardize(1)))) is not None


def _loss(model) -> float:
    mll = _mll(model)
    with torch.no_grad():
        value = -float(mll(model(*model.train_inputs), model.train_targets))
    model.eval()
    return value


@pytest.mark.parametrize("n, d, seed", [(4, 1, 6), (12, 1, 7), (40, 1, 8), (10, 2, 9), (50, 2, 10)])
def test_analytic_fit_reaches_botorch_s_optimum(n, d, seed) -> None:
    X, Y, bounds = _data(n, d, seed)
    ours = paper_gp(X, Y, bounds)
    assert analytic_map_fit(_mll(ours))
    reference = fit_model(paper_gp(X, Y, bounds), lean=False)
    # The same objective and optimiser: BoTorch's optimum, or a point at least as good.
    assert _loss(ours) <= _loss(reference) + 1e-7
    for (name, a), (_, b) in zip(ours.named_parameters(), reference.named_parameters()):
        assert torch.allclose(a, b, rtol=1e-3, atol=1e-4), name
    assert not ours.training  # left in eval mode, as fit_gpytorch_mll leaves it


def test_analytic_fit_declines_what_it_does_not_cover() -> None:
    X, Y, bounds = _data(10, 2, 11)
    matern = SingleTaskGP(X, Y, covar_module=ScaleKernel(MaternKernel()), outcome_transform=Standardize(1))
    before = {k: v.detach().clone() for k, v in matern.named_parameters()}
    assert not analytic_map_fit(_mll(matern))
    assert all(torch.equal(v, before[k]) for k, v in matern.named_parameters())
    # BoTorch's default SingleTaskGP (softplus-free bounds, LogNormal priors) is covered.
    assert analytic_map_fit(_mll(SingleTaskGP(X, Y, outcome_transform=Standardize(1))))


def test_analytic_fit_covers_a_linear_prior_mean() -> None:
    torch.manual_seed(0)  # LinearMean draws its initial weights at random
    X, Y, bounds = _data(15, 2, 12)
    Y = Y + 0.05 * X.sum(-1, keepdim=True)
    ours = paper_gp(X, Y, bounds, mean_module=LinearMean(2))
    reference = paper_gp(X, Y, bounds, mean_module=LinearMean(2))
    reference.load_state_dict(ours.state_dict())  # the same start for both fits
    assert analytic_map_fit(_mll(ours))
    fit_gpytorch_mll(_mll(reference))
    reference.eval()
    assert abs(_loss(ours) - _loss(reference)) < 1e-6
    # The likelihood is nearly flat along the linear mean's weights (the kernel absorbs part of
    # a linear trend), so the two optimisers may stop a few 1e-4 apart along that valley; what
    # the fit is for, the posterior, must agree.
    test_X = torch.rand(50, 2, generator=torch.Generator().manual_seed(1), dtype=torch.double) * 30 - 15
    with torch.no_grad():
        a, b = ours.posterior(test_X), reference.posterior(test_X)
    scale = float(Y.std())
    assert torch.allclose(a.mean, b.mean, atol=1e-3 * scale)
    assert torch.allclose(a.variance.sqrt(), b.variance.sqrt(), atol=1e-3 * scale)
    # The lean closure itself stays with the constant mean it was checked against.
    assert lean_mll_closure(_mll(paper_gp(X, Y, bounds, mean_module=LinearMean(2)))) is None
