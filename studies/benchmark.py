"""``python -m studies.benchmark``: ``best`` against its peers at equal budgets, and the loop's cost.

Runs every peer of :mod:`studies.peers` (``best``, the paper's replica, scikit-optimize, Optuna's
GP and TPE samplers, random, grid, Jiang et al.'s force model, the force direction) on the same
simulated phantoms, probes, noise and budgets; ``best`` on the paper's Table I protocol; a
robustness check (3x sensor noise, friction 0.5); and the BO overhead per iteration against
BoTorch's default loop measured in the same run.

Examples::

    python -m studies.benchmark --quick                          # a few minutes: the same code path, small
    python -m studies.benchmark --out results/benchmark --runs 3
    python -m studies.benchmark --sections main --peers best paper skopt --executor serial
    python -m studies.benchmark --executor ray --address ray://head:10001

Writes in ``--out`` (default ``results/benchmark``): ``results.sqlite`` (every finished run, keyed
by its configuration: rerunning resumes and recomputes nothing), ``summary.json``, ``report.md``,
``runs.csv``, ``error_vs_budget.png`` (a row of panels per section with runs, main and bodies)
and ``overhead.png`` (when measured). ``--json`` prints ``summary.json``
and turns the progress bar off. skopt and Optuna are the optional extra ``peers``.

The protocol: :mod:`studies.benchmark_protocol`; the peers: :mod:`studies.peers`.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import replace
from typing import Sequence

from rusopt_mobo import RusoptError
from sim.cli import OneLineArgumentParser, budget_int, positive_int, remove_stale_outputs, run_cli, seed_int
from sim.errors import SimError
from studies import benchmark_protocol, peers
from studies.environment import environment_summary
from studies.peers import PEER_SEED_LIMITS
from studies.benchmark_plots import plot_error_vs_budget, plot_overhead
from studies.benchmark_protocol import PROTOCOL_VERSION, QUICK, SECTIONS, Settings, study_plan
from studies.benchmark_report import build_summary, render_report, write_runs_csv
from studies.benchmark_run import run_benchmark_config
from studies.errors import StudyConfigError, StudyError
from studies.overhead import measure_overhead
from studies.runner import run_study
from studies.runtime import configure_torch
from studies.sample_stats import mean_sd_text
from studies.store import ResultStore, releasing_out_locks
from studies.study_cli import RESUME_NOTE, STORE_FILE, add_executor_arguments, check_executor_arguments, check_run_seeds, prepare_out, workers_used

PROG = "python -m studies.benchmark"
#: The smallest budget every method answers at (skopt's minimiser refuses fewer calls; the defaults start at 5).
MIN_BUDGET = 5
DEFAULT_OUT = os.path.join("results", "benchmark")


def build_parser() -> OneLineArgumentParser:
    p = OneLineArgumentParser(prog=PROG, description=__doc__.split("\n\n")[1])
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR", help=f"output directory and results store (default: {DEFAULT_OUT})")
    p.add_argument("--quick", action="store_true", help="budgets 5/10/15, one seed, linear probe, tilted and rough phantoms; same code path")
    p.add_argument("--seed", type=seed_int, default=0, help="base seed: run r of every scenario has seed SEED + r (default: 0)")
    p.add_argument("--runs", type=positive_int, default=None, help=f"seeds per scenario (default: {Settings.runs}; --quick: {QUICK.runs})")
    p.add_argument("--table1-runs", type=positive_int, default=None, help=f"runs per Table I cell (default: {Settings.table1_runs}, the paper's)")
    p.add_argument("--budgets", nargs="+", type=budget_int, default=None, metavar="N", help=f"budgets to answer at (default: {' '.join(map(str, Settings.budgets))})")
    p.add_argument("--headline-budget", type=budget_int, default=None, help=f"budget of the top-level numbers (default: {Settings.headline_budget}); must be one of --budgets")
    p.add_argument("--peers", nargs="+", choices=tuple(peers.PEERS), default=list(peers.PEERS), help="which methods to run (default: all)")
    p.add_argument("--sections", nargs="+", choices=SECTIONS, default=None, help="main (every peer), robustness (best vs paper), table1 (best on Table I), ablation (best with one idea taken out), bodies (every peer on the anny bodies; not in --quick). Default: all, bodies only when the bodies extra is installed")
    p.add_argument("--overhead-repeats", type=int, default=None, help="data sets per overhead point (default 3, --quick 2; 0 skips the overhead measurement)")
    add_executor_arguments(p)
    p.add_argument("--json", action="store_true", help="print summary.json on stdout (no tables, no progress bar)")
    return p


def _settings(args) -> Settings:
    base = QUICK if args.quick else Settings()
    s = replace(base, base_seed=args.seed)
    if args.runs is not None:
        s = replace(s, runs=args.runs)
    if args.table1_runs is not None:
        s = replace(s, table1_runs=args.table1_runs)
    if args.budgets is not None:
        # skopt's and the BO methods' initial designs need a few readings before the first model.
        small = [b for b in args.budgets if b < MIN_BUDGET]
        if small:
            raise StudyError(f"--budgets {' '.join(map(str, small))}: every budget must be >= {MIN_BUDGET} (skopt's minimiser and the initial designs need that many readings)")
        s = replace(s, budgets=tuple(sorted(set(args.budgets))))
    headline = args.headline_budget if args.headline_budget is not None else (s.headline_budget if s.headline_budget in s.budgets else max(s.budgets))
    if headline not in s.budgets:
        raise StudyError(f"--headline-budget {headline} is not one of the budgets {list(s.budgets)}")
    return replace(s, headline_budget=headline)


def check_peer_seeds(configs: Sequence[dict]) -> None:
    """Refuse run seeds a peer's library cannot take (:data:`studies.peers.PEER_SEED_LIMITS`).

    Raises:
        StudyConfigError: naming the peer, the largest seed its runs would get and the bound.
    """
    for peer, limit in PEER_SEED_LIMITS.items():
        seeds = [c.get("seed", 0) for c in configs if c.get("peer") == peer]
        if seeds and max(seeds) >= limit:
            below = limit - (max(seeds) - min(seeds))  # the largest run index added to SEED
            raise StudyConfigError(
                f"--seed: the {peer} runs' seeds (SEED + run index) reach {max(seeds)}; {peer} takes seeds below {limit} "
                f"(numpy's RandomState): give --seed below {below} or leave {peer} out of --peers"
            )


@releasing_out_locks
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    check_executor_arguments(args)
    if args.overhead_repeats is not None and args.overhead_repeats < 0:
        raise StudyError(f"--overhead-repeats must be >= 0; got {args.overhead_repeats}")
    sections = tuple(args.sections) if args.sections else SECTIONS
    if args.sections and "bodies" in sections:
        # Asked for by name, the bodies section must not plan nothing without saying so.
        if args.quick:
            raise StudyError("--sections bodies does not run with --quick (the bodies are not part of the quick benchmark)")
        if not benchmark_protocol.bodies_available():
            raise StudyError("--sections bodies needs the anny bodies: pip install -e '.[bodies]'")
    configure_torch()
    t0 = time.perf_counter()
    settings = _settings(args)
    configs = study_plan(settings, args.quick, sections, tuple(args.peers))
    check_run_seeds(c.get("seed", 0) for c in configs)
    check_peer_seeds(configs)
    out = prepare_out(args.out, "benchmark")
    with ResultStore(os.path.join(out, STORE_FILE), study="benchmark", protocol_version=PROTOCOL_VERSION) as store:
        stats = run_study(run_benchmark_config, configs, store, executor=args.executor, workers=args.workers, address=args.address, quiet=args.json, desc="benchmark runs", retry_failed=args.retry_failed)
        # Timed after the runs, in this process alone, so that the two loops share the machine's state.
        repeats = args.overhead_repeats if args.overhead_repeats is not None else (2 if args.quick else 3)
        overhead = measure_overhead((10, 50) if args.quick else (10, 20, 30, 50), (1,) if args.quick else (1, 2), repeats) if repeats else None
        extra = {
            "quick": args.quick,
            "command": " ".join([PROG, *(argv if argv is not None else sys.argv[1:])]),
            "runs": {"total": stats.total, "reused_from_store": stats.reused, "ran": stats.ran, "failed": stats.failed},
            "executor": args.executor,
            "workers": workers_used(args),
            **environment_summary(stats.other_environments, stats.computed_elsewhere),
        }
        summary = build_summary(configs, store, settings, overhead, extra)
        summary["csv_rows"] = write_runs_csv(os.path.join(out, "runs.csv"), configs, store)
    figures = []
    if plot_error_vs_budget(summary, os.path.join(out, "error_vs_budget.png")):
        figures.append("error_vs_budget.png")
    if overhead:
        figures.append("overhead.png")
        plot_overhead(overhead, os.path.join(out, "overhead.png"))
    remove_stale_outputs(out, sorted({"error_vs_budget.png", "overhead.png"} - set(figures)))
    summary["wall_s"] = round(time.perf_counter() - t0, 2)
    with open(os.path.join(out, "summary.json"), "w", encoding="utf-8") as fh:
        json.dump(summary, fh, indent=1)
    with open(os.path.join(out, "report.md"), "w", encoding="utf-8") as fh:
        fh.write(render_report(summary, benchmark_protocol.__doc__, peers.__doc__, figures))
    if args.json:
        print(json.dumps(summary))
    else:
        _print(summary, out)
    return 0


def _print(summary: dict, out: str) -> None:
    h = summary["headline_budget"]
    print(f"Methods at {h} readings (main section: mean ± SD deg, share < 3 deg, ms/iteration):")
    for name, m in sorted(summary["methods"].items(), key=lambda kv: kv[1]["mean_error_deg"] if kv[1]["mean_error_deg"] is not None else 1e9):
        print(f"  {name:16s} {mean_sd_text(m['mean_error_deg'], m['sd_error_deg'], 3):>17s}  {100 * m['share_below_3deg']:5.1f} %  {m['ms_per_iteration']:8.1f} ms  ({m['runs']} runs)")
    print("Targets:")
    for c in summary["must_show"]:
        print(f"  [{ {True: 'yes', False: 'NO', None: '--'}[c['holds']] }] {c['claim']}: {c['measured']}")
    r = summary["runs"]
    print(f"{r['total']} runs ({r['reused_from_store']} from the store, {r['ran']} run now, {r['failed']} failed) in {summary['wall_s']} s; outputs in {out}")


if __name__ == "__main__":
    sys.exit(run_cli(PROG, main, errors=(SimError, RusoptError, StudyError), interrupted_note=RESUME_NOTE))
