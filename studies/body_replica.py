"""``python -m studies.body_replica``: the paper's body experiment (its Fig. 8) on the anny bodies.

H0, H1, H2 (:mod:`sim.phenotypes`), one region (default ``suprapubic``), linear probe, limits
[-15, 15], ``--seeds`` runs per body and rotation (default 10, the paper's), in-plane and
out-plane, with a method of ``studies.normalize`` (default ``paper``, the replica). The nominal
frame of each 1-D search is aligned on the unsearched axis (:class:`sim.body_scene.BodyScene`,
``align``): the paper's protocol, so the true normal lies inside the searched line. Angular error:
the 3-D angle between the returned probe axis and the ray-cast normal (``--ground-truth``).

Examples::

    python -m studies.body_replica --out results/body_replica            # 60 runs, ~10 min
    python -m studies.body_replica --quick                               # 2 seeds
    python -m studies.body_replica --method best --friction 0 --robot panda

Writes ``summary.json`` (per body and rotation: mean, SD, share below 3 deg, the paper's
2.1 +/- 1.3 deg and > 75 % beside), ``runs.csv``, ``report.md`` and ``errors.png`` (box plot, the
paper's figure) in ``--out``, with ``results.sqlite``, which keeps each run as it finishes (a
killed study resumes when rerun; ``--executor``/``--workers`` as every stored study); ``--json``
prints the summary.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time

import numpy as np

from rusopt_mobo import RusoptError, SearchSpace
from sim.bodies import load_body
from sim.body_scene import BodyScene
from sim.cli import FRICTION, OneLineArgumentParser, budget_int, positive_int, run_cli, seed_int
from sim.control import ControlConfig
from sim.errors import MeasurementError, SimError
from sim.ground_truth import GROUND_TRUTHS
from sim.phenotypes import NAMED_BODIES
from sim.probes import get_probe
from sim.regions import REGION_ALIASES, REGIONS, canonical_region
from sim.robot import ROBOTS
from sim.tissue import DEFAULT_FRICTION, TissueContact
from studies.environment import environment_summary
from studies.methods import METHODS, get_method
from studies.normalization import run_normalization
from studies.errors import StudyError
from studies.runtime import configure_torch
from studies.sample_stats import mean_sd
from studies.store import releasing_out_locks
from studies.study_cli import (
    RESUME_NOTE,
    add_executor_arguments,
    check_budget,
    check_executor_arguments,
    check_run_seeds,
    prepare_out,
    run_grid_in_store,
)

PROG = "python -m studies.body_replica"
STUDY = "body_replica"
#: The paper's body result (abstract and §V-C): mean +/- SD over 60 runs, share below 3 deg.
PAPER_MEAN_DEG, PAPER_SD_DEG, PAPER_SHARE_BELOW_3 = 2.1, 1.3, 0.75
ROTATIONS = ("in-plane", "out-plane")
#: The results store's protocol: bump it when a run's result would change.
PROTOCOL_VERSION = "3"  # 2: the tangential position loop carries the weight it moves (a sticking contact no longer keeps part of the carriage's weight as friction). 3: the acquisition's variance floors in the outcome's standardised units (rusopt_mobo.variance_floors; session 33)


def build_parser() -> OneLineArgumentParser:
    p = OneLineArgumentParser(prog=PROG, description="The paper's body experiment on the anny bodies H0, H1, H2.")
    p.add_argument("--out", default=os.path.join("results", "body_replica"), metavar="DIR", help="output directory (default: results/body_replica)")
    p.add_argument("--bodies", nargs="+", choices=list(NAMED_BODIES), default=list(NAMED_BODIES), help="bodies (default: H0 H1 H2)")
    p.add_argument("--region", choices=[*REGIONS, *sorted(REGION_ALIASES)], default="suprapubic", help="scanning region or its alias, as studies.normalize takes it (default: suprapubic)")
    p.add_argument("--method", choices=METHODS, default="paper", help="paper (the replica, default) or best")
    p.add_argument("--seeds", type=positive_int, default=None, help="runs per body and rotation, seeds SEED..SEED+N-1 (default: 10; 2 with --quick)")
    p.add_argument("--seed", type=seed_int, default=0, help="first seed (default: 0)")
    p.add_argument("--budget", type=budget_int, default=30, help="force readings per run (default: 30)")
    p.add_argument("--friction", type=FRICTION, default=DEFAULT_FRICTION, help=f"probe-skin friction (default: {DEFAULT_FRICTION})")
    p.add_argument("--ground-truth", choices=GROUND_TRUTHS, default="ray", help="ground-truth normal (default: ray)")
    p.add_argument("--robot", choices=ROBOTS, default="none", help="arm holding the probe (default: none, the free probe)")
    p.add_argument("--quick", action="store_true", help="2 seeds per body and rotation (an explicit --seeds stands)")
    add_executor_arguments(p.add_argument_group("execution"))
    p.add_argument("--json", action="store_true", help="print summary.json (no progress bar)")
    return p


def summarise(errors: list[float | None]) -> dict:
    """Mean, SD, share below 3 deg and extremes of a list of angular errors (degrees).

    ``None`` is a run that failed: counted in ``failed``, left out of the statistics (which are
    ``None`` when no run finished; the SD is ``None`` for one run, :mod:`studies.sample_stats`).
    """
    e = np.asarray([x for x in errors if x is not None], dtype=float)
    if e.size == 0:
        return {"runs": 0, "failed": len(errors), "mean_deg": None, "sd_deg": None, "share_below_3deg": None, "max_deg": None}
    mean, sd = mean_sd(e, digits=3)
    return {
        "runs": int(e.size),
        "failed": len(errors) - int(e.size),
        "mean_deg": mean,
        "sd_deg": sd,
        "share_below_3deg": round(float((e < 3.0).mean()), 3),
        "max_deg": round(float(e.max()), 3),
    }


#: The columns of ``runs.csv``, in order.
FIELDS = ("body", "rotation", "seed", "angular_error_deg", "in_plane_deg", "out_plane_deg", "failed_evaluations", "wall_s", "failed")


def run_body_config(config: dict) -> dict:
    """One run (a worker's entry point): its row, with the angular error and the pose found."""
    probe = get_probe("linear")
    rotation = config["rotation"]
    scene = BodyScene(
        tissue=TissueContact(friction=config["friction"]), body=load_body(config["body"]), region=config["region"],
        align=rotation, ground_truth=config["ground_truth"],
    )
    space = SearchSpace(rotation=rotation, limits_deg=(-15.0, 15.0))
    method = get_method(config["method"], dim=1, probe=probe, rotation=rotation)
    try:
        rec = run_normalization(
            scene, probe, space, method, budget=config["budget"], seed=config["seed"], control=ControlConfig(), robot=config["robot"]
        )
    except MeasurementError as exc:  # the same seed fails the same way: counted, not retried
        return failed_row(config, str(exc))
    return {
        "body": config["body"],
        "rotation": rotation,
        "seed": config["seed"],
        "angular_error_deg": rec["angular_error_deg"],
        "in_plane_deg": rec["best_angles_deg"]["in_plane"],
        "out_plane_deg": rec["best_angles_deg"]["out_plane"],
        "failed_evaluations": rec["failed_evaluations"],
        "wall_s": rec["wall_s"],
        "failed": "",
    }


def failed_row(config: dict, error: str) -> dict:
    """The row of a run that raised (every reading failed, say), as the store keeps it."""
    return {
        "body": config["body"], "rotation": config["rotation"], "seed": config["seed"], "angular_error_deg": None,
        "in_plane_deg": None, "out_plane_deg": None, "failed_evaluations": None, "wall_s": None, "failed": error,
    }


def run_seeds(args: argparse.Namespace) -> list[int]:
    """The seeds of the runs per body and rotation: ``--seeds`` from ``--seed`` (default 10, 2
    with ``--quick``, which shortens only what was not given, as in the other studies)."""
    n_seeds = args.seeds if args.seeds is not None else (2 if args.quick else 10)
    return list(range(args.seed, args.seed + n_seeds))


@releasing_out_locks
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    args.region = canonical_region(args.region)  # the records name the region one way
    check_executor_arguments(args)
    configure_torch()
    check_budget(args.budget, args.method)
    TissueContact(friction=args.friction)  # refused here, not by every run after --out is written
    seeds = run_seeds(args)
    check_run_seeds(seeds)
    prepare_out(args.out, STUDY)
    t0 = time.perf_counter()
    bodies = list(dict.fromkeys(args.bodies))
    for name in bodies:
        load_body(name)  # generated and cached once here, not by each worker at once
    configs = [
        {
            "body": name, "region": args.region, "rotation": rotation, "seed": seed, "method": args.method, "budget": args.budget,
            "friction": args.friction, "ground_truth": args.ground_truth, "robot": args.robot,
        }
        for name in bodies
        for rotation in ROTATIONS
        for seed in seeds
    ]
    rows, stats = run_grid_in_store(
        run_body_config, configs, args.out, args, study=STUDY, protocol_version=PROTOCOL_VERSION, desc=f"{args.method} on bodies",
        failed_row=failed_row,
    )
    errors = [r["angular_error_deg"] for r in rows]
    summary = {
        "study": STUDY,
        "command": " ".join([PROG] + (argv if argv is not None else sys.argv[1:])),
        "method": args.method,
        "region": args.region,
        "friction": args.friction,
        "ground_truth": args.ground_truth,
        "robot": args.robot,
        "limits_deg": [-15.0, 15.0],
        "budget": args.budget,
        "seeds": seeds,
        "paper": {"mean_deg": PAPER_MEAN_DEG, "sd_deg": PAPER_SD_DEG, "share_below_3deg": f"> {PAPER_SHARE_BELOW_3}"},
        "all": summarise(errors),
        "cells": {
            f"{b}/{rot}": summarise([r["angular_error_deg"] for r in rows if r["body"] == b and r["rotation"] == rot])
            for b in bodies
            for rot in ROTATIONS
        },
        "failed": sum(1 for r in rows if r["failed"]),
        "store": {"reused": stats.reused, "ran": stats.ran},
        **environment_summary(stats.other_environments, stats.computed_elsewhere),
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    with open(os.path.join(args.out, "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=2)
    with open(os.path.join(args.out, "runs.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    _plot(rows, args, os.path.join(args.out, "errors.png"))
    _report(summary, os.path.join(args.out, "report.md"))
    if summary["failed"] == len(rows):
        raise StudyError(f"every one of the {len(rows)} runs failed (the first: {rows[0]['failed']}); the table and runs.csv are in {args.out}")
    if args.json:
        print(json.dumps(summary))
    else:
        print(open(os.path.join(args.out, "report.md")).read())
    return 0


def _report(summary: dict, path: str) -> None:
    lines = [
        f"# {summary['method']} on the anny bodies, {summary['region']}",
        "",
        f"`{summary['command']}`",
        "",
        f"Limits [-15, 15] deg, budget {summary['budget']}, friction {summary['friction']}, ground truth {summary['ground_truth']}, robot {summary['robot']}, seeds {summary['seeds'][0]}-{summary['seeds'][-1]}.",
        "",
        "| cell | runs | mean (deg) | SD | share < 3 deg | max |",
        "|---|---|---|---|---|---|",
    ]
    for k, s in list(summary["cells"].items()) + [("all", summary["all"])]:
        if s["mean_deg"] is None:
            lines.append(f"| {k} | 0 ({s['failed']} failed) | n/a | n/a | n/a | n/a |")
            continue
        runs = f"{s['runs']}" + (f" ({s['failed']} failed)" if s["failed"] else "")
        sd = "— (1 run)" if s["sd_deg"] is None else f"{s['sd_deg']:.2f}"
        lines.append(f"| {k} | {runs} | {s['mean_deg']:.2f} | {sd} | {100 * s['share_below_3deg']:.0f} % | {s['max_deg']:.2f} |")
    lines += ["", f"Paper: {PAPER_MEAN_DEG} +/- {PAPER_SD_DEG} deg over 60 runs, more than {100 * PAPER_SHARE_BELOW_3:.0f} % below 3 deg.", ""]
    with open(path, "w") as fh:
        fh.write("\n".join(lines))


def _plot(rows: list[dict], args, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    labels, data = [], []
    for b in dict.fromkeys(args.bodies):
        for rot in ROTATIONS:
            labels.append(f"{b}\n{rot}")
            data.append([r["angular_error_deg"] for r in rows if r["body"] == b and r["rotation"] == rot and r["angular_error_deg"] is not None])
    ax.boxplot(data)
    ax.set_xticks(range(1, len(labels) + 1), labels)
    ax.axhline(PAPER_MEAN_DEG, color="C3", ls="--", label=f"paper mean {PAPER_MEAN_DEG} deg")
    ax.axhline(3.0, color="grey", ls=":", label="3 deg")
    ax.set_ylabel("angular error (deg)")
    ax.set_title(f"{args.method} on anny bodies, {args.region}, [-15, 15], friction {args.friction}, {args.ground_truth} normal", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def cli(argv: list[str] | None = None) -> int:
    """:func:`main` with every typed error as one line on stderr and exit code 2."""
    return run_cli(PROG, main, argv, errors=(SimError, RusoptError, StudyError), interrupted_note=RESUME_NOTE)


if __name__ == "__main__":
    sys.exit(cli())
