"""``python -m studies.unsearched_tilt``: what a tilt on the axis a 1-D search leaves alone does to it.

The paper searches one angle at a time. If the surface is also tilted by ``delta`` on the other
axis, the probe reads a steady lateral force there, ``f_perp = f_d tan(delta)``, and eq. 6's
denominator ``f_x f_y + lambda ||f|| + eps`` becomes ``f_perp f_d tan(theta) + lambda f_d /
cos(theta) + ...``: the 1-D maximiser moves from the normal by ``f_perp / lambda`` rad (small
angles), 4.2 deg for ``delta`` = 0.25 deg at f_d = 5 N and lambda = 0.3, while the best a 1-D
search can do is the run's ``error_floor_deg``, about ``|delta|``. This is why the replica misses the paper's level on the rough
phantom, whose contact facet leans 0.35-0.70 deg off the mean plane (README, "The replica on the
paper's protocol"); here the same effect is measured on exact planes.

Each run is a tilted phantom with the replica protocol's seeded tilt on the searched axis
(:func:`studies.paper_protocol.tilt_for_run`, inside the limits) and ``delta`` on the other, a 1-D
search over ``--limits`` with ``--budget`` readings; run ``r`` has seed ``--seed + r``. Writes
``unsearched_tilt.png`` (mean error vs ``delta`` with the error eq. 6's optimum predicts and the
searched space's floor), ``runs.csv``, ``summary.json``, ``report.md`` and ``results.sqlite``
(each run as it finishes: a killed study resumes when rerun) in ``--out``; ``--quick`` runs an
8-run grid, ``--executor``/``--workers`` as every stored study.
"""

from __future__ import annotations

import json
import math
import os
import sys

import numpy as np

from rusopt_mobo import PAPER_MAX_PARAM, RusoptError, SearchSpace
from sim.cli import FORCE_N, FRICTION, OneLineArgumentParser, bounded_float, budget_int, finite_float, positive_int, run_cli, seed_int
from sim.control import ControlConfig
from sim.errors import MeasurementError, SimError
from sim.probes import PROBES, get_probe
from sim.scenes import TiltedPhantom
from sim.tissue import DEFAULT_FRICTION, TissueContact
from studies.errors import StudyConfigError, StudyError
from studies.methods import get_method
from studies.normalization import run_normalization
from studies.paper_protocol import tilt_for_run
from studies.sample_stats import mean_sd, sd_or_zero
from studies.store import releasing_out_locks
from studies.study_cli import (
    RESUME_NOTE,
    add_executor_arguments,
    cell_mean_sd_text,
    fill_grid_defaults,
    run_grid_in_store,
    start_grid_study,
    write_grid_outputs,
)

PROG = "python -m studies.unsearched_tilt"
STUDY = "unsearched_tilt"
METHODS = ("paper", "best")
ROTATIONS = ("in-plane", "out-plane")
#: The results store's protocol: bump it when a run's result would change.
PROTOCOL_VERSION = "3"  # 2: the tangential position loop carries the weight it moves (a sticking contact no longer keeps part of the carriage's weight as friction). 3: the acquisition's variance floors in the outcome's standardised units (rusopt_mobo.variance_floors; session 33)
#: The largest unsearched tilt the study takes, degrees (beyond it the question is a 2-D search's).
MAX_UNSEARCHED_DEG = 10.0


def predicted_error_deg(delta_deg: float, force_n: float, lam: float) -> float:
    """Angle of eq. 6's noise-free 1-D maximiser from the normal, degrees (frictionless statics).

    The maximiser moves by ``f_perp / lambda`` rad on the searched axis, ``f_perp = f_d
    tan(delta)``, and the unsearched axis keeps its ``delta``: ``hypot(shift, delta)``.

    Args:
        delta_deg: tilt on the unsearched axis, degrees.
        force_n: the desired force f_d, N.
        lam: eq. 6's lambda, > 0.
    """
    shift = math.degrees(force_n * math.tan(math.radians(abs(delta_deg))) / lam)
    return math.hypot(shift, delta_deg)


#: The columns of ``runs.csv``, in order.
FIELDS = ("method", "probe", "rotation", "unsearched_deg", "seed", "tilt_deg", "angular_error_deg", "error_floor_deg", "failed")


def study_plan(
    deltas_deg: list[float],
    methods: list[str],
    probes: list[str],
    rotations: list[str],
    *,
    seeds: int,
    base_seed: int,
    budget: int,
    limits_deg: tuple[float, float],
    friction: float,
    lam: float,
    force_n: float,
) -> list[dict]:
    """The grid's runs, one configuration each (the results store's key), in the table's order."""
    configs = []
    for method in methods:
        for probe in probes:
            for rotation in rotations:
                for delta in deltas_deg:
                    for r in range(seeds):
                        seed = base_seed + r
                        searched = tilt_for_run(limits_deg, rotation, seed)
                        tilt = (searched[0], delta) if rotation == "in-plane" else (delta, searched[1])
                        configs.append(
                            {
                                "method": method, "probe": probe, "rotation": rotation, "unsearched_deg": delta,
                                "seed": seed, "tilt_deg": list(tilt), "budget": budget, "limits_deg": list(limits_deg),
                                "friction": friction, "lambda": lam, "force_n": force_n,
                            }
                        )
    return configs


def _row(config: dict) -> dict:
    return {k: config[k] for k in FIELDS[:6]}


def run_tilt_config(config: dict) -> dict:
    """One run of the grid (a worker's entry point): its row, with the angular error."""
    probe = get_probe(config["probe"])
    space = SearchSpace(rotation=config["rotation"], limits_deg=tuple(config["limits_deg"]))
    method = get_method(config["method"], dim=1, lam=config["lambda"], probe=probe, rotation=config["rotation"])
    try:
        scene = TiltedPhantom(tilt_deg=tuple(config["tilt_deg"]), tissue=TissueContact(friction=config["friction"]))
        out = run_normalization(
            scene, probe, space, method, budget=config["budget"], seed=config["seed"], control=ControlConfig(force_n=config["force_n"])
        )
    except MeasurementError as exc:  # a run the engine could not finish is counted, not lost
        return failed_row(config, str(exc))
    return {**_row(config), "angular_error_deg": out["angular_error_deg"], "error_floor_deg": out["error_floor_deg"], "failed": ""}


def failed_row(config: dict, error: str) -> dict:
    """The row of a run that failed: its readings (``MeasurementError``), or with an exception
    the executor stored."""
    return {**_row(config), "angular_error_deg": None, "error_floor_deg": None, "failed": error}


def summarise(rows: list[dict], *, force_n: float, lam: float) -> list[dict]:
    """Mean and SD of the error per (method, probe, rotation, delta), with the mean floor of the
    searched space and the error eq. 6's noise-free optimum predicts."""
    keys = sorted({(r["method"], r["probe"], r["rotation"], r["unsearched_deg"]) for r in rows})
    out = []
    for method, probe, rotation, delta in keys:
        sel = [r for r in rows if (r["method"], r["probe"], r["rotation"], r["unsearched_deg"]) == (method, probe, rotation, delta)]
        errs = [r["angular_error_deg"] for r in sel]
        ok = [e for e in errs if e is not None]
        floors = [r["error_floor_deg"] for r in sel if r["error_floor_deg"] is not None]
        mean, sd = mean_sd(ok)
        out.append(
            {
                "method": method,
                "probe": probe,
                "rotation": rotation,
                "unsearched_deg": delta,
                "runs": len(errs),
                "failed": len(errs) - len(ok),
                "mean_deg": mean,
                "sd_deg": sd,
                "floor_deg": float(np.mean(floors)) if floors else None,
                "eq6_predicted_deg": predicted_error_deg(delta, force_n, lam),
            }
        )
    return out


def plot(cells: list[dict], path: str, *, force_n: float, lam: float, budget: int) -> None:
    """Mean error vs the unsearched tilt, one panel per rotation, with the prediction and the floor."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rotations = [r for r in ROTATIONS if any(c["rotation"] == r for c in cells)]
    fig, axes = plt.subplots(1, len(rotations), figsize=(6.0 * len(rotations), 4.4), dpi=110, squeeze=False)
    deltas = sorted({c["unsearched_deg"] for c in cells})
    grid = np.linspace(min(deltas), max(deltas), 200)
    for ax, rotation in zip(axes[0], rotations):
        ax.plot(grid, [predicted_error_deg(d, force_n, lam) for d in grid], color="k", lw=1, ls="--", label=f"error of eq. 6's noise-free optimum (shift f_d tan δ / λ, λ = {lam:g})")
        floor = sorted((c["unsearched_deg"], c["floor_deg"]) for c in cells if c["rotation"] == rotation and c["floor_deg"] is not None)
        if floor:
            ax.plot(*zip(*floor), color="grey", lw=1, ls=":", label="the searched space's floor (the best a 1-D search can do)")
        ax.axhline(3.5, color="tab:red", lw=0.8, alpha=0.6, label="the paper's level, 3.5 deg")
        styles = {"paper": "o-", "best": "s--"}
        for k, (method, probe) in enumerate(sorted({(c["method"], c["probe"]) for c in cells})):
            sel = sorted((c for c in cells if (c["method"], c["probe"], c["rotation"]) == (method, probe, rotation) and c["mean_deg"] is not None), key=lambda c: c["unsearched_deg"])
            if sel:
                x = [c["unsearched_deg"] for c in sel]
                ax.errorbar(x, [c["mean_deg"] for c in sel], yerr=[sd_or_zero(c["sd_deg"]) for c in sel], fmt=styles.get(method, "^-"), ms=4, lw=1, capsize=2, color=f"C{k}", label=f"{method}, {probe} probe")
        ax.set_title(f"{rotation} search", fontsize=10)
        ax.set_xlabel("tilt on the unsearched axis, δ (deg)")
        ax.set_ylabel("angular error of the returned pose (deg)")
        ax.set_ylim(bottom=0)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(f"1-D search on tilted planes, f_d = {force_n:g} N, budget {budget}: mean ± SD over seeds", fontsize=11)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    fig.savefig(path)
    plt.close(fig)


def build_parser() -> OneLineArgumentParser:
    """The study's flags."""
    p = OneLineArgumentParser(prog=PROG, description="Measure how a tilt on the unsearched axis moves a 1-D search's result.")
    p.add_argument("--unsearched-deg", nargs="+", type=finite_float, default=None, metavar="DELTA", help="tilts on the unsearched axis, degrees, within [-10, 10] (default: 0 0.1 0.25 0.5 1; --quick 0 0.5)")
    p.add_argument("--method", nargs="+", choices=METHODS, default=list(METHODS), help="methods (default: paper best)")
    p.add_argument("--probe", nargs="+", choices=PROBES, default=None, help="probes (default: both; --quick linear)")
    p.add_argument("--rotation", nargs="+", choices=ROTATIONS, default=None, help="searched rotations (default: both, one at a time; --quick in-plane)")
    p.add_argument("--seeds", type=positive_int, default=None, help="runs per cell (default: 5; --quick 2)")
    p.add_argument("--seed", type=seed_int, default=0, help="run r has seed SEED + r (default: 0)")
    p.add_argument("--budget", type=budget_int, default=None, help="readings per run (default: 30, the replica protocol's; --quick 12)")
    p.add_argument("--limits", nargs=2, type=finite_float, default=(-15.0, 15.0), metavar=("LO", "HI"), help="search limits, degrees, within [-45, 45] (default: -15 15)")
    p.add_argument("--friction", type=FRICTION, default=DEFAULT_FRICTION, help=f"friction coefficient (default: {DEFAULT_FRICTION})")
    p.add_argument(
        "--lambda", dest="lam", type=bounded_float(0.0, PAPER_MAX_PARAM, lo_open=True), default=0.3,
        help=f"eq. 6's lambda for the replica and the prediction, in (0, {PAPER_MAX_PARAM:g}] (default: 0.3)",
    )
    p.add_argument("--force", type=FORCE_N, default=ControlConfig().force_n, help="desired force f_d, N (default: 5)")
    p.add_argument("--out", default=os.path.join("results", "unsearched_tilt"), help="output directory (default: results/unsearched_tilt)")
    p.add_argument("--quick", action="store_true", help=f"a small grid: {QUICK_TEXT}")
    add_executor_arguments(p.add_argument_group("execution"))
    p.add_argument("--json", action="store_true", help="print summary.json on stdout, no progress bar")
    return p


#: ``--quick``'s grid, where a flag does not set it: both methods, 8 runs.
QUICK = {"unsearched_deg": [0.0, 0.5], "probe": ["linear"], "rotation": ["in-plane"], "seeds": 2, "budget": 12}
FULL = {"unsearched_deg": [0.0, 0.1, 0.25, 0.5, 1.0], "probe": list(PROBES), "rotation": list(ROTATIONS), "seeds": 5, "budget": 30}
QUICK_TEXT = "delta 0 and 0.5 deg, linear probe, in-plane, 2 seeds, budget 12"


@releasing_out_locks
def main(argv: list[str] | None = None) -> int:
    """Run the grid and write the outputs (see the module docstring); returns the exit code."""
    args = build_parser().parse_args(argv)
    fill_grid_defaults(args, QUICK, FULL)
    bad = [d for d in args.unsearched_deg if abs(d) > MAX_UNSEARCHED_DEG]
    if bad:
        raise StudyConfigError(f"--unsearched-deg must be within [-{MAX_UNSEARCHED_DEG:g}, {MAX_UNSEARCHED_DEG:g}] deg, got {bad[0]:g}")
    ControlConfig(force_n=args.force)  # refused with one line before any output is made
    (lo, hi), out_dir, settings = start_grid_study(args, STUDY)
    configs = study_plan(
        sorted(set(args.unsearched_deg)),
        list(dict.fromkeys(args.method)),
        list(dict.fromkeys(args.probe)),
        list(dict.fromkeys(args.rotation)),
        seeds=args.seeds,
        base_seed=args.seed,
        budget=args.budget,
        limits_deg=(lo, hi),
        friction=args.friction,
        lam=args.lam,
        force_n=args.force,
    )
    rows, stats = run_grid_in_store(
        run_tilt_config, configs, out_dir, args, study=STUDY, protocol_version=PROTOCOL_VERSION, desc="unsearched tilt", failed_row=failed_row
    )
    cells = summarise(rows, force_n=args.force, lam=args.lam)
    plot(cells, os.path.join(out_dir, "unsearched_tilt.png"), force_n=args.force, lam=args.lam, budget=args.budget)
    lines = ["# Tilt on the unsearched axis", "", __doc__.split("\n\n", 1)[1].strip(), ""]
    lines += ["| method | probe | rotation | delta (deg) | mean ± SD (deg) | floor (deg) | eq. 6's optimum (deg) | failed |", "|---|---|---|---|---|---|---|---|"]
    for c in cells:
        mean = cell_mean_sd_text(c)
        floor = "n/a" if c["floor_deg"] is None else f"{c['floor_deg']:.2f}"
        lines.append(f"| {c['method']} | {c['probe']} | {c['rotation']} | {c['unsearched_deg']:g} | {mean} | {floor} | {c['eq6_predicted_deg']:.2f} | {c['failed']} |")
    summary = write_grid_outputs(
        out_dir, STUDY, settings, rows, cells, "\n".join(lines) + "\n\n![unsearched tilt](unsearched_tilt.png)\n", stats=stats, fields=FIELDS
    )
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"wrote {out_dir}/summary.json, report.md, runs.csv, unsearched_tilt.png ({stats.reused} runs reused, {stats.ran} run)")
    return 0


def cli(argv: list[str] | None = None) -> int:
    """:func:`main` with every typed error as one line on stderr and exit code 2."""
    return run_cli(PROG, main, argv, errors=(SimError, StudyError, RusoptError), interrupted_note=RESUME_NOTE)


if __name__ == "__main__":
    sys.exit(cli())
