r"""One-shot acquisitions (the knowledge gradients): their batch shape and their maximiser.

BoTorch's one-shot acquisitions (``qKnowledgeGradient``, ``qHypervolumeKnowledgeGradient`` and
their multi-fidelity forms) are evaluated on the candidate *and* its fantasy solutions together:
``forward`` takes ``b x q_aug x d`` with ``q_aug = get_augmented_q_batch_size(q)``, and the
candidate is ``extract_candidates(X_full)``, the first ``q`` points. They are maximised jointly
over all ``q_aug`` points by gradients (``optimize_acqf``), never on a grid of candidates: a grid
point's value would need an inner optimisation of its fantasies (``evaluate``), a few hundred
L-BFGS runs per iteration. So the loops hand a one-shot plug-in to :func:`maximize_one_shot`,
and check its contract on :func:`augmented_batch` points.
"""

from __future__ import annotations

import warnings
from typing import Any, Callable

import torch
from botorch.acquisition.acquisition import AcquisitionFunction, OneShotAcquisitionFunction
from botorch.acquisition.knowledge_gradient import qKnowledgeGradient
from botorch.acquisition.multi_objective.hypervolume_knowledge_gradient import (
    qHypervolumeKnowledgeGradient,
)
from botorch.exceptions.warnings import OptimizationWarning
from botorch.optim import optimize_acqf
from botorch.optim.initializers import (
    gen_batch_initial_conditions,
    gen_one_shot_hvkg_initial_conditions,
    gen_one_shot_kg_initial_conditions,
)
from torch import Tensor

# Restarts and raw samples of the joint optimisation. BoTorch's KG tutorial uses 10 and 512 in
# 6-D; our spaces are 1-D and 2-D, and each raw sample costs one fantasy-model evaluation.
ONE_SHOT_RESTARTS = 8
ONE_SHOT_RAW_SAMPLES = 128


def is_one_shot(acqf: AcquisitionFunction) -> bool:
    r"""Whether ``acqf`` is evaluated on a candidate and its fantasy points together."""
    return isinstance(acqf, OneShotAcquisitionFunction)


def base_acquisition(acqf: AcquisitionFunction) -> AcquisitionFunction:
    r"""The acquisition under the loops' checking wrapper (``acqf`` itself if unwrapped)."""
    inner = getattr(acqf, "acqf", None)
    return inner if isinstance(inner, AcquisitionFunction) else acqf


def augmented_batch(acqf: AcquisitionFunction, X: Tensor) -> Tensor:
    r"""``b x 1 x d`` candidates as a one-shot acquisition takes them: ``b x q_aug x d``.

    The fantasy solutions start at the candidate itself, a point every such acquisition accepts.
    A ``q = 1`` acquisition's batch is returned as it is.

    Args:
        acqf: the acquisition to evaluate.
        X: ``b x 1 x d`` candidates.

    Returns:
        ``X`` for an ordinary acquisition, else ``X`` repeated to ``b x q_aug x d``.
    """
    if not is_one_shot(acqf):
        return X
    q_aug = int(acqf.get_augmented_q_batch_size(1))
    return X.expand(*X.shape[:-2], q_aug, X.shape[-1])


def _initial_conditions(acqf: AcquisitionFunction) -> Callable[..., Tensor]:
    r"""BoTorch's one-shot initial conditions for the acquisition under any wrapper.

    ``optimize_acqf`` picks them by the acquisition's type, which a wrapper hides; they also read
    its fantasy count and value function, so they are given the acquisition itself.
    """
    base = base_acquisition(acqf)
    if isinstance(base, qKnowledgeGradient):
        generator: Callable[..., Tensor] = gen_one_shot_kg_initial_conditions
    elif isinstance(base, qHypervolumeKnowledgeGradient):
        generator = gen_one_shot_hvkg_initial_conditions
    else:
        generator = gen_batch_initial_conditions
        base = acqf

    def generate(acq_function: AcquisitionFunction, *args: Any, **kwargs: Any) -> Tensor:
        return generator(base, *args, **kwargs)

    return generate


def maximize_one_shot(acqf: AcquisitionFunction, bounds: Tensor, *, seed: int = 0) -> Tensor:
    r"""The ``q = 1`` candidate that maximises a one-shot acquisition.

    ``optimize_acqf`` over the candidate and its fantasy points jointly (L-BFGS-B from
    :data:`ONE_SHOT_RESTARTS` starts among :data:`ONE_SHOT_RAW_SAMPLES` raw samples, BoTorch's
    one-shot initial conditions), under ``seed``; the global generator is restored afterwards.

    Args:
        acqf: a one-shot acquisition (or the loops' checking wrapper of one).
        bounds: ``2 x d`` bounds, degrees.
        seed: seeds the raw samples and the fantasies' starting points.

    Returns:
        A ``d`` tensor, the candidate.
    """
    d = bounds.shape[-1]
    with torch.random.fork_rng(), warnings.catch_warnings():
        torch.manual_seed(seed)
        # A restart that stops early still returns its best point; the best restart is kept.
        warnings.simplefilter("ignore", OptimizationWarning)
        candidate, _ = optimize_acqf(
            acqf,
            bounds,
            q=1,
            num_restarts=ONE_SHOT_RESTARTS,
            raw_samples=ONE_SHOT_RAW_SAMPLES,
            ic_generator=_initial_conditions(acqf),
            retry_on_optimization_warning=False,
        )
    return candidate.detach().reshape(d)
