"""Benchmark: ms per force evaluation and BO overhead per iteration, with a baseline in the same run.

    python benchmarks/loop_overhead.py [--repeats 5]

* Force evaluation: one settled reading (``ProbeSimulator.measure``) per scene and probe, as the
  median over tilts in [-15, 15] deg.
* BO overhead per iteration at n = 10, 25, 50 points: the time from a training set to the next
  pose, without the evaluation. Ours: ``paper_gp`` refit by L-BFGS-B (warm-started, with the
  closed-form gradient of :func:`rusopt_mobo.fitting.analytic_map_fit`) + the paper's EI
  maximised on a dense grid refined on finer local grids. Two baselines, measured in the same run on the same
  data: the previous loop (BoTorch's own closure, grid + L-BFGS polish: ``ours_before_ms``) and
  BoTorch's default loop, SingleTaskGP + fit_gpytorch_mll + LogEI through optimize_acqf (8
  restarts, 256 raw samples). Reported as medians and the ratios ours/baseline.

Numbers are for this machine only; compare ratios, not seconds, across machines.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import torch
from botorch.acquisition import LogExpectedImprovement
from botorch.fit import fit_gpytorch_mll
from botorch.models import SingleTaskGP
from botorch.optim import optimize_acqf
from gpytorch.mlls import ExactMarginalLogLikelihood

from rusopt_mobo import build_acquisition, fit_model, maximize_acquisition, paper_gp
from sim.probes import get_probe
from sim.scenes import PlanarPhantom, RoughPhantom, TiltedPhantom
from sim.simulator import ProbeSimulator
from studies.runtime import configure_torch


def force_eval_ms() -> dict[str, float]:
    out = {}
    for scene in (PlanarPhantom(), TiltedPhantom(tilt_deg=(8.0, 0.0)), RoughPhantom()):
        for probe in ("linear", "convex"):
            with ProbeSimulator(scene, get_probe(probe)) as sim:
                sim.measure(0.0, 0.0)
                times = []
                for t in np.linspace(-15, 15, 13):
                    t0 = time.perf_counter()
                    sim.measure(float(t), 0.0)
                    times.append((time.perf_counter() - t0) * 1e3)
            out[f"{scene.name}/{probe}"] = statistics.median(times)
    return out


def data(n: int, seed: int):
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(n, 1, generator=g, dtype=torch.double) * 30 - 15
    Y = -((X - 4.0) / 10.0) ** 2 + 0.02 * torch.randn(n, 1, generator=g, dtype=torch.double)
    return X, Y


def ours(X, Y, bounds, warm, before: bool = False):
    model = fit_model(paper_gp(X, Y, bounds), warm, lean=not before)
    acqf = build_acquisition("paper_ei", model, X, Y, bounds)
    maximize_acquisition(acqf, bounds, seed=0, refine="polish" if before else "grid")
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


def baseline(X, Y, bounds):
    from botorch.models.transforms import Normalize, Standardize

    model = SingleTaskGP(X, Y, input_transform=Normalize(1, bounds=bounds), outcome_transform=Standardize(1))
    fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
    acqf = LogExpectedImprovement(model, best_f=Y.max())
    with torch.random.fork_rng():
        torch.manual_seed(0)
        optimize_acqf(acqf, bounds=bounds, q=1, num_restarts=8, raw_samples=256)


def overhead(repeats: int) -> dict[str, dict[str, float]]:
    bounds = torch.tensor([[-15.0], [15.0]], dtype=torch.double)
    out = {}
    for n in (10, 25, 50):
        t_ours, t_before, t_base = [], [], []
        for r in range(repeats):
            X, Y = data(n + 1, r)
            warm = ours(X[:-1], Y[:-1], bounds, None)  # the previous iteration's fit, for the warm start
            t0 = time.perf_counter()
            ours(X, Y, bounds, warm)
            t_ours.append((time.perf_counter() - t0) * 1e3)
            t0 = time.perf_counter()
            ours(X, Y, bounds, warm, before=True)
            t_before.append((time.perf_counter() - t0) * 1e3)
            t0 = time.perf_counter()
            baseline(X, Y, bounds)
            t_base.append((time.perf_counter() - t0) * 1e3)
        mo, mp, mb = statistics.median(t_ours), statistics.median(t_before), statistics.median(t_base)
        out[str(n)] = {
            "ours_ms": round(mo, 1),
            "ours_before_ms": round(mp, 1),
            "botorch_default_ms": round(mb, 1),
            "ratio_vs_before": round(mo / mp, 3),
            "ratio": round(mo / mb, 3),
        }
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    configure_torch()
    result = {"ms_per_force_evaluation": {k: round(v, 2) for k, v in force_eval_ms().items()}, "bo_overhead_per_iteration": overhead(args.repeats)}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
