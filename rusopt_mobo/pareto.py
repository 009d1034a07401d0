r"""Pareto utilities: non-dominated sets, reference points and hypervolume, all maximisation.

Thin, checked wrappers over BoTorch: :func:`botorch.utils.multi_objective.is_non_dominated` for
Pareto extraction, :class:`~botorch.utils.multi_objective.box_decompositions.DominatedPartitioning`
for the hypervolume and :func:`~botorch.utils.multi_objective.hypervolume.infer_reference_point`
for a reference point inferred from data (``nadir - 0.1 * range``, Ishibuchi et al. 2011).

Shapes follow BoTorch: ``Y`` is ``n x m`` objective values, larger is better on every column;
``ref_point`` is ``m``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import torch
from botorch.utils.multi_objective import is_non_dominated
from botorch.utils.multi_objective.box_decompositions import DominatedPartitioning
from botorch.utils.multi_objective.hypervolume import MIN_Y_RANGE, infer_reference_point
from torch import Tensor

from rusopt_mobo.checks import as_real, check_positive, flat_items, shown
from rusopt_mobo.errors import InvalidArgumentError


def as_ref_point(ref_point: Sequence[float] | Tensor, objectives: Sequence[str]) -> Tensor:
    r"""Check a reference point against the objectives and return it as a double tensor.

    Args:
        ref_point: ``m`` finite values, one per objective, in objective units (maximisation).
        objectives: the ``m`` objective names (they name the values in the error message).

    Returns:
        An ``m`` double tensor.

    Raises:
        InvalidArgumentError: if the length is not ``m`` or a value is not finite.
    """
    try:
        point = torch.as_tensor(ref_point, dtype=torch.double)
        if point.dim() != 1:  # [[-1, -1]] is not a point: a batch of them, or a typo
            raise ValueError
    except (TypeError, ValueError, RuntimeError):
        raise InvalidArgumentError(
            f"ref_point must be {len(objectives)} numbers ({', '.join(objectives)}); "
            f"got {ref_point!r}"
        ) from None
    if point.numel() != len(objectives):
        raise InvalidArgumentError(
            f"ref_point must have {len(objectives)} values, one per objective "
            f"({', '.join(objectives)}); got {point.numel()}: {point.tolist()}"
        )
    if not bool(torch.isfinite(point).all()):
        raise InvalidArgumentError(f"ref_point must be finite; got {point.tolist()}")
    return point


def _numbers(value: Tensor | Sequence, name: str, shape: str) -> Tensor:
    r"""``value`` as a floating-point tensor (a floating-point tensor keeps its dtype), of real
    numbers only: a bool or complex tensor, or a bool in a list, would be cast to 1.0 / 0.0 or lose
    its imaginary part, and an integer beyond a float overflowed.

    Raises:
        InvalidArgumentError: naming ``name`` and the ``shape`` expected.
    """
    refusal = f"{name} must be an {shape} array of real numbers; got {type(value).__name__}"
    if isinstance(value, Tensor):
        if value.is_floating_point():
            return value
        if value.dtype == torch.bool or value.is_complex():
            raise InvalidArgumentError(f"{refusal} of {value.dtype}")
        return value.to(torch.double)
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        return torch.as_tensor(value, dtype=torch.double)
    try:
        items = np.asarray(value, dtype=object)
    except (TypeError, ValueError):
        raise InvalidArgumentError(refusal) from None
    numbers_ = [as_real(v) for v in items.reshape(-1)]
    if any(v is None for v in numbers_) or isinstance(value, (str, bytes)):
        raise InvalidArgumentError(refusal)
    return torch.tensor(numbers_, dtype=torch.double).reshape(items.shape)


def _objective_values(Y: Tensor | Sequence[Sequence[float]], name: str = "Y") -> Tensor:
    r"""``Y`` as an ``n x m`` floating-point tensor of finite values (a tensor keeps its dtype).

    Raises:
        InvalidArgumentError: not numbers, not two-dimensional with ``m >= 1``, or a row that
            is not finite (a failed evaluation: leave it out).
    """
    values = _numbers(Y, name, "n x m")
    if values.dim() != 2 or values.shape[-1] < 1:
        raise InvalidArgumentError(
            f"{name} must be n x m (a row per point, a column per objective); got shape {tuple(values.shape)}"
        )
    bad = (~torch.isfinite(values)).any(-1).nonzero().flatten().tolist()
    if bad:
        raise InvalidArgumentError(
            f"{name} must be finite; row(s) {', '.join(map(str, bad[:5]))}{' ...' if len(bad) > 5 else ''} "
            "hold NaN or inf (leave failed evaluations out)"
        )
    return values


def pareto_mask(Y: Tensor) -> Tensor:
    r"""Which rows of ``Y`` are non-dominated (maximisation; duplicates kept once).

    Args:
        Y: ``n x m`` finite objective values (a tensor, or nested sequences of numbers).

    Returns:
        An ``n`` bool tensor.

    Raises:
        InvalidArgumentError: ``Y`` is not ``n x m`` finite numbers.
    """
    return _non_dominated(_objective_values(Y))


def _non_dominated(Y: Tensor) -> Tensor:
    # Y checked by _objective_values
    if Y.shape[0] == 0:
        return torch.zeros(0, dtype=torch.bool)
    return is_non_dominated(Y, deduplicate=True)


def pareto_front(X: Tensor, Y: Tensor) -> tuple[Tensor, Tensor]:
    r"""The Pareto set and front of observed points, sorted by the first objective.

    Args:
        X: ``n x d`` inputs (angles, degrees).
        Y: ``n x m`` objective values at them.

    Returns:
        ``(X_pareto (p x d), Y_pareto (p x m))``, ascending in ``Y[:, 0]``.

    Raises:
        InvalidArgumentError: ``Y`` is not ``n x m`` finite numbers, or ``X`` is not ``n`` rows.
    """
    Y = _objective_values(Y)
    try:
        X = X if isinstance(X, Tensor) else torch.as_tensor(X, dtype=torch.double)
    except (TypeError, ValueError, RuntimeError):
        raise InvalidArgumentError(f"X must be an n x d array of numbers; got {type(X).__name__}") from None
    if X.dim() != 2 or X.shape[0] != Y.shape[0]:
        raise InvalidArgumentError(
            f"X must be n x d with a row per row of Y ({Y.shape[0]}); got shape {tuple(X.shape)}"
        )
    mask = _non_dominated(Y)
    X_p, Y_p = X[mask], Y[mask]
    order = torch.argsort(Y_p[:, 0]) if Y_p.shape[0] else torch.zeros(0, dtype=torch.long)
    return X_p[order], Y_p[order]


def hypervolume(Y: Tensor, ref_point: Tensor) -> float:
    r"""The hypervolume dominated by ``Y`` and bounded below by ``ref_point``.

    Points that do not strictly dominate the reference point add nothing.

    Args:
        Y: ``n x m`` objective values (``n`` may be 0).
        ref_point: ``m`` reference point.

    Returns:
        The hypervolume, in the product of the objectives' units; 0.0 for no points.

    Raises:
        InvalidArgumentError: ``Y`` is not ``n x m`` finite numbers, or ``ref_point`` is not
            ``m`` finite numbers.
    """
    Y = _objective_values(Y)
    ref_point = as_ref_point(ref_point, [f"objective {i}" for i in range(Y.shape[-1])])
    if Y.shape[0] == 0:
        return 0.0
    if Y.shape[-1] == 1:  # a length; BoTorch's box decompositions need two objectives or more
        return max(float(Y.max()) - float(ref_point[0]), 0.0)
    partitioning = DominatedPartitioning(ref_point=ref_point.to(Y), Y=Y)
    return float(partitioning.compute_hypervolume())


def hypervolume_trace(Y: Tensor, feasible: Tensor, ref_point: Tensor) -> list[float]:
    r"""The hypervolume of the feasible points after each evaluation, in order.

    Args:
        Y: ``n x m`` objective values in evaluation order (rows of failed evaluations may hold
            anything: mark them infeasible).
        feasible: ``n`` bool, which rows count (succeeded and met the constraints).
        ref_point: ``m`` reference point.

    Returns:
        ``n`` non-decreasing hypervolumes; entry ``i`` covers evaluations ``0..i``.

    Raises:
        InvalidArgumentError: ``Y`` is not ``n x m`` numbers, ``feasible`` not ``n`` bools, a
            feasible row not finite, or ``ref_point`` not ``m`` finite numbers.
    """
    Y = _numbers(Y, "Y", "n x m")
    if Y.dim() != 2 or Y.shape[-1] < 1:
        raise InvalidArgumentError(f"Y must be n x m (a row per evaluation); got shape {tuple(Y.shape)}")
    flags = flat_items(feasible)
    if len(flags) != Y.shape[0] or not all(isinstance(v, (bool, np.bool_)) for v in flags):
        # A shorter mask was an IndexError part way through.
        raise InvalidArgumentError(f"feasible must be {Y.shape[0]} bools, one per row of Y; got {shown(feasible)}")
    feasible = torch.tensor([bool(v) for v in flags])
    trace: list[float] = []
    current = 0.0
    for i in range(Y.shape[0]):
        if bool(feasible[i]):
            current = hypervolume(Y[: i + 1][feasible[: i + 1]], ref_point)
        trace.append(current)
    return trace


def infer_ref_point(Y: Tensor, scale: float = 0.1) -> Tensor:
    r"""A reference point inferred from data: ``nadir - scale * range`` of its Pareto front.

    BoTorch's :func:`infer_reference_point` on the non-dominated rows of ``Y``. Where the front
    has no range in an objective (a single Pareto point, say) it steps below the front by
    ``scale`` times that objective's range over all of ``Y``, else its largest ``|y|`` on the
    front, else 1, so that the reference bounds a non-empty box and (but for an all-zero
    objective) scales with the objective's units.

    Args:
        Y: ``n x m`` objective values, ``n >= 1``.
        scale: the fraction of the front's range to step below its nadir.

    Returns:
        An ``m`` double tensor.

    Raises:
        InvalidArgumentError: if ``Y`` has no rows or non-finite values.
    """
    Y = _numbers(Y, "Y", "n x m")
    if Y.dim() != 2 or Y.shape[-1] < 1:
        raise InvalidArgumentError(f"Y must be n x m (a row per point, a column per objective); got shape {tuple(Y.shape)}")
    if Y.shape[0] == 0 or not bool(torch.isfinite(Y).all()):
        raise InvalidArgumentError(
            f"cannot infer a reference point from {Y.shape[0]} points"
            + ("" if Y.shape[0] == 0 else " with non-finite values")
        )
    step = as_real(scale)
    if step is None or not (math.isfinite(step) and step >= 0):
        # NaN gave a NaN point, and a negative scale one above the front's nadir.
        raise InvalidArgumentError(f"scale must be a finite number >= 0; got {scale!r}")
    scale = step
    front = Y[pareto_mask(Y)]
    ref = infer_reference_point(front, scale=scale)
    nadir = front.min(0).values
    span = front.max(0).values - nadir
    # BoTorch floors the range at an absolute MIN_Y_RANGE (1e-7): a front narrower than that in
    # the objective's units (an objective reported in 1e-7) got another reference point. Below
    # the floor, BoTorch's own formula without it.
    ref = torch.where((span > 0) & (span < MIN_Y_RANGE), nadir - scale * span, ref)
    # A flat objective steps by its range over Y, else its size on the front, else 1: in its
    # own units (a floor of 1, as before, swamped an objective in 1e-3).
    pool_span = Y.max(0).values - Y.min(0).values
    size = front.abs().max(0).values
    unit = torch.where(pool_span > 0, pool_span, torch.where(size > 0, size, torch.ones_like(size)))
    ref = torch.where(span <= 0, nadir - scale * unit, ref)
    return ref.to(torch.double)


def log_hypervolume_difference(
    hv: Sequence[float], max_hv: float, floor: float = 1e-12
) -> list[float]:
    r"""``log10(max_hv - hv)``, as BoTorch's tutorials plot convergence.

    Args:
        hv: hypervolumes.
        max_hv: the best hypervolume (the true front's, or the best known).
        floor: the smallest difference plotted, so that reaching ``max_hv`` stays finite.

    Returns:
        One value per entry of ``hv``.

    Raises:
        InvalidArgumentError: ``floor`` not a finite number > 0 (0 was a math domain error), or
            a hypervolume that is not a finite number.
    """
    floor = check_positive("floor", floor)
    values = [as_real(h) for h in flat_items(hv)] + [as_real(max_hv)]
    if any(v is None or not math.isfinite(v) for v in values):
        raise InvalidArgumentError(f"hypervolumes must be finite numbers; got hv={shown(hv)}, max_hv={max_hv!r}")
    *hv_values, top = values
    return [math.log10(max(top - h, floor)) for h in hv_values]
