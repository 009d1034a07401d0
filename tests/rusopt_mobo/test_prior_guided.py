"""Tests of rusopt_mobo/prior_guided.py: piBO through BoTorch's PriorGuidedAcquisitionFunction,
the prior-informed initial design, and the ``prior=`` hook of run_bo."""

import math

import pytest
import torch
from botorch.acquisition import ExpectedImprovement, LogExpectedImprovement, UpperConfidenceBound
from botorch.acquisition.multi_objective.logei import qLogNoisyExpectedHypervolumeImprovement
from botorch.acquisition.multi_objective.parego import qLogNParEGO
from botorch.models import ModelListGP
from botorch.sampling import SobolQMCNormalSampler

from rusopt_mobo import InvalidArgumentError, SearchSpace, run_bo
from rusopt_mobo.errors import AcquisitionError
from rusopt_mobo.models import fit_model, paper_gp
from rusopt_mobo.prior_guided import PriorGuidance, is_log_acquisition
from rusopt_mobo.priors import fit_gaussian_prior

SPACE = SearchSpace("both", (-15.0, 15.0))
OPT = torch.tensor([6.0, -8.0], dtype=torch.double)


def quadratic(x_deg):
    return -float(((x_deg - OPT) ** 2).sum()) / 50.0


def prior_at(mean, sd=1.5, space=SPACE):
    return fit_gaussian_prior(torch.tensor([mean], dtype=torch.double), space.bounds_deg, min_sd_deg=sd)


def fitted_gp(seed=0, outcomes=1):
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(8, 2, generator=g, dtype=torch.double) * 30 - 15
    models = []
    for k in range(outcomes):
        Y = torch.tensor([[quadratic(x) - 0.3 * k * float(x[0])] for x in X], dtype=torch.double)
        models.append(fit_model(paper_gp(X, Y, SPACE.bounds_deg)))
    return X, models


def points(n=6, seed=1):
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(n, 1, 2, generator=g, dtype=torch.double) * 30 - 15)


def test_logei_is_weighted_in_log_space_with_exponent_beta_over_n():
    X_train, (model,) = fitted_gp()
    prior = prior_at([5.0, -7.0])
    guidance = PriorGuidance(prior, beta=6.0)
    base = LogExpectedImprovement(model, best_f=model.train_targets.max())
    guided = guidance.guide(base, n=4)
    X = points()
    assert is_log_acquisition(base)
    expected = base(X) + 1.5 * prior.log_prob(X).squeeze(-1)
    assert torch.allclose(guided(X), expected)
    # Recomputed per iteration: the exponent decays as 1/n.
    later = guidance.guide(base, n=12)
    assert torch.allclose(later(X), base(X) + 0.5 * prior.log_prob(X).squeeze(-1))


@pytest.mark.filterwarnings("ignore::botorch.exceptions.warnings.NumericsWarning")
def test_ei_is_weighted_by_the_density_to_the_power_beta_over_n():
    _, (model,) = fitted_gp()
    prior = prior_at([5.0, -7.0])
    base = ExpectedImprovement(model, best_f=0.0)
    guided = PriorGuidance(prior, beta=3.0).guide(base, n=2)
    X = points()
    assert torch.allclose(guided(X), base(X) * prior.prob(X).squeeze(-1) ** 1.5)


def test_an_unknown_acquisition_is_evaluated_once_per_call_and_weighted_like_ei():
    from botorch.acquisition import AcquisitionFunction
    from botorch.utils.transforms import t_batch_mode_transform

    _, (model,) = fitted_gp()
    ei = ExpectedImprovement(model, best_f=model.train_targets.max())

    class CountingEI(AcquisitionFunction):
        calls = 0

        @t_batch_mode_transform(expected_q=1)
        def forward(self, X):
            CountingEI.calls += 1
            return ei(X)

    prior = prior_at([5.0, -7.0])
    guided = PriorGuidance(prior, beta=3.0).guide(CountingEI(model), n=2)
    X = points()
    values = guided(X)
    assert CountingEI.calls == 1
    assert torch.allclose(values, ei(X) * prior.prob(X).squeeze(-1) ** 1.5)


def test_entropy_searches_dipping_below_zero_are_read_as_zero():
    from botorch.acquisition.max_value_entropy_search import qLowerBoundMaxValueEntropy

    X_train, (model,) = fitted_gp()

    class Dipping(qLowerBoundMaxValueEntropy):  # a noisy estimate a little below 0 at some points
        def forward(self, X):
            return super().forward(X) * 0.0 + torch.linspace(-0.03, 0.05, X.shape[0], dtype=X.dtype)

    prior = prior_at([5.0, -7.0])
    X = points()
    acqf = Dipping(model, candidate_set=X_train)
    values = PriorGuidance(prior, beta=3.0).guide(acqf, n=2)(X)
    raw = torch.linspace(-0.03, 0.05, X.shape[0], dtype=X.dtype)
    assert torch.allclose(values, raw.clamp_min(0.0) * prior.prob(X).squeeze(-1) ** 1.5)
    assert bool((values[raw < 0] == 0).all())


def test_signed_acquisitions_are_refused():
    _, (model,) = fitted_gp()
    with pytest.raises(AcquisitionError, match="UpperConfidenceBound is signed"):
        PriorGuidance(prior_at([0.0, 0.0])).guide(UpperConfidenceBound(model, beta=2.0), n=3)


def test_multi_objective_acquisitions_are_guided_in_log_space():
    X_train, models = fitted_gp(outcomes=2)
    model = ModelListGP(*models)
    prior = prior_at([5.0, -7.0])
    guidance = PriorGuidance(prior, beta=4.0)
    sampler = lambda: SobolQMCNormalSampler(torch.Size([64]), seed=0)  # noqa: E731
    X = points()
    nehvi = qLogNoisyExpectedHypervolumeImprovement(
        model, ref_point=[-10.0, -10.0], X_baseline=X_train, sampler=sampler(), prune_baseline=False
    )
    guided = guidance.guide(nehvi, n=8)
    assert torch.allclose(guided(X), nehvi(X) + 0.5 * prior.log_prob(X).squeeze(-1))
    parego = qLogNParEGO(model, X_baseline=X_train, sampler=sampler(), prune_baseline=False)
    guided = guidance.guide(parego, n=8)
    values = guided(X)  # the sample-reducing path: the prior enters before the reductions
    assert values.shape == (6,) and bool(torch.isfinite(values).all())
    with torch.no_grad():
        assert torch.allclose(values, parego(X) + 0.5 * prior.log_prob(X).squeeze(-1), atol=1e-6)


def test_initial_design_draws_the_prior_share_first():
    prior = prior_at([5.0, -7.0], sd=0.5)
    design = PriorGuidance(prior, init_fraction=0.4).initial_design(SPACE, 5, seed=7)
    assert design.shape == (5, 2)
    assert torch.equal(design[:2], prior.sample(2, 7))
    assert torch.equal(design[2:], SPACE.sample_uniform(3, 8))
    full = PriorGuidance(prior).initial_design(SPACE, 5, seed=7)
    assert torch.equal(full, prior.sample(5, 7))
    assert PriorGuidance(prior, init_fraction=0.0).initial_design(SPACE, 3, 1).shape == (3, 2)


def test_bad_guidance_is_refused():
    prior = prior_at([0.0, 0.0])
    with pytest.raises(InvalidArgumentError, match="beta"):
        PriorGuidance(prior, beta=0.0)
    with pytest.raises(InvalidArgumentError, match="init_fraction"):
        PriorGuidance(prior, init_fraction=1.5)
    # float() would take these; a number should be given as one.
    with pytest.raises(InvalidArgumentError, match=r"beta must be a finite number > 0; got '2'"):
        PriorGuidance(prior, beta="2")
    with pytest.raises(InvalidArgumentError, match="init_fraction"):
        PriorGuidance(prior, init_fraction="0.5")
    with pytest.raises(InvalidArgumentError, match="TruncatedGaussianMixturePrior"):
        PriorGuidance("prior")
    with pytest.raises(InvalidArgumentError, match="n must be >= 1"):
        PriorGuidance(prior).exponent(0)
    other = SearchSpace("both", (-10.0, 10.0))
    with pytest.raises(InvalidArgumentError, match="differ from the search space"):
        run_bo(quadratic, other, budget=3, prior=PriorGuidance(prior))
    with pytest.raises(InvalidArgumentError, match="prior must be a PriorGuidance"):
        run_bo(quadratic, SPACE, budget=3, prior=prior)


def errors_by_evaluation(result):
    return [float((e.x_deg - OPT).norm()) for e in result.history]


def run(prior, seed, budget):
    guidance = None if prior is None else PriorGuidance(prior, beta=10.0)
    return run_bo(
        quadratic, SPACE, budget=budget, n_init=5, acquisition="logei", recommend="posterior",
        seed=seed, prior=guidance,
    )


def test_run_bo_starts_from_the_prior_and_repeats_for_a_seed():
    prior = prior_at([6.5, -7.0])
    result = run(prior, 3, 7)
    assert torch.equal(torch.stack([e.x_deg for e in result.history[:5]]), prior.sample(5, 3))
    assert [e.x_deg.tolist() for e in run(prior, 3, 7).history] == [
        e.x_deg.tolist() for e in result.history
    ]


def test_a_good_prior_finds_the_optimum_sooner_and_a_wrong_one_still_finds_it():
    # Two seeds; evaluations until a pose within 1 deg of the optimum is evaluated.
    def first_within(errors, tol=1.0):
        return next((i + 1 for i, e in enumerate(errors) if e < tol), math.inf)

    good, none, wrong = [], [], []
    for seed in range(2):
        good.append(first_within(errors_by_evaluation(run(prior_at([6.5, -7.0]), seed, 10))))
        none.append(first_within(errors_by_evaluation(run(None, seed, 10))))
        # 20 deg off, confident: the decay (beta / n) lets the data win within 18 evaluations.
        wrong_run = run(prior_at([-8.0, 6.0], sd=1.0), seed, 18)
        wrong.append(float((wrong_run.x_deg - OPT).norm()))
    assert sum(good) < sum(none), (good, none)
    assert max(wrong) < 1.0, wrong


def test_pending_points_stay_with_a_non_sample_reducing_base():
    X_train, models = fitted_gp(outcomes=2)
    model = ModelListGP(*models)
    prior = prior_at([5.0, -7.0])
    nehvi = qLogNoisyExpectedHypervolumeImprovement(
        model, ref_point=[-10.0, -10.0], X_baseline=X_train,
        sampler=SobolQMCNormalSampler(torch.Size([64]), seed=0), prune_baseline=False,
    )
    nehvi.set_X_pending(torch.tensor([[5.0, -7.0]], dtype=torch.double))
    guided = PriorGuidance(prior, beta=4.0).guide(nehvi, n=8)
    assert nehvi.X_pending is not None and guided.X_pending is None
    X = points()
    assert torch.allclose(guided(X), nehvi(X) + 0.5 * prior.log_prob(X).squeeze(-1))


def test_run_mobo_takes_the_same_prior_hook():
    from rusopt_mobo.mobo import run_mobo

    def two_outcomes(x_deg):
        return {"a": quadratic(x_deg), "b": -float(((x_deg + OPT) ** 2).sum()) / 50.0}

    prior = prior_at([6.0, -8.0], sd=1.0)
    result = run_mobo(
        two_outcomes, SPACE, outcomes=["a", "b"], budget=8, n_init=4, q=2, grid_points=41, seed=2,
        prior=PriorGuidance(prior, beta=10.0),
    )
    assert torch.equal(torch.stack([e.x_deg for e in result.history[:4]]), prior.sample(4, 2))
    assert len(result.history) == 8
    # The prior (near a's optimum) pulls the first proposal there: beta / n = 2.5 at n = 4.
    assert float((result.history[4].x_deg - OPT).norm()) < 4.0


def test_a_checked_plugin_keeps_its_pending_points_under_the_prior():
    from botorch.acquisition.monte_carlo import SampleReducingMCAcquisitionFunction
    from botorch.acquisition.prior_guided import PriorGuidedAcquisitionFunction

    _, (model,) = fitted_gp()

    class PluginQEI(SampleReducingMCAcquisitionFunction):  # qEI written as a plug-in would be
        def __init__(self, model, best_f):
            super().__init__(model, sampler=SobolQMCNormalSampler(torch.Size([64]), seed=0))
            self.best_f = best_f

        def _sample_forward(self, obj):
            return (obj - self.best_f).clamp_min(0.0)

    prior = prior_at([5.0, -7.0])
    acqf = PluginQEI(model, model.train_targets.min())
    acqf.set_X_pending(torch.tensor([[5.0, -7.0]], dtype=torch.double))
    guided = PriorGuidance(prior, beta=3.0).guide(acqf, n=2)
    X = torch.tensor([[[5.0, -7.0]], [[-10.0, 10.0]]], dtype=torch.double)
    expected = PriorGuidedAcquisitionFunction.forward(guided, X)  # BoTorch's own weighting
    assert torch.allclose(guided(X), expected) and float(expected[1]) > 0.01
    assert guided(X[0]).shape == expected[:1].shape  # a q x d point, t-batched as BoTorch does
