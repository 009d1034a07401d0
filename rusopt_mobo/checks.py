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

from rusopt_mobo.errors import InvalidArgumentError


def check_int(name: str, value: Any, minimum: int) -> int:
    r"""``value`` as an ``int``, if it is an integer (Python's or numpy's, not a bool) ``>= minimum``.

    Raises:
        InvalidArgumentError: naming ``name``, the bound and the value given.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise InvalidArgumentError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def check_positive(name: str, value: Any) -> float:
    r"""``value`` as a ``float``, if it is a finite real number (not a bool or a string) ``> 0``.

    Raises:
        InvalidArgumentError: naming ``name`` and the value given.
    """
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    number = float(value) if ok else math.nan
    if not (math.isfinite(number) and number > 0):
        raise InvalidArgumentError(f"{name} must be a finite number > 0; got {value!r}")
    return number
