"""``python -m studies.reproduce_paper``: the RUSOpt paper's Tables I-III and body figure, rerun.

Reruns the paper's protocol in our simulation with the replica (``--method paper`` of
``studies.normalize``) and prints every cell beside the paper's value (the project's copy of the
paper's tables: ``studies/data/rusopt_paper_tables.json``), with the paper's trends checked.

Examples::

    python -m studies.reproduce_paper --quick                   # ~1-2 min: every table, a subset of cells
    python -m studies.reproduce_paper --out results/paper       # the full protocol, 450 runs
    python -m studies.reproduce_paper --executor ray --workers 8
    python -m studies.reproduce_paper --executor ray --address ray://head:10001

Writes in ``--out`` (default ``results/reproduce_paper``): ``results.sqlite`` (every finished run,
keyed by its configuration: rerunning resumes and recomputes nothing), ``summary.json``,
``report.md``, ``runs.csv`` (one row per run), ``error_vs_limits.png``, ``bodies_boxplot.png``,
``convergence.png`` and ``gp_run.png``. ``--json`` prints ``summary.json`` instead of the tables
and turns the progress bar off.

The protocol and every choice the paper leaves open: :mod:`studies.paper_protocol`.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import replace

from rusopt_mobo import RusoptError
from sim.cli import OneLineArgumentParser, budget_int, remove_stale_outputs, run_cli, seed_int
from sim.errors import SimError
from studies import paper_protocol
from studies.environment import environment_summary
from studies.errors import StudyError
from studies.paper_plots import plot_bodies_box, plot_convergence, plot_error_vs_limits
from studies.paper_protocol import PROTOCOL_VERSION, TABLES, Settings, load_paper_tables, study_plan
from studies.paper_report import build_summary, cell_runs, render_report, write_runs_csv
from studies.paper_run import run_paper_config
from studies.runner import run_study
from studies.runtime import bodies_unavailable, configure_torch
from studies.store import ResultStore, releasing_out_locks
from studies.study_cli import RESUME_NOTE, STORE_FILE, add_executor_arguments, check_budget, check_executor_arguments, check_run_seeds, prepare_out, workers_used

PROG = "python -m studies.reproduce_paper"
DEFAULT_OUT = os.path.join("results", "reproduce_paper")


def build_parser() -> OneLineArgumentParser:
    p = OneLineArgumentParser(prog=PROG, description=__doc__.split("\n\n")[1])
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR", help=f"output directory and results store (default: {DEFAULT_OUT})")
    p.add_argument("--quick", action="store_true", help="a reduced protocol (a subset of cells, one run each), same code path")
    p.add_argument("--tables", nargs="+", choices=TABLES, default=list(TABLES), help="which tables to run (default: all); the others still render with the paper's values")
    p.add_argument("--seed", type=seed_int, default=0, help="base seed: run r of every cell has seed SEED + r (default: 0)")
    p.add_argument("--budget", type=budget_int, default=Settings.budget, help=f"force readings per run (default: {Settings.budget})")
    add_executor_arguments(p)
    p.add_argument("--json", action="store_true", help="print summary.json on stdout (no tables, no progress bar)")
    return p


@releasing_out_locks
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    check_executor_arguments(args)
    configure_torch()
    t0 = time.perf_counter()
    check_budget(args.budget, "paper")
    settings = replace(Settings(), base_seed=args.seed, budget=args.budget)
    tables = tuple(args.tables)
    bodies_missing = bodies_unavailable() if "bodies" in tables else None
    if bodies_missing is not None:
        tables = tuple(t for t in tables if t != "bodies")
    plan = study_plan(settings, args.quick, tables)
    configs = [c for cr in plan for c in cr.configs]
    check_run_seeds(c.get("seed", 0) for c in configs)
    out = prepare_out(args.out, "reproduce_paper")  # after the checks: a refusal writes nothing
    paper = load_paper_tables()
    with ResultStore(os.path.join(out, STORE_FILE), study="reproduce_paper", protocol_version=PROTOCOL_VERSION) as store:
        stats = run_study(
            run_paper_config,
            configs,
            store,
            executor=args.executor,
            workers=args.workers,
            address=args.address,
            quiet=args.json,
            desc="reproduce_paper runs",
            retry_failed=args.retry_failed,
        )
        extra = {
            "runs": {"total": stats.total, "reused_from_store": stats.reused, "ran": stats.ran, "failed": stats.failed},
            "executor": args.executor,
            "workers": workers_used(args),
            "bodies_unavailable": bodies_missing,
            **environment_summary(stats.other_environments, stats.computed_elsewhere),
        }
        summary = build_summary(plan, store, settings, paper, quick=args.quick, extra=extra)
        grouped = cell_runs(plan, store)
        n_rows = write_runs_csv(os.path.join(out, "runs.csv"), plan, store, settings)
    figures = ["error_vs_limits.png", "bodies_boxplot.png", "convergence.png", "gp_run.png"]
    plot_error_vs_limits(summary, os.path.join(out, figures[0]))
    plot_bodies_box(grouped, paper["human_meshes_sim"], os.path.join(out, figures[1]))
    plot_convergence(grouped, settings.budget, os.path.join(out, figures[2]))
    # The GP posterior/acquisition picture: the first run of the first cell that ran, recomputed
    # here (same seed, same result) because the store keeps numbers, not models.
    example = next(
        (cr for cr in plan if cr.configs and cr.cell.table == "table1" and cr.cell.surface == "tilted" and cr.cell.limits == (-15.0, 15.0)),
        None,
    )
    example = example or next((cr for cr in plan if cr.configs), None)
    if example is not None:
        run_paper_config(example.configs[0], plot_path=os.path.join(out, figures[3]))
    else:
        remove_stale_outputs(out, [figures.pop()])
    summary["csv_rows"] = n_rows
    summary["wall_s"] = round(time.perf_counter() - t0, 2)
    with open(os.path.join(out, "summary.json"), "w", encoding="utf-8") as fh:
        json.dump(summary, fh, indent=1)
    with open(os.path.join(out, "report.md"), "w", encoding="utf-8") as fh:
        fh.write(render_report(summary, paper_protocol.__doc__, figures))
    if args.json:
        print(json.dumps(summary))
    else:
        _print_tables(summary, out)
    return 0


def _print_tables(summary: dict, out: str) -> None:
    def fmt(s):
        if s.get("mean") is None:
            return "   —      "
        # One run has no SD (studies.sample_stats): a dash, where "±0.00" read as runs that agreed.
        return f"{s['mean']:5.2f}±" + ("  — " if s.get("sd") is None else f"{s['sd']:4.2f}")

    for name, table in summary["tables"].items():
        print(f"\n{table['title']}   (ours mean±SD (runs) | paper mean±SD)")
        for c in table["cells"]:
            lo, hi = c["limits_deg"]
            lam = f" lambda={c['lambda']:<4g}" if name == "table3" else ""
            note = "" if c["status"] == "ran" else f"  [{c['status']}]"
            print(f"  {c['probe']:6s} {c['surface']:7s} {c['rotation']:9s} [{lo:g},{hi:g}]{lam}: ours {fmt(c['ours'])} ({c['ours']['runs']}) | paper {fmt(c['paper'])}{note}")
        o = table["overall"]
        print(f"  overall: ours {fmt(o['ours'])} over {o['ours']['runs']} runs | paper {fmt(o['paper'])}")
    print("\nThe paper's trends:")
    for t in summary["trends"]:
        holds = {True: "holds", False: "does NOT hold", None: "not enough runs"}[t["holds"]]
        print(f"  {t['trend']}: {holds} (ours {t['ours']}; paper {t['paper']})")
    r = summary["runs"]
    print(f"\n{r['total']} runs ({r['reused_from_store']} from the store, {r['ran']} run now, {r['failed']} failed) in {summary['wall_s']} s; outputs in {out}")


def run(argv: list[str] | None = None) -> int:
    """``main`` with every typed error mapped to one line on stderr and exit code 2."""
    return run_cli(PROG, main, argv, errors=(SimError, RusoptError, StudyError), interrupted_note=RESUME_NOTE)


if __name__ == "__main__":
    sys.exit(run())
