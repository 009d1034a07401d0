r"""A lean loss closure for fitting small exact GPs: the same marginal likelihood, less overhead.

``fit_gpytorch_mll`` spends almost all of its time, at the tens of points a probe normalisation
has, in GPyTorch's generic machinery (lazy linear operators, module calls, distribution objects)
rather than in arithmetic: about 8 ms per loss evaluation at 30 points, 30-40 evaluations per
fit. :func:`lean_mll_closure` computes the *same* objective, the negative exact marginal log
likelihood plus the log priors divided by the number of points (what
``ExactMarginalLogLikelihood`` returns), directly with dense torch operations for the model this
package uses: a single-output ``SingleTaskGP`` with a constant mean, an RBF kernel (optionally
inside a ``ScaleKernel``) and a homoskedastic Gaussian likelihood. It reads every hyper-parameter
through its own constraint and every prior from the modules (``model.named_priors()``), so priors,
bounds and transforms stay GPyTorch's. The optimiser, its bounds, the retries and the warnings are
still BoTorch's: the closure is handed to ``fit_gpytorch_mll(mll, closure=...)``.

Any other model (batched or multi-output, other kernels or likelihoods, learnable input
transforms, active dimensions) gets ``None``, and the caller falls back to BoTorch's own closure.
Tests check value and gradient against BoTorch's closure on random hyper-parameters.

:func:`analytic_map_fit` goes one step further for the same models (and a ``LinearMean``): the
gradient in closed form, in NumPy, under the same L-BFGS-B, bounds and starting point, without
autograd or module calls per step; :func:`rusopt_mobo.fit_model` uses it first and falls
back to ``fit_gpytorch_mll``. Tests check that it reaches BoTorch's optimum.
"""

from __future__ import annotations

import functools
import math
from typing import Callable

import numpy as np
import scipy.linalg
import scipy.linalg.lapack
import scipy.optimize
import scipy.special
import torch
from botorch.models import SingleTaskGP
from botorch.optim.closures import ForwardBackwardClosure
from botorch.optim.utils import get_parameters, get_parameters_and_bounds
from gpytorch.kernels import RBFKernel, ScaleKernel
from gpytorch.likelihoods import GaussianLikelihood
from gpytorch.means import ConstantMean, LinearMean
from gpytorch.mlls import ExactMarginalLogLikelihood
from gpytorch.priors import GammaPrior, LogNormalPrior, NormalPrior
from linear_operator.utils.cholesky import psd_safe_cholesky
from threadpoolctl import ThreadpoolController
from torch import Tensor

__all__ = ["analytic_map_fit", "lean_mll_closure"]


def _supported(mll: ExactMarginalLogLikelihood, linear_mean: bool = False) -> bool:
    model = mll.model
    if not isinstance(mll, ExactMarginalLogLikelihood) or type(model) is not SingleTaskGP:
        return False
    if model.num_outputs != 1 or len(model.train_inputs) != 1 or model.train_targets.dim() != 1:
        return False
    means = (ConstantMean, LinearMean) if linear_mean else (ConstantMean,)
    if type(model.mean_module) not in means or type(model.likelihood) is not GaussianLikelihood:
        return False
    if isinstance(model.mean_module, LinearMean) and model.mean_module.bias is None:
        return False
    kernel = model.covar_module
    base = kernel.base_kernel if isinstance(kernel, ScaleKernel) else kernel
    if type(base) is not RBFKernel or base.active_dims is not None or isinstance(kernel, ScaleKernel) and kernel.active_dims is not None:
        return False
    if kernel.batch_shape != torch.Size([]) or base.batch_shape != torch.Size([]):
        return False
    if model.likelihood.noise_covar.raw_noise.numel() != 1:
        return False
    transform = getattr(model, "input_transform", None)
    if transform is not None and any(p.requires_grad for p in transform.parameters()):
        return False
    # Added loss terms (variational and the like) are not in the lean objective.
    return not any(True for _ in model.added_loss_terms())


def lean_mll_closure(mll: ExactMarginalLogLikelihood) -> ForwardBackwardClosure | None:
    r"""A forward-backward closure for ``fit_gpytorch_mll``, or ``None`` if the model is not covered.

    Args:
        mll: the exact marginal log likelihood of a single-output ``SingleTaskGP`` with
            ``ConstantMean``, ``[ScaleKernel(]RBFKernel[)]`` and ``GaussianLikelihood``.

    Returns:
        A closure returning ``(loss, grads)`` over ``get_parameters(mll, requires_grad=True)``,
        the loss being ``-ExactMarginalLogLikelihood`` (priors included); ``None`` otherwise.
    """
    if not _supported(mll):
        return None
    model = mll.model
    with torch.no_grad():
        X = model.transform_inputs(model.train_inputs[0]).detach()
    y = model.train_targets.detach()
    n = y.shape[-1]
    kernel = model.covar_module
    scaled = isinstance(kernel, ScaleKernel)
    base = kernel.base_kernel if scaled else kernel
    noise_covar = model.likelihood.noise_covar
    mean = model.mean_module
    priors = list(model.named_priors())  # as ExactMarginalLogLikelihood: the model's, once each
    eye = torch.eye(n, dtype=X.dtype, device=X.device)
    log_2pi = math.log(2.0 * math.pi)

    # Squared differences per dimension, once: each step then costs one (n^2 x d) @ (d) product.
    diff2 = (X.unsqueeze(-2) - X.unsqueeze(-3)).pow(2).reshape(n * n, X.shape[-1])

    def loss() -> Tensor:
        inv_ls2 = base.lengthscale.reshape(-1).pow(-2)  # (d,) or (1,) without ARD
        K = torch.exp(-0.5 * (diff2 * inv_ls2).sum(-1).reshape(n, n))
        if scaled:
            K = kernel.outputscale * K
        K = K + noise_covar.noise.reshape(()) * eye
        r = (y - mean.constant.reshape(())).unsqueeze(-1)
        L = psd_safe_cholesky(K)  # GPyTorch's own: jitter on failure, NotPSDError at the end
        alpha = torch.cholesky_solve(r, L)
        log_lik = -0.5 * (r * alpha).sum() - torch.log(torch.diagonal(L)).sum() - 0.5 * n * log_2pi
        for _, module, prior, closure, _ in priors:
            log_lik = log_lik + prior.log_prob(closure(module)).sum()
        return -log_lik / n

    return ForwardBackwardClosure(forward=loss, parameters=get_parameters(mll, requires_grad=True))


# --- Analytic MAP fit -------------------------------------------------------------------------
#
# The closure above still pays torch's autograd and per-operation dispatch, about 1 ms per step
# at these sizes. For the covered model the gradient of the objective has a closed form
# (d log p(y) / d theta = tr((alpha alpha^T - K^-1) dK/dtheta) / 2), and at tens of points the
# whole objective and gradient cost tens of microseconds in NumPy. ``analytic_map_fit`` runs the
# same optimiser as ``fit_gpytorch_mll`` (scipy's L-BFGS-B with its default options) over the
# same raw parameters, starting point and bounds (BoTorch's ``get_parameters_and_bounds``), and
# writes the optimum back into the model. Anything it does not cover returns ``None`` so the
# caller can use BoTorch's own fit, and so does a run that does not end in L-BFGS-B's success.

_SOFTPLUS = torch.nn.functional.softplus


def _constraint_map(constraint) -> tuple[str, float] | None:
    """``("identity", lower)`` or ``("softplus", lower)`` for a lower-bound constraint, else ``None``."""
    if constraint is None:
        return ("identity", -math.inf)
    upper = float(torch.as_tensor(constraint.upper_bound).reshape(-1)[0])
    lower = float(torch.as_tensor(constraint.lower_bound).reshape(-1)[0])
    if torch.as_tensor(constraint.lower_bound).numel() != 1 or math.isfinite(upper):
        return None
    if not constraint.enforced:
        return ("identity", lower)
    transform = getattr(constraint, "_transform", None)
    if transform is _SOFTPLUS or isinstance(transform, torch.nn.Softplus) and transform.beta == 1:
        return ("softplus", lower)
    return None


def _log_prior_and_grad(prior) -> Callable[[np.ndarray], tuple[float, np.ndarray]] | None:
    """``x -> (sum log p(x), d/dx)`` for GPyTorch's LogNormal, Gamma and Normal priors with scalar
    parameters; ``None`` for any other prior."""
    if isinstance(prior, LogNormalPrior):
        mu, sigma = float(prior.loc.reshape(-1)[0]), float(prior.scale.reshape(-1)[0])
        if prior.loc.numel() != 1 or prior.scale.numel() != 1:
            return None
        const = -math.log(sigma) - 0.5 * math.log(2 * math.pi)

        def f(x: np.ndarray) -> tuple[float, np.ndarray]:
            z = (np.log(x) - mu) / sigma
            return float(np.sum(const - np.log(x) - 0.5 * z * z)), (-1.0 - z / sigma) / x

        return f
    if isinstance(prior, GammaPrior):
        if prior.concentration.numel() != 1 or prior.rate.numel() != 1:
            return None
        a, b = float(prior.concentration.reshape(-1)[0]), float(prior.rate.reshape(-1)[0])
        const = a * math.log(b) - math.lgamma(a)

        def f(x: np.ndarray) -> tuple[float, np.ndarray]:
            return float(np.sum(const + (a - 1.0) * np.log(x) - b * x)), (a - 1.0) / x - b

        return f
    if isinstance(prior, NormalPrior):
        if prior.loc.numel() != 1 or prior.scale.numel() != 1:
            return None
        mu, sigma = float(prior.loc.reshape(-1)[0]), float(prior.scale.reshape(-1)[0])
        const = -math.log(sigma) - 0.5 * math.log(2 * math.pi)

        def f(x: np.ndarray) -> tuple[float, np.ndarray]:
            z = (x - mu) / sigma
            return float(np.sum(const - 0.5 * z * z)), -z / sigma

        return f
    return None


# Which hyper-parameter each covered prior is on, by the prior's name in ``named_priors``.
_PRIOR_TARGETS = {
    "likelihood.noise_covar.noise_prior": "noise",
    "covar_module.outputscale_prior": "outputscale",
    "covar_module.base_kernel.lengthscale_prior": "lengthscale",
    "covar_module.lengthscale_prior": "lengthscale",
    "mean_module.mean_prior": "constant",
}


def analytic_map_fit(mll: ExactMarginalLogLikelihood) -> bool:
    r"""Fit the covered model's hyper-parameters with a closed-form gradient; ``False`` if not done.

    The objective is the one ``fit_gpytorch_mll`` minimises for this model (the negative exact
    marginal log likelihood plus log priors, over the number of points; see
    :func:`lean_mll_closure`), minimised by scipy's L-BFGS-B from the model's current
    hyper-parameters within BoTorch's bounds. On success the optimum is written into the model,
    which is left in eval mode, as ``fit_gpytorch_mll`` leaves it.

    Args:
        mll: the exact marginal log likelihood of a single-output ``SingleTaskGP`` with a
            ``ConstantMean`` or ``LinearMean``, ``[ScaleKernel(]RBFKernel[)]`` and a
            ``GaussianLikelihood``, whose constraints are lower bounds (identity or softplus)
            and whose priors are LogNormal, Gamma or Normal with scalar parameters.

    Returns:
        ``True`` if the model was fitted; ``False`` if it is not covered or L-BFGS-B did not
        report success (the model's parameters are then unchanged).
    """
    if not _supported(mll, linear_mean=True):
        return False
    model = mll.model
    kernel = model.covar_module
    scaled = isinstance(kernel, ScaleKernel)
    base = kernel.base_kernel if scaled else kernel
    noise_covar = model.likelihood.noise_covar
    mean = model.mean_module
    # The hyper-parameters: (role, module, raw attribute name, constraint).
    linear = isinstance(mean, LinearMean)
    roles = (
        {"constant": (mean, "bias", None), "weights": (mean, "weights", None)}
        if linear
        else {"constant": (mean, "raw_constant" if hasattr(mean, "raw_constant") else "constant", None)}
    )
    roles |= {
        "noise": (noise_covar, "raw_noise", noise_covar.raw_noise_constraint),
        "lengthscale": (base, "raw_lengthscale", base.raw_lengthscale_constraint),
    }
    if scaled:
        roles["outputscale"] = (kernel, "raw_outputscale", kernel.raw_outputscale_constraint)
    maps = {}
    for role, (module, attr, constraint) in roles.items():
        if getattr(module, attr) is None:
            return False
        if role in ("constant", "weights"):
            constraint = getattr(module, "raw_constant_constraint", None)
        cmap = _constraint_map(constraint)
        if cmap is None:
            return False
        maps[role] = cmap
    priors: dict[str, list] = {role: [] for role in roles}
    for name, _, prior, _, _ in model.named_priors():
        role = _PRIOR_TARGETS.get(name)
        fn = _log_prior_and_grad(prior)
        if role is None or role not in roles or fn is None:
            return False
        priors[role].append(fn)
    parameters, bounds = get_parameters_and_bounds(mll)
    trainable = {id(p) for p in parameters.values() if p.requires_grad}
    tensors = {role: getattr(module, attr) for role, (module, attr, _) in roles.items()}
    order = [role for role in roles if id(tensors[role]) in trainable]
    if len(order) != len(trainable):  # a trainable parameter outside the covered ones
        return False

    with torch.no_grad():
        X = model.transform_inputs(model.train_inputs[0]).detach().cpu().numpy()
    y = model.train_targets.detach().cpu().numpy()
    n, d = X.shape
    diff2 = (X[:, None, :] - X[None, :, :]) ** 2  # n x n x d
    sizes = {role: tensors[role].numel() for role in order}
    if sizes.get("lengthscale", 1) not in (1, d):
        return False
    fixed = {role: tensors[role].detach().cpu().numpy().reshape(-1).astype(float) for role in roles}

    def constrained(role: str, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        kind, lower = maps[role]
        if kind == "identity":
            return raw, np.ones_like(raw)
        value = np.logaddexp(0.0, raw)  # softplus, as GPyTorch's constraint transform
        return value + lower, scipy.special.expit(raw)

    def split(z: np.ndarray) -> dict[str, np.ndarray]:
        out, i = dict(fixed), 0
        for role in order:
            out[role] = z[i : i + sizes[role]]
            i += sizes[role]
        return out

    log_2pi = math.log(2.0 * math.pi)

    def objective(z: np.ndarray) -> tuple[float, np.ndarray]:
        raw = split(z)
        values, slopes = {}, {}
        for role in roles:
            values[role], slopes[role] = constrained(role, raw[role])
        ls = values["lengthscale"]
        scaled_d2 = diff2 / (ls * ls)  # n x n x d (broadcasts a shared length-scale)
        R = np.exp(-0.5 * scaled_d2.sum(-1))
        s = float(values["outputscale"][0]) if scaled else 1.0
        K = s * R
        K.flat[:: n + 1] += float(values["noise"][0])
        L = _cholesky(K)
        K_inv, info = scipy.linalg.lapack.dpotri(L, lower=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"dpotri failed with info {info}")
        K_inv = np.tril(K_inv) + np.tril(K_inv, -1).T
        r = y - float(values["constant"][0])
        if linear:
            r = r - X @ values["weights"]
        alpha = K_inv @ r
        log_lik = -0.5 * float(r @ alpha) - float(np.log(np.diag(L)).sum()) - 0.5 * n * log_2pi
        W = np.outer(alpha, alpha) - K_inv
        grads = {
            "constant": np.array([alpha.sum()]),
            "weights": X.T @ alpha if linear else None,
            "noise": np.array([0.5 * np.trace(W)]),
        }
        WR = W * R
        if scaled:
            grads["outputscale"] = np.array([0.5 * float(WR.sum())])
        # dK/dl_j = s R * diff2_j / l_j^3
        g_ls = 0.5 * s * (WR.reshape(-1) @ scaled_d2.reshape(n * n, d)) / ls
        grads["lengthscale"] = g_ls if ls.size == d else np.array([g_ls.sum()])
        for role, fns in priors.items():
            for fn in fns:
                lp, dlp = fn(values[role])
                log_lik += lp
                grads[role] = grads[role] + dlp
        g = np.concatenate([grads[role] * slopes[role] for role in order])
        return -log_lik / n, -g / n

    z0 = np.concatenate([fixed[role] for role in order])
    names = {id(p): name for name, p in parameters.items()}
    box = []
    for role in order:
        lo, hi = bounds.get(names[id(tensors[role])], (None, None))
        lo = None if lo is None or not math.isfinite(float(lo)) else float(lo)
        hi = None if hi is None or not math.isfinite(float(hi)) else float(hi)
        box += [(lo, hi)] * sizes[role]
    try:
        # L-BFGS-B's line search may probe hyper-parameters where the loss overflows; it backs
        # off from an infinite loss, so the warnings are noise. One BLAS thread: at these sizes
        # threads cost more than they save, and OpenBLAS's spinning threads slow every process
        # down by orders of magnitude when the cores are shared (a parallel study).
        with np.errstate(all="ignore"), _blas_controller().limit(limits=1, user_api="blas"):
            result = scipy.optimize.minimize(objective, z0, jac=True, method="L-BFGS-B", bounds=box)
    except (np.linalg.LinAlgError, FloatingPointError, ValueError):
        return False
    if not result.success or not np.all(np.isfinite(result.x)):
        return False
    with torch.no_grad():
        for role, value in split(result.x).items():
            if role in order:
                t = tensors[role]
                t.copy_(torch.as_tensor(value, dtype=t.dtype, device=t.device).reshape(t.shape))
    mll.eval()
    return True


@functools.lru_cache(maxsize=1)
def _blas_controller() -> ThreadpoolController:
    """One controller of the loaded BLAS libraries (entering its ``limit`` costs ~15 us)."""
    return ThreadpoolController()


def _cholesky(K: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor, with GPyTorch's jitter schedule (1e-8 for doubles, x10, 3 tries)."""
    L, info = scipy.linalg.lapack.dpotrf(K, lower=1, clean=1)
    jitter = 1e-8
    for _ in range(3):
        if info == 0:
            return L
        L, info = scipy.linalg.lapack.dpotrf(K + jitter * np.eye(K.shape[0]), lower=1, clean=1)
        jitter *= 10.0
    if info == 0:
        return L
    raise np.linalg.LinAlgError("covariance not positive definite after jitter")
