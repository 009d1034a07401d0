r"""Seeds: what the loops accept, and the independent sub-seeds they derive from one.

A run is reproducible from its one ``seed``: each random step (the initial design, a random
pose, a fit's restarts, the acquisition's tie-breaks and QMC samples) gets its own sub-seed,
derived from the seed and the step's name and index, so that adding a step elsewhere does not
shift the others.
"""

from __future__ import annotations

import numbers
import random
from typing import Any

from rusopt_mobo.errors import InvalidArgumentError

SEED_RANGE: tuple[int, int] = (-(2**63), 2**64)
r"""Seeds torch's generators take: ``SEED_RANGE[0] <= seed < SEED_RANGE[1]``."""


def check_seed(seed: Any) -> int:
    r"""``seed`` as an ``int``, if it is an integer torch's generators take.

    Raises:
        InvalidArgumentError: naming the seed and the range.
    """
    lo, hi = SEED_RANGE
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not lo <= seed < hi:
        raise InvalidArgumentError(f"seed must be an integer in [-2**63, 2**64); got {seed!r}")
    return int(seed)


def next_seed(seed: int) -> int:
    r"""``seed + 1``, wrapped to the bottom of :data:`SEED_RANGE` past its top (a second stream of
    the same run: the top seed a loop accepts overflowed torch's generator)."""
    return seed + 1 if seed + 1 < SEED_RANGE[1] else SEED_RANGE[0]


def derived_seed(seed: int, *stream: object) -> int:
    r"""A 63-bit sub-seed for the step named by ``stream`` (e.g. ``"fit", 3``) of run ``seed``.

    Seeding :class:`random.Random` with a string hashes it with SHA-512, so the sub-seed does
    not depend on ``PYTHONHASHSEED``.
    """
    return random.Random("/".join(map(str, (seed, *stream)))).getrandbits(63)
