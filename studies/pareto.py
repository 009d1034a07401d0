"""``python -m studies.pareto``: Pareto fronts of force-based normality vs image quality.

Multi-objective BO of the probe's orientation on a scene where the force optimum (the surface
normal) and the image-quality optimum differ, against ParEGO, a scalarised baseline and Sobol
(random) search at equal budgets over seeds. The protocol: :mod:`studies.pareto_protocol`.

Examples::

    python -m studies.pareto --quick                          # 2 seeds x 12 evaluations
    python -m studies.pareto --out results/pareto             # 5 seeds x 30 evaluations
    python -m studies.pareto --rotation both --budget 40
    python -m studies.pareto --constraint "axial_force_n>=4.5" --constraint "contact_fraction>=0.9"
    python -m studies.pareto --plugin mylab.acquisitions --acquisition my_mo_acq
    python -m studies.pareto --executor ray --address ray://head:10001

Writes in ``--out`` (default ``results/pareto``): ``results.sqlite`` (every finished sweep and run,
keyed by its configuration: rerunning resumes and recomputes nothing), ``summary.json``
(``methods`` -> name -> ``hypervolume`` after each evaluation (mean over seeds),
``final_hypervolume`` {``mean``, ``sd``}, ``pareto_front``; ``reference_point``), ``runs.csv``,
``pareto.png`` (the fronts, with B-mode thumbnails at a few Pareto points), ``hypervolume.png``
(log hypervolume difference vs evaluations) and ``report.md``. ``--json`` prints
``summary.json`` instead of the table and turns the progress bar off.
"""

from __future__ import annotations

import csv
import json
import os
import shlex
import sys
import time
import warnings
from typing import TextIO
from dataclasses import replace

import torch

from rusopt_mobo import (
    OutcomeConstraint,
    RusoptError,
    check_acquisition_options,
    infer_ref_point,
    load_plugin,
    multi_output_gp,
    plugin_digest,
)
from rusopt_mobo.mobo import acquisition_inputs
from rusopt_mobo.preflight import preflight
from sim.cli import OneLineArgumentParser, budget_int, check_sensor_below_force, finite_float, nonnegative_float, positive_int, run_cli, seed_int
from sim.control import MAX_FORCE_N as MAX_AXIAL_FORCE_N
from sim.errors import SimError
from studies import pareto_protocol
from studies.environment import environment_summary
from studies.errors import StudyConfigError, StudyError
from studies.pareto_protocol import METHODS, OBJECTIVES, OUTCOMES, PROTOCOL_VERSION, Settings, quick, run_config, sweep_config
from studies.pareto_report import build_summary, hypervolume_text, render_report
from studies.pareto_run import run_pareto_config
from studies.runner import run_study
from studies.runtime import configure_torch
from studies.store import ResultStore, releasing_out_locks, run_key
from studies.study_cli import RESUME_NOTE, STORE_FILE, add_executor_arguments, check_executor_arguments, check_run_seeds, json_stdout, prepare_out, search_space_from_flags, workers_used

PROG = "python -m studies.pareto"
DEFAULT_OUT = os.path.join("results", "pareto")
N_THUMBNAILS = 4


def build_parser() -> OneLineArgumentParser:
    p = OneLineArgumentParser(prog=PROG, description=__doc__.split("\n\n")[1])
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR", help=f"output directory and results store (default: {DEFAULT_OUT})")
    p.add_argument("--quick", action="store_true", help="2 seeds x 12 evaluations, the same code path")
    p.add_argument("--seed", type=seed_int, default=0, help="base seed: seed s of every method is SEED + s (default: 0)")
    p.add_argument("--seeds", type=positive_int, default=None, help=f"seeds per method (default: {Settings.seeds}; 2 with --quick)")
    p.add_argument("--budget", type=budget_int, default=None, help=f"evaluations per run, each a force reading and an image (default: {Settings.budget}; 12 with --quick)")
    p.add_argument("--q", type=positive_int, default=1, help="candidates per BO iteration (default: 1)")
    p.add_argument("--rotation", choices=("out-plane", "in-plane", "both"), default=Settings.rotation, help=f"searched angle(s) (default: {Settings.rotation})")
    p.add_argument("--limits", nargs=2, type=finite_float, default=Settings.limits_deg, metavar=("LO", "HI"), help="search limits, degrees, within [-45, 45] (default: -15 15)")
    p.add_argument("--noise-n", type=nonnegative_float, default=Settings.noise_n, help=f"sensor force noise SD per axis, N (default: {Settings.noise_n})")
    p.add_argument("--sweep-points", type=positive_int, default=None, metavar="N", help="grid points per axis of the reference sweep that sets the reference point (default: 61 in 1-D, 13 in 2-D)")
    p.add_argument("--methods", nargs="+", default=list(METHODS), metavar="METHOD", help=f"methods to compare (default: {' '.join(METHODS)})")
    p.add_argument("--constraint", action="append", default=[], metavar="OUTCOME>=BOUND", help=f"outcome constraint (repeatable); outcomes: {', '.join(OUTCOMES[2:])}")
    p.add_argument("--acquisition", action="append", default=[], metavar="NAME", help="also run this registered multi-objective acquisition (repeatable; e.g. a plug-in's)")
    p.add_argument("--plugin", action="append", default=[], metavar="MODULE", help="import MODULE (a module name or a .py file) first, to register acquisitions (repeatable)")
    add_executor_arguments(p)
    p.add_argument("--json", action="store_true", help="print summary.json on stdout (no table, no progress bar)")
    return p


def settings_from_args(args) -> Settings:
    """Check the flags (one-line errors naming them) and build the study's settings."""
    # Each plug-in's code is part of its runs' keys (studies.store): a plug-in edited between two
    # runs of a study into one --out runs again instead of reusing the old code's results.
    args.plugin_sha256 = {plugin: plugin_digest(load_plugin(plugin)) for plugin in args.plugin}
    unknown = [m for m in args.methods if m not in METHODS]
    if unknown:
        raise StudyConfigError(f"--methods {' '.join(unknown)}: unknown; allowed: {', '.join(METHODS)} (add plug-ins with --acquisition)")
    for name in args.acquisition:
        check_acquisition_options(name, {"ref_point": None, "objective": None, "constraints": None}, multi_objective=True)
    space = search_space_from_flags(args.rotation, args.limits)
    lo, hi = space.limits_deg
    constraints = []
    for text in args.constraint:
        c = OutcomeConstraint.parse(text)
        constraints.append(c)
        if c.outcome not in OUTCOMES:
            raise RusoptError(f"--constraint {text!r}: unknown outcome {c.outcome!r}; outcomes: {', '.join(OUTCOMES)}")
        if c.outcome == "contact_fraction" and not 0.0 <= c.bound <= 1.0:
            # The coupled share of the array lies in [0, 1]: a bound outside never (or always) holds.
            raise StudyConfigError(f"--constraint {text!r}: contact_fraction lies in [0, 1]; give a bound in [0, 1]")
        if c.outcome == "axial_force_n" and not 0.0 <= c.bound <= MAX_AXIAL_FORCE_N:
            # The controller holds the axial force at --force, within (0, 50] N: a bound outside
            # never (or always) holds, and was found only after the reference sweep.
            raise StudyConfigError(f"--constraint {text!r}: axial_force_n lies in [0, {MAX_AXIAL_FORCE_N:g}] N; give a bound there")
    duplicated = [name for name in args.acquisition if name in args.methods]
    if duplicated:
        raise StudyConfigError(f"--acquisition {' '.join(duplicated)}: already a method (--methods); give it once")
    settings = Settings(
        rotation=args.rotation,
        limits_deg=(lo, hi),
        budget=args.budget or Settings.budget,
        seeds=args.seeds or Settings.seeds,
        base_seed=args.seed,
        q=args.q,
        noise_n=args.noise_n,
        methods=tuple(dict.fromkeys([*args.methods, *args.acquisition])),
        constraints=tuple(args.constraint),
        plugin_methods=tuple(args.acquisition),
        sweep_points_per_axis=args.sweep_points,
    )
    if args.quick:
        # --quick shortens what was not given: an explicit --budget or --seeds stands.
        short = quick(settings)
        settings = replace(settings, seeds=args.seeds or short.seeds, budget=args.budget or short.budget)
    check_run_seeds([settings.base_seed + settings.seeds - 1])
    check_sensor_below_force(settings.noise_n, (0.0, 0.0, 0.0), settings.force_n, f"{settings.force_n:g} N")
    if settings.sweep_points < 2:
        raise StudyConfigError(f"--sweep-points {settings.sweep_points}: need at least 2")
    if settings.budget <= settings.n_init:
        raise StudyConfigError(f"--budget {settings.budget}: must exceed the {settings.n_init} Sobol initial points")
    if args.acquisition:
        # Last, after the cheap checks: a plug-in that breaks its contract fails here, before any
        # reading, not in every run of its method (which would then drop out of the tables); it
        # gets the runs' options and, with --q 2 or more, pending points as the runs do. The
        # trial build's own warnings (BoTorch's, torch's) are not the study's: kept off stderr.
        bounds = space.bounds_deg
        modelled, trial = acquisition_inputs(
            OUTCOMES, OBJECTIVES, constraints, torch.full((len(OBJECTIVES),), -2.0, dtype=torch.double)
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for name in args.acquisition:
                preflight(name, trial, multi_output_gp, bounds, n_outcomes=len(modelled), pending=args.q > 1)
    return settings


@releasing_out_locks
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with json_stdout(args.json) as stdout:
        return _main(args, argv, stdout)


def _main(args, argv: list[str] | None, stdout: TextIO) -> int:
    """The study of :func:`main`; ``stdout`` is where ``--json`` prints (:func:`studies.study_cli.json_stdout`)."""
    check_executor_arguments(args)
    configure_torch()
    t0 = time.perf_counter()
    settings = settings_from_args(args)
    out = prepare_out(args.out, "pareto")
    plugins = list(args.plugin)
    common = {"executor": args.executor, "workers": args.workers, "address": args.address, "quiet": args.json, "retry_failed": args.retry_failed}
    with ResultStore(os.path.join(out, STORE_FILE), study="pareto", protocol_version=PROTOCOL_VERSION) as store:
        # Phase 1: the reference sweep, which fixes the reference point for every run.
        sweep_cfg = sweep_config(settings)
        s1 = run_study(run_pareto_config, [sweep_cfg], store, desc="pareto reference sweep", **common)
        sweep = _stored(store, sweep_cfg)
        _check_feasible(sweep, settings, out)
        ref_point = _reference_point(sweep)
        # Phase 2: every method x seed at equal budgets.
        configs: dict[str, list[dict]] = {}
        for method in settings.methods:
            configs[method] = []
            for s in range(settings.seeds):
                cfg = run_config(settings, method, settings.base_seed + s, ref_point)
                if method in settings.plugin_methods:
                    cfg["plugins"] = plugins
                    cfg["plugin_sha256"] = args.plugin_sha256
                configs[method].append(cfg)
        flat = [c for cs in configs.values() for c in cs]
        s2 = run_study(run_pareto_config, flat, store, desc="pareto runs", **common)
        runs = {m: [r for r in (_stored(store, c, required=False) for c in cs) if r is not None] for m, cs in configs.items()}
        failures = [
            {"method": m, "seed": c["seed"], "error": row.error, "readings_kept": row.readings_before_failure or 0}
            for m, cs in configs.items()
            for c in cs
            if (row := store.get(run_key(c))) is not None and row.status == "failed"
        ]
    extra = {
        "runs": {"total": s1.total + s2.total, "reused_from_store": s1.reused + s2.reused, "ran": s1.ran + s2.ran, "failed": s1.failed + s2.failed},
        "failed_runs": failures,
        "executor": args.executor,
        "workers": workers_used(args),
        "command": _command(argv),
        **environment_summary(s1.other_environments + s2.other_environments, s1.computed_elsewhere + s2.computed_elsewhere),
    }
    summary = build_summary(settings, ref_point, sweep, runs, extra)
    _write_runs_csv(os.path.join(out, "runs.csv"), configs, runs)
    from studies.pareto_plots import plot_hypervolume, plot_pareto

    figures = ["pareto.png", "hypervolume.png"]
    plot_pareto(summary, _thumbnails(summary, settings), os.path.join(out, figures[0]))
    plot_hypervolume(summary, os.path.join(out, figures[1]))
    summary["wall_s"] = round(time.perf_counter() - t0, 2)
    with open(os.path.join(out, "summary.json"), "w", encoding="utf-8") as fh:
        json.dump(summary, fh, indent=1)
    with open(os.path.join(out, "report.md"), "w", encoding="utf-8") as fh:
        fh.write(render_report(summary, pareto_protocol.__doc__, summary["command"], figures))
    if args.json:
        print(json.dumps(summary), file=stdout)
    else:
        _print_table(summary, out)
    broken = [f for f in failures if f["method"] in settings.plugin_methods and str(f["error"]).startswith("PluginError")]
    if broken:
        # A broken plug-in is bad input, as in studies.normalize, but only once every other run
        # is computed and written: the results are kept, and --retry-failed reruns these.
        first = broken[0]
        raise StudyError(
            f"{len(broken)} run(s) of plug-in method(s) {', '.join(sorted({f['method'] for f in broken}))} failed "
            f"(seed {first['seed']}: {first['error']}); the other results are in {out}; fix the plug-in and rerun with --retry-failed"
        )
    return 0


def _command(argv: list[str] | None) -> str:
    return " ".join(["python -m studies.pareto", *map(shlex.quote, sys.argv[1:] if argv is None else argv)])


def _stored(store: ResultStore, config: dict, required: bool = True) -> dict | None:
    row = store.get(run_key(config))
    if row is None or row.status != "ok":
        if not required:
            return None
        raise StudyError(f"the {config['kind']} failed: {None if row is None else row.error}")
    return row.result


def _check_feasible(sweep: dict, settings: Settings, out: str) -> None:
    """Refuse constraints that no pose of the reference sweep meets (raises :class:`StudyConfigError`).

    The hypervolume of an empty feasible front is 0 for every method, and a log difference of 0
    from 0 reads as perfect convergence: a study of such runs compares nothing. The sweep stays
    in the store.
    """
    ok = [e for e in sweep["evaluations"] if e["values"] is not None]
    if not settings.constraints or not ok or any(e["feasible"] for e in ok):
        return
    seen = []
    for text in settings.constraints:
        outcome = OutcomeConstraint.parse(text).outcome
        values = [e["values"][outcome] for e in ok if outcome in e["values"]]
        if values:
            seen.append(f"{outcome} {min(values):.3g} to {max(values):.3g}")
    raise StudyConfigError(
        f"--constraint {' '.join(repr(c) for c in settings.constraints)}: no pose of the reference sweep "
        f"({len(ok)} readings) meets the constraints ({'; '.join(seen)} there), so every method's hypervolume "
        f"would be 0; loosen them (the sweep is kept in {out})"
    )


def _reference_point(sweep: dict) -> list[float]:
    import torch

    ok = [e for e in sweep["evaluations"] if e["values"] is not None]
    rows = [e for e in ok if e["feasible"]] or ok  # as run_mobo infers it
    if len(rows) < 2:
        raise StudyError(f"the reference sweep has {len(rows)} successful evaluations; need 2")
    Y = torch.tensor([[e["values"][k] for k in OBJECTIVES] for e in rows], dtype=torch.double)
    # Every row, as run_mobo passes them: a flat objective steps by its range over all of them.
    return infer_ref_point(Y).tolist()


def _thumbnails(summary: dict, settings: Settings):
    """B-mode images at a few points of qLogNEHVI's front (or the first method with one)."""
    method = next((m for m in ("qlognehvi", *summary["methods"]) if summary["methods"].get(m, {}).get("pareto_front")), None)
    if method is None:
        return []
    front = summary["methods"][method]["pareto_front"]
    picks = sorted({round(i * (len(front) - 1) / (N_THUMBNAILS - 1)) for i in range(N_THUMBNAILS)}) if len(front) > 1 else [0]
    from studies.scan_image import bmode_at

    config = pareto_protocol.scene_config(settings)
    out = []
    for i in picks:
        r = front[i]
        out.append((r["angles_deg"], r["force"], r["image"], bmode_at(config, r["angles_deg"], seed=settings.base_seed)))
    return out


def _write_runs_csv(path: str, configs: dict[str, list[dict]], runs: dict[str, list[dict]]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["method", "seed", "evaluation", "in_plane_deg", "out_plane_deg", *OUTCOMES, "feasible", "failed", "hypervolume"])
        for method, cs in configs.items():
            for cfg, res in zip(cs, runs[method]):
                for i, e in enumerate(res["evaluations"]):
                    v = e["values"] or {}
                    w.writerow([method, cfg["seed"], i, e["angles_deg"]["in_plane"], e["angles_deg"]["out_plane"], *[v.get(k, "") for k in OUTCOMES], e["feasible"], e["failed"] or "", res["hypervolume"][i]])


def _print_table(summary: dict, out: str) -> None:
    rp = summary["reference_point"]
    print(f"Pareto study ({summary['settings']['budget']} evaluations, {summary['settings']['seeds']} seeds); reference point force {rp['force']:.4g}, image {rp['image']:.4g}; best hypervolume {summary['max_hypervolume']:.4g}")
    for name, m in summary["methods"].items():
        f = m["final_hypervolume"]
        print(f"  {name:12s} final hypervolume {hypervolume_text(f, ' +/- ')} ({f['n']} seeds)   log10 HV difference {m['log_hypervolume_difference'][-1]:.2f}")
    for key, c in summary["comparisons"].items():
        print(f"  {key}: {c['difference_mean']:+.4g}, higher on {c['seeds_won']}/{c['seeds']} seeds")
    for f in summary.get("failed_runs", []):
        print(f"  failed: {f['method']} seed {f['seed']}: {f['error']}")
    r = summary["runs"]
    print(f"{r['total']} entries ({r['reused_from_store']} from the store, {r['ran']} run now, {r['failed']} failed) in {summary['wall_s']} s; outputs in {out}")


def run(argv: list[str] | None = None) -> int:
    """``main`` with every typed error mapped to one line on stderr and exit code 2."""
    return run_cli(PROG, main, argv, errors=(SimError, RusoptError, StudyError), interrupted_note=RESUME_NOTE)


if __name__ == "__main__":
    sys.exit(run())
