"""Tests of rusopt_mobo/acquisition.py: registry, built-ins, plug-in contract, maximiser."""

import sys

import numpy as np
import pytest
import torch
from botorch.acquisition import (
    AcquisitionFunction,
    ExpectedImprovement,
    LogExpectedImprovement,
    PosteriorMean,
    UpperConfidenceBound,
)
from botorch.acquisition.acquisition import OneShotAcquisitionFunction
from botorch.models.deterministic import GenericDeterministicModel

import rusopt_mobo.acquisition as acquisition
from rusopt_mobo import (
    PAPER_XI,
    AcquisitionError,
    InvalidArgumentError,
    PluginError,
    available_acquisitions,
    build_acquisition,
    check_acquisition_options,
    fit_model,
    get_acquisition_factory,
    maximize_acquisition,
    paper_gp,
    register_acquisition,
    unregister_acquisition,
)
from rusopt_mobo.acquisition import checked_acquisition

BOUNDS_1D = torch.tensor([[-15.0], [15.0]], dtype=torch.double)
BOUNDS_2D = torch.tensor([[-15.0, -15.0], [15.0, 15.0]], dtype=torch.double)


@pytest.fixture(scope="module")
def fitted():
    X = torch.linspace(-12, 12, 7, dtype=torch.double).unsqueeze(-1)
    Y = -((X - 4.2) ** 2) / 10
    return fit_model(paper_gp(X, Y, BOUNDS_1D)), X, Y


def known(center):
    """PosteriorMean of a deterministic model: ``-||x - center||^2``, maximal at ``center``."""
    c = torch.as_tensor(center, dtype=torch.double)
    return PosteriorMean(
        GenericDeterministicModel(lambda X: -((X - c) ** 2).sum(-1, keepdim=True), num_outputs=1)
    )


# --- registry -------------------------------------------------------------------------------


def test_builtins_are_registered():
    assert {"paper_ei", "ei", "logei", "ucb"} <= set(available_acquisitions())
    assert available_acquisitions() == sorted(available_acquisitions())
    assert get_acquisition_factory("paper_ei") is acquisition.paper_ei


def test_duplicate_registration_is_refused(plugin_names):
    def mine(model, train_X, train_Y, bounds):
        return PosteriorMean(model)

    plugin_names.append("mine")
    register_acquisition("mine", mine)
    with pytest.raises(AcquisitionError, match="'mine' is already registered"):
        register_acquisition("mine", mine)
    with pytest.raises(AcquisitionError, match="'ei' is already registered"):
        register_acquisition("ei", mine)
    assert get_acquisition_factory("ei") is acquisition.ei  # the refusal changed nothing


def test_overwrite_and_decorator_form(plugin_names):
    plugin_names.append("pm")

    @register_acquisition("pm")
    def first(model, train_X, train_Y, bounds):
        return PosteriorMean(model)

    assert get_acquisition_factory("pm") is first
    assert callable(first)  # the decorator returns the factory itself

    def second(model, train_X, train_Y, bounds):
        return PosteriorMean(model)

    register_acquisition("pm", second, overwrite=True)
    assert get_acquisition_factory("pm") is second


def test_unknown_name_lists_the_registered_names():
    with pytest.raises(AcquisitionError, match=r"unknown acquisition 'qEI'; allowed: .*logei.*ucb"):
        get_acquisition_factory("qEI")
    with pytest.raises(AcquisitionError, match="unknown acquisition"):
        unregister_acquisition("qEI")


@pytest.mark.parametrize(
    "name, factory",
    [
        ("", lambda *a: None),
        (3, lambda *a: None),
        ("x", 42),
        # Not one word: it would break the one-line "allowed: a, b" lists, or read as a flag.
        ("my acq", lambda *a: None),
        ("two\nlines", lambda *a: None),
        ("a,b", lambda *a: None),
        ("  ", lambda *a: None),
        ("--x", lambda *a: None),
    ],
)
def test_bad_registrations(name, factory):
    with pytest.raises(AcquisitionError):
        register_acquisition(name, factory)
    assert not {"x", "my acq", "two\nlines", "a,b", "  ", "--x"} & set(available_acquisitions())


def test_names_of_one_word_with_punctuation_or_accents_register(plugin_names):
    for name in ("team/ucb-0.5", "ucb_β"):
        plugin_names.append(name)
        register_acquisition(name, lambda *a: None)
        assert name in available_acquisitions()


# --- built-ins ------------------------------------------------------------------------------


def test_paper_ei_folds_xi_into_best_f(fitted):
    model, X, Y = fitted
    acqf = build_acquisition("paper_ei", model, X, Y, BOUNDS_1D)
    assert type(acqf) is ExpectedImprovement
    assert PAPER_XI == 0.45
    assert float(acqf.best_f) == pytest.approx(float(Y.max()) + 0.45)
    custom = build_acquisition("paper_ei", model, X, Y, BOUNDS_1D, xi=0.1)
    assert float(custom.best_f) == pytest.approx(float(Y.max()) + 0.1)


def test_paper_ei_is_eq7(fitted):
    # (mu - F+ - xi) Phi(Z) + sigma phi(Z), Z = (mu - F+ - xi) / sigma, by hand.
    model, X, Y = fitted
    x = torch.tensor([[[1.3]], [[9.0]]], dtype=torch.double)
    with torch.no_grad():
        post = model.posterior(x)
        mu, sigma = post.mean.reshape(-1), post.variance.sqrt().reshape(-1)
        value = build_acquisition("paper_ei", model, X, Y, BOUNDS_1D)(x)
    normal = torch.distributions.Normal(0.0, 1.0)
    u = mu - Y.max() - 0.45
    z = u / sigma
    expected = u * normal.cdf(z) + sigma * normal.log_prob(z).exp()
    assert torch.allclose(value, expected, rtol=1e-6)


def test_other_builtins(fitted):
    model, X, Y = fitted
    ei = build_acquisition("ei", model, X, Y, BOUNDS_1D)
    assert type(ei) is ExpectedImprovement and float(ei.best_f) == float(Y.max())
    logei = build_acquisition("logei", model, X, Y, BOUNDS_1D)
    assert type(logei) is LogExpectedImprovement and float(logei.best_f) == float(Y.max())
    ucb = build_acquisition("ucb", model, X, Y, BOUNDS_1D)
    assert type(ucb) is UpperConfidenceBound and float(ucb.beta) == 2.0
    assert float(build_acquisition("ucb", model, X, Y, BOUNDS_1D, beta=0.5).beta) == 0.5


def test_builtin_options_are_checked(fitted):
    model, X, Y = fitted
    with pytest.raises(AcquisitionError, match="'ei' does not take option"):
        build_acquisition("ei", model, X, Y, BOUNDS_1D, xi=0.1)
    with pytest.raises(AcquisitionError, match="beta of acquisition 'ucb'.*>= 0"):
        build_acquisition("ucb", model, X, Y, BOUNDS_1D, beta=-1.0)
    with pytest.raises(AcquisitionError, match="xi"):
        build_acquisition("paper_ei", model, X, Y, BOUNDS_1D, xi=float("nan"))
    with pytest.raises(AcquisitionError, match="'logei' does not take option.*beta"):
        check_acquisition_options("logei", {"beta": 1.0})
    # float() takes these; they ran as beta 2 and xi 1.
    with pytest.raises(AcquisitionError, match=r"beta of acquisition 'ucb' must be a finite number >= 0.0; got '2'"):
        build_acquisition("ucb", model, X, Y, BOUNDS_1D, beta="2")
    with pytest.raises(AcquisitionError, match=r"xi of acquisition 'paper_ei' must be a finite number; got True"):
        build_acquisition("paper_ei", model, X, Y, BOUNDS_1D, xi=True)
    # numpy and 0-d torch numbers are numbers.
    build_acquisition("ucb", model, X, Y, BOUNDS_1D, beta=np.float32(2.0))
    build_acquisition("paper_ei", model, X, Y, BOUNDS_1D, xi=torch.tensor(0.45))


def test_no_numerics_warning_for_the_deliberate_ei(fitted, recwarn):
    model, X, Y = fitted
    build_acquisition("paper_ei", model, X, Y, BOUNDS_1D)
    assert not [w for w in recwarn if "LogExpectedImprovement" in str(w.message)]


# --- plug-in contract -----------------------------------------------------------------------


class _WrongShape(AcquisitionFunction):
    def forward(self, X):
        return X.sum(-1)  # b x 1, not b


class _OneShotWrongShape(OneShotAcquisitionFunction):
    """A one-shot plug-in with 4 fantasies that forgets to reduce over its points."""

    def get_augmented_q_batch_size(self, q):
        return q + 4

    def extract_candidates(self, X_full):
        return X_full[..., :1, :]

    def forward(self, X):
        return X.sum(-1)  # b x q_aug, not b


class _OneShotBadAugmentedSize(_OneShotWrongShape):
    """A one-shot plug-in whose augmented batch size is not one (broken, or no fantasy point)."""

    def __init__(self, model, size):
        super().__init__(model)
        self.size = size

    def get_augmented_q_batch_size(self, q):
        if isinstance(self.size, Exception):
            raise self.size
        return self.size


class _OneShotViewsItsBatch(_OneShotWrongShape):
    """A one-shot plug-in that reshapes its batch with ``view``, as the optimiser's batches allow."""

    def forward(self, X):
        flat = X.view(-1, X.shape[-1])
        return flat.sum(-1).view(X.shape[:-1]).mean(-1)


class _Exits(AcquisitionFunction):
    def forward(self, X):
        sys.exit(3)


class _NonFinite(AcquisitionFunction):
    def forward(self, X):
        return torch.full(X.shape[:-2], float("nan"), dtype=X.dtype)


@pytest.mark.parametrize(
    "factory, fragment",
    [
        (lambda model, X, Y, bounds: "not an acquisition", r"'bad' returned str, not a botorch"),
        (lambda model, X, Y, bounds: _WrongShape(model), r"'bad' returned shape \(2, 1\).*\(2,\)"),
        (lambda model, X, Y, bounds: _NonFinite(model), r"'bad' returned non-finite"),
        (lambda model, X, Y, bounds: 1 / 0, r"'bad' failed: ZeroDivisionError: division by zero"),
        (lambda model, X, Y, bounds: sys.exit(0), r"'bad' failed: SystemExit: 0$"),
        (lambda model, X, Y, bounds: _Exits(model), r"'bad' failed on a 2 x 1 x d batch: SystemExit: 3$"),
        (lambda model, X, Y, bounds: _OneShotWrongShape(model), r"'bad' returned shape \(2, 5\) on a 2 x 5 x d batch"),
        (
            lambda model, X, Y, bounds: _OneShotBadAugmentedSize(model, RuntimeError("boom")),
            r"'bad': _OneShotBadAugmentedSize.get_augmented_q_batch_size\(1\) failed: RuntimeError: boom",
        ),
        (
            lambda model, X, Y, bounds: _OneShotBadAugmentedSize(model, -1),
            r"'bad': .*get_augmented_q_batch_size\(1\) returned -1; allowed: an integer above 1",
        ),
        (lambda model, X, Y, bounds: _OneShotBadAugmentedSize(model, 1), r"returned 1; allowed: an integer above 1"),
        (lambda model, X, Y, bounds: _OneShotBadAugmentedSize(model, 2.5), r"returned 2.5; allowed"),
        (lambda model, X, Y, bounds: _OneShotBadAugmentedSize(model, torch.tensor([3])), r"returned tensor\(\[3\]\); allowed"),
    ],
)
def test_broken_plugins_raise_plugin_error_naming_them(fitted, plugin_names, factory, fragment):
    model, X, Y = fitted
    plugin_names.append("bad")
    register_acquisition("bad", factory)
    with pytest.raises(PluginError, match=fragment) as info:
        build_acquisition("bad", model, X, Y, BOUNDS_1D)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, AcquisitionError)


def test_plugin_that_fails_when_evaluated(fitted, plugin_names):
    class _Raises(AcquisitionFunction):
        def forward(self, X):
            raise RuntimeError("boom\nsecond line")

    model, X, Y = fitted
    plugin_names.append("raises")
    register_acquisition("raises", lambda model, X, Y, bounds: _Raises(model))
    expected = "'raises' failed on a 2 x 1 x d batch: RuntimeError: boom second line"
    with pytest.raises(PluginError, match=expected):
        build_acquisition("raises", model, X, Y, BOUNDS_1D)


def test_a_plugin_with_no_finite_value_on_the_whole_grid_is_refused(fitted, plugin_names):
    # Finite on the 2-point contract probe, NaN on every grid batch: the maximiser used to
    # return the seeded shuffle's first point, a proposal the plug-in never ranked.
    class _NaNOnGrids(AcquisitionFunction):
        def forward(self, X):
            if X.shape[0] <= 2:
                return X.sum((-1, -2))
            return torch.full(X.shape[:-2], float("nan"), dtype=X.dtype)

    model, X, Y = fitted
    plugin_names.append("nan_on_grids")
    register_acquisition("nan_on_grids", lambda model, X, Y, bounds: _NaNOnGrids(model))
    acqf = checked_acquisition(build_acquisition("nan_on_grids", model, X, Y, BOUNDS_1D), "nan_on_grids")  # as the loops do
    with pytest.raises(PluginError, match=r"'nan_on_grids' returned NaN or -inf at every one of the 1001 grid points"):
        maximize_acquisition(acqf, BOUNDS_1D, grid_points=1001)


@pytest.mark.parametrize(
    "factory, fragment",
    [
        (lambda model, X: None, r"'sig': its factory must take \(model, train_X, train_Y, bounds\) positionally; its signature is \(model, X\)"),
        (lambda model, X, Y, bounds, *, kappa: None, r"'sig': its factory cannot be called .* option\(s\) none: missing a required argument: 'kappa'"),
    ],
)
def test_a_factory_with_the_wrong_signature_is_named_as_such(plugin_names, factory, fragment):
    plugin_names.append("sig")
    register_acquisition("sig", factory)
    with pytest.raises(AcquisitionError, match=fragment):
        check_acquisition_options("sig", {})


def test_overwritten_builtin_is_checked_as_a_plugin(fitted):
    model, X, Y = fitted
    original = get_acquisition_factory("ucb")
    try:
        register_acquisition("ucb", lambda model, X, Y, bounds, beta=2.0: None, overwrite=True)
        with pytest.raises(PluginError, match="'ucb' returned NoneType"):
            build_acquisition("ucb", model, X, Y, BOUNDS_1D)
    finally:
        register_acquisition("ucb", original, overwrite=True)


def test_good_plugin_with_options(fitted, plugin_names):
    model, X, Y = fitted
    plugin_names.append("scaled_ucb")

    @register_acquisition("scaled_ucb")
    def scaled_ucb(model, train_X, train_Y, bounds, *, kappa=1.0):
        return UpperConfidenceBound(model, beta=kappa**2)

    acqf = build_acquisition("scaled_ucb", model, X, Y, BOUNDS_1D, kappa=3.0)
    assert float(acqf.beta) == 9.0
    with pytest.raises(AcquisitionError, match="does not take option"):
        build_acquisition("scaled_ucb", model, X, Y, BOUNDS_1D, beta=3.0)


# --- maximiser ------------------------------------------------------------------------------


def _refined_to(bounds):
    # The refinement stops once its spacing is below the documented share of the range, so the
    # answer is within half of that spacing of the maximum on every axis.
    d = bounds.shape[-1]
    return 0.5 * acquisition._REFINE_RESOLUTION[d] * float((bounds[1] - bounds[0]).max())


class _WarnsLikeGPyTorch(AcquisitionFunction):
    """``-||x - 2||^2`` that warns as GPyTorch does when it clamps a negative variance, and once
    more with another warning of the same class."""

    def __init__(self, message):
        super().__init__(model=None)
        self.message = message

    def forward(self, X):
        import warnings

        from gpytorch.utils.warnings import NumericalWarning

        warnings.warn(self.message, NumericalWarning)
        return -((X - 2.0) ** 2).sum(dim=(-1, -2))


@pytest.mark.parametrize("bounds", [BOUNDS_1D, BOUNDS_2D])
def test_maximize_silences_only_the_clamped_variance_warning(bounds):
    import warnings

    clamp = "Negative variance values detected. This is likely due to numerical instabilities. Rounding negative variances up to 1e-10."
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        x = maximize_acquisition(_WarnsLikeGPyTorch(clamp), bounds)
    assert torch.allclose(x, torch.full_like(x, 2.0), atol=_refined_to(bounds))
    assert not [w for w in caught if "Negative variance" in str(w.message)]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        maximize_acquisition(_WarnsLikeGPyTorch("Very small noise values detected."), bounds)
    assert any("Very small noise" in str(w.message) for w in caught)


@pytest.mark.parametrize(
    "center, bounds",
    [([4.2137], BOUNDS_1D), ([-14.3], BOUNDS_1D), ([-3.31, 6.07], BOUNDS_2D)],
)
def test_maximize_finds_a_known_maximum(center, bounds):
    x = maximize_acquisition(known(center), bounds)
    assert x.shape == (bounds.shape[-1],)
    assert torch.allclose(x, torch.tensor(center, dtype=torch.double), atol=_refined_to(bounds))  # refined


def test_maximize_with_a_coarse_grid_still_polishes():
    x = maximize_acquisition(known([-3.31, 6.07]), BOUNDS_2D, grid_points=5)
    assert torch.allclose(x, torch.tensor([-3.31, 6.07], dtype=torch.double), atol=_refined_to(BOUNDS_2D))


def test_maximize_above_two_dims_uses_restarts():
    bounds = torch.tensor([[-15.0] * 3, [15.0] * 3], dtype=torch.double)
    center = [1.0, -7.5, 12.0]
    x = maximize_acquisition(known(center), bounds, seed=3)
    assert torch.allclose(x, torch.tensor(center, dtype=torch.double), atol=0.1)


def test_maximize_stays_in_bounds_when_the_maximum_is_outside():
    x = maximize_acquisition(known([30.0, -40.0]), BOUNDS_2D)
    assert torch.allclose(x, torch.tensor([15.0, -15.0], dtype=torch.double))


def test_maximize_posterior_mean_of_a_gp_fit_to_a_parabola():
    X = torch.linspace(-15, 15, 13, dtype=torch.double).unsqueeze(-1)
    model = fit_model(paper_gp(X, -((X - 4.2) ** 2), BOUNDS_1D))
    assert abs(float(maximize_acquisition(PosteriorMean(model), BOUNDS_1D)) - 4.2) < 0.1

    g = torch.Generator().manual_seed(0)
    X2 = -15 + 30 * torch.rand(40, 2, generator=g, dtype=torch.double)
    Y2 = -((X2 - torch.tensor([-3.0, 6.0], dtype=torch.double)) ** 2).sum(-1, keepdim=True)
    model2 = fit_model(paper_gp(X2, Y2, BOUNDS_2D))
    x2 = maximize_acquisition(PosteriorMean(model2), BOUNDS_2D)
    assert float((x2 - torch.tensor([-3.0, 6.0], dtype=torch.double)).norm()) < 0.1


def test_maximize_beats_the_grid_on_a_real_acquisition(fitted):
    model, X, Y = fitted
    acqf = build_acquisition("logei", model, X, Y, BOUNDS_1D)
    x = maximize_acquisition(acqf, BOUNDS_1D)
    grid = torch.linspace(-15, 15, 20001, dtype=torch.double).reshape(-1, 1, 1)
    with torch.no_grad():
        assert float(acqf(x.reshape(1, 1, 1))) >= float(acqf(grid).max()) - 1e-9


def test_flat_acquisition_ties_break_by_seed_and_leave_global_rng_alone():
    flat = PosteriorMean(GenericDeterministicModel(lambda X: 0 * X.sum(-1, keepdim=True), 1))
    state = torch.get_rng_state()
    a = maximize_acquisition(flat, BOUNDS_2D, seed=1)
    assert torch.equal(torch.get_rng_state(), state)
    assert torch.equal(a, maximize_acquisition(flat, BOUNDS_2D, seed=1))
    others = [maximize_acquisition(flat, BOUNDS_2D, seed=s) for s in range(2, 6)]
    assert any(not torch.equal(a, b) for b in others)
    # Not pinned to a corner, as a first-index argmax would be.
    assert not torch.equal(a, BOUNDS_2D[0])
    assert bool((a >= -15).all() and (a <= 15).all())


def test_acquisition_without_gradient_returns_the_grid_point():
    # A step function has no autograd graph: the polish cannot run, the grid answer stands.
    step = PosteriorMean(
        GenericDeterministicModel(lambda X: (X > 2.0).all(-1, keepdim=True).double(), 1)
    )
    x = maximize_acquisition(step, BOUNDS_1D, grid_points=31)
    assert float(x) > 2.0
    assert float(x) in torch.linspace(-15, 15, 31, dtype=torch.double).tolist()


def test_grid_needs_two_points_per_axis():
    with pytest.raises(InvalidArgumentError, match="grid_points must be an integer >= 2; got 1"):
        maximize_acquisition(known([0.0]), BOUNDS_1D, grid_points=1)


# --- multi-objective built-ins -------------------------------------------------------------


@pytest.fixture(scope="module")
def fitted_two_outcomes():
    from rusopt_mobo import multi_output_gp

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        X = torch.linspace(-12, 12, 7, dtype=torch.double).unsqueeze(-1)
        Y = torch.cat([-((X - 5) ** 2), -((X + 5) ** 2)], dim=-1) / 100
        return fit_model(multi_output_gp(X, Y, BOUNDS_1D)), X, Y
    finally:
        torch.set_num_threads(threads)


def test_multi_objective_builtins_are_registered_as_such():
    from rusopt_mobo import is_multi_objective

    assert available_acquisitions(multi_objective=True) == ["qlognehvi", "qlognparego"]
    assert "qlognehvi" not in available_acquisitions(multi_objective=False)
    assert is_multi_objective("qlognparego") and not is_multi_objective("logei")
    with pytest.raises(AcquisitionError, match="'qlognehvi' is multi-objective"):
        check_acquisition_options("qlognehvi", {})  # the single-objective default
    assert check_acquisition_options("qlognehvi", {"ref_point": 0}, multi_objective=True)


def test_qlognehvi_and_qlognparego_are_botorchs(fitted_two_outcomes):
    from botorch.acquisition.multi_objective.logei import (
        qLogNoisyExpectedHypervolumeImprovement,
    )
    from botorch.acquisition.multi_objective.parego import qLogNParEGO

    model, X, Y = fitted_two_outcomes
    ref = torch.tensor([-3.0, -3.0], dtype=torch.double)
    common = {"ref_point": ref, "objective": None, "constraints": None}
    nehvi = build_acquisition("qlognehvi", model, X, Y, BOUNDS_1D, **common, mc_samples=64)
    assert type(nehvi) is qLogNoisyExpectedHypervolumeImprovement
    assert nehvi.ref_point.tolist() == ref.tolist() and nehvi.sampler.sample_shape == (64,)
    # Between the two optima the hypervolume improves more than outside them.
    with torch.no_grad():
        inside, outside = nehvi(torch.tensor([[[0.5]], [[14.0]]], dtype=torch.double)).tolist()
    assert inside > outside
    parego = build_acquisition("qlognparego", model, X, Y, BOUNDS_1D, **common, weights=[3, 1])
    assert type(parego) is qLogNParEGO
    assert parego.scalarization_weights.tolist() == [0.75, 0.25]
    with pytest.raises(AcquisitionError, match="weights of acquisition 'qlognparego' must be 2"):
        build_acquisition("qlognparego", model, X, Y, BOUNDS_1D, **common, weights=[1, -1])
    with pytest.raises(AcquisitionError, match="mc_samples of acquisition 'qlognehvi'"):
        build_acquisition("qlognehvi", model, X, Y, BOUNDS_1D, **common, mc_samples=0)


def test_register_multi_objective_decorator(plugin_names):
    from rusopt_mobo import is_multi_objective

    plugin_names.append("my_mo")

    @register_acquisition("my_mo", multi_objective=True)
    def my_mo(model, train_X, train_Y, bounds, *, ref_point, objective, constraints):
        return PosteriorMean(model)

    assert is_multi_objective("my_mo")
    register_acquisition("my_mo", my_mo, overwrite=True)  # re-registered single-objective
    assert not is_multi_objective("my_mo")


def test_a_one_shot_plugin_may_view_its_batch(fitted, plugin_names):
    # The contract probe's batch is contiguous, like the optimiser's: ``view`` works on both.
    model, X, Y = fitted
    plugin_names.append("views")
    register_acquisition("views", lambda model, X, Y, bounds: _OneShotViewsItsBatch(model))
    acqf = build_acquisition("views", model, X, Y, BOUNDS_1D)
    assert isinstance(acqf, OneShotAcquisitionFunction)


def test_unregistering_a_plugin_over_a_builtin_gives_the_name_back_to_the_builtin():
    original = get_acquisition_factory("logei")
    register_acquisition("logei", lambda model, X, Y, bounds: None, overwrite=True)
    unregister_acquisition("logei")
    # Before: "logei" was gone for the rest of the process.
    assert "logei" in available_acquisitions(multi_objective=False)
    assert get_acquisition_factory("logei") is original
    multi = get_acquisition_factory("qlognehvi")
    register_acquisition("qlognehvi", lambda model, X, Y, bounds: None, overwrite=True)
    unregister_acquisition("qlognehvi")
    assert get_acquisition_factory("qlognehvi") is multi and "qlognehvi" in available_acquisitions(multi_objective=True)


def test_option_and_grid_types_are_typed_errors(fitted):
    model, X, Y = fitted
    with pytest.raises(AcquisitionError, match="options of acquisition 'ucb' must be a mapping; got NoneType"):
        check_acquisition_options("ucb", None)
    with pytest.raises(InvalidArgumentError, match="grid_points must be an integer >= 2; got 2.5"):  # a linspace TypeError
        maximize_acquisition(PosteriorMean(model), BOUNDS_1D, grid_points=2.5)
    # numpy's integers, as budgets, q and seeds take them (np.int64(32) was refused).
    assert acquisition._mc_samples("qlognehvi", np.int64(32)) == 32
