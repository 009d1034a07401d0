"""Run a study's configurations resumably: skip what the store has, execute the rest, store each.

:func:`run_study` is the loop every study shares (``reproduce_paper``, ``pareto``, ``priors``,
``benchmark``): key each configuration (:func:`studies.store.run_key`), drop the ones already in
the store (saying so on stderr for runs stored in another computing environment,
:mod:`studies.environment`), hand the rest to an executor (:mod:`studies.executors`), and write
each outcome to the store the moment it arrives (a failed run with the readings it took before it failed), with one
progress bar for the whole study (runs done / total, ETA).
Killing the study loses only the runs in flight; rerunning it computes only the missing runs.

Example:
    >>> store = ResultStore(out / "results.sqlite", study="my_study", protocol_version="1")
    >>> stats = run_study(my_run, configs, store, executor="process", workers=2)
    >>> rows = [store.get(run_key(c)) for c in configs]
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from sim.cli import raise_if_interrupted
from studies.environment import store_environment_note
from studies.executors import DEFAULT_EXECUTOR, Outcome, RunFn, Task, execute
from studies.progress import progress_bar
from studies.store import ResultStore, run_key


@dataclass(frozen=True)
class StudyStats:
    """What one call of :func:`run_study` did.

    Attributes:
        total: configurations asked for (distinct).
        reused: found in the store, not recomputed.
        ran: computed now.
        failed: stored as failed, computed now (after their retry) or reused from the store.
        failed_now: of those, the ones computed now.
        other_environments: ``(environment record, runs)`` of the reused runs that were stored
            in another computing environment, most runs first
            (:meth:`studies.store.ResultStore.other_environments`).
        computed_elsewhere: likewise for the runs computed now by workers whose environment is
            not this process's (a Ray cluster's other nodes).
    """

    total: int
    reused: int
    ran: int
    failed: int
    failed_now: int = 0
    other_environments: tuple[tuple[dict[str, Any], int], ...] = ()
    computed_elsewhere: tuple[tuple[dict[str, Any], int], ...] = ()


def run_study(
    fn: RunFn,
    configs: Sequence[dict[str, Any]],
    store: ResultStore,
    *,
    executor: str = DEFAULT_EXECUTOR,
    workers: int | None = None,
    address: str | None = None,
    retries: int = 1,
    quiet: bool = False,
    desc: str = "runs",
    on_outcome: Callable[[Outcome], None] | None = None,
    retry_failed: bool = False,
) -> StudyStats:
    """Compute every configuration not yet in ``store`` and store each as it finishes.

    Args:
        fn: module-level ``config -> JSON-ready dict`` (one run).
        configs: the study's runs; duplicates are run once.
        store: the study's results store.
        executor, workers, address, retries: see :func:`studies.executors.execute`.
        quiet: no progress bar (``--json``).
        desc: the progress bar's label.
        on_outcome: called with each new outcome after it is stored.
        retry_failed: compute the runs stored as failed again (``--retry-failed``: after a
            fixed plug-in, say); otherwise they are reused as stored.

    Returns:
        The counts of :class:`StudyStats`.
    """
    tasks: dict[str, Task] = {}
    for config in configs:
        key = run_key(config)
        tasks.setdefault(key, Task(key, config))
    done = store.keys(status="ok") if retry_failed else store.keys()
    todo = [t for k, t in tasks.items() if k not in done]
    reused = len(tasks) - len(todo)
    reused_keys = set(tasks) - {t.key for t in todo}
    others = tuple(store.other_environments(reused_keys))
    note = store_environment_note(others, store.environment)
    if note is not None:
        # Reused, not refused: the protocol is the same; the reader is told where the runs came from.
        print(note, file=sys.stderr, flush=True)
    failed = 0
    with progress_bar(len(tasks), desc, disable=quiet) as bar:
        bar.update(reused)
        for outcome in execute(fn, todo, executor=executor, workers=workers, address=address, retries=retries):
            store.put(
                outcome.task.key,
                outcome.task.config,
                outcome.result,
                status=outcome.status,
                error=outcome.error,
                attempts=outcome.attempts,
                wall_s=round(outcome.wall_s, 4),
                partial=outcome.partial,
                environment=outcome.environment,
            )
            failed += outcome.status == "failed"
            bar.update(1)
            if on_outcome is not None:
                on_outcome(outcome)
            raise_if_interrupted()  # a Ctrl-C the run's C code swallowed stops the study here
    # A rerun reuses failed runs as stored (they fail again the same way): count them too.
    failed_stored = len(store.keys(status="failed") & reused_keys)
    elsewhere = tuple(store.other_environments(t.key for t in todo))
    computed_note = store_environment_note(elsewhere, store.environment, reused=False)
    if computed_note is not None:
        print(computed_note, file=sys.stderr, flush=True)
    return StudyStats(
        total=len(tasks), reused=reused, ran=len(todo), failed=failed + failed_stored, failed_now=failed,
        other_environments=others if note is not None else (),
        computed_elsewhere=elsewhere if computed_note is not None else (),
    )
