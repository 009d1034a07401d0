"""``python -m studies.noise_sweep``: how the replica and the default method degrade with sensor noise.

The paper adds eq. 6's ``lambda ||f||`` term to tame a noisy force sensor but reports no noise
level. Here the wrist sensor's noise SD (:class:`sim.sensing.NoiseModel`: ``--noise-n`` sets the
force SD per axis and the moment SD scales with it, 0.5 mN m per 0.01 N) is swept over the
values given, the rest of the replica protocol held: limits ``--limits``, ``--budget`` readings,
f_d 5 N, default friction, a 1-D search per rotation. The planar phantom, the tilted one (the
protocol's seeded tilt on the searched axis, :func:`studies.paper_protocol.tilt_for_run`) and the
rough one (height-field seed = run) are the paper's phantoms; run ``r`` of a cell has seed
``--seed + r``, the same at every noise level, so the cells differ by the noise only.

Writes ``noise_sweep.png`` (mean error vs noise SD per method and probe, one panel per surface
and rotation), ``runs.csv``, ``summary.json``, ``report.md`` and ``results.sqlite`` (each run as
it finishes: a killed sweep resumes when rerun, :func:`studies.study_cli.run_grid_in_store`) in
``--out``; ``--quick`` runs a 16-run grid, ``--executor``/``--workers`` as every stored study.
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

from rusopt_mobo import RusoptError, SearchSpace
from sim.cli import FRICTION, OneLineArgumentParser, budget_int, finite_float, nonnegative_float, positive_int, run_cli, seed_int
from sim.errors import MeasurementError, SimError
from sim.probes import PROBES, get_probe
from sim.scenes import PlanarPhantom, RoughPhantom, TiltedPhantom
from sim.sensing import NoiseModel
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

PROG = "python -m studies.noise_sweep"
STUDY = "noise_sweep"
METHODS = ("paper", "best")
ROTATIONS = ("in-plane", "out-plane")
SURFACES = ("planar", "tilted", "rough")
#: The results store's protocol: bump it when a run's result would change.
PROTOCOL_VERSION = "3"  # 2: the tangential position loop carries the weight it moves (a sticking contact no longer keeps part of the carriage's weight as friction). 3: the acquisition's variance floors in the outcome's standardised units (rusopt_mobo.variance_floors; session 33)
#: The largest force noise SD the study takes, N (a tenth of the protocol's 5 N).
MAX_NOISE_N = 0.5


def noise_model(force_sd_n: float) -> NoiseModel:
    """The sensor noise at force SD ``force_sd_n``, the moment SD scaled as ``--noise-n`` scales it."""
    default = NoiseModel()
    return NoiseModel(force_sd_n=force_sd_n, torque_sd_nm=force_sd_n * default.torque_sd_nm / default.force_sd_n)


def _scene(surface: str, limits_deg: tuple[float, float], rotation: str, seed: int, run: int, friction: float):
    tissue = TissueContact(friction=friction)
    if surface == "planar":
        return PlanarPhantom(tissue=tissue)
    if surface == "tilted":
        return TiltedPhantom(tilt_deg=tilt_for_run(limits_deg, rotation, seed), tissue=tissue)
    return RoughPhantom(seed=run, tissue=tissue)


def study_plan(
    noises_n: list[float],
    methods: list[str],
    probes: list[str],
    rotations: list[str],
    surfaces: list[str],
    *,
    seeds: int,
    base_seed: int,
    budget: int,
    limits_deg: tuple[float, float],
    friction: float,
) -> list[dict]:
    """The grid's runs, one configuration each (the results store's key), in the table's order."""
    return [
        {
            "method": method,
            "probe": probe,
            "rotation": rotation,
            "surface": surface,
            "noise_n": noise,
            "seed": base_seed + r,
            "run": r,
            "budget": budget,
            "limits_deg": list(limits_deg),
            "friction": friction,
        }
        for method in methods
        for probe in probes
        for rotation in rotations
        for surface in surfaces
        for noise in noises_n
        for r in range(seeds)
    ]


#: The columns of ``runs.csv``, in order.
FIELDS = ("method", "probe", "rotation", "surface", "noise_n", "seed", "angular_error_deg", "failed_readings", "failed")


def _row(config: dict) -> dict:
    return {k: config[k] for k in FIELDS[:6]}


def run_noise_config(config: dict) -> dict:
    """One run of the grid (a worker's entry point): its row, with the angular error."""
    probe = get_probe(config["probe"])
    limits = tuple(config["limits_deg"])
    space = SearchSpace(rotation=config["rotation"], limits_deg=limits)
    method = get_method(config["method"], dim=1, probe=probe, rotation=config["rotation"])
    scene = _scene(config["surface"], limits, config["rotation"], config["seed"], config["run"], config["friction"])
    try:
        out = run_normalization(scene, probe, space, method, budget=config["budget"], seed=config["seed"], noise=noise_model(config["noise_n"]))
    except MeasurementError as exc:  # a run the engine could not finish is counted, not lost
        return failed_row(config, str(exc))
    return {**_row(config), "angular_error_deg": out["angular_error_deg"], "failed_readings": out["failed_evaluations"], "failed": ""}


def failed_row(config: dict, error: str) -> dict:
    """The row of a run that failed: its readings (``MeasurementError``), or with an exception
    the executor stored."""
    return {**_row(config), "angular_error_deg": None, "failed_readings": None, "failed": error}


def summarise(rows: list[dict]) -> list[dict]:
    """Mean, SD and worst error per (method, probe, rotation, surface, noise)."""
    keys = sorted({(r["method"], r["probe"], r["rotation"], r["surface"], r["noise_n"]) for r in rows})
    out = []
    for key in keys:
        errs = [r["angular_error_deg"] for r in rows if (r["method"], r["probe"], r["rotation"], r["surface"], r["noise_n"]) == key]
        ok = [e for e in errs if e is not None]
        method, probe, rotation, surface, noise = key
        mean, sd = mean_sd(ok)
        out.append(
            {
                "method": method,
                "probe": probe,
                "rotation": rotation,
                "surface": surface,
                "noise_n": noise,
                "runs": len(errs),
                "failed": len(errs) - len(ok),
                "mean_deg": mean,
                "sd_deg": sd,
                "max_deg": float(np.max(ok)) if ok else None,
            }
        )
    return out


def plot(cells: list[dict], path: str, *, budget: int, limits_deg: tuple[float, float]) -> None:
    """Mean error vs noise SD, one panel per (surface, rotation), a line per (method, probe)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    surfaces = [s for s in SURFACES if any(c["surface"] == s for c in cells)]
    rotations = [r for r in ROTATIONS if any(c["rotation"] == r for c in cells)]
    fig, axes = plt.subplots(len(rotations), len(surfaces), figsize=(4.6 * len(surfaces), 3.6 * len(rotations)), dpi=110, squeeze=False, sharey=True)
    noises = sorted({c["noise_n"] for c in cells})
    # A symlog axis keeps the noise-free level (0) on the plot beside the log-spaced ones.
    positive = [n for n in noises if n > 0]
    linthresh = min(positive) if positive else 1e-3
    series = sorted({(c["method"], c["probe"]) for c in cells})
    styles = {"paper": "o-", "best": "s--"}
    for i, rotation in enumerate(rotations):
        for j, surface in enumerate(surfaces):
            ax = axes[i, j]
            ax.axhline(3.5, color="tab:red", lw=0.8, alpha=0.6, label="the paper's level, 3.5 deg")
            ax.axvline(NoiseModel().force_sd_n, color="grey", lw=0.8, ls=":", label="default noise, 0.01 N")
            for k, (method, probe) in enumerate(series):
                sel = sorted((c for c in cells if (c["method"], c["probe"], c["rotation"], c["surface"]) == (method, probe, rotation, surface) and c["mean_deg"] is not None), key=lambda c: c["noise_n"])
                if sel:
                    ax.errorbar([c["noise_n"] for c in sel], [c["mean_deg"] for c in sel], yerr=[sd_or_zero(c["sd_deg"]) for c in sel], fmt=styles.get(method, "^-"), ms=4, lw=1, capsize=2, color=f"C{k}", label=f"{method}, {probe} probe")
            ax.set_xscale("symlog", linthresh=linthresh)
            ax.set_title(f"{surface}, {rotation}", fontsize=10)
            ax.set_xlabel("force noise SD per axis (N)")
            if j == 0:
                ax.set_ylabel("angular error (deg)")
    # One shared range set once: set_ylim on each panel would freeze it at the first panel's data.
    top = max([c["mean_deg"] + sd_or_zero(c["sd_deg"]) for c in cells if c["mean_deg"] is not None] + [3.5])
    axes[0, 0].set_ylim(0.0, 1.05 * top)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    lo, hi = limits_deg
    fig.suptitle(f"Sensor noise: 1-D search, limits [{lo:g}, {hi:g}], budget {budget}, mean ± SD over seeds", fontsize=11)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(path)
    plt.close(fig)


def build_parser() -> OneLineArgumentParser:
    """The study's flags."""
    p = OneLineArgumentParser(prog=PROG, description="Measure how sensor noise degrades the replica and the default method.")
    p.add_argument("--noise-n", nargs="+", type=nonnegative_float, default=None, metavar="SD", help=f"force noise SDs per axis, N, within [0, {MAX_NOISE_N:g}]; the moment SD scales with each (default: 0 0.01 0.03 0.1 0.2; --quick 0 0.1)")
    p.add_argument("--method", nargs="+", choices=METHODS, default=list(METHODS), help="methods (default: paper best)")
    p.add_argument("--probe", nargs="+", choices=PROBES, default=None, help="probes (default: both; --quick linear)")
    p.add_argument("--rotation", nargs="+", choices=ROTATIONS, default=None, help="searched rotations, one at a time (default: both; --quick in-plane)")
    p.add_argument("--surface", nargs="+", choices=SURFACES, default=None, help="phantoms (default: all three; --quick planar rough)")
    p.add_argument("--seeds", type=positive_int, default=None, help="runs per cell (default: 5; --quick 2)")
    p.add_argument("--seed", type=seed_int, default=0, help="run r has seed SEED + r (default: 0)")
    p.add_argument("--budget", type=budget_int, default=None, help="readings per run (default: 30, the replica protocol's; --quick 12)")
    p.add_argument("--limits", nargs=2, type=finite_float, default=(-15.0, 15.0), metavar=("LO", "HI"), help="search limits, degrees, within [-45, 45] (default: -15 15)")
    p.add_argument("--friction", type=FRICTION, default=DEFAULT_FRICTION, help=f"friction coefficient (default: {DEFAULT_FRICTION})")
    p.add_argument("--out", default=os.path.join("results", "noise_sweep"), help="output directory (default: results/noise_sweep)")
    p.add_argument("--quick", action="store_true", help=f"a small grid: {QUICK_TEXT}")
    add_executor_arguments(p.add_argument_group("execution"))
    p.add_argument("--json", action="store_true", help="print summary.json on stdout, no progress bar")
    return p


#: ``--quick``'s grid, where a flag does not set it: both methods, 16 runs.
QUICK = {"noise_n": [0.0, 0.1], "probe": ["linear"], "rotation": ["in-plane"], "surface": ["planar", "rough"], "seeds": 2, "budget": 12}
FULL = {"noise_n": [0.0, 0.01, 0.03, 0.1, 0.2], "probe": list(PROBES), "rotation": list(ROTATIONS), "surface": list(SURFACES), "seeds": 5, "budget": 30}
QUICK_TEXT = "noise 0 and 0.1 N, linear probe, in-plane, planar and rough, 2 seeds, budget 12"


@releasing_out_locks
def main(argv: list[str] | None = None) -> int:
    """Run the grid and write the outputs (see the module docstring); returns the exit code."""
    args = build_parser().parse_args(argv)
    fill_grid_defaults(args, QUICK, FULL)
    bad = [n for n in args.noise_n if n > MAX_NOISE_N]
    if bad:
        raise StudyConfigError(f"--noise-n must be within [0, {MAX_NOISE_N:g}] N, got {bad[0]:g}")
    flat = [s for s in args.surface if s in ("planar", "rough")]
    if flat and args.limits[0] < args.limits[1] and not args.limits[0] <= 0.0 <= args.limits[1]:
        # The normal of these lies at 0 deg on the searched axis (a tilted run's tilt is drawn
        # inside the limits): outside them a run's "error" is the gap to the nearest limit.
        raise StudyConfigError(
            f"--limits {args.limits[0]:g} {args.limits[1]:g} leave out the {flat[0]} phantom's normal (0 deg on the searched axis); "
            "give limits around 0 or leave it out of --surface"
        )
    (lo, hi), out_dir, settings = start_grid_study(args, STUDY)
    configs = study_plan(
        sorted(set(args.noise_n)),
        list(dict.fromkeys(args.method)),
        list(dict.fromkeys(args.probe)),
        list(dict.fromkeys(args.rotation)),
        list(dict.fromkeys(args.surface)),
        seeds=args.seeds,
        base_seed=args.seed,
        budget=args.budget,
        limits_deg=(lo, hi),
        friction=args.friction,
    )
    rows, stats = run_grid_in_store(
        run_noise_config, configs, out_dir, args, study=STUDY, protocol_version=PROTOCOL_VERSION, desc="noise sweep", failed_row=failed_row
    )
    cells = summarise(rows)
    plot(cells, os.path.join(out_dir, "noise_sweep.png"), budget=args.budget, limits_deg=(lo, hi))
    lines = ["# Sensor noise", "", __doc__.split("\n\n", 1)[1].strip(), ""]
    lines += ["| method | probe | rotation | surface | noise SD (N) | mean ± SD (deg) | worst (deg) | failed |", "|---|---|---|---|---|---|---|---|"]
    for c in cells:
        mean = cell_mean_sd_text(c)
        worst = "n/a" if c["max_deg"] is None else f"{c['max_deg']:.2f}"
        lines.append(f"| {c['method']} | {c['probe']} | {c['rotation']} | {c['surface']} | {c['noise_n']:g} | {mean} | {worst} | {c['failed']} |")
    summary = write_grid_outputs(
        out_dir, STUDY, settings, rows, cells, "\n".join(lines) + "\n\n![noise sweep](noise_sweep.png)\n", stats=stats, fields=FIELDS
    )
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"wrote {out_dir}/summary.json, report.md, runs.csv, noise_sweep.png ({stats.reused} runs reused, {stats.ran} run)")
    return 0


def cli(argv: list[str] | None = None) -> int:
    """:func:`main` with every typed error as one line on stderr and exit code 2."""
    return run_cli(PROG, main, argv, errors=(SimError, StudyError, RusoptError), interrupted_note=RESUME_NOTE)


if __name__ == "__main__":
    sys.exit(cli())
