r"""The probe-orientation search space: which rotations are searched and within what limits.

Angles are in degrees relative to the nominal frame at the contact point (DESIGN.md section 2).
In-plane rotation turns the probe within the imaging plane (about probe y); out-plane rotation
tilts the imaging plane (about probe x).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from botorch.utils.sampling import draw_sobol_samples
from torch import Tensor

from rusopt_mobo.checks import check_int
from rusopt_mobo.errors import InvalidSearchSpaceError
from rusopt_mobo.seeding import check_seed

ROTATIONS: tuple[str, ...] = ("in-plane", "out-plane", "both")
r"""The rotations a search can cover; ``"both"`` searches in-plane and out-plane jointly."""

MAX_LIMIT_DEG: float = 45.0
r"""The largest absolute search limit, degrees (the paper's widest limits are well inside)."""

LIMITS_SLACK_DEG: float = 1e-6
r"""How far past its limits :meth:`SearchSpace.angles_deg` takes a point, degrees (round-off of
the optimisers and of the unit-cube transforms)."""

_AXES: dict[str, tuple[str, ...]] = {
    "in-plane": ("in_plane",),
    "out-plane": ("out_plane",),
    "both": ("in_plane", "out_plane"),
}


@dataclass(frozen=True)
class SearchSpace:
    r"""A box of probe angles, the same limits on each searched axis.

    Example:
        >>> space = SearchSpace("both", (-15.0, 15.0))
        >>> space.dim, space.names
        (2, ('in_plane', 'out_plane'))

    Args:
        rotation: one of :data:`ROTATIONS`.
        limits_deg: ``(lo, hi)`` limits in degrees, ``-45 <= lo < hi <= 45``.

    Raises:
        InvalidSearchSpaceError: on an unknown rotation or limits that are not finite, not
            strictly increasing or outside ``[-MAX_LIMIT_DEG, MAX_LIMIT_DEG]``.
    """

    rotation: str
    limits_deg: tuple[float, float]

    def __post_init__(self) -> None:
        if self.rotation not in ROTATIONS:
            raise InvalidSearchSpaceError(
                f"unknown rotation {self.rotation!r}; allowed: {', '.join(ROTATIONS)}"
            )
        try:
            # float() takes "12" and True; a string of two digits would unpack as two limits.
            if isinstance(self.limits_deg, (str, bytes)):
                raise TypeError
            values = tuple(self.limits_deg)  # once: an iterator is read a single time
            if any(isinstance(v, (str, bytes, bool)) for v in values):
                raise TypeError
            lo, hi = (float(v) for v in values)
        except (TypeError, ValueError):
            raise InvalidSearchSpaceError(
                f"limits_deg must be two numbers (lo, hi); got {self.limits_deg!r}"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise InvalidSearchSpaceError(f"limits_deg must be finite; got ({lo}, {hi})")
        if not lo < hi:
            raise InvalidSearchSpaceError(
                f"limits_deg must satisfy lo < hi; got ({lo}, {hi})"
            )
        if lo < -MAX_LIMIT_DEG or hi > MAX_LIMIT_DEG:
            raise InvalidSearchSpaceError(
                f"limits_deg ({lo}, {hi}) outside the allowed "
                f"[-{MAX_LIMIT_DEG}, {MAX_LIMIT_DEG}] degrees"
            )
        # Normalise to a tuple of floats so equal spaces compare and hash equal.
        object.__setattr__(self, "limits_deg", (lo, hi))

    @property
    def dim(self) -> int:
        r"""The number of searched angles: 1 for a single rotation, 2 for ``"both"``."""
        return len(_AXES[self.rotation])

    @property
    def names(self) -> tuple[str, ...]:
        r"""The searched axes in column order: ``in_plane`` before ``out_plane``."""
        return _AXES[self.rotation]

    @property
    def bounds_deg(self) -> Tensor:
        r"""A ``2 x d`` double tensor of lower and upper bounds, degrees."""
        lo, hi = self.limits_deg
        return torch.tensor([[lo] * self.dim, [hi] * self.dim], dtype=torch.double)

    def angles_deg(self, x_deg: Tensor) -> dict[str, float]:
        r"""Both probe angles of a point in this space.

        Args:
            x_deg: a ``d`` tensor of searched angles, degrees, in :attr:`names` order.

        Returns:
            ``{"in_plane": ..., "out_plane": ...}`` in degrees; the axis not searched is 0.0.

        Raises:
            InvalidSearchSpaceError: if ``x_deg`` does not have shape ``(d,)``, or an angle is
                not finite or outside the limits (by more than :data:`LIMITS_SLACK_DEG`): an
                objective called at 40 deg in a [-15, 15] space measured there in silence.
        """
        x_deg = torch.as_tensor(x_deg, dtype=torch.double)
        if tuple(x_deg.shape) != (self.dim,):
            raise InvalidSearchSpaceError(
                f"x_deg must have shape ({self.dim},) for rotation {self.rotation!r}; "
                f"got {tuple(x_deg.shape)}"
            )
        lo, hi = self.limits_deg
        if not bool(torch.isfinite(x_deg).all()) or bool(((x_deg < lo - LIMITS_SLACK_DEG) | (x_deg > hi + LIMITS_SLACK_DEG)).any()):
            raise InvalidSearchSpaceError(
                f"x_deg {[round(v, 6) for v in x_deg.tolist()]} is outside the search space's limits [{lo:g}, {hi:g}] deg"
            )
        angles = {"in_plane": 0.0, "out_plane": 0.0}
        for name, value in zip(self.names, x_deg.tolist()):
            angles[name] = float(value)
        return angles

    def sample_sobol(self, n: int, seed: int) -> Tensor:
        r"""A scrambled Sobol' design in the box (BoTorch's ``draw_sobol_samples``), seeded.

        Space-filling where ``n`` uniform draws may cluster: with the few initial poses of a
        probe normalisation, two close draws waste a reading.

        Args:
            n: the number of points, ``n >= 0``.
            seed: seeds the scrambling; the global RNG is untouched.

        Returns:
            An ``n x d`` double tensor of angles, degrees.
        """
        n, seed = check_int("n", n, 0), check_seed(seed)
        if n == 0:
            return torch.empty(0, self.dim, dtype=torch.double)
        # torch's SobolEngine computes its first point in the default dtype and then casts it, so
        # under torch.set_default_dtype(torch.float64) the same seed gave another first pose
        # (1.7e-7 deg off, and a different run after it): drawn under float32 always.
        default = torch.get_default_dtype()
        torch.set_default_dtype(torch.float32)
        try:
            return draw_sobol_samples(self.bounds_deg, n=n, q=1, seed=seed).reshape(n, self.dim)
        finally:
            torch.set_default_dtype(default)

    def sample_uniform(self, n: int, seed: int) -> Tensor:
        r"""Draw points uniformly in the box, deterministically for a seed.

        Args:
            n: the number of points, ``n >= 0``.
            seed: seeds a local ``torch.Generator``; the global RNG is untouched.

        Returns:
            An ``n x d`` double tensor of angles, degrees.
        """
        n, seed = check_int("n", n, 0), check_seed(seed)
        generator = torch.Generator().manual_seed(seed)
        u = torch.rand(n, self.dim, generator=generator, dtype=torch.double)
        lo, hi = self.limits_deg
        return lo + (hi - lo) * u
