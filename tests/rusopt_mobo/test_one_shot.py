"""Tests of rusopt_mobo/one_shot.py: one-shot (knowledge-gradient) plug-ins in the loops."""

import sys

import numpy as np
import pytest
import torch
from botorch.acquisition import qKnowledgeGradient
from botorch.acquisition.acquisition import OneShotAcquisitionFunction
from botorch.optim import optimize_acqf
from botorch.sampling import SobolQMCNormalSampler

from rusopt_mobo import (
    AcquisitionError,
    PluginError,
    SearchSpace,
    build_acquisition,
    fit_model,
    maximize_acquisition,
    paper_gp,
    register_acquisition,
    run_bo,
)
from rusopt_mobo.acquisition import checked_acquisition
from rusopt_mobo.one_shot import (
    ONE_SHOT_RAW_SAMPLES,
    ONE_SHOT_RESTARTS,
    augmented_batch,
    augmented_q,
    is_one_shot,
    maximize_one_shot,
)
from rusopt_mobo.prior_guided import PriorGuidance
from rusopt_mobo.priors import fit_gaussian_prior

BOUNDS_1D = torch.tensor([[-15.0], [15.0]], dtype=torch.double)
FANTASIES = 8


def kg(model, train_X, train_Y, bounds):
    return qKnowledgeGradient(
        model, sampler=SobolQMCNormalSampler(torch.Size([FANTASIES])), num_fantasies=FANTASIES
    )


@pytest.fixture(scope="module")
def fitted():
    X = torch.linspace(-12, 12, 6, dtype=torch.double).unsqueeze(-1)
    Y = -((X - 4.2) ** 2) / 10
    return fit_model(paper_gp(X, Y, BOUNDS_1D)), X, Y


@pytest.fixture
def kg_plugin(plugin_names):
    plugin_names.append("test_kg")
    register_acquisition("test_kg", kg)
    return "test_kg"


def test_augmented_batch_repeats_the_candidate_for_the_fantasies(fitted, kg_plugin):
    model, X, Y = fitted
    acqf = build_acquisition(kg_plugin, model, X, Y, BOUNDS_1D)
    candidates = torch.tensor([[[1.0]], [[-3.0]]], dtype=torch.double)
    batch = augmented_batch(acqf, candidates)
    assert batch.shape == (2, 1 + FANTASIES, 1)
    assert torch.equal(batch, candidates.expand(2, 1 + FANTASIES, 1))
    assert augmented_batch(object(), candidates) is candidates  # not one-shot: as it was


def test_checked_plugin_stays_one_shot_and_is_maximised_as_botorch_would(fitted, kg_plugin):
    # The loops' checking wrapper must not change the answer: the same candidate as
    # optimize_acqf on the bare qKG with BoTorch's own (KG-specific) initial conditions.
    model, X, Y = fitted
    acqf = build_acquisition(kg_plugin, model, X, Y, BOUNDS_1D)
    checked = checked_acquisition(acqf, kg_plugin)
    assert checked is not acqf and is_one_shot(checked)
    state = torch.get_rng_state()
    x = maximize_acquisition(checked, BOUNDS_1D, seed=3)
    assert torch.equal(torch.get_rng_state(), state)  # the caller's generator is left alone
    with torch.random.fork_rng():
        torch.manual_seed(3)
        reference, _ = optimize_acqf(
            acqf, BOUNDS_1D, q=1, num_restarts=ONE_SHOT_RESTARTS, raw_samples=ONE_SHOT_RAW_SAMPLES,
            retry_on_optimization_warning=False,
        )
    assert x.shape == (1,) and -15.0 <= float(x) <= 15.0
    # BoTorch's generic starts instead of its KG ones moved this candidate by 1e-4 deg.
    assert torch.allclose(x, reference.reshape(1), rtol=0.0, atol=1e-6)
    assert torch.equal(maximize_one_shot(checked, BOUNDS_1D, seed=3, base=acqf), x)  # same seed, same point


@pytest.mark.slow  # one-shot qKG maximised each iteration: 17 s (session 20, a slow spell)
def test_run_bo_with_knowledge_gradient_finds_the_maximum(kg_plugin):
    torch.set_num_threads(1)
    calls = []

    def objective(x_deg):
        calls.append(float(x_deg[0]))
        return float(-((x_deg[0] - 6.0) ** 2) / 50)

    space = SearchSpace("in-plane", (-15.0, 15.0))
    result = run_bo(objective, space, budget=8, acquisition=kg_plugin, recommend="posterior", seed=0)
    assert len(calls) == 8
    assert abs(float(result.x_deg[0]) - 6.0) < 1.0
    again = run_bo(lambda x: float(-((x[0] - 6.0) ** 2) / 50), space, budget=8,
                   acquisition=kg_plugin, recommend="posterior", seed=0)
    assert torch.equal(again.train_X, result.train_X)


def test_a_prior_with_a_one_shot_acquisition_is_refused_before_the_first_reading(kg_plugin):
    space = SearchSpace("in-plane", (-15.0, 15.0))
    prior = PriorGuidance(fit_gaussian_prior(torch.tensor([[4.0], [5.0]], dtype=torch.double), space.bounds_deg))
    calls = []
    with pytest.raises(AcquisitionError, match="qKnowledgeGradient is a one-shot acquisition") as info:
        run_bo(lambda x: calls.append(x) or 0.0, space, budget=6, acquisition=kg_plugin, prior=prior)
    assert calls == [] and "\n" not in str(info.value)


def test_a_one_shot_plugin_that_fails_in_its_maximisation_is_a_plugin_error(fitted, plugin_names):
    class _Fails(qKnowledgeGradient):
        def forward(self, X):
            if X.shape[0] > 2:  # the contract's probe passes; the maximiser's raw samples do not
                raise RuntimeError("fantasy model diverged")
            return super().forward(X)

    plugin_names.append("fails_kg")
    register_acquisition("fails_kg", lambda model, X, Y, bounds: _Fails(model, num_fantasies=4))
    model, X, Y = fitted
    acqf = checked_acquisition(build_acquisition("fails_kg", model, X, Y, BOUNDS_1D), "fails_kg")
    with pytest.raises(PluginError, match="'fails_kg'.*fantasy model diverged") as info:
        maximize_acquisition(acqf, BOUNDS_1D, seed=0)
    assert "\n" not in str(info.value)


def test_a_plugin_that_exits_in_its_maximisation_is_a_plugin_error(fitted, plugin_names):
    # sys.exit(0) from a plug-in's forward must not end a study as a success.
    class _Exits(qKnowledgeGradient):
        def forward(self, X):
            if X.shape[0] > 2:
                sys.exit(0)
            return super().forward(X)

    plugin_names.append("exits_kg")
    register_acquisition("exits_kg", lambda model, X, Y, bounds: _Exits(model, num_fantasies=4))
    model, X, Y = fitted
    acqf = checked_acquisition(build_acquisition("exits_kg", model, X, Y, BOUNDS_1D), "exits_kg")
    with pytest.raises(PluginError, match="'exits_kg' could not be maximised: SystemExit: 0$"):
        maximize_acquisition(acqf, BOUNDS_1D, seed=0)


class _MeanOfFantasyMeans(OneShotAcquisitionFunction):
    """A one-shot acquisition of another kind: the posterior mean at the candidate plus a small
    reward for fantasy points that are far from it (so the fantasy points matter)."""

    def get_augmented_q_batch_size(self, q):
        return q + 3

    def extract_candidates(self, X_full):
        return X_full[..., :1, :]

    def forward(self, X):
        mean = self.model.posterior(X[..., :1, :]).mean.reshape(X.shape[:-2])
        spread = (X[..., 1:, :] - X[..., :1, :]).pow(2).sum((-1, -2))
        return mean + 1e-4 * spread


def test_another_one_shot_plugin_gets_starts_on_its_augmented_batch(fitted, plugin_names):
    # BoTorch's generic starts take q = 1 and would hand it b x 1 x d batches; they get q_aug.
    plugin_names.append("fantasy_means")
    register_acquisition("fantasy_means", lambda model, X, Y, bounds: _MeanOfFantasyMeans(model))
    model, X, Y = fitted
    acqf = checked_acquisition(build_acquisition("fantasy_means", model, X, Y, BOUNDS_1D), "fantasy_means")
    x = maximize_acquisition(acqf, BOUNDS_1D, seed=0)
    assert x.shape == (1,)
    assert abs(float(x) - 4.2) < 0.5  # the posterior mean's maximum (data: -(x - 4.2)^2 / 10)


class _SizedBy(_MeanOfFantasyMeans):
    """A one-shot plug-in whose augmented batch size comes as another integer type."""

    def __init__(self, model, size):
        super().__init__(model)
        self.size = size

    def get_augmented_q_batch_size(self, q):
        return self.size


@pytest.mark.parametrize("size", [4, np.int64(4), torch.tensor(4)])
def test_an_integer_scalar_of_any_kind_is_an_augmented_size(fitted, size):
    model, _, _ = fitted
    q_aug = augmented_q(_SizedBy(model, size))
    assert q_aug == 4 and type(q_aug) is int
    assert augmented_batch(_SizedBy(model, size), torch.zeros(2, 1, 1)).shape == (2, 4, 1)
