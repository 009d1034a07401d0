"""The mean and standard deviation every study's summary reports, computed and written one way.

A study's cell is a handful of seeded runs, so its spread is the *sample* SD (``ddof = 1``). One
run has no spread to report: its SD is ``None`` (JSON ``null``) and its text says ``(1 run)``, not
``± 0.00``, which reads as runs that agreed exactly.

Example:
    >>> mean_sd([2.0, 4.0])
    (3.0, 1.4142135623730951)
    >>> mean_sd_text(*mean_sd([2.5]))
    '2.50 (1 run)'
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np


def mean_sd(values: Sequence[float], digits: int | None = None) -> tuple[float | None, float | None]:
    """Mean and sample SD (``ddof = 1``) of ``values``.

    Args:
        values: finite numbers (a study leaves its failed runs out before).
        digits: round both to this many decimals; ``None`` keeps them as computed.

    Returns:
        ``(mean, sd)``; ``sd`` is ``None`` for one value, both are ``None`` for none.

    Raises:
        ValueError: a value that is not a finite number (a failed run counted as a result).
    """
    a = np.asarray(list(values), dtype=float)
    if a.size and not np.isfinite(a).all():
        raise ValueError(f"mean_sd: the values must be finite numbers; got {float(a[~np.isfinite(a)][0])!r}")
    mean = float(a.mean()) if a.size else None
    sd = float(a.std(ddof=1)) if a.size > 1 else None
    if digits is not None:
        mean, sd = (None if v is None else round(v, digits) for v in (mean, sd))
    return mean, sd


def mean_sd_text(
    mean: float | None, sd: float | None, digits: int = 2, *, sep: str = " ± ", missing: str = "n/a", no_sd: str = " (1 run)"
) -> str:
    """``mean ± sd`` to ``digits`` decimals; ``mean`` and ``no_sd`` without an SD (a table that
    gives the run count beside it says ``±—``); ``missing`` without a mean."""
    if mean is None or not math.isfinite(mean):
        return missing
    if sd is None:
        return f"{mean:.{digits}f}{no_sd}"
    return f"{mean:.{digits}f}{sep}{sd:.{digits}f}"


def sd_or_zero(sd: float | None) -> float:
    """The half-width of an error bar: no bar (0) where there is no SD."""
    return 0.0 if sd is None else sd
