"""``python -m studies.priors``: sample efficiency with and without expert-demonstration priors (piBO).

Runs the default method three ways at equal budgets, on several surfaces and seeds: without a
prior, with a prior fitted from a simulated expert's demonstrations (noisy near the true normal),
and with a prior fitted from a misleading expert's (a tight cluster 10 deg off). The protocol:
:mod:`studies.prior_protocol`; piBO: :mod:`rusopt_mobo.prior_guided`.

Examples::

    python -m studies.priors --quick                       # 2 surfaces x 2 seeds x 3 conditions, budget 20
    python -m studies.priors --out results/priors          # 4 surfaces x 10 seeds x 3 conditions, budget 40
    python -m studies.priors --demonstrations demos.csv    # the expert condition from a file
    python -m studies.priors --executor ray --workers 8

Writes in ``--out`` (default ``results/priors``): ``results.sqlite`` (every finished run, keyed by
its configuration: a killed study resumes and recomputes nothing), ``summary.json`` (``conditions``
-> ``none``, ``expert``, ``misleading``, each with ``error_by_evaluation``,
``evaluations_to_1deg``, ``evaluations_to_3deg``, ``final_error_deg``: means over runs with SDs
beside them; ``by_surface``; ``must_show``), ``runs.csv``, ``convergence.png`` and ``report.md``.
``--json`` prints ``summary.json`` and turns the progress bar off. A malformed demonstrations
file (missing column, NaN, angle outside the limits ...) exits with code 2 and one line naming the
row.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from dataclasses import asdict

from rusopt_mobo import (
    RusoptError,
    SearchSpace,
    load_demonstrations,
    select_demonstrations,
)
from rusopt_mobo.priors import MAX_SPREAD_BOX_WIDTHS, PRIOR_KINDS
from sim.cli import OneLineArgumentParser, budget_int, finite_float, positive_float, positive_int, run_cli, seed_int
from sim.errors import SimError
from sim.probes import PROBES
from studies.environment import environment_summary
from studies.errors import StudyConfigError, StudyError
from studies.prior_plots import plot_convergence
from studies.prior_protocol import PROTOCOL_VERSION, SURFACES, Settings, surface_config, study_plan
from studies.prior_report import build_summary, render_report, write_runs_csv
from studies.prior_run import check_plan, run_prior_config, scene_for
from studies.runner import run_study
from studies.runtime import configure_torch
from studies.store import ResultStore, releasing_out_locks, run_key
from studies.study_cli import RESUME_NOTE, STORE_FILE, add_executor_arguments, check_budget, check_executor_arguments, check_run_seeds, prepare_out, search_space_from_flags

PROG = "python -m studies.priors"
DEFAULT_OUT = os.path.join("results", "priors")
DEFAULT_SEEDS = 10
r"""Runs per surface and condition. The runs' SDs are about as large as their means and the
sphere's dominate them: at 5 seeds the expert-versus-none ordering of evaluations to 1 deg
flipped with the seed set (seeds 0-4: 7.8 vs 6.7, seeds 5-9: 6.5 vs 10.5, at commit a383694)."""
QUICK_SURFACES = ("planar", "tilted")


def _surface(text: str) -> str:
    if text in SURFACES or (text.startswith("body:") and len(text.split(":")) in (2, 3)):
        return text
    raise argparse.ArgumentTypeError(
        f"{text!r} is not a surface; allowed: {', '.join(SURFACES)}, body:NAME[:REGION]"
    )


def _fraction(text: str) -> float:
    value = finite_float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text!r} must be in [0, 1]")
    return value


def build_parser() -> OneLineArgumentParser:
    d = Settings()
    p = OneLineArgumentParser(prog=PROG, description=__doc__.split("\n\n")[1])
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR", help=f"output directory and results store (default: {DEFAULT_OUT})")
    p.add_argument("--quick", action="store_true", help="a small version: planar and tilted, 2 seeds, budget 20 (unless given)")
    p.add_argument("--surfaces", nargs="+", type=_surface, default=None, metavar="SURFACE", help=f"surfaces: {', '.join(SURFACES)}, body:NAME[:REGION] (default: all four phantoms/mesh)")
    p.add_argument("--seed", type=seed_int, default=0, help="base seed: run r has seed SEED + r (default: 0)")
    p.add_argument("--seeds", type=positive_int, default=None, help=f"runs per surface and condition (default: {DEFAULT_SEEDS}; --quick: 2)")
    p.add_argument("--budget", type=budget_int, default=None, help=f"force readings per run, every condition (default: {d.budget}; --quick: 20)")
    p.add_argument("--rotation", choices=("in-plane", "out-plane", "both"), default=d.rotation, help="searched angle(s) (default: both)")
    p.add_argument("--limits", nargs=2, type=finite_float, default=d.limits_deg, metavar=("LO", "HI"), help="search limits, degrees, within [-45, 45] (default: -15 15)")
    p.add_argument("--probe", choices=PROBES, default=d.probe, help="probe (default: linear)")
    g = p.add_argument_group("prior and piBO")
    g.add_argument("--prior", choices=PRIOR_KINDS, default=d.prior_kind, help="prior fitted from the demonstrations (default: gaussian)")
    g.add_argument("--beta", type=positive_float, default=d.beta, help=f"piBO confidence: exponent beta / n after n readings (default: {d.beta:g})")
    g.add_argument("--init-fraction", type=_fraction, default=d.init_fraction, help="share of the initial design drawn from the prior (default: 1)")
    g.add_argument("--min-sd-deg", type=positive_float, default=d.min_sd_deg, help="floor on the prior's SD (gaussian) or bandwidth (kde), deg (default: 1)")
    g.add_argument("--uniform-weight", type=_fraction, default=d.uniform_weight, help="the prior's defensive uniform share, in [0, 1) (default: 0.05)")
    g.add_argument("--demos", type=positive_int, default=d.n_demonstrations, help=f"demonstrations per run from the simulated experts (default: {d.n_demonstrations})")
    g.add_argument("--expert-bias-deg", nargs=2, type=finite_float, default=d.expert_bias_deg, metavar=("IN", "OUT"), help="simulated expert's bias, deg (default: 1 -1)")
    g.add_argument("--expert-spread-deg", type=positive_float, default=d.expert_spread_deg, help="simulated expert's spread (SD), deg (default: 2)")
    g.add_argument("--misleading-offset-deg", type=positive_float, default=d.misleading_offset_deg, help="misleading expert's distance from the truth, deg (default: 10)")
    g.add_argument("--misleading-spread-deg", type=positive_float, default=d.misleading_spread_deg, help="misleading expert's spread (SD), deg (default: 0.5)")
    g.add_argument("--demonstrations", metavar="FILE", default=None, help="CSV or JSON demonstrations for the expert condition (format: rusopt_mobo.demonstrations)")
    e = p.add_argument_group("execution")
    add_executor_arguments(e)
    p.add_argument("--json", action="store_true", help="print summary.json (no progress bar)")
    return p


def settings_from_args(args) -> Settings:
    """The study's :class:`Settings` from the parsed flags (validated)."""
    space = search_space_from_flags(args.rotation, args.limits)
    if args.uniform_weight >= 1.0:
        raise StudyConfigError(f"--uniform-weight must be < 1, got {args.uniform_weight:g}")
    _check_expert_flags(args, *space.limits_deg)
    demos = None
    if args.demonstrations is not None:
        demos = tuple(load_demonstrations(args.demonstrations, space))
    return Settings(
        budget=args.budget or (20 if args.quick else Settings.budget),
        rotation=args.rotation,
        limits_deg=tuple(float(v) for v in args.limits),
        probe=args.probe,
        prior_kind=args.prior,
        beta=args.beta,
        init_fraction=args.init_fraction,
        min_sd_deg=args.min_sd_deg,
        uniform_weight=args.uniform_weight,
        n_demonstrations=args.demos,
        expert_bias_deg=tuple(args.expert_bias_deg),
        expert_spread_deg=args.expert_spread_deg,
        misleading_offset_deg=args.misleading_offset_deg,
        misleading_spread_deg=args.misleading_spread_deg,
        demonstrations=demos,
    )


def _check_expert_flags(args, lo: float, hi: float) -> None:
    """Refuse experts and priors wider than the search window, which were clipped to it silently.

    An offset or bias beyond the window's width puts every demonstration on a limit whatever the
    truth; a spread or SD floor beyond :data:`~rusopt_mobo.priors.MAX_SPREAD_BOX_WIDTHS` widths is
    flat over the window (and ``--min-sd-deg 1e308`` overflowed in the fit of every run).
    """
    width = hi - lo
    window = f"for --limits {lo:g} {hi:g}"
    for flag, value in (("--misleading-offset-deg", args.misleading_offset_deg), ("--expert-bias-deg", max(abs(v) for v in args.expert_bias_deg))):
        if value > width:
            raise StudyConfigError(f"{flag} {value:g}: at most the search window's width ({width:g} deg {window}); every demonstration would be clipped to a limit")
    top = MAX_SPREAD_BOX_WIDTHS * width
    for flag, value in (("--expert-spread-deg", args.expert_spread_deg), ("--misleading-spread-deg", args.misleading_spread_deg), ("--min-sd-deg", args.min_sd_deg)):
        if value > top:
            raise StudyConfigError(f"{flag} {value:g}: at most {MAX_SPREAD_BOX_WIDTHS:g} times the search window's width ({top:g} deg {window}); a wider spread is flat over the window")


def _check_file_covers(settings: Settings, surfaces: list[str], seed: int) -> None:
    # Fail before any run: every surface needs demonstrations of its scene in the file.
    if settings.demonstrations is None:
        return
    for surface in surfaces:
        scene = scene_for(surface_config(surface, seed), settings.friction)
        try:
            select_demonstrations(settings.demonstrations, scene=scene.name)
        except RusoptError as exc:
            raise StudyConfigError(f"--demonstrations {surface}: {exc}") from None


def _settings_record(settings: Settings) -> dict:
    record = asdict(settings)
    record["limits_deg"] = list(settings.limits_deg)
    record["expert_bias_deg"] = list(settings.expert_bias_deg)
    record["demonstrations"] = None if settings.demonstrations is None else len(settings.demonstrations)
    return record


@releasing_out_locks
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    configure_torch()
    check_executor_arguments(args)
    settings = settings_from_args(args)
    surfaces = list(args.surfaces or (QUICK_SURFACES if args.quick else SURFACES))
    surfaces = list(dict.fromkeys(surfaces))
    n_seeds = args.seeds or (2 if args.quick else DEFAULT_SEEDS)
    seeds = [args.seed + r for r in range(n_seeds)]
    check_run_seeds(seeds)
    _check_file_covers(settings, surfaces, seeds[0])
    check_budget(settings.budget, settings.method, dim=SearchSpace(settings.rotation, settings.limits_deg).dim)
    configs = study_plan(settings, surfaces, seeds)
    check_plan(configs)
    prepare_out(args.out, "priors")
    with ResultStore(os.path.join(args.out, STORE_FILE), study="priors", protocol_version=PROTOCOL_VERSION) as store:
        stats = run_study(
            run_prior_config, configs, store, executor=args.executor, workers=args.workers, address=args.address, quiet=args.json, desc="priors", retry_failed=args.retry_failed
        )
        rows = [store.get(run_key(c)) for c in configs]
    runs = [(c, r.result) for c, r in zip(configs, rows) if r is not None and r.status == "ok"]
    failed = sum(1 for r in rows if r is None or r.status != "ok")
    command = " ".join(["python -m studies.priors"] + [shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:])])
    summary = build_summary(runs, settings=_settings_record(settings), surfaces=surfaces, seeds=seeds, failed=failed, command=command)
    summary["store"] = {"reused": stats.reused, "ran": stats.ran, "failed": stats.failed}
    summary.update(environment_summary(stats.other_environments, stats.computed_elsewhere))
    with open(os.path.join(args.out, "summary.json"), "w") as stream:
        json.dump(summary, stream, indent=1)
    write_runs_csv(runs, os.path.join(args.out, "runs.csv"))
    if runs:
        plot_convergence(runs, summary, os.path.join(args.out, "convergence.png"))
    report = render_report(summary)
    with open(os.path.join(args.out, "report.md"), "w") as stream:
        stream.write(report)
    if args.json:
        print(json.dumps(summary))
    else:
        table_and_checks = [line for line in report.splitlines() if line.startswith(("|", "- "))]
        print("\n".join(table_and_checks))
        print(f"wrote {args.out}/summary.json, report.md, runs.csv, convergence.png ({stats.reused} runs reused, {stats.ran} run)")
    return 0


def run(argv: list[str] | None = None) -> int:
    """``main`` with every typed error mapped to one line on stderr and exit code 2."""
    return run_cli(PROG, main, argv, errors=(SimError, RusoptError, StudyError), interrupted_note=RESUME_NOTE)


if __name__ == "__main__":
    sys.exit(run())
