r"""An example multi-objective one-shot plug-in: BoTorch's hypervolume knowledge gradient.

Registered as ``"qhvkg"`` for :func:`rusopt_mobo.run_mobo` and ``studies.pareto``::

    python -m studies.pareto --plugin examples/hypervolume_knowledge_gradient_plugin.py \
        --acquisition qhvkg --quick

The hypervolume knowledge gradient (Daulton et al. 2023) values a candidate by how much it
would raise the hypervolume of the Pareto front of the *posterior mean* once observed. Like the
knowledge gradient (``examples/knowledge_gradient_plugin.py``) it is one-shot: it takes the
candidate with ``num_fantasies x num_pareto`` fantasy solutions, and the loop maximises them
jointly (``rusopt_mobo/one_shot.py``).

BoTorch implements it for a ``ModelListGP`` only, and the loop's default model is a batched
multi-output ``SingleTaskGP`` (``rusopt_mobo.models.multi_output_gp``), so the factory splits it
with ``subset_output``. It does so on a copy put back in training mode: split in evaluation
mode, as the loop hands it over, the models' fantasies failed on a second batch size
("Attempting to broadcast a dimension of length 2", BoTorch 0.18.1 with the loop's ``Normalize``
input transform; in training mode, as BoTorch builds models, they did not).
"""

from __future__ import annotations

import copy
import numbers

from botorch.acquisition.multi_objective.hypervolume_knowledge_gradient import (
    qHypervolumeKnowledgeGradient,
)
from botorch.acquisition.multi_objective.objective import MCMultiOutputObjective
from botorch.models import ModelListGP
from botorch.models.model import Model
from torch import Tensor

from rusopt_mobo import register_acquisition

NAME = "qhvkg"


def as_model_list(model: Model) -> ModelListGP:
    r"""``model`` as a ``ModelListGP`` of its outputs (itself if it already is one).

    Args:
        model: a fitted model, a batched multi-output ``SingleTaskGP`` or a ``ModelListGP``.

    Returns:
        A ``ModelListGP`` in evaluation mode with the same hyper-parameters; ``model`` itself is
        left as it was.
    """
    if isinstance(model, ModelListGP):
        return model
    base = copy.deepcopy(model).train()
    return ModelListGP(*[base.subset_output([i]) for i in range(base.num_outputs)]).eval()


def qhvkg(
    model: Model,
    train_X: Tensor,
    train_Y: Tensor,
    bounds: Tensor,
    *,
    ref_point: Tensor,
    objective: MCMultiOutputObjective | None,
    constraints: list | None,
    num_fantasies: int = 4,
    num_pareto: int = 4,
) -> qHypervolumeKnowledgeGradient:
    r"""The one-shot hypervolume knowledge gradient.

    Args:
        model: the loop's fitted model of the ``k`` outcomes.
        train_X: ``n x d`` observed angles, degrees (unused).
        train_Y: ``n x k`` observed outcomes (unused).
        bounds: ``2 x d`` bounds, degrees (unused).
        ref_point: the ``m`` reference point in objective space.
        objective: selects the ``m`` objectives from the ``k`` outcomes, or ``None``.
        constraints: outcome constraints, or ``None``; BoTorch's qHVKG does not take them.
        num_fantasies: fantasy observations per candidate.
        num_pareto: Pareto-optimal points of each fantasy's posterior mean.

    Returns:
        A ``qHypervolumeKnowledgeGradient``.

    Raises:
        ValueError: if constraints are given, or a count is not a positive integer.
    """
    if constraints:
        raise ValueError("qhvkg takes no outcome constraints (BoTorch's qHVKG has none); drop --constraint")
    for key, value in (("num_fantasies", num_fantasies), ("num_pareto", num_pareto)):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
            raise ValueError(f"qhvkg: {key} must be a positive integer, got {value!r}")
    return qHypervolumeKnowledgeGradient(
        as_model_list(model),
        ref_point=ref_point,
        num_fantasies=int(num_fantasies),
        num_pareto=int(num_pareto),
        objective=objective,
    )


register_acquisition(NAME, qhvkg, multi_objective=True)
