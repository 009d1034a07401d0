r"""The paper's surrogate: a GP with an RBF + white-noise kernel, fitted by L-BFGS.

RUSOpt eq. 3 (``eq:kernel``) writes the kernel as
``sigma_r * exp(-||p_i - p_j||^2 / (2 l^2)) + sigma_w * I``. In GPyTorch that is
``ScaleKernel(RBFKernel())`` (``sigma_r``, ``l``) with a ``GaussianLikelihood`` whose noise
(``sigma_w``) is learned. Hyper-parameters maximise the log marginal likelihood with scipy's
L-BFGS-B (BoTorch's default fitting routine).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping, Sequence

import torch
from botorch.fit import fit_gpytorch_mll
from botorch.models import ModelListGP, SingleTaskGP
from botorch.models.model import Model
from botorch.models.transforms.input import Normalize
from botorch.models.transforms.outcome import Standardize
from gpytorch.constraints import GreaterThan
from gpytorch.kernels import RBFKernel, ScaleKernel
from gpytorch.likelihoods import GaussianLikelihood
from gpytorch.likelihoods.gaussian_likelihood import _GaussianLikelihoodBase
from gpytorch.means import Mean
from gpytorch.mlls import ExactMarginalLogLikelihood, SumMarginalLogLikelihood
from gpytorch.models import ExactGP
from gpytorch.priors import GammaPrior, LogNormalPrior
from torch import Tensor

from rusopt_mobo.errors import InvalidArgumentError, one_line
from rusopt_mobo.fitting import analytic_map_fit, lean_mll_closure

ModelFactory = Callable[[Tensor, Tensor, Tensor], Model]
r"""``factory(train_X (n x d, deg), train_Y (n x 1), bounds (2 x d, deg)) -> Model``."""

MIN_NOISE: float = 1e-6
r"""Lower bound on the learned noise variance (standardised units), low enough for noiseless
data; BoTorch's default is 1e-4."""


def paper_gp(train_X: Tensor, train_Y: Tensor, bounds: Tensor, mean_module: Mean | None = None) -> SingleTaskGP:
    r"""The paper's GP: ``ScaleKernel(RBF)`` plus learned white noise, unfitted.

    Inputs are normalised to the unit cube with the search bounds (so length-scales do not
    depend on the limits) and outcomes are standardised. Priors are modest and standard:

    * length-scale: BoTorch's dimension-scaled ``LogNormal(sqrt(2) + log(d)/2, sqrt(3))``
      (Hvarfner et al. 2024, SingleTaskGP's default), length-scale >= 0.025;
    * output scale: ``Gamma(2.0, 0.15)``, BoTorch's long-standing ``ScaleKernel`` prior;
    * noise variance: ``LogNormal(-4, 1)`` (SingleTaskGP's default), bounded below by
      :data:`MIN_NOISE` instead of BoTorch's 1e-4.

    Args:
        train_X: ``n x d`` probe angles, degrees, double.
        train_Y: ``n x 1`` objective values, double.
        bounds: ``2 x d`` lower and upper bounds of the angles, degrees.
        mean_module: the prior mean (default GPyTorch's ``ConstantMean``, as in the paper),
            on the normalised inputs.

    Returns:
        A ``SingleTaskGP`` in training mode; fit it with :func:`fit_model`.
    """
    d = train_X.shape[-1]
    lengthscale_prior = LogNormalPrior(loc=math.sqrt(2.0) + 0.5 * math.log(d), scale=math.sqrt(3.0))
    rbf = RBFKernel(
        ard_num_dims=d,
        lengthscale_prior=lengthscale_prior,
        lengthscale_constraint=GreaterThan(
            2.5e-2, transform=None, initial_value=lengthscale_prior.mode
        ),
    )
    covar_module = ScaleKernel(rbf, outputscale_prior=GammaPrior(2.0, 0.15))
    noise_prior = LogNormalPrior(loc=-4.0, scale=1.0)
    likelihood = GaussianLikelihood(
        noise_prior=noise_prior,
        # transform=None: L-BFGS-B sees the bound directly, as in BoTorch's own likelihoods.
        noise_constraint=GreaterThan(MIN_NOISE, transform=None, initial_value=noise_prior.mode),
    )
    return SingleTaskGP(
        train_X,
        train_Y,
        likelihood=likelihood,
        covar_module=covar_module,
        mean_module=mean_module,
        input_transform=Normalize(d, bounds=bounds),
        outcome_transform=Standardize(1, min_stdv=scaled_min_stdv(train_Y)),
    ).to(train_X)


#: BoTorch's ``Standardize`` default: outcomes spread less than this are left unscaled.
BOTORCH_MIN_STDV = 1e-8


def scaled_min_stdv(train_Y: Tensor) -> float:
    r"""The ``min_stdv`` of the default models' ``Standardize``: BoTorch's 1e-8, scaled down with
    outcomes smaller than 1.

    BoTorch leaves an outcome whose spread is below 1e-8 unscaled, as if it were constant, and
    an objective in small units (a force in MN, a score times 1e-9) is then fitted on its raw
    values against priors set for unit scale: ``run_bo`` on ``-((x - 4) / 10)^2 * 1e-9`` (budget
    15, ``logei``) proposed -15, 15, -15, ... and returned 15 deg, against 4.19 deg at ``1e-6``.
    Scaling the threshold by the outcomes' magnitude (``max |Y|``, per output, the smallest)
    when it is below 1 keeps it far above round-off; at 1 and above it is BoTorch's own, so the
    replica's and the studies' fits are unchanged. The fit is then the same in any units; the
    acquisitions' variance floors are scaled to match by :mod:`rusopt_mobo.variance_floors`.
    """
    magnitude = float(train_Y.detach().abs().amax(dim=-2).min()) if train_Y.numel() else 1.0
    return max(BOTORCH_MIN_STDV * min(1.0, magnitude), torch.finfo(torch.double).tiny)


def fit_model(model: Model, warm_start: Mapping[str, Any] | None = None, lean: bool = True) -> Model:
    r"""Fit a GP's hyper-parameters by L-BFGS-B on the exact log marginal likelihood.

    The model a factory returns decides how: an exact GP with a Gaussian likelihood (the
    default models) by the exact marginal likelihood; a ``ModelListGP`` by the sum of its
    members' (``SumMarginalLogLikelihood``); a fully Bayesian GP (SAAS) is taken as its factory
    fitted it (``fit_fully_bayesian_model_nuts``, which needs BoTorch's ``fully_bayesian`` extra).

    Args:
        model: an exact GP (e.g. from :func:`paper_gp`), a ``ModelListGP`` of exact GPs, or a
            fully Bayesian GP.
        warm_start: optionally, a previous model's ``state_dict()``. Its hyper-parameters
            (the model's trainable parameters, where names and shapes match) become the
            starting point of this fit, which usually converges in fewer steps. Buffers such as
            the outcome transform's mean and scale are not copied: they belong to the new data.
        lean: where the model is covered, minimise the same objective with the same optimiser
            but a closed-form gradient (:func:`rusopt_mobo.fitting.analytic_map_fit`), falling
            back to ``fit_gpytorch_mll`` with :func:`rusopt_mobo.fitting.lean_mll_closure`;
            ``False`` uses ``fit_gpytorch_mll`` with BoTorch's own closure.

    Returns:
        The same model, fitted and in eval mode.

    Raises:
        botorch.exceptions.ModelFittingError: if every fitting attempt fails.
        InvalidArgumentError: a model none of the above covers (not an exact GP, a likelihood
            that is not Gaussian), or a fully Bayesian GP its factory did not fit.
    """
    if getattr(model, "_is_fully_bayesian", False):  # BoTorch's own mark (SAAS, multi-task SAAS)
        return _fit_fully_bayesian(model)
    if isinstance(model, ModelListGP):
        _check_exact(model.models, "a ModelListGP member")
        _warm_start(model, warm_start)
        fit_gpytorch_mll(SumMarginalLogLikelihood(model.likelihood, model))
        return model
    _check_exact([model], "the model")
    _warm_start(model, warm_start)
    mll = ExactMarginalLogLikelihood(model.likelihood, model)
    mll.train()
    # The same objective and optimiser with a closed-form gradient where the model allows
    # (rusopt_mobo.fitting); otherwise, or if that run does not succeed, BoTorch's fit with its
    # retries, through the lean closure where it covers the model.
    if lean and analytic_map_fit(mll):
        return model
    fit_gpytorch_mll(mll, closure=lean_mll_closure(mll) if lean else None)
    return model


def _check_exact(models: Sequence[Model], what: str) -> None:
    for m in models:
        if not isinstance(m, ExactGP) or not isinstance(getattr(m, "likelihood", None), _GaussianLikelihoodBase):
            likelihood = type(getattr(m, "likelihood", None)).__name__
            raise InvalidArgumentError(
                f"cannot fit {what}, a {type(m).__name__} with a {likelihood}: the loops fit exact GPs "
                "with a Gaussian likelihood, ModelListGPs of them and fully Bayesian GPs"
            )


def _fit_fully_bayesian(model: Model) -> Model:
    try:
        model._check_if_fitted()
    except RuntimeError as exc:
        raise InvalidArgumentError(
            f"a fully Bayesian {type(model).__name__} must be fitted by its model factory "
            f"(botorch.fit.fit_fully_bayesian_model_nuts): {one_line(exc)}"
        ) from exc
    return model.eval()  # refitting by the marginal likelihood would drop its NUTS samples


def _warm_start(model: Model, warm_start: Mapping[str, Any] | None) -> None:
    if warm_start is not None:
        own = dict(model.named_parameters())
        hyper = {
            key: value
            for key, value in warm_start.items()
            if key in own and own[key].shape == value.shape
        }
        model.load_state_dict(hyper, strict=False)


def multi_output_gp(train_X: Tensor, train_Y: Tensor, bounds: Tensor) -> SingleTaskGP:
    r"""A batched multi-output GP, one independent GP per outcome, unfitted (the MOBO default).

    BoTorch's ``SingleTaskGP`` on ``n x k`` outcomes: a batch of ``k`` GPs with their own
    hyper-parameters and noise levels, BoTorch's default kernel and priors (RBF with the
    dimension-scaled length-scale prior of Hvarfner et al. 2024, learned Gaussian noise), inputs
    normalised to the unit cube with the search bounds and each outcome standardised. This is
    the model of BoTorch's multi-objective tutorials; it is faster to fit than a
    ``ModelListGP`` of the same GPs and gives the same posterior.

    Args:
        train_X: ``n x d`` probe angles, degrees, double.
        train_Y: ``n x k`` outcomes (objectives and constrained outcomes), double.
        bounds: ``2 x d`` bounds of the angles, degrees.

    Returns:
        A ``SingleTaskGP`` with ``k`` outputs in training mode; fit it with :func:`fit_model`.
    """
    d, k = train_X.shape[-1], train_Y.shape[-1]
    return SingleTaskGP(
        train_X,
        train_Y,
        input_transform=Normalize(d, bounds=bounds),
        outcome_transform=Standardize(k, min_stdv=scaled_min_stdv(train_Y)),
    ).to(train_X)
