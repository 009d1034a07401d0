r"""piBO: a prior over the optimum's location guides the acquisition and the initial design.

Hvarfner et al. (ICLR 2022), "piBO: Augmenting Acquisition Functions with User Beliefs for
Bayesian Optimization": after ``n`` evaluations the next pose maximises

    ``alpha(x; D_n) * pi(x) ** (beta / n)``,

the acquisition weighted by the prior raised to a decaying exponent. Early on the prior steers
the search; as ``n`` grows the exponent goes to 0 and the search becomes plain BO, so a wrong
prior delays convergence but does not prevent it (Hvarfner et al., Theorem 1; it needs
``pi > 0`` everywhere, which the defensive uniform share of our priors guarantees).

The weighting is BoTorch's own ``PriorGuidedAcquisitionFunction`` with
``prior_exponent = beta / n``, rebuilt every iteration (the loop builds a new acquisition after
each fit, so the exponent is recomputed each time). For acquisitions in log space (BoTorch marks
them ``_log = True``: ``LogExpectedImprovement``, ``qLogNoisyExpectedImprovement``,
``qLogNoisyExpectedHypervolumeImprovement``, ``qLogNParEGO`` ...) it is applied in log space,
``log alpha(x) + (beta / n) log pi(x)``, with the prior's log density (``log=True``): no
underflow where LogEI is tiny. Other acquisitions must be non-negative (EI, PI): the product
with a density only makes sense for them (a negative value times a large density ranks the
prior's mode worst), so BoTorch's signed ones (UCB, qUCB, the posterior mean, qSimpleRegret,
qNIPV) are refused, the entropy searches (qMES, its lower bound, qJES, qPES), non-negative in
theory but estimated with noise, are clamped at 0, and any other acquisition outside the EI/PI
family (a plug-in) is checked at every call: a negative value is an ``AcquisitionError``.

``beta`` is the prior's confidence, in "evaluations' worth": ``pi`` enters with exponent 1 after
``beta`` evaluations, with exponent 1/2 after ``2 beta``. ``n`` counts every evaluation so far,
the initial design and failed readings included (the loop's ``len(history)``).

The prior-informed initial design draws ``ceil(init_fraction * n_init)`` of the initial poses
from the prior and the rest uniformly (Hvarfner et al. draw the whole initial design from the
prior: ``init_fraction = 1``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from botorch.acquisition import (
    AcquisitionFunction,
    ExpectedImprovement,
    NoisyExpectedImprovement,
    PosteriorMean,
    PriorGuidedAcquisitionFunction,
    ProbabilityOfImprovement,
    qExpectedImprovement,
    qNegIntegratedPosteriorVariance,
    qNoisyExpectedImprovement,
    qProbabilityOfImprovement,
    qSimpleRegret,
    qUpperConfidenceBound,
    UpperConfidenceBound,
)
from botorch.acquisition.joint_entropy_search import qJointEntropySearch
from botorch.acquisition.max_value_entropy_search import qLowerBoundMaxValueEntropy, qMaxValueEntropy
from botorch.acquisition.monte_carlo import SampleReducingMCAcquisitionFunction
from botorch.acquisition.predictive_entropy_search import qPredictiveEntropySearch
from botorch.utils.transforms import average_over_ensemble_models, concatenate_pending_points, t_batch_mode_transform
from torch import Tensor
from torch.nn import Module

from rusopt_mobo.checks import as_real, check_positive
from rusopt_mobo.errors import AcquisitionError, InvalidArgumentError
from rusopt_mobo.one_shot import is_one_shot
from rusopt_mobo.priors import TruncatedGaussianMixturePrior
from rusopt_mobo.search_space import SearchSpace
from rusopt_mobo.seeding import next_seed

DEFAULT_BETA: float = 10.0
r"""The default prior confidence ``beta`` (exponent ``beta / n`` after ``n`` evaluations)."""

_SIGNED_ACQUISITIONS: tuple[type, ...] = (
    UpperConfidenceBound,
    PosteriorMean,
    qUpperConfidenceBound,
    qSimpleRegret,
    qNegIntegratedPosteriorVariance,
)
# Non-negative in theory, estimated with noise: clamped at 0 (see _ClampedPriorGuided).
_ENTROPY_ACQUISITIONS: tuple[type, ...] = (qMaxValueEntropy, qLowerBoundMaxValueEntropy, qJointEntropySearch, qPredictiveEntropySearch)
# Non-negative by construction: no check at each call.
_NON_NEGATIVE_ACQUISITIONS: tuple[type, ...] = (
    ExpectedImprovement,
    NoisyExpectedImprovement,
    ProbabilityOfImprovement,
    qExpectedImprovement,
    qNoisyExpectedImprovement,
    qProbabilityOfImprovement,
)


class _CheckedPriorGuided(PriorGuidedAcquisitionFunction):
    r"""piBO on an acquisition of unknown sign: a negative value is refused, not weighted.

    The acquisition is evaluated once per call and weighted with BoTorch's own pending points,
    batch transform and reductions (the parent's ``forward`` would evaluate it a second time).
    """

    def _raw(self, X: Tensor) -> Tensor:
        return self.acq_func._non_reduced_forward(X) if self._is_sample_reducing_af else self.acq_func(X).unsqueeze(-1)

    def _check(self, raw: Tensor) -> Tensor:
        if bool((raw < 0).any()):
            raise AcquisitionError(
                f"piBO weights a non-negative or log-space acquisition by a density; "
                f"{type(self.acq_func).__name__} returned {float(raw.min()):.3g} (mark a log-space "
                "acquisition with _log = True)"
            )
        return raw

    @concatenate_pending_points
    @t_batch_mode_transform()
    @average_over_ensemble_models
    def forward(self, X: Tensor) -> Tensor:
        prior = self.prior_module(X)  # batch x q
        if not self._is_sample_reducing_af and prior.shape[-1] > 1:
            raise AcquisitionError(f"piBO on {type(self.acq_func).__name__} takes q = 1 batches; got q = {prior.shape[-1]}")
        weighted = self._check(self._raw(X)) * prior.pow(self._prior_exponent)
        if self._is_sample_reducing_af:
            return self.acq_func._sample_reduction(self.acq_func._q_reduction(weighted))
        return weighted.squeeze(-1)


class _ClampedPriorGuided(_CheckedPriorGuided):
    r"""piBO on an entropy search: >= 0 in theory, but its Monte Carlo and lower-bound estimates
    dip a little below (qMES -1e-4, qLowerBoundMES -0.03 seen), which are read as 0."""

    def _check(self, raw: Tensor) -> Tensor:
        return raw.clamp_min(0.0)


class _Density(Module):
    # BoTorch's non-log path multiplies by prior_module(X) ** exponent: it needs densities.
    def __init__(self, prior: TruncatedGaussianMixturePrior) -> None:
        super().__init__()
        self.prior = prior

    def forward(self, X: Tensor) -> Tensor:
        return self.prior.prob(X)


def is_log_acquisition(acqf: AcquisitionFunction) -> bool:
    r"""Whether an acquisition returns log values (BoTorch's ``_log`` class flag)."""
    return bool(getattr(acqf, "_log", False))


@dataclass(frozen=True)
class PriorGuidance:
    r"""A prior over the optimum and how the loop uses it (piBO).

    :func:`rusopt_mobo.run_bo` (and the multi-objective loop) take one as ``prior=``: the loop
    draws its initial design with :meth:`initial_design` and wraps each acquisition it builds
    with :meth:`guide`. Any acquisition from the registry can be guided, so the hook is the
    same for single- and multi-objective loops.

    Example:
        >>> from rusopt_mobo.priors import fit_gaussian_prior
        >>> space = SearchSpace("both", (-15.0, 15.0))
        >>> prior = fit_gaussian_prior(torch.tensor([[4.0, -6.0], [5.0, -7.0]]), space.bounds_deg)
        >>> guidance = PriorGuidance(prior, beta=10.0)
        >>> guidance.exponent(5)
        2.0

    Attributes:
        prior: the density over the searched angles, degrees, truncated to the search box.
        beta: the prior's confidence, ``> 0`` (module docstring): exponent ``beta / n``.
        init_fraction: the share of the initial design drawn from the prior, in ``[0, 1]``.
    """

    prior: TruncatedGaussianMixturePrior
    beta: float = DEFAULT_BETA
    init_fraction: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.prior, TruncatedGaussianMixturePrior):
            raise InvalidArgumentError(
                f"prior must be a TruncatedGaussianMixturePrior; got {type(self.prior).__name__}"
            )
        beta = check_positive("beta", self.beta)
        fraction = as_real(self.init_fraction)
        if fraction is None or not 0.0 <= fraction <= 1.0:
            raise InvalidArgumentError(
                f"init_fraction must be in [0, 1]; got {self.init_fraction!r}"
            )
        object.__setattr__(self, "beta", beta)
        object.__setattr__(self, "init_fraction", fraction)

    def check_space(self, space: SearchSpace) -> None:
        r"""Raise unless the prior lives on ``space``'s box.

        Raises:
            InvalidArgumentError: if the prior's bounds differ from ``space.bounds_deg``.
        """
        bounds = space.bounds_deg
        own = self.prior.bounds_deg
        if own.shape != bounds.shape or not torch.allclose(own, bounds):
            raise InvalidArgumentError(
                f"the prior's bounds {own.tolist()} deg differ from the search space's "
                f"{bounds.tolist()} deg; fit the prior on the same space"
            )

    def exponent(self, n: int) -> float:
        r"""The piBO exponent ``beta / n`` after ``n >= 1`` evaluations."""
        if n < 1:
            raise InvalidArgumentError(f"n must be >= 1 evaluation; got {n!r}")
        return self.beta / n

    def guide(self, acqf: AcquisitionFunction, n: int) -> PriorGuidedAcquisitionFunction:
        r"""Weight an acquisition by the prior with exponent ``beta / n`` (piBO).

        Args:
            acqf: a non-negative acquisition or one in log space (``_log = True``), mapping
                ``b x q x d`` angles in degrees to ``b`` values.
            n: the number of evaluations so far, ``>= 1``.

        Returns:
            BoTorch's ``PriorGuidedAcquisitionFunction``, in log space if ``acqf`` is.

        Raises:
            AcquisitionError: if ``acqf`` is one of BoTorch's signed acquisitions (UCB, qUCB, the
                posterior mean, qSimpleRegret, qNIPV); the returned acquisition raises it when
                an acquisition outside the EI/PI family returns a negative value.
        """
        if is_one_shot(acqf):
            # Its forward takes the fantasy points too, which a density over the candidate
            # would weight as if they were candidates.
            raise AcquisitionError(
                f"piBO weights an acquisition of the candidate by a density; {type(acqf).__name__} "
                "is a one-shot acquisition (it takes fantasy points with the candidate): use it "
                "without a prior, or a non-negative or log-space one (logei, a qLog* acquisition)"
            )
        if isinstance(acqf, _SIGNED_ACQUISITIONS):
            raise AcquisitionError(
                f"piBO weights a non-negative or log-space acquisition by a density; "
                f"{type(acqf).__name__} is signed (use ei, logei or a qLog* acquisition)"
            )
        log = is_log_acquisition(acqf)
        module = self.prior if log else _Density(self.prior)
        if log or isinstance(acqf, _NON_NEGATIVE_ACQUISITIONS):
            guided_cls = PriorGuidedAcquisitionFunction
        elif isinstance(acqf, _ENTROPY_ACQUISITIONS):
            guided_cls = _ClampedPriorGuided
        else:
            guided_cls = _CheckedPriorGuided
        exponent = self.exponent(n)
        pending = getattr(acqf, "X_pending", None)
        if pending is None:
            return guided_cls(acqf, module, log=log, prior_exponent=exponent)
        if isinstance(acqf, SampleReducingMCAcquisitionFunction):
            # BoTorch's way: pending points on the wrapper, which weights the whole q-batch
            # before the acquisition's own q- and sample-reductions.
            acqf.set_X_pending(None)
            return guided_cls(acqf, module, log=log, prior_exponent=exponent, X_pending=pending)
        # Other acquisitions (qLogNEHVI, analytic ones) take q = 1 under the wrapper: the base
        # keeps its pending points (qLogNEHVI has cached them in its baseline) and the prior
        # weights the one candidate. The wrapper refuses a base with pending points set, so they
        # are lifted for its construction only.
        acqf.X_pending = None
        try:
            guided = guided_cls(acqf, module, log=log, prior_exponent=exponent)
        finally:
            acqf.X_pending = pending
        return guided

    def initial_design(self, space: SearchSpace, n_init: int, seed: int) -> Tensor:
        r"""The initial poses: ``ceil(init_fraction * n_init)`` from the prior, the rest uniform.

        Args:
            space: the search space (the prior's box).
            n_init: the number of initial poses, ``>= 0``.
            seed: makes the design reproducible.

        Returns:
            An ``n_init x d`` double tensor of angles, degrees; prior draws first.
        """
        self.check_space(space)
        n_prior = min(n_init, math.ceil(self.init_fraction * n_init - 1e-9))
        from_prior = self.prior.sample(n_prior, seed)
        uniform = space.sample_uniform(n_init - n_prior, next_seed(seed))
        return torch.cat([from_prior, uniform])
