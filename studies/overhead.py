"""BO overhead per iteration of ``best``'s loop against BoTorch's default loop, in the same run.

One iteration's overhead is the time from a training set of ``n`` points to the next pose, without
the force reading. Ours: ``best``'s composition, :func:`rusopt_mobo.paper_gp` refit by L-BFGS-B
from the previous fit's hyper-parameters (as :func:`rusopt_mobo.run_bo` does; closed-form
gradient, :func:`rusopt_mobo.fitting.analytic_map_fit`) and LogEI maximised by
:func:`rusopt_mobo.maximize_acquisition` (dense grid refined on finer local grids). ``best``'s
returned pose (the friction circle's fit, :mod:`rusopt_mobo.friction_circle`) is not needed to
choose the next reading and is not part of it; the benchmark's ``ms_per_iteration`` includes it,
since the study records the returned pose after every reading. The baseline, on the
same data: SingleTaskGP + ``fit_gpytorch_mll`` + LogEI through ``optimize_acqf`` with 8 restarts
from 256 raw samples (``benchmarks/loop_overhead.py`` measures the same baseline against the
paper's EI). Seconds depend on the machine and its load; the ratio is measured side by side.
"""

from __future__ import annotations

import statistics
import time
from typing import Any, Sequence

import torch
from botorch.acquisition import LogExpectedImprovement
from botorch.fit import fit_gpytorch_mll
from botorch.models import SingleTaskGP
from botorch.models.transforms import Normalize, Standardize
from botorch.optim import optimize_acqf
from gpytorch.mlls import ExactMarginalLogLikelihood

from rusopt_mobo import build_acquisition, fit_model, maximize_acquisition, paper_gp


def synthetic_data(n: int, dim: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``n x dim`` angles in [-15, 15] deg and ``n x 1`` values of a noisy quadratic bowl."""
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(n, dim, generator=g, dtype=torch.double) * 30 - 15
    Y = -(((X - 4.0) / 10.0) ** 2).sum(-1, keepdim=True) + 0.02 * torch.randn(n, 1, generator=g, dtype=torch.double)
    return X, Y


def ours_step(X: torch.Tensor, Y: torch.Tensor, bounds: torch.Tensor, warm: dict[str, Any] | None) -> dict[str, Any]:
    """One iteration of ``best``'s loop; returns the fitted hyper-parameters (the next warm start)."""
    model = fit_model(paper_gp(X, Y, bounds), warm)
    acqf = build_acquisition("logei", model, X, Y, bounds)
    maximize_acquisition(acqf, bounds, seed=0)
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


def botorch_default_step(X: torch.Tensor, Y: torch.Tensor, bounds: torch.Tensor) -> None:
    """One iteration of BoTorch's default loop (SingleTaskGP, fit_gpytorch_mll, LogEI, optimize_acqf)."""
    d = X.shape[-1]
    model = SingleTaskGP(X, Y, input_transform=Normalize(d, bounds=bounds), outcome_transform=Standardize(1))
    fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
    acqf = LogExpectedImprovement(model, best_f=Y.max())
    with torch.random.fork_rng():
        torch.manual_seed(0)
        optimize_acqf(acqf, bounds=bounds, q=1, num_restarts=8, raw_samples=256)


def measure_overhead(points: Sequence[int], dims: Sequence[int] = (1, 2), repeats: int = 3) -> list[dict[str, Any]]:
    """Median overhead per iteration, ours and the baseline, at each number of points.

    Args:
        points: training-set sizes ``n``.
        dims: search dimensions.
        repeats: data sets per ``(dim, n)`` (seeds ``0 .. repeats - 1``); medians are reported.

    Returns:
        One row per ``(dim, n)``: ``dim``, ``points``, ``ours_ms``, ``botorch_default_ms``,
        ``speedup`` (``botorch_default_ms / ours_ms``).
    """
    rows = []
    for dim in dims:
        bounds = torch.tensor([[-15.0] * dim, [15.0] * dim], dtype=torch.double)
        for n in points:
            t_ours, t_base = [], []
            for r in range(repeats):
                X, Y = synthetic_data(n + 1, dim, r)
                warm = ours_step(X[:-1], Y[:-1], bounds, None)  # the previous iteration's fit
                t0 = time.perf_counter()
                ours_step(X, Y, bounds, warm)
                t_ours.append(1e3 * (time.perf_counter() - t0))
                t0 = time.perf_counter()
                botorch_default_step(X, Y, bounds)
                t_base.append(1e3 * (time.perf_counter() - t0))
            mo, mb = statistics.median(t_ours), statistics.median(t_base)
            rows.append({"dim": dim, "points": n, "ours_ms": round(mo, 2), "botorch_default_ms": round(mb, 2), "speedup": round(mb / mo, 3)})
    return rows
