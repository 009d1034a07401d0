r"""Checks of scalar arguments shared by the public API: typed, one-line refusals.

``float()`` takes ``"2"`` and ``True`` and ``int``-ness is not ``isinstance(v, int)`` for numpy's
integers, so each public constructor checking its numbers its own way accepted some of those and
raised a bare ``TypeError`` on others; these two checks say what is allowed, in one line, as an
:class:`~rusopt_mobo.errors.InvalidArgumentError`.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from torch import Tensor

from rusopt_mobo.errors import InvalidArgumentError


def as_real(value: Any) -> float | None:
    r"""``value`` as a ``float`` if it is a real number (Python's or numpy's, or a one-element
    tensor or array), else ``None``: not a bool or a string, which ``float()`` would also take.
    An integer too large for a float is infinite (``float(10**400)`` raises ``OverflowError``).
    """
    if isinstance(value, (Tensor, np.ndarray)) and math.prod(value.shape) == 1:
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    try:
        return float(value)
    except OverflowError:  # an integer (or fraction) beyond the largest float: infinite as a float
        return math.inf if value > 0 else -math.inf


def flat_items(value: Any) -> list[Any]:
    r"""The entries of a tensor, array, (nested) sequence or scalar, flattened, each as it is:
    a bool stays a bool and ``10**400`` an ``int`` for :func:`as_real` to judge, where a
    conversion of the whole to a double tensor took bools as 1.0 and 0.0 and overflowed."""
    if isinstance(value, Tensor):
        return value.detach().reshape(-1).tolist()
    if isinstance(value, np.ndarray):
        return value.reshape(-1).tolist()
    return list(np.asarray(value, dtype=object).reshape(-1))


def shown(value: Any) -> str:
    r"""``value`` for an error message: short, on one line."""
    return " ".join(repr(value).split())[:60]


def check_int(name: str, value: Any, minimum: int) -> int:
    r"""``value`` as an ``int``, if it is an integer (Python's or numpy's, not a bool) ``>= minimum``.

    Raises:
        InvalidArgumentError: naming ``name``, the bound and the value given.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise InvalidArgumentError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def check_callable(name: str, value: Any) -> None:
    r"""Refuse a ``value`` that is neither ``None`` nor callable (a callback, a rule), before the
    first reading rather than at the first call.

    Raises:
        InvalidArgumentError: naming ``name`` and the type given.
    """
    if value is not None and not callable(value):
        raise InvalidArgumentError(f"{name} must be callable or None; got {type(value).__name__} {shown(value)}")


def check_positive(name: str, value: Any) -> float:
    r"""``value`` as a ``float``, if it is a finite real number (:func:`as_real`) ``> 0``.

    Raises:
        InvalidArgumentError: naming ``name`` and the value given.
    """
    number = as_real(value)
    if number is None or not (math.isfinite(number) and number > 0):
        raise InvalidArgumentError(f"{name} must be a finite number > 0; got {value!r}")
    return number
