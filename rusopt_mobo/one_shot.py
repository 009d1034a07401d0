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

import operator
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

from rusopt_mobo.errors import AcquisitionError, one_line

#: L-BFGS-B restarts of the joint optimisation (BoTorch's KG tutorial: 10, in 6-D; ours are 1-D
#: and 2-D).
ONE_SHOT_RESTARTS = 8
#: Raw samples the restarts are picked from (the tutorial: 512); each costs one evaluation of the
#: fantasy model.
ONE_SHOT_RAW_SAMPLES = 128


def is_one_shot(acqf: AcquisitionFunction) -> bool:
    r"""Whether ``acqf`` is evaluated on a candidate and its fantasy points together."""
    return isinstance(acqf, OneShotAcquisitionFunction)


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
    q_aug = augmented_q(acqf)
    # Contiguous: a plug-in may view or write into its batch, as it can with the optimiser's.
    return X.expand(*X.shape[:-2], q_aug, X.shape[-1]).contiguous()


def augmented_q(acqf: AcquisitionFunction, q: int = 1) -> int:
    r"""The candidate-plus-fantasy batch size of a one-shot acquisition for ``q`` candidates.

    Raises:
        AcquisitionError: if ``get_augmented_q_batch_size`` fails or returns anything but an
            integer above ``q`` (a one-shot acquisition needs at least one fantasy point).
    """
    try:
        raw = acqf.get_augmented_q_batch_size(q)
    except Exception as exc:
        raise AcquisitionError(f"{type(acqf).__name__}.get_augmented_q_batch_size({q}) failed: {one_line(exc)}") from exc
    try:
        # An int, a NumPy integer or a 0-d torch integer; a 1-element tensor is a batch, not a size.
        scalar = not isinstance(raw, bool) and getattr(raw, "ndim", 0) == 0
        q_aug = operator.index(raw) if scalar else None
    except TypeError:
        q_aug = None
    if q_aug is None or q_aug <= q:
        raise AcquisitionError(
            f"{type(acqf).__name__}.get_augmented_q_batch_size({q}) returned {raw!r}; "
            f"allowed: an integer above {q} (the candidates and at least one fantasy point)"
        )
    return q_aug


def _initial_conditions(acqf: AcquisitionFunction, base: AcquisitionFunction) -> Callable[..., Tensor]:
    r"""BoTorch's one-shot initial conditions for ``acqf``, chosen by the type of ``base``.

    ``optimize_acqf`` picks them by the acquisition's type, which the loops' checking wrapper
    hides, and they read the acquisition's fantasy count, sampler and value function (and, for
    qHVKG, test its multi-fidelity subclass), so the knowledge gradients' generators get ``base``
    itself. Any other one-shot acquisition gets BoTorch's generic raw-sample starts on its
    augmented batch, evaluated through ``acqf``.
    """
    if isinstance(base, qKnowledgeGradient):
        generator: Callable[..., Tensor] = gen_one_shot_kg_initial_conditions
    elif isinstance(base, qHypervolumeKnowledgeGradient):
        generator = gen_one_shot_hvkg_initial_conditions
    else:

        def generic(acq_function: AcquisitionFunction, bounds: Tensor, q: int, **kwargs: Any) -> Tensor:
            q_aug = augmented_q(acqf, q)
            return gen_batch_initial_conditions(acq_function=acqf, bounds=bounds, q=q_aug, **kwargs)

        return generic

    def generate(acq_function: AcquisitionFunction, **kwargs: Any) -> Tensor:
        return generator(acq_function=base, **kwargs)

    return generate


def maximize_one_shot(
    acqf: AcquisitionFunction, bounds: Tensor, *, seed: int = 0, base: AcquisitionFunction | None = None
) -> Tensor:
    r"""The ``q = 1`` candidate that maximises a one-shot acquisition.

    ``optimize_acqf`` over the candidate and its fantasy points jointly (L-BFGS-B from
    :data:`ONE_SHOT_RESTARTS` starts among :data:`ONE_SHOT_RAW_SAMPLES` raw samples, BoTorch's
    one-shot initial conditions), under ``seed``; the global generator is restored afterwards.

    Args:
        acqf: a one-shot acquisition, or a wrapper of one that is itself one-shot (the loops'
            checking wrapper).
        bounds: ``2 x d`` bounds, degrees.
        seed: seeds the raw samples and the fantasies' starting points.
        base: the acquisition under ``acqf``'s wrapper, whose type and attributes BoTorch's
            knowledge-gradient initial conditions read (default: ``acqf``).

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
            ic_generator=_initial_conditions(acqf, acqf if base is None else base),
            retry_on_optimization_warning=False,
        )
    return candidate.detach().reshape(d)
