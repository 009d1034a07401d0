"""Checks of the simulator's scalar and vector parameters: typed, one-line refusals.

``float()`` takes ``"5"`` and ``True``, and ``math.isfinite`` a one-element array, so each
constructor that checked its numbers with them accepted a bool as 1 (a friction of ``True`` was
mu = 1) and raised a bare ``TypeError`` on a string; these say what is allowed, in one line, as
the caller's :class:`~sim.errors.SimError`.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from sim.errors import ConfigError


def scalar(value: Any) -> Any:
    """The item of a one-element array or tensor; anything else as it is."""
    if hasattr(value, "shape") and hasattr(value, "item") and math.prod(value.shape) == 1:
        return value.item()
    return value


def shown(value: Any) -> str:
    """``value`` for an error message: short, on one line."""
    return " ".join(repr(value).split())[:60]


def real(
    name: str,
    value: Any,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    error: type[Exception] = ConfigError,
    unit: str = "",
) -> float:
    """``value`` as a float, if a finite real number (not a bool or a string) within the range.

    Raises:
        error: in one line naming ``name``, the range and the value given.
    """
    v = scalar(value)
    ok = isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(float(v))
    if ok:
        v = float(v)
        ok = (lo < v if lo_open else lo <= v) and v <= hi
    if not ok:
        raise error(f"{name} must be a finite number{_range(lo, hi, lo_open, unit)}, got {shown(value)}")
    return v


def integer(name: str, value: Any, lo: int, hi: int | None = None, *, error: type[Exception] = ConfigError) -> int:
    """``value`` as an int, if an integer (Python's or numpy's, not a bool) in ``[lo, hi]``.

    Raises:
        error: in one line naming ``name``, the range and the value given.
    """
    v = scalar(value)
    if isinstance(v, bool) or not isinstance(v, (numbers.Integral, np.integer)) or not (lo <= int(v) and (hi is None or int(v) <= hi)):
        top = "" if hi is None else f", {hi}"
        raise error(f"{name} must be an integer in [{lo}{top or ', ...'}], got {shown(value)}")
    return int(v)


def vector(name: str, value: Any, n: int = 3, bound: float = math.inf, *, error: type[Exception] = ConfigError, unit: str = "") -> tuple[float, ...]:
    """``value`` as ``n`` finite floats of magnitude at most ``bound`` (a list, tuple or array).

    Raises:
        error: another length, or an entry that is not such a number (a one-element bias was
            broadcast to all three axes).
    """
    limit = "" if bound == math.inf else f" within +-{bound:g}{unit}"
    refusal = f"{name} must be {n} finite numbers{limit}, got {shown(value)}"
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise error(refusal)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(refusal) from None
    if arr.shape != (n,) or not all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in np.asarray(value, dtype=object).ravel()) or not np.all(np.isfinite(arr)) or np.any(np.abs(arr) > bound):
        raise error(refusal)
    return tuple(float(v) for v in arr)


def _range(lo: float, hi: float, lo_open: bool, unit: str) -> str:
    if lo == -math.inf and hi == math.inf:
        return ""
    if hi == math.inf:
        return f" {'>' if lo_open else '>='} {lo:g}{unit}"
    if lo == -math.inf:
        return f" <= {hi:g}{unit}"
    return f" in {'(' if lo_open else '['}{lo:g}, {hi:g}]{unit}"
