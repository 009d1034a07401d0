"""Command-line pieces every study shares: the executor flags and the output directory.

``studies.reproduce_paper``, ``studies.pareto``, ``studies.priors`` and ``studies.benchmark`` take
the same ``--executor``/``--workers``/``--address`` flags and write into ``--out DIR``; both are
defined once here so that the studies' contracts stay the same (DESIGN.md, section 5).
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import os
import sys
from contextlib import contextmanager, redirect_stdout
from typing import Any, Callable, Iterable, Iterator, Sequence, TextIO

from rusopt_mobo import ROTATIONS, InvalidSearchSpaceError, SearchSpace
from sim.cli import positive_int
from sim.tissue import TissueContact
from studies.environment import environment_summary
from studies.errors import StoreError, StudyConfigError, StudyError
from studies.executors import DEFAULT_EXECUTOR, EXECUTORS, RunFn, check_reachable, pool_size
from studies.runner import StudyStats, run_study
from studies.runtime import configure_torch
from studies.sample_stats import mean_sd_text
from studies.store import ResultStore, lock_out_dir, run_key

#: The results store's file in a study's ``--out``.
STORE_FILE = "results.sqlite"


#: What a study with a results store adds to ``interrupted`` (``sim.cli.run_cli``'s ``interrupted_note``).
RESUME_NOTE = "; runs already stored are kept (a study resumes when rerun with the same command)"


@contextmanager
def json_stdout(as_json: bool) -> Iterator[TextIO]:
    """The stream a CLI prints its ``--json`` object on.

    With ``--json`` stdout is that one object: anything else printed to stdout inside the block
    (a plug-in's ``print`` when it is imported or called) goes to stderr instead, where it used
    to come before the object and break the line a caller parses. Without ``--json``, stdout.
    """
    real = sys.stdout
    if not as_json:
        yield real
        return
    with redirect_stdout(sys.stderr):
        yield real


def add_executor_arguments(parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """Add ``--executor``, ``--workers``, ``--address`` (see :mod:`studies.executors`) and ``--retry-failed``."""
    parser.add_argument("--executor", choices=EXECUTORS, default=DEFAULT_EXECUTOR, help=f"how runs are executed (default: {DEFAULT_EXECUTOR})")
    parser.add_argument("--workers", type=positive_int, default=None, help="parallel workers (default: the usable CPUs)")
    parser.add_argument("--address", default=None, help="an existing Ray cluster's address (with --executor ray)")
    parser.add_argument(
        "--retry-failed", action="store_true", help="run again the runs the store holds as failed (default: reuse them as stored)"
    )


def check_executor_arguments(args: argparse.Namespace) -> None:
    """Refuse executor flags the executors cannot honour, before the study creates its ``--out``.

    ``--address`` without ``--executor ray``; ``--executor ray`` without Ray installed; an
    ``--address`` nothing listens at (found here, not after the store was made and the plan
    built).

    Raises:
        StudyError: in one line, naming the flag.
    """
    if args.address is not None and args.executor != "ray":
        raise StudyError("--address needs --executor ray")
    if args.executor == "ray":
        if importlib.util.find_spec("ray") is None:
            raise StudyError("--executor ray needs Ray: pip install -e '.[ray]'")
        if args.address is not None:
            check_reachable(args.address)


def workers_used(args: argparse.Namespace) -> int:
    """The workers the study runs at most at once (:func:`studies.executors.pool_size`), for its summary."""
    return pool_size(args.executor, args.workers, args.address)


def study_of(out: str) -> str | None:
    """The study whose outputs ``out`` holds: its ``summary.json``'s ``"study"``, else ``None``."""
    try:
        with open(os.path.join(out, "summary.json"), encoding="utf-8") as stream:
            study = json.load(stream).get("study")
    except (OSError, ValueError, AttributeError):
        return None
    return study if isinstance(study, str) else None


def prepare_out(out: str, study: str | None = None, *, lock: bool = True, outputs: Iterable[str] = ()) -> str:
    """Create the study's output directory and check it is writable and not another study's.

    Args:
        out: the ``--out`` directory.
        study: the study about to write there (its ``summary.json``'s ``"study"``); a directory
            holding another study's summary is refused, since the same file names would overwrite
            it. ``None`` skips that check.
        lock: take the directory's lock (:func:`studies.store.lock_out_dir`), which the study's
            ``main`` releases when it ends (:func:`studies.store.releasing_out_locks`); a study
            without a store passes ``False``.
        outputs: file names the study writes besides ``summary.json``: a directory holding one of
            them is the study's too (a study without a store, stopped before its summary was
            written, is not then refused its own ``--out``).

    Raises:
        StoreError: in one line, naming the directory.
    """
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as exc:
        raise StoreError(f"--out {out!r} cannot be created: {exc.strerror}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise StoreError(f"--out {out!r} is not writable")
    # A file the study rewrites (its store, summary.json, a plot) that is read-only would fail
    # only after the runs were computed: refuse it now.
    for name in sorted(os.listdir(out)):
        path = os.path.join(out, name)
        if os.path.isfile(path) and not os.access(path, os.W_OK):
            raise StoreError(f"--out {out!r}: {name} is not writable; make it writable or give another directory")
    # A folder of someone's own files (a report.md of their notes) was written over: a study writes
    # only into a new or empty folder or one that holds a study's outputs (its store or summary).
    theirs = sorted(n for n in os.listdir(out) if not n.startswith("."))
    if theirs and not {STORE_FILE, "summary.json", *outputs} & set(theirs):
        shown = ", ".join(theirs[:3]) + (" ..." if len(theirs) > 3 else "")
        raise StoreError(f"--out {out!r} holds files that are no study's outputs ({shown}); give a new or empty directory")
    owner = study_of(out)
    if study is not None and owner is not None and owner != study:
        raise StoreError(f"--out {out!r} holds the outputs of studies.{owner}; give another directory (writing here would overwrite them)")
    if lock:
        lock_out_dir(out)
    return out


def check_budget(budget: int, method: str, dim: int = 1) -> None:
    """Refuse a budget the method's initial design uses up (raises :class:`StudyConfigError`).

    A run of only initial poses fits no model and returns a random pose; a study of such runs
    gives ties and NaN correlations, not a result.
    """
    from studies.methods import get_method

    n_init = get_method(method, dim=dim).n_init
    if budget <= n_init:
        raise StudyConfigError(f"--budget {budget}: must exceed the {n_init} initial poses of method {method!r}")


def check_run_seeds(seeds: Iterable[int]) -> None:
    """Refuse run seeds (``SEED + r``) that ``studies.normalize --seed`` could not replay.

    ``--seed`` stops below 2**63 everywhere; a study adds the run index to it, so near the top of
    the range its runs would have seeds no single run can be given.

    Raises:
        StudyConfigError: the largest run seed is 2**63 or more.
    """
    top = max(seeds, default=0)
    if top >= 2**63:
        raise StudyConfigError(
            f"--seed: the runs' seeds (SEED + run index) reach {top}, beyond 2**63 - 1, where studies.normalize --seed cannot replay a run; give a smaller --seed"
        )


def search_space_from_flags(rotation: str, limits: Sequence[float]) -> SearchSpace:
    """The :class:`~rusopt_mobo.SearchSpace` of ``--rotation`` and ``--limits LO HI``.

    Raises:
        InvalidSearchSpaceError: in one line naming the flag, in the search space's own words.
    """
    lo, hi = (float(v) for v in limits)
    try:
        return SearchSpace(rotation=rotation, limits_deg=(lo, hi))
    except InvalidSearchSpaceError as exc:
        # 15 digits: --limits -45 45.0000001 must not echo as the valid "-45 45".
        raise InvalidSearchSpaceError(f"--limits {lo:.15g} {hi:.15g}: {exc}") from None


def check_limits(limits: Sequence[float]) -> tuple[float, float]:
    """``--limits LO HI`` as ``(lo, hi)``, checked by the search space's own rule.

    For a grid study, which searches several rotations with one ``--limits``: the limits' rule
    (finite, ``LO < HI``, within [-45, 45] deg) is the same for every rotation, so the refusal
    reads as :func:`search_space_from_flags`'s in ``normalize``, ``pareto`` and ``priors``.

    Raises:
        InvalidSearchSpaceError: in one line naming the flag, with the limits given.
    """
    return search_space_from_flags(ROTATIONS[0], limits).limits_deg


def fill_grid_defaults(args: argparse.Namespace, quick: dict[str, Any], full: dict[str, Any]) -> None:
    """Give each grid flag left unset (``None``) its ``--quick`` value, or the full grid's."""
    for key, value in (quick if args.quick else full).items():
        if getattr(args, key) is None:
            setattr(args, key, value)


def start_grid_study(args: argparse.Namespace, study: str) -> tuple[tuple[float, float], str, dict[str, Any]]:
    """The checks every grid study makes of its shared flags, then its ``--out``.

    ``--executor``/``--address``, ``--limits``, ``--friction``, ``--budget`` for each
    ``--method``, the last run's seed; then torch's threads and the output directory, so a
    refusal writes nothing.

    Returns:
        ``(limits_deg, out_dir, settings)``: the checked limits, the prepared ``--out`` and the
        :func:`grid_settings` for ``summary.json``.

    Raises:
        StudyError, ConfigError: in one line, naming the flag.
    """
    check_executor_arguments(args)
    limits = check_limits(args.limits)
    TissueContact(friction=args.friction)
    for name in args.method:
        check_budget(args.budget, name)
    check_run_seeds([args.seed + args.seeds - 1])
    configure_torch()
    return limits, prepare_out(args.out, study), grid_settings(args)


def grid_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The flags that decide a grid study's numbers, for its ``summary.json`` (not where it
    writes, nor how its runs are executed: the executors give the same numbers)."""
    skip = {"out", "json", "executor", "workers", "address", "retry_failed"}
    return {k: v for k, v in vars(args).items() if k not in skip}


def run_grid_in_store(
    fn: RunFn,
    configs: Sequence[dict[str, Any]],
    out_dir: str,
    args: argparse.Namespace,
    *,
    study: str,
    protocol_version: str,
    desc: str,
    failed_row: Callable[[dict[str, Any], str], dict[str, Any]],
) -> tuple[list[dict[str, Any]], StudyStats]:
    """Run a grid study's configurations through its results store, with the executor flags.

    The store (``--out``/:data:`STORE_FILE`) keeps each run as it finishes, so a killed study
    resumes where it stopped and a rerun computes only what is missing (:func:`studies.runner.run_study`).

    Args:
        fn: module-level ``config -> row`` (one run; a run the engine could not finish is a row
            with its ``failed`` set, not an exception).
        configs: the study's runs, in the order of its table.
        out_dir: ``--out``, prepared (:func:`prepare_out`).
        args: the parsed flags: ``--executor``, ``--workers``, ``--address``, ``--retry-failed``
            (:func:`add_executor_arguments`) and ``--json`` (no progress bar).
        study, protocol_version: the store's study and protocol (a store of another is refused;
            bump the version when a run's result would change).
        desc: the progress bar's label.
        failed_row: the row of a run that raised (a bug, not a failed reading), from its
            configuration and the stored error.

    Returns:
        The rows in the order of ``configs``, and what the store did.
    """
    with ResultStore(os.path.join(out_dir, STORE_FILE), study=study, protocol_version=protocol_version) as store:
        stats = run_study(
            fn, configs, store, executor=args.executor, workers=args.workers, address=args.address,
            quiet=args.json, desc=desc, retry_failed=args.retry_failed,
        )
        stored = [store.get(run_key(c)) for c in configs]
    rows = [
        s.result if s is not None and s.status == "ok" else failed_row(c, s.error if s is not None else "not run")
        for c, s in zip(configs, stored)
    ]
    return rows, stats


def write_grid_outputs(
    out_dir: str,
    study: str,
    settings: dict[str, Any],
    rows: list[dict[str, Any]],
    cells: list[dict[str, Any]],
    report: str,
    stats: StudyStats | None = None,
    fields: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Write a grid study's ``runs.csv`` (one row per run), ``summary.json`` and ``report.md``.

    Returns:
        The summary: ``study``, ``settings``, ``cells``, ``failed`` (runs whose ``failed`` is
        set) and, given ``stats``, ``store``: the runs ``reused`` from the store and ``ran`` now.
        ``fields`` orders the CSV's columns (the store returns a row's keys sorted); default
        the first row's order.

    Raises:
        StudyError: every run failed (after the files are written): a table of ``n/a`` is no
            result, and the CLI exits 2 as ``studies.normalize`` does when every reading fails.
    """
    summary = {"study": study, "settings": settings, "cells": cells, "failed": sum(1 for r in rows if r["failed"])}
    if stats is None:
        summary.update(environment_summary())
    else:
        summary["store"] = {"reused": stats.reused, "ran": stats.ran}
        summary.update(environment_summary(stats.other_environments, stats.computed_elsewhere))
    with open(os.path.join(out_dir, "runs.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(fields or rows[0]))
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(out_dir, "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=2)
    with open(os.path.join(out_dir, "report.md"), "w") as fh:
        fh.write(report)
    if rows and summary["failed"] == len(rows):
        raise StudyError(f"every one of the {len(rows)} runs failed (the first: {rows[0]['failed']}); the table and runs.csv are in {out_dir}")
    return summary


def cell_mean_sd_text(cell: dict[str, Any]) -> str:
    """A summary cell's ``mean ± SD`` (deg, 2 decimals; :func:`studies.sample_stats.mean_sd_text`)."""
    return mean_sd_text(cell["mean_deg"], cell["sd_deg"])
