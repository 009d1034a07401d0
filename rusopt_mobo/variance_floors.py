r"""GPyTorch's and BoTorch's variance floors, in the outcome's standardised units.

The default models standardise each outcome (``Standardize``), so their fits do not depend on
the objective's units; their posteriors are returned in those units. Three absolute floors then
act in the objective's units: GPyTorch clamps a posterior variance below ``1e-10`` (double),
BoTorch's analytic acquisitions clamp it at ``1e-12`` and GPyTorch's Cholesky adds ``1e-8`` of
jitter when a covariance is not positive definite. For an objective whose values spread over
``1e-6`` the whole posterior variance is below the first floor, so the acquisition reads the
model as certain everywhere and only exploits: ``run_bo`` on an objective times ``1e-6``
(``logei``, budget 10) stayed on a local peak the same objective times 1 left after seven
readings. :func:`scale_invariant_floors` scales the floors by the square of the outcome's
standardisation scale, so that a run's choices do not depend on the objective's units; at scale
1 they are the libraries' own.
"""

from __future__ import annotations

import inspect
from contextlib import ExitStack, contextmanager
from typing import Iterator

import gpytorch
import torch
from botorch.acquisition.analytic import AnalyticAcquisitionFunction
from botorch.models.model import Model
from botorch.models.transforms.outcome import Standardize

#: GPyTorch's floors and jitter in double precision (``gpytorch.settings``) and BoTorch's default
#: ``min_var`` of ``AnalyticAcquisitionFunction._mean_and_sigma``, as the installed libraries
#: define them (1e-10, 1e-8 and 1e-12 in GPyTorch 1.15 and BoTorch 0.18).
GPYTORCH_MIN_VARIANCE = gpytorch.settings.min_variance.value(torch.double)
GPYTORCH_CHOLESKY_JITTER = gpytorch.settings.cholesky_jitter.value(torch.double)
BOTORCH_MIN_VAR = inspect.signature(AnalyticAcquisitionFunction._mean_and_sigma).parameters["min_var"].default


def outcome_variance_scale(model: Model | None) -> float:
    r"""The square of the smallest standardisation scale of ``model``'s outcomes (``Standardize``
    ``stdvs``, in any sub-model), or 1.0 for a model without one."""
    if model is None:
        return 1.0
    scales = [
        float(module.stdvs.detach().min())
        for module in model.modules()
        if isinstance(module, Standardize) and getattr(module, "stdvs", None) is not None and module.stdvs.numel()
    ]
    if not scales:
        return 1.0
    return max(min(scales) ** 2, torch.finfo(torch.double).tiny)


@contextmanager
def scale_invariant_floors(model: Model | None) -> Iterator[None]:
    r"""Within the block, GPyTorch's minimum variance and Cholesky jitter and BoTorch's analytic
    ``min_var`` are their defaults times :func:`outcome_variance_scale` of ``model``.

    The floors are then the same in the standardised units whatever the objective's units: the
    block's acquisition values scale with the objective and their argmax does not move.
    """
    scale = outcome_variance_scale(model)
    if scale == 1.0:
        yield
        return
    tiny = torch.finfo(torch.double).tiny
    original = AnalyticAcquisitionFunction._mean_and_sigma

    def mean_and_sigma(self, X, compute_sigma: bool = True, min_var: float = BOTORCH_MIN_VAR):
        return original(self, X, compute_sigma, max(min_var * scale, tiny) if min_var == BOTORCH_MIN_VAR else min_var)

    # The settings in force (a caller's own, or the defaults), scaled.
    min_variance = gpytorch.settings.min_variance.value(torch.double)
    jitter = gpytorch.settings.cholesky_jitter.value(torch.double)
    with ExitStack() as stack:
        stack.enter_context(gpytorch.settings.min_variance(double_value=max(min_variance * scale, tiny)))
        stack.enter_context(gpytorch.settings.cholesky_jitter(double_value=max(jitter * scale, tiny)))
        # BoTorch takes its floor as a default argument, not a setting: replaced for the block only.
        AnalyticAcquisitionFunction._mean_and_sigma = mean_and_sigma
        try:
            yield
        finally:
            AnalyticAcquisitionFunction._mean_and_sigma = original
