r"""Recommend the pose where signed residuals are predicted to vanish.

A force objective such as :func:`rusopt_mobo.centre_of_pressure_objective` is a function of a few
signed quantities that are all zero at the surface normal: the force's lateral-to-axial ratios
and the centre of pressure's offsets on the face, ``F = -log(sum_k r_k^2 + floor^2)``. A GP on
``F`` sees a bowl whose bottom is flat (quadratic in the misalignment), so near the normal the
sensor noise hides where the bottom is. The residuals themselves cross zero there with a
slope: each is close to linear in the angles, and readings on both sides of the normal pin the
crossing down (what Jiang et al.'s sinusoid fit of the lateral force exploits).

:func:`residual_recommendation` therefore fits one GP per residual (:func:`residual_models`)
on the same readings and returns the pose that minimises the residuals' expected squared norm
under the posterior, ``argmin_x sum_k (mu_k(x)^2 + sigma_k(x)^2)``, with the package's grid
maximiser. The acquisition that chose the
readings is unchanged; only the returned pose is. The objective reports its residuals in the
evaluation's info under :data:`RESIDUALS_KEY`.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import torch
from botorch.acquisition import AcquisitionFunction
from botorch.models import ModelListGP
from botorch.models.model import Model
from botorch.utils.transforms import t_batch_mode_transform
from gpytorch.means import LinearMean
from torch import Tensor

from rusopt_mobo.acquisition import maximize_acquisition
from rusopt_mobo.checks import as_real, flat_items, shown
from rusopt_mobo.errors import InvalidArgumentError
from rusopt_mobo.models import fit_model, paper_gp

RESIDUALS_KEY = "residuals"
r"""The key of an evaluation's info that holds its residuals (a sequence of ``k`` floats)."""


class NegativeExpectedSquaredResidualNorm(AcquisitionFunction):
    r"""``-E[sum_k r_k(x)^2] = -sum_k (mu_k(x)^2 + sigma_k(x)^2)`` under a multi-output posterior.

    The expected squared norm of the residuals (their latent values, without observation
    noise). Its maximiser is where the model is confident that every residual vanishes: the
    variance term keeps the answer off a crossing that only an extrapolation puts somewhere
    with no readings (the squared posterior mean alone would take it). Not an acquisition for
    choosing readings (it has no exploration term) but a recommendation rule in BoTorch's
    acquisition interface, like ``PosteriorMean``.
    """

    def __init__(self, model: Model) -> None:
        super().__init__(model=model)

    @t_batch_mode_transform(expected_q=1)
    def forward(self, X: Tensor) -> Tensor:
        posterior = self.model.posterior(X)  # b x 1 x k
        return -(posterior.mean.square() + posterior.variance).sum(dim=-1).squeeze(-1)


def residuals_of(history: Sequence[Any]) -> Tensor:
    r"""The ``n x k`` residuals of the successful evaluations in ``history``.

    Args:
        history: :class:`rusopt_mobo.Evaluation` records; the failed ones are skipped.

    Returns:
        An ``n x k`` double tensor.

    Raises:
        InvalidArgumentError: if a successful evaluation has no residuals, they are not finite,
            or their number differs between evaluations.
    """
    rows = []
    for e in history:
        if e.failed is not None:
            continue
        info: Mapping[str, Any] = e.info or {}
        if RESIDUALS_KEY not in info:
            raise InvalidArgumentError(
                f"evaluation {e.index} has no {RESIDUALS_KEY!r} in its info; "
                "recommend='residuals' needs an objective that reports them"
            )
        values = [as_real(v) for v in flat_items(info[RESIDUALS_KEY])]
        if not values or not all(v is not None and math.isfinite(v) for v in values):
            raise InvalidArgumentError(f"evaluation {e.index} has residuals {shown(info[RESIDUALS_KEY])}; need finite values")
        if rows and len(values) != rows[0].numel():
            raise InvalidArgumentError(
                f"evaluation {e.index} has {len(values)} residuals, earlier ones {rows[0].numel()}"
            )
        rows.append(torch.tensor(values, dtype=torch.double))
    if not rows:
        raise InvalidArgumentError("no successful evaluation to take residuals from")
    return torch.stack(rows)


def residual_models(
    train_X: Tensor,
    residuals: Tensor,
    bounds: Tensor,
    warm_start: Sequence[Mapping[str, Any]] | None = None,
) -> ModelListGP:
    r"""One :func:`rusopt_mobo.paper_gp` with a linear prior mean per residual, fitted, as a
    ``ModelListGP``.

    The linear mean because residuals are close to linear in the angles near the normal: from
    the few readings of a short run a constant-mean GP reverts to the mean away from them and
    puts the zero anywhere, a linear mean extrapolates the slope to the crossing. Independent
    single-output GPs (each with its own length-scale, signal and noise) rather than one batched
    multi-output GP: each fits through the package's closed-form MAP fit
    (:func:`rusopt_mobo.fitting.analytic_map_fit`) in milliseconds.

    Args:
        train_X: ``n x d`` angles, degrees.
        residuals: ``n x k`` residuals.
        bounds: ``2 x d`` bounds, degrees.
        warm_start: the previous models' ``state_dict()``, one per residual.
    """
    k = residuals.shape[-1]
    warm = list(warm_start) if warm_start is not None and len(warm_start) == k else [None] * k
    d = train_X.shape[-1]
    models = [
        fit_model(paper_gp(train_X, residuals[:, j : j + 1], bounds, mean_module=LinearMean(d)), warm[j])
        for j in range(k)
    ]
    return ModelListGP(*models)


def residual_recommendation(
    train_X: Tensor,
    residuals: Tensor,
    bounds: Tensor,
    *,
    warm_start: Sequence[Mapping[str, Any]] | None = None,
    seed: int = 0,
) -> tuple[Tensor, list[dict[str, Tensor]]]:
    r"""The pose in the bounds where a GP per residual expects their squared norm to be least.

    Args:
        train_X: ``n x d`` angles, degrees (``n >= 2``).
        residuals: ``n x k`` residuals at those angles.
        bounds: ``2 x d`` bounds, degrees.
        warm_start: the previous call's states (their hyper-parameters start these fits).
        seed: seeds the maximiser's tie-break.

    Returns:
        ``(x, states)``: the ``d`` recommended angles and each residual model's ``state_dict()``
        (the next call's ``warm_start``).
    """
    if train_X.shape[0] != residuals.shape[0]:
        raise InvalidArgumentError(
            f"train_X has {train_X.shape[0]} rows but residuals {residuals.shape[0]}"
        )
    model = residual_models(train_X, residuals, bounds, warm_start)
    states = [{k: v.detach().clone() for k, v in m.state_dict().items()} for m in model.models]
    return maximize_acquisition(NegativeExpectedSquaredResidualNorm(model), bounds, seed=seed), states
