"""The accuracy tables of the foundation issue, per cell and per seed.

``python benchmarks/accuracy_cells.py`` runs the protocols of :mod:`studies.accuracy` (the ones
``tests/studies/test_accuracy.py`` holds to 3.5 deg) and prints one markdown row per cell: the
mean angular error and each seed's, in degrees.

* ``--check replica`` (default): the paper's 1-D protocol, 3 phantoms x 2 rotations x 2 probes,
  with ``--method paper`` (default, the replica) or ``best``.
* ``--check phantoms-2d``: ``best`` in 2-D on the tilted and rough phantoms, both probes.
* ``--check meshes-2d``: ``best`` in 2-D on the sphere and the cylinder, linear probe.

``--surfaces``, ``--rotations`` and ``--probes`` pick cells, ``--seeds N`` runs seeds 0..N-1
(default 5, the tests' seeds), ``--budget N`` gives every run N readings instead of the
protocol's (30 in 1-D, 40 in 2-D: a measurement beside the check, which the tests keep at the
protocol's), ``--json`` prints one JSON object instead of the table.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from sim.cli import budget_int, positive_int
from studies.accuracy import BUDGET, BUDGET_2D, SEEDS, SHAPES, SURFACES, SURFACES_2D, TARGET_DEG, cell_errors, curved_mesh_errors, phantom_2d_errors
from studies.progress import progress_bar

ROTATIONS = ("in-plane", "out-plane")
PROBES = ("linear", "convex")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python benchmarks/accuracy_cells.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--check", choices=("replica", "phantoms-2d", "meshes-2d"), default="replica")
    p.add_argument("--method", choices=("paper", "best"), default=None, help="replica: paper (default) or best; the 2-D checks: best (default) or paper")
    p.add_argument("--surfaces", nargs="+", default=None, help=f"replica: {' '.join(SURFACES)}; phantoms-2d: {' '.join(SURFACES_2D)}; meshes-2d: {' '.join(SHAPES)} (default: all)")
    p.add_argument("--rotations", nargs="+", choices=ROTATIONS, default=list(ROTATIONS), help="replica only")
    p.add_argument("--probes", nargs="+", choices=PROBES, default=list(PROBES), help="replica and phantoms-2d")
    p.add_argument("--seeds", type=positive_int, default=len(SEEDS), help="seeds 0..N-1 (default: 5)")
    p.add_argument("--budget", type=budget_int, default=None, help=f"readings per run (default: the protocol's, {BUDGET} in 1-D, {BUDGET_2D} in 2-D)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def run_budget(args: argparse.Namespace) -> int:
    """Readings per run: ``--budget``, else the protocol's for ``--check``."""
    return args.budget or (BUDGET if args.check == "replica" else BUDGET_2D)


def cells(args: argparse.Namespace) -> list[dict]:
    """The cells the flags select, each ``{"label", "run"}`` with ``run(seeds, on_run)``."""
    allowed = {"replica": SURFACES, "phantoms-2d": SURFACES_2D, "meshes-2d": SHAPES}[args.check]
    surfaces = args.surfaces or list(allowed)
    bad = [s for s in surfaces if s not in allowed]
    if bad:
        raise ValueError(f"--surfaces {' '.join(bad)}: not in --check {args.check}'s {', '.join(allowed)}")
    if args.check == "replica":
        method, budget = args.method or "paper", run_budget(args)
        return [
            {"label": f"{method} {s} {r} {p}", "run": lambda seeds, on_run, s=s, r=r, p=p: cell_errors(method, s, r, p, seeds, on_run, budget)}
            for s in surfaces for r in args.rotations for p in args.probes
        ]
    method, budget = args.method or "best", run_budget(args)
    if args.check == "phantoms-2d":
        return [
            {"label": f"{method} {s} both {p}", "run": lambda seeds, on_run, s=s, p=p: phantom_2d_errors(s, p, seeds, method, on_run, budget)}
            for s in surfaces for p in args.probes
        ]
    return [{"label": f"{method} {s} both linear", "run": lambda seeds, on_run, s=s: curved_mesh_errors(s, seeds, method, on_run, budget)} for s in surfaces]


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        selected = cells(args)
    except ValueError as exc:
        parser.error(str(exc))
    seeds = range(args.seeds)
    start = time.perf_counter()
    rows = []
    with progress_bar(len(selected) * len(seeds), "runs") as bar:
        for cell in selected:
            errors = cell["run"](seeds, bar.update)
            mean = float(np.mean(errors))
            rows.append({"cell": cell["label"], "mean_deg": round(mean, 4), "meets_target": mean <= TARGET_DEG, "errors_deg": [round(e, 4) for e in errors]})
    wall_s = round(time.perf_counter() - start, 1)
    if args.json:
        print(json.dumps({"check": args.check, "seeds": args.seeds, "budget": run_budget(args), "target_deg": TARGET_DEG, "cells": rows, "wall_s": wall_s}))
        return 0
    print(f"| cell | mean (deg) | per seed (deg) | <= {TARGET_DEG} |")
    print("|---|---|---|---|")
    for row in rows:
        ok = "yes" if row["meets_target"] else "no"
        print(f"| {row['cell']} | {row['mean_deg']:.2f} | {', '.join(f'{e:.2f}' for e in row['errors_deg'])} | {ok} |")
    print(f"{len(rows)} cells x {args.seeds} seeds in {wall_s} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
