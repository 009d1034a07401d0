r"""Prior densities over the search space, fitted from expert demonstrations.

A prior says where the user believes the optimum (the normal pose) lies, as a density over the
searched angles in degrees, truncated to the search box. :mod:`rusopt_mobo.prior_guided` uses it
in BoTorch's ``PriorGuidedAcquisitionFunction`` (piBO) and for a prior-informed initial design.

Every prior here is a :class:`TruncatedGaussianMixturePrior`,

    ``pi(x) = (1 - eps) * sum_k w_k N(x; m_k, S_k) / Z + eps / V``   for ``x`` in the box,

with ``Z = sum_k w_k P_k(box)`` (the mass of the mixture inside the box, so the Gaussian part
integrates to 1 over the box), ``V`` the box's volume and ``eps = uniform_weight`` a defensive
uniform share: the density never falls below ``eps / V``, so a confidently wrong prior cannot
forbid any pose (piBO's recovery depends on that, and in log space it bounds the penalty a
wrong prior adds to the acquisition by ``log((1 - eps) max g + eps / V) - log(eps / V)``).
Outside the box the density is 0 (log density ``-inf``).

Two fitters build one from demonstration angles:

* :func:`fit_gaussian_prior`: one component, the weighted mean and covariance of the
  demonstrations, its standard deviations floored at ``min_sd_deg`` (a single demonstration, or
  several identical ones, give an isotropic Gaussian of that width);
* :func:`fit_kde_prior`: a Gaussian kernel density, one component per demonstration with the
  bandwidth matrix of Scott's rule, ``n_eff^(-2/(d+4)) * Cov``, floored at ``min_bandwidth_deg``;
  it keeps several modes (e.g. two experts who disagree) where the Gaussian averages them.

Weights are the demonstrations' quality (:func:`rusopt_mobo.demonstrations.demonstration_angles`).
The fit does not correct for truncation: demonstrations lie inside the limits by validation, and
the fitted density is renormalised to the box.
"""

from __future__ import annotations

import inspect
import math
import numbers
from typing import Any, Sequence

import numpy as np
import torch
from scipy.stats import multivariate_normal
from torch import Tensor
from torch.nn import Module

from rusopt_mobo.checks import as_real, check_positive
from rusopt_mobo.demonstrations import Demonstration, demonstration_angles
from rusopt_mobo.errors import InvalidArgumentError
from rusopt_mobo.seeding import check_seed
from rusopt_mobo.search_space import SearchSpace

PRIOR_KINDS: tuple[str, ...] = ("gaussian", "kde")
r"""The fitters :func:`fit_prior` knows by name."""

DEFAULT_UNIFORM_WEIGHT: float = 0.05
r"""The default defensive uniform share ``eps`` of a fitted prior."""

DEFAULT_MIN_SD_DEG: float = 1.0
r"""The default floor on a fitted Gaussian's standard deviations, degrees."""

_MAX_REJECTION_ROUNDS = 1000

MAX_SPREAD_BOX_WIDTHS: float = 10.0
r"""The widest SD floor or bandwidth, in widths of the search box's widest side.

At 10 widths a Gaussian's density changes by 0.5 % across the box, so a wider prior is flat there;
far wider, its mass in the box underflows (an SD of 1e10 deg) or its variance overflows (1e308)."""


def _box_mass(mean: np.ndarray, cov: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    # P(lo <= X <= hi) for X ~ N(mean, cov): exact per axis for a diagonal covariance, else
    # Genz's algorithm (scipy), seeded so that the same prior always has the same normaliser.
    sd = np.sqrt(np.diag(cov))
    off_diagonal = cov - np.diag(np.diag(cov))
    if np.allclose(off_diagonal, 0.0, atol=1e-12 * float(sd.max()) ** 2):
        z_hi = torch.special.ndtr(torch.as_tensor((hi - mean) / sd))
        z_lo = torch.special.ndtr(torch.as_tensor((lo - mean) / sd))
        return float(torch.prod(z_hi - z_lo))
    mvn = multivariate_normal(mean=mean, cov=cov, abseps=1e-8, releps=1e-8)
    return float(mvn.cdf(hi, lower_limit=lo, rng=np.random.default_rng(0)))


class TruncatedGaussianMixturePrior(Module):
    r"""A Gaussian mixture over probe angles (degrees), truncated to the search box, plus a
    defensive uniform share (the module docstring gives the density).

    As a BoTorch ``prior_module`` its ``forward`` maps ``batch_shape x q x d`` angles in degrees
    to ``batch_shape x q`` **log** densities (``PriorGuidedAcquisitionFunction(..., log=True)``);
    :meth:`prob` gives densities.

    Example:
        >>> space = SearchSpace("both", (-15.0, 15.0))
        >>> prior = TruncatedGaussianMixturePrior(
        ...     torch.tensor([[4.0, -6.0]]), torch.eye(2).unsqueeze(0) * 4.0, space.bounds_deg
        ... )
        >>> prior.log_prob(torch.tensor([[4.0, -6.0]], dtype=torch.double)).shape
        torch.Size([1])

    Args:
        means_deg: ``k x d`` component means, degrees.
        covariances_deg2: ``k x d x d`` component covariances, degrees squared, positive
            definite.
        bounds_deg: ``2 x d`` lower and upper bounds of the search box, degrees.
        weights: ``k`` non-negative component weights (default equal); normalised.
        uniform_weight: the uniform share ``eps`` in ``[0, 1)``.

    Raises:
        InvalidArgumentError: on inconsistent shapes, a covariance that is not positive
            definite, negative or all-zero weights, ``uniform_weight`` outside ``[0, 1)``, or a
            mixture with (numerically) no mass inside the box.
    """

    def __init__(
        self,
        means_deg: Tensor,
        covariances_deg2: Tensor,
        bounds_deg: Tensor,
        weights: Tensor | None = None,
        uniform_weight: float = DEFAULT_UNIFORM_WEIGHT,
    ) -> None:
        super().__init__()
        means = torch.as_tensor(means_deg, dtype=torch.double)
        covs = torch.as_tensor(covariances_deg2, dtype=torch.double)
        bounds = torch.as_tensor(bounds_deg, dtype=torch.double)
        if bounds.dim() != 2 or bounds.shape[0] != 2 or not bool((bounds[0] < bounds[1]).all()):
            raise InvalidArgumentError(
                f"bounds_deg must be 2 x d with lower < upper; got {bounds.tolist()}"
            )
        d = bounds.shape[-1]
        if means.dim() != 2 or means.shape[-1] != d or means.shape[0] < 1:
            raise InvalidArgumentError(
                f"means_deg must be k x {d}; got shape {tuple(means.shape)}"
            )
        k = means.shape[0]
        if tuple(covs.shape) != (k, d, d):
            raise InvalidArgumentError(
                f"covariances_deg2 must be {k} x {d} x {d}; got shape {tuple(covs.shape)}"
            )
        if not (bool(torch.isfinite(means).all()) and bool(torch.isfinite(covs).all())):
            raise InvalidArgumentError("means_deg and covariances_deg2 must be finite")
        w = torch.ones(k, dtype=torch.double) if weights is None else torch.as_tensor(
            weights, dtype=torch.double
        )
        if tuple(w.shape) != (k,) or not bool(torch.isfinite(w).all()) or bool((w < 0).any()):
            raise InvalidArgumentError(f"weights must be {k} finite numbers >= 0; got {w.tolist()}")
        if float(w.sum()) <= 0:
            raise InvalidArgumentError("weights must not all be zero")
        eps = as_real(uniform_weight)  # float() took "0.5" and raised a TypeError on None
        if eps is None or not (math.isfinite(eps) and 0.0 <= eps < 1.0):
            raise InvalidArgumentError(f"uniform_weight must be in [0, 1); got {uniform_weight!r}")
        try:
            scale_tril = torch.linalg.cholesky(covs)
        except RuntimeError:
            raise InvalidArgumentError(
                "covariances_deg2 must be positive definite (symmetric, eigenvalues > 0)"
            ) from None
        w = w / w.sum()
        lo, hi = bounds[0].numpy(), bounds[1].numpy()
        masses = torch.tensor(
            [_box_mass(m.numpy(), c.numpy(), lo, hi) for m, c in zip(means, covs)],
            dtype=torch.double,
        )
        mass = float((w * masses).sum())
        if not mass > 1e-12:
            raise InvalidArgumentError(
                f"the prior has no mass inside the search box {bounds.tolist()} (mass {mass:.3g})"
            )
        self.register_buffer("means_deg", means)
        self.register_buffer("covariances_deg2", covs)
        self.register_buffer("bounds_deg", bounds)
        self.register_buffer("weights", w)
        self.register_buffer("component_box_mass", masses)
        self.uniform_weight = eps
        self._scale_tril = scale_tril
        self._log_mass = math.log(mass)
        self._log_volume = float(torch.log(bounds[1] - bounds[0]).sum())

    @property
    def dim(self) -> int:
        r"""The number of searched angles ``d``."""
        return self.bounds_deg.shape[-1]

    @property
    def mean_deg(self) -> Tensor:
        r"""``d`` mean of the untruncated mixture, degrees (clipped to the box)."""
        mean = (self.weights.unsqueeze(-1) * self.means_deg).sum(0)
        return torch.minimum(torch.maximum(mean, self.bounds_deg[0]), self.bounds_deg[1])

    def _mixture(self) -> torch.distributions.MixtureSameFamily:
        return torch.distributions.MixtureSameFamily(
            torch.distributions.Categorical(probs=self.weights),
            torch.distributions.MultivariateNormal(self.means_deg, scale_tril=self._scale_tril),
            validate_args=False,
        )

    def log_prob(self, x_deg: Tensor) -> Tensor:
        r"""Log density at angles in degrees.

        Args:
            x_deg: ``... x d`` angles, degrees, in the search space's ``names`` order.

        Returns:
            ``...`` log densities, in log(1 / deg^d); ``-inf`` outside the box.
        """
        x = x_deg.to(self.means_deg)
        log_g = self._mixture().log_prob(x) - self._log_mass
        if self.uniform_weight > 0.0:
            log_u = torch.full_like(log_g, math.log(self.uniform_weight) - self._log_volume)
            log_p = torch.logaddexp(log_g + math.log1p(-self.uniform_weight), log_u)
        else:
            log_p = log_g
        inside = ((x >= self.bounds_deg[0]) & (x <= self.bounds_deg[1])).all(-1)
        return log_p.masked_fill(~inside, -math.inf)

    def prob(self, x_deg: Tensor) -> Tensor:
        r"""Density at angles in degrees: ``...`` values in 1 / deg^d, 0 outside the box."""
        return self.log_prob(x_deg).exp()

    def forward(self, X: Tensor) -> Tensor:
        r"""BoTorch's ``prior_module`` contract: ``batch_shape x q x d`` -> ``batch_shape x q``
        log densities."""
        return self.log_prob(X)

    def sample(self, n: int, seed: int) -> Tensor:
        r"""Draw ``n`` angles from the truncated prior, deterministically for a seed.

        Each draw comes from the uniform share with probability ``uniform_weight``, else from
        the mixture by rejection (draws outside the box are redrawn).

        Args:
            n: the number of draws, ``>= 0``.
            seed: seeds a local generator; the global RNG is untouched.

        Returns:
            An ``n x d`` double tensor of angles in the box, degrees.
        """
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 0:
            raise InvalidArgumentError(f"n must be an integer >= 0; got {n!r}")
        generator = torch.Generator().manual_seed(check_seed(seed))
        lo, hi = self.bounds_deg[0], self.bounds_deg[1]
        out = torch.empty(n, self.dim, dtype=torch.double)
        uniform = torch.rand(n, generator=generator, dtype=torch.double) < self.uniform_weight
        n_uniform = int(uniform.sum())
        out[uniform] = lo + (hi - lo) * torch.rand(
            n_uniform, self.dim, generator=generator, dtype=torch.double
        )
        todo = (~uniform).nonzero().flatten().tolist()
        for _ in range(_MAX_REJECTION_ROUNDS):
            if not todo:
                break
            m = max(2 * len(todo), 16)
            comp = torch.multinomial(self.weights, m, replacement=True, generator=generator)
            z = torch.randn(m, self.dim, generator=generator, dtype=torch.double)
            draws = self.means_deg[comp] + (self._scale_tril[comp] @ z.unsqueeze(-1)).squeeze(-1)
            ok = draws[((draws >= lo) & (draws <= hi)).all(-1)]
            take = min(len(todo), ok.shape[0])
            out[todo[:take]] = ok[:take]
            todo = todo[take:]
        if todo:  # the mixture's box mass is tiny: fall back on the uniform share
            out[todo] = lo + (hi - lo) * torch.rand(
                len(todo), self.dim, generator=generator, dtype=torch.double
            )
        return out

    def extra_repr(self) -> str:
        return (
            f"components={self.means_deg.shape[0]}, d={self.dim}, "
            f"uniform_weight={self.uniform_weight:g}"
        )


def _check_points(
    x_deg: Tensor, bounds_deg: Tensor, weights: Tensor | None
) -> tuple[Tensor, Tensor]:
    x = torch.as_tensor(x_deg, dtype=torch.double)
    d = bounds_deg.shape[-1]
    if x.dim() != 2 or x.shape[-1] != d or x.shape[0] < 1:
        raise InvalidArgumentError(f"x_deg must be n x {d} with n >= 1; got {tuple(x.shape)}")
    if not bool(torch.isfinite(x).all()):
        raise InvalidArgumentError("x_deg must be finite")
    w = torch.ones(x.shape[0], dtype=torch.double) if weights is None else torch.as_tensor(
        weights, dtype=torch.double
    )
    if (
        tuple(w.shape) != (x.shape[0],)
        or not bool(torch.isfinite(w).all())
        or bool((w < 0).any())
        or float(w.sum()) <= 0
    ):
        raise InvalidArgumentError(
            f"weights must be {x.shape[0]} finite numbers >= 0, not all zero; got {w.tolist()}"
        )
    return x, w / w.sum()


def _weighted_cov(x: Tensor, w: Tensor) -> Tensor:
    # The reliability-weighted (unbiased) covariance; 0 for one effective point.
    mean = (w.unsqueeze(-1) * x).sum(0)
    dx = x - mean
    cov = (w.view(-1, 1, 1) * dx.unsqueeze(-1) * dx.unsqueeze(-2)).sum(0)
    denom = 1.0 - float((w**2).sum())
    return cov / denom if denom > 1e-12 else torch.zeros_like(cov)


def _check_spread(name: str, value: Any, bounds: Tensor) -> float:
    """``value`` as a float in ``(0, MAX_SPREAD_BOX_WIDTHS x the box's widest side]``."""
    value = check_positive(name, value)
    top = MAX_SPREAD_BOX_WIDTHS * float((bounds[1] - bounds[0]).max())
    if value > top:
        raise InvalidArgumentError(
            f"{name}={value:g} is too large: at most {MAX_SPREAD_BOX_WIDTHS:g} times the search box's "
            f"widest side ({top:g} deg here); a wider prior is flat over the box"
        )
    return value


def _floor_eigenvalues(cov: Tensor, floor_deg: float, name: str = "min_sd_deg") -> Tensor:
    cov = 0.5 * (cov + cov.transpose(-1, -2))
    values, vectors = torch.linalg.eigh(cov)
    values = values.clamp_min(floor_deg**2)
    floored = vectors @ torch.diag_embed(values) @ vectors.transpose(-1, -2)
    if torch.linalg.cholesky_ex(floored).info.any():
        # A floor so small that the spread of collinear or repeated points stays singular.
        raise InvalidArgumentError(
            f"{name}={floor_deg:g} is too small: the demonstrations' spread is singular along "
            "an axis (collinear or repeated points); use a larger floor"
        )
    return floored


def fit_gaussian_prior(
    x_deg: Tensor,
    bounds_deg: Tensor,
    *,
    weights: Tensor | None = None,
    min_sd_deg: float = DEFAULT_MIN_SD_DEG,
    uniform_weight: float = DEFAULT_UNIFORM_WEIGHT,
) -> TruncatedGaussianMixturePrior:
    r"""A truncated Gaussian prior: the weighted mean and covariance of demonstration angles.

    Args:
        x_deg: ``n x d`` demonstrated angles, degrees.
        bounds_deg: ``2 x d`` search bounds, degrees.
        weights: ``n`` non-negative weights (e.g. the quality), default equal.
        min_sd_deg: floor on the standard deviation along every principal axis, degrees: the
            spread of a few demonstrations underestimates the uncertainty at a new contact.
        uniform_weight: the defensive uniform share ``eps``.

    Returns:
        A one-component :class:`TruncatedGaussianMixturePrior`.

    Raises:
        InvalidArgumentError: on bad shapes, non-finite angles, bad weights or a floor <= 0.
    """
    bounds = torch.as_tensor(bounds_deg, dtype=torch.double)
    x, w = _check_points(x_deg, bounds, weights)
    min_sd_deg = _check_spread("min_sd_deg", min_sd_deg, bounds)
    mean = (w.unsqueeze(-1) * x).sum(0)
    cov = _floor_eigenvalues(_weighted_cov(x, w), min_sd_deg)
    return TruncatedGaussianMixturePrior(
        mean.unsqueeze(0), cov.unsqueeze(0), bounds, uniform_weight=uniform_weight
    )


def fit_kde_prior(
    x_deg: Tensor,
    bounds_deg: Tensor,
    *,
    weights: Tensor | None = None,
    bandwidth_deg: float | None = None,
    min_bandwidth_deg: float = DEFAULT_MIN_SD_DEG,
    uniform_weight: float = DEFAULT_UNIFORM_WEIGHT,
) -> TruncatedGaussianMixturePrior:
    r"""A truncated Gaussian kernel density of demonstration angles.

    Args:
        x_deg: ``n x d`` demonstrated angles, degrees.
        bounds_deg: ``2 x d`` search bounds, degrees.
        weights: ``n`` non-negative weights (e.g. the quality), default equal.
        bandwidth_deg: an isotropic kernel standard deviation, degrees; default Scott's rule,
            kernel covariance ``n_eff^(-2/(d+4)) * Cov`` with ``n_eff = 1 / sum w_i^2``.
        min_bandwidth_deg: floor on the kernel's standard deviation along every principal
            axis, degrees (Scott's rule collapses for identical demonstrations).
        uniform_weight: the defensive uniform share ``eps``.

    Returns:
        A :class:`TruncatedGaussianMixturePrior` with one component per demonstration.

    Raises:
        InvalidArgumentError: on bad shapes, non-finite angles, bad weights or a bandwidth
            <= 0.
    """
    bounds = torch.as_tensor(bounds_deg, dtype=torch.double)
    x, w = _check_points(x_deg, bounds, weights)
    min_bandwidth_deg = _check_spread("min_bandwidth_deg", min_bandwidth_deg, bounds)
    d = x.shape[-1]
    if bandwidth_deg is not None:
        h = _check_spread("bandwidth_deg", bandwidth_deg, bounds)
        kernel = torch.eye(d, dtype=torch.double) * h**2
    else:
        n_eff = 1.0 / float((w**2).sum())
        kernel = _weighted_cov(x, w) * n_eff ** (-2.0 / (d + 4))
    kernel = _floor_eigenvalues(kernel, min_bandwidth_deg, "min_bandwidth_deg")
    keep = w > 0
    x, w = x[keep], w[keep]
    return TruncatedGaussianMixturePrior(
        x, kernel.expand(x.shape[0], d, d).clone(), bounds, weights=w, uniform_weight=uniform_weight
    )


def fit_prior(
    demonstrations: Sequence[Demonstration],
    space: SearchSpace,
    kind: str = "gaussian",
    **options: float,
) -> TruncatedGaussianMixturePrior:
    r"""Fit a prior over ``space`` from demonstrations, weighted by their quality.

    Args:
        demonstrations: at least one demonstration (see :mod:`rusopt_mobo.demonstrations`).
        space: the search space; the prior is over its searched angles, truncated to its box.
        kind: ``"gaussian"`` (:func:`fit_gaussian_prior`) or ``"kde"`` (:func:`fit_kde_prior`).
        **options: keyword options of that fitter (``min_sd_deg``, ``bandwidth_deg``,
            ``min_bandwidth_deg``, ``uniform_weight``).

    Returns:
        The fitted prior.

    Raises:
        InvalidArgumentError: on an unknown ``kind`` or options the fitter does not take.
        DemonstrationError: if there are no demonstrations or every quality is 0.
    """
    x_deg, weights = demonstration_angles(demonstrations, space)
    fitters = {"gaussian": fit_gaussian_prior, "kde": fit_kde_prior}
    if not isinstance(kind, str) or kind not in fitters:
        raise InvalidArgumentError(f"unknown prior kind {kind!r}; allowed: {', '.join(PRIOR_KINDS)}")
    fitter = fitters[kind]
    try:
        inspect.signature(fitter).bind(x_deg, space.bounds_deg, weights=weights, **options)
    except TypeError:
        raise InvalidArgumentError(
            f"prior kind {kind!r} does not take option(s) {', '.join(sorted(options))}"
        ) from None
    return fitter(x_deg, space.bounds_deg, weights=weights, **options)
