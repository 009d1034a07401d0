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
    """
    if isinstance(value, (Tensor, np.ndarray)) and math.prod(value.shape) == 1:
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    return float(value)


def check_int(name: str, value: Any, minimum: int) -> int:
    r"""``value`` as an ``int``, if it is an integer (Python's or numpy's, not a bool) ``>= minimum``.

    Raises:
        InvalidArgumentError: naming ``name``, the bound and the value given.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise InvalidArgumentError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def check_positive(name: str, value: Any) -> float:
    r"""``value`` as a ``float``, if it is a finite real number (:func:`as_real`) ``> 0``.

    Raises:
        InvalidArgumentError: naming ``name`` and the value given.
    """
    number = as_real(value)
    if number is None or not (math.isfinite(number) and number > 0):
        raise InvalidArgumentError(f"{name} must be a finite number > 0; got {value!r}")
    return number
