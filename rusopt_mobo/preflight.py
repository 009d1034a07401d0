r"""A trial build of a loop's model and acquisition on placeholder data, before any evaluation.

The loops' first model exists only after the initial design, and each evaluation may be a robot
reading. Option names are checked against the factory's signature up front
(:func:`~rusopt_mobo.acquisition.check_acquisition_options`), but a bad option value (UCB's
``beta = -1``, ``mc_samples = 0``), a model factory that returns no model, a plug-in that breaks
its contract or a prior with a signed acquisition would only show once readings were taken.
:func:`preflight` builds the whole chain once on three placeholder points so that these fail
first. It draws no random numbers from the caller's stream (it runs under ``fork_rng``), so a
run's results do not depend on it.
"""

from __future__ import annotations

from typing import Any, Mapping

import torch
from botorch.models.model import Model
from torch import Tensor

from rusopt_mobo.acquisition import build_acquisition, checked_acquisition, set_pending
from rusopt_mobo.errors import AcquisitionError, InvalidArgumentError, RusoptError, one_line
from rusopt_mobo.models import ModelFactory, fit_model
from rusopt_mobo.one_shot import augmented_batch
from rusopt_mobo.prior_guided import PriorGuidance


def placeholder_data(bounds: Tensor, n_outcomes: int) -> tuple[Tensor, Tensor]:
    r"""Three points inside ``bounds`` and ``3 x n_outcomes`` values spanning ``[-1, 1]``.

    Negative values are included on purpose: an acquisition that is signed shows it there.
    """
    frac = torch.tensor([[0.2], [0.5], [0.8]], dtype=torch.double)
    lo, hi = bounds[0].double(), bounds[1].double()
    X = lo + (hi - lo) * frac
    column = torch.tensor([[-1.0], [0.0], [1.0]], dtype=torch.double)
    Y = torch.cat([column if k % 2 == 0 else column.flip(0) for k in range(n_outcomes)], dim=-1)
    return X, Y


def preflight(
    acquisition: str,
    options: Mapping[str, Any],
    model_factory: ModelFactory,
    bounds: Tensor,
    *,
    n_outcomes: int = 1,
    prior: PriorGuidance | None = None,
    pending: bool = False,
) -> None:
    r"""Build the model and the (prior-guided) acquisition once on placeholder data.

    Args:
        acquisition: the registered acquisition name.
        options: every option the loop passes to its factory (a multi-objective loop's
            ``ref_point``, ``objective`` and ``constraints`` included; the placeholder values
            lie in ``[-1, 1]``, so a reference point still to be inferred can be ``-2``).
        model_factory: ``(train_X, train_Y, bounds) -> Model``, unfitted (or fitted, for a
            fully Bayesian model: :func:`~rusopt_mobo.models.fit_model`); fitted here as the loops
            fit it.
        bounds: ``2 x d`` search bounds, degrees.
        n_outcomes: the number of modelled outcomes (1 for :func:`rusopt_mobo.run_bo`).
        prior: the run's piBO guidance, if any.
        pending: the loop will give the acquisition pending points (``q >= 2``): try that too.

    Raises:
        InvalidArgumentError: if ``model_factory`` raises, returns something that is not a
            BoTorch ``Model``, or a model that cannot be fitted.
        AcquisitionError: a bad option value, a built-in acquisition that cannot be built on the
            model, or a prior with a signed acquisition.
        PluginError: a plug-in factory or its acquisition breaks the contract.
    """
    X, Y = placeholder_data(bounds, n_outcomes)
    with torch.random.fork_rng():
        torch.manual_seed(0)
        try:
            model = model_factory(X, Y, bounds)
        except RusoptError:
            raise
        except Exception as exc:
            raise InvalidArgumentError(
                f"model_factory failed on 3 placeholder points: {one_line(exc)}"
            ) from exc
        if not isinstance(model, Model):
            raise InvalidArgumentError(
                f"model_factory must return a botorch Model; got {type(model).__name__}"
            )
        try:
            # The loops refit every model they are given: a model they cannot fit (a ModelListGP
            # member with another likelihood, a float model on double data) shows here.
            model = fit_model(model)
        except RusoptError:
            raise
        except Exception as exc:
            raise InvalidArgumentError(
                f"the model_factory's {type(model).__name__} cannot be fitted on 3 placeholder points: {one_line(exc)}"
            ) from exc
        try:
            acqf = build_acquisition(acquisition, model, X, Y, bounds, **options)
        except RusoptError:
            raise
        except Exception as exc:  # a built-in on a model it does not take (the plug-ins' are PluginErrors)
            raise AcquisitionError(
                f"acquisition {acquisition!r} cannot be built on the model_factory's {type(model).__name__}: {one_line(exc)}"
            ) from exc
        if pending:
            set_pending(acqf, X[:1], acquisition)
        if prior is not None:
            acqf = prior.guide(acqf, X.shape[0])
        try:
            with torch.no_grad():
                checked_acquisition(acqf, acquisition)(augmented_batch(acqf, X.unsqueeze(-2)))
        except RusoptError:
            raise
        except Exception as exc:
            raise AcquisitionError(
                f"acquisition {acquisition!r} failed on a trial batch of 3 points: {one_line(exc)}"
            ) from exc
