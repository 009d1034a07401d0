r"""An example one-shot plug-in: BoTorch's knowledge gradient, registered as ``"qkg"``.

Use it from the command line or from Python as any plug-in::

    python -m studies.normalize --plugin examples/knowledge_gradient_plugin.py --acquisition qkg

    from rusopt_mobo import load_plugin, run_bo
    load_plugin("examples/knowledge_gradient_plugin.py")  # registers "qkg"
    result = run_bo(objective, space, budget=20, acquisition="qkg", recommend="posterior")

Why this one: EI values a reading by how much it beats the best reading so far; the knowledge
gradient (Frazier et al. 2009; Wu and Frazier 2016) values it by how much it would raise the
maximum of the *posterior mean*, which is what ``recommend="posterior"`` returns at the end. With
noisy force readings the two differ.

A one-shot acquisition takes the candidate and its ``num_fantasies`` fantasy solutions together
(``b x (1 + num_fantasies) x d``), so the loops check it on such batches and maximise it jointly
with ``optimize_acqf`` instead of on a grid (``rusopt_mobo/one_shot.py``). That costs more: with
16 fantasies, ``run_bo`` at 12 readings on one thread spent 0.7-0.9 s per iteration on it in
1-D and 1.0-1.7 s in 2-D (two runs on this 2-core machine), against 16 ms for ``logei``. A knowledge
gradient cannot be prior-guided (``--prior``): piBO would weight the fantasy points as if they
were candidates, and the loops refuse it before the first reading.
"""

from __future__ import annotations

import numbers

import torch
from botorch.acquisition import qKnowledgeGradient
from botorch.models.model import Model
from botorch.sampling import SobolQMCNormalSampler
from torch import Tensor

from rusopt_mobo import register_acquisition

NAME = "qkg"


def qkg(
    model: Model,
    train_X: Tensor,
    train_Y: Tensor,
    bounds: Tensor,
    *,
    num_fantasies: int = 16,
) -> qKnowledgeGradient:
    r"""The one-shot knowledge gradient of a single-outcome model.

    Args:
        model: a fitted single-outcome model on angles in degrees.
        train_X: ``n x d`` observed angles, degrees (unused: the model holds them).
        train_Y: ``n x 1`` observed objective values (unused).
        bounds: ``2 x d`` bounds, degrees (unused: the maximiser keeps the fantasies in them).
        num_fantasies: fantasy observations per candidate, Sobol QMC; an integer of at least 2
            (BoTorch's one-shot starts draw 90 % of the fantasy points from the posterior and
            round that down: with 1 there is none to draw, and the maximisation fails).

    Returns:
        A ``qKnowledgeGradient``; its ``current_value`` is left out, which shifts every value
        by the same constant and so does not move the maximiser.

    Raises:
        ValueError: if ``num_fantasies`` is not an integer of at least 2 (checked here, before
            the run's first reading, not in its first maximisation).
    """
    if isinstance(num_fantasies, bool) or not isinstance(num_fantasies, numbers.Integral) or num_fantasies < 2:
        raise ValueError(f"qkg: num_fantasies must be an integer >= 2, got {num_fantasies!r}")
    n = int(num_fantasies)
    return qKnowledgeGradient(model, sampler=SobolQMCNormalSampler(torch.Size([n])), num_fantasies=n)


register_acquisition(NAME, qkg)
