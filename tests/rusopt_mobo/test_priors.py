"""Tests of rusopt_mobo/priors.py: truncated Gaussian-mixture priors fitted from demonstrations."""

import math
import re

import numpy as np
import pytest
import torch

from rusopt_mobo import SearchSpace
from rusopt_mobo.demonstrations import Demonstration
from rusopt_mobo.errors import InvalidArgumentError
from rusopt_mobo.priors import (
    TruncatedGaussianMixturePrior,
    fit_gaussian_prior,
    fit_kde_prior,
    fit_prior,
)

SPACE_2D = SearchSpace("both", (-15.0, 15.0))
SPACE_1D = SearchSpace("in-plane", (-10.0, 20.0))
B2 = SPACE_2D.bounds_deg


def grid_2d(n=601):
    axis = torch.linspace(-15.0, 15.0, n, dtype=torch.double)
    return torch.cartesian_prod(axis, axis), (30.0 / (n - 1)) ** 2


def integral_2d(prior, n=601):
    # Trapezoid rule on the box.
    X, cell = grid_2d(n)
    p = prior.prob(X).reshape(n, n)
    w = torch.ones(n, dtype=torch.double)
    w[0] = w[-1] = 0.5
    return float((w[:, None] * w[None, :] * p).sum() * cell)


def test_gaussian_fit_is_the_weighted_mean_and_covariance():
    x = torch.tensor([[1.0, 2.0], [4.0, -1.0], [2.0, 5.0], [-3.0, 0.0]], dtype=torch.double)
    w = torch.tensor([1.0, 2.0, 1.0, 0.5], dtype=torch.double)
    prior = fit_gaussian_prior(x, B2, weights=w, min_sd_deg=0.1)
    expected_cov = np.cov(x.numpy().T, aweights=w.numpy(), ddof=1)
    assert torch.allclose(prior.means_deg[0], (w[:, None] * x).sum(0) / w.sum())
    assert np.allclose(prior.covariances_deg2[0].numpy(), expected_cov)


def test_gaussian_floor_makes_one_demonstration_isotropic():
    prior = fit_gaussian_prior(torch.tensor([[3.0, -4.0]]), B2, min_sd_deg=2.0)
    assert torch.allclose(prior.covariances_deg2[0], 4.0 * torch.eye(2, dtype=torch.double))


@pytest.mark.parametrize(
    "make",
    [
        lambda: fit_gaussian_prior(torch.tensor([[13.0, 3.0], [14.5, 5.0], [12.0, 1.0]]), B2),
        lambda: fit_gaussian_prior(
            torch.tensor([[1.0, 1.0], [2.0, 2.2], [3.0, 2.9], [4.0, 4.1]]), B2, min_sd_deg=0.3,
            uniform_weight=0.0,
        ),
        lambda: fit_kde_prior(torch.tensor([[14.0, 3.0], [-12.0, 5.0], [13.0, 2.0]]), B2),
    ],
    ids=["gaussian-at-the-edge", "gaussian-correlated", "kde"],
)
def test_density_integrates_to_one_over_the_box(make):
    assert integral_2d(make()) == pytest.approx(1.0, abs=2e-3)


def test_one_dimensional_prior_integrates_to_one_and_is_zero_outside():
    demos = [Demonstration("s", "r", 19.0, 0.0), Demonstration("s", "r", 17.0, 40.0)]
    prior = fit_prior(demos, SPACE_1D, "gaussian", min_sd_deg=2.0, uniform_weight=0.1)
    x = torch.linspace(-10.0, 20.0, 30001, dtype=torch.double).unsqueeze(-1)
    assert float(torch.trapezoid(prior.prob(x), x.squeeze(-1))) == pytest.approx(1.0, abs=1e-6)
    outside = torch.tensor([[-10.01], [20.01]], dtype=torch.double)
    assert torch.equal(prior.log_prob(outside), torch.full((2,), -math.inf, dtype=torch.double))


def test_uniform_share_bounds_the_density_below():
    prior = fit_gaussian_prior(torch.tensor([[10.0, 10.0]]), B2, min_sd_deg=0.5, uniform_weight=0.1)
    far = torch.tensor([[-15.0, -15.0]], dtype=torch.double)
    assert float(prior.prob(far)) == pytest.approx(0.1 / 900.0, rel=1e-9)
    no_share = fit_gaussian_prior(torch.tensor([[10.0, 10.0]]), B2, min_sd_deg=0.5, uniform_weight=0.0)
    assert float(no_share.prob(far)) < 1e-100


def test_forward_is_the_log_density_in_botorchs_prior_module_shape():
    prior = fit_gaussian_prior(torch.tensor([[1.0, 2.0]]), B2)
    X = torch.rand(7, 3, 2, dtype=torch.double) * 30 - 15
    out = prior(X)
    assert out.shape == (7, 3)
    assert torch.allclose(out, prior.prob(X).log())


def test_kde_keeps_two_modes_where_the_gaussian_averages_them():
    x = torch.tensor([[-8.0, 0.0], [-7.5, 0.5], [8.0, 0.0], [7.5, -0.5]], dtype=torch.double)
    kde = fit_kde_prior(x, B2, bandwidth_deg=1.5)
    gauss = fit_gaussian_prior(x, B2)
    modes = torch.tensor([[-7.75, 0.25], [7.75, -0.25]], dtype=torch.double)
    middle = torch.tensor([[0.0, 0.0]], dtype=torch.double)
    assert bool((kde.log_prob(modes) > kde.log_prob(middle) + 5).all())
    assert bool((gauss.log_prob(middle) > gauss.log_prob(modes)).all())


def test_quality_weights_pull_the_prior():
    demos = [Demonstration("s", "r", -5.0, 0.0, None, 1.0), Demonstration("s", "r", 5.0, 0.0, None, 0.25)]
    prior = fit_prior(demos, SPACE_2D, "gaussian")
    assert float(prior.means_deg[0, 0]) == pytest.approx(-3.0)
    kde = fit_prior(demos, SPACE_2D, "kde", bandwidth_deg=1.0)
    assert torch.allclose(kde.weights, torch.tensor([0.8, 0.2], dtype=torch.double))


def test_samples_lie_in_the_box_follow_the_density_and_repeat_for_a_seed():
    prior = fit_gaussian_prior(torch.tensor([[13.0, -2.0]]), B2, min_sd_deg=3.0)
    s = prior.sample(4000, seed=3)
    assert s.shape == (4000, 2)
    assert bool(((s >= -15) & (s <= 15)).all())
    assert torch.equal(s, prior.sample(4000, seed=3))
    assert not torch.equal(s, prior.sample(4000, seed=4))
    X, cell = grid_2d(301)
    p = prior.prob(X)
    mean = (p[:, None] * X).sum(0) / p.sum()  # the truncated mean, below 13 deg
    assert float(mean[0]) < 12.5
    assert torch.allclose(s.mean(0), mean, atol=0.15)


def test_bad_arguments_are_refused():
    with pytest.raises(InvalidArgumentError, match="positive definite"):
        TruncatedGaussianMixturePrior(torch.zeros(1, 2), torch.zeros(1, 2, 2), B2)
    with pytest.raises(InvalidArgumentError, match="uniform_weight"):
        fit_gaussian_prior(torch.zeros(1, 2), B2, uniform_weight=1.0)
    with pytest.raises(InvalidArgumentError, match="no mass inside"):
        TruncatedGaussianMixturePrior(
            torch.tensor([[200.0, 0.0]]), torch.eye(2).unsqueeze(0), B2, uniform_weight=0.0
        )
    with pytest.raises(InvalidArgumentError, match="x_deg must be n x 2"):
        fit_kde_prior(torch.zeros(3), B2)
    with pytest.raises(InvalidArgumentError, match="min_sd_deg"):
        fit_gaussian_prior(torch.zeros(1, 2), B2, min_sd_deg=0.0)
    with pytest.raises(InvalidArgumentError, match="min_sd_deg must be a finite number > 0; got '1'"):
        fit_gaussian_prior(torch.zeros(1, 2), B2, min_sd_deg="1")  # float() would take it
    demos = [Demonstration("s", "r", 0.0, 0.0)]
    with pytest.raises(InvalidArgumentError, match="unknown prior kind"):
        fit_prior(demos, SPACE_2D, "mixture")
    with pytest.raises(InvalidArgumentError, match="does not take option"):
        fit_prior(demos, SPACE_2D, "gaussian", bandwidth_deg=1.0)


def test_bad_weights_floors_and_draw_counts_are_named():
    b = SPACE_2D.bounds_deg
    x = torch.tensor([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    with pytest.raises(InvalidArgumentError, match=r"weights must be 3 finite numbers >= 0.*nan"):
        fit_gaussian_prior(x, b, weights=torch.tensor([math.nan, 1.0, 1.0]))
    # Collinear points with a vanishing floor: the floor is named, not a covariance never passed.
    with pytest.raises(InvalidArgumentError, match="min_sd_deg=1e-09 is too small"):
        fit_gaussian_prior(x, b, min_sd_deg=1e-9)
    # A floor far wider than the box: its mass there underflowed (1e10) or its square overflowed
    # (1e308, an OverflowError); refused by name at 10 box widths, and 10 widths still fit.
    for name, fit in (("min_sd_deg", fit_gaussian_prior), ("min_bandwidth_deg", fit_kde_prior), ("bandwidth_deg", fit_kde_prior)):
        for too_wide in (300.001, 1e10, 1e308):
            with pytest.raises(InvalidArgumentError, match=re.escape(f"{name}={too_wide:g}") + r" is too large: at most 10 times the search box's widest side \(300 deg here\)"):
                fit(x, b, **{name: too_wide})
        wide = fit(x, b, **{name: 300.0})
        density = wide.log_prob(torch.tensor([[-15.0, -15.0], [15.0, 15.0]])).exp()
        assert float(density.max() / density.min()) < 1.01  # flat over the box, as the docstring says
    prior = fit_gaussian_prior(x, b)
    with pytest.raises(InvalidArgumentError, match="n must be an integer >= 0; got -1"):
        prior.sample(-1, 0)
    with pytest.raises(InvalidArgumentError, match="seed must be an integer"):
        prior.sample(2, 2**70)


@pytest.mark.parametrize("weight", [None, "0.5", True])
def test_a_uniform_weight_is_a_real_number(weight):
    # None was a TypeError and the string "0.5" was taken as 0.5.
    with pytest.raises(InvalidArgumentError, match=r"uniform_weight must be in \[0, 1\)"):
        fit_gaussian_prior(torch.tensor([[1.0, 2.0]]), B2, uniform_weight=weight)


def test_a_prior_kind_that_is_not_a_string_is_an_unknown_kind():
    with pytest.raises(InvalidArgumentError, match=r"unknown prior kind \['kde'\]"):  # "unhashable"
        fit_prior([Demonstration("s", "r", 0.0, 0.0)], SPACE_2D, kind=["kde"])
