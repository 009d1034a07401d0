"""Tests of studies/runner.py: resumable runs, and what a rerun reports."""

from __future__ import annotations

from studies.runner import run_study
from studies.store import ResultStore


def _square_or_fail(config):
    if config["x"] < 0:
        raise ValueError("negative")
    return {"y": config["x"] ** 2}


def test_a_rerun_computes_nothing_and_still_counts_the_stored_failures(tmp_path):
    configs = [{"x": x} for x in (1, 2, -1)]
    with ResultStore(tmp_path / "r.sqlite", study="t", protocol_version="1") as store:
        first = run_study(_square_or_fail, configs, store, executor="serial", quiet=True)
        again = run_study(_square_or_fail, configs, store, executor="serial", quiet=True)
    assert (first.total, first.reused, first.ran, first.failed, first.failed_now) == (3, 0, 3, 1, 1)
    # The failed run is reused as stored, not retried: it counts as failed, not as "failed now".
    assert (again.total, again.reused, again.ran, again.failed, again.failed_now) == (3, 3, 0, 1, 0)


_FIXED = {"on": False}


def _fails_until_fixed(config):
    if config["x"] < 0 and not _FIXED["on"]:
        raise ValueError("negative")
    return {"y": abs(config["x"])}


def test_retry_failed_runs_only_the_stored_failures_again(tmp_path):
    configs = [{"x": x} for x in (1, 2, -1)]
    with ResultStore(tmp_path / "r.sqlite", study="t", protocol_version="1") as store:
        run_study(_fails_until_fixed, configs, store, executor="serial", quiet=True)
        _FIXED["on"] = True  # the plug-in, say, was fixed
        try:
            plain = run_study(_fails_until_fixed, configs, store, executor="serial", quiet=True)
            retried = run_study(_fails_until_fixed, configs, store, executor="serial", quiet=True, retry_failed=True)
        finally:
            _FIXED["on"] = False
        assert (plain.ran, plain.failed) == (0, 1)
        assert (retried.reused, retried.ran, retried.failed, retried.failed_now) == (2, 1, 0, 0)
        assert store.keys(status="failed") == set() and len(store.keys(status="ok")) == 3
