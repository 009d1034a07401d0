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


def _breaks_at_the_fourth_reading(config):
    import torch

    from rusopt_mobo import SearchSpace, run_bo

    calls = []

    def objective(x_deg: torch.Tensor):
        calls.append(1)
        if len(calls) == 4:
            raise RuntimeError("the robot's controller went away")
        return -float((x_deg - config["optimum"]).square().sum()), {"force_n": [0.1, float("nan"), 5.0]}

    result = run_bo(objective, SearchSpace(rotation="in-plane", limits_deg=(-15.0, 15.0)), budget=8, n_init=3, seed=config["seed"])
    return {"x": result.x_deg.tolist()}


def test_a_run_that_breaks_mid_run_is_stored_with_the_readings_it_took(tmp_path):
    import math

    from studies.store import run_key

    config = {"seed": 0, "optimum": 4.0}
    with ResultStore(tmp_path / "r.sqlite", study="t", protocol_version="1") as store:
        stats = run_study(_breaks_at_the_fourth_reading, [config], store, executor="serial", quiet=True, retries=0)
        row = store.get(run_key(config))
    assert stats.failed == 1 and row.status == "failed" and row.error.startswith("RuntimeError: the robot's controller went away")
    partial = row.partial
    assert partial["evaluations"] == 3 and [e["index"] for e in partial["history"]] == [0, 1, 2]
    for e in partial["history"]:
        (x,) = e["x_deg"]
        assert -15.0 <= x <= 15.0 and math.isclose(e["value"], -((x - 4.0) ** 2), rel_tol=1e-9)
        # Strict JSON in the store: a NaN reading is kept as null, not dropped with the run.
        assert e["info"]["force_n"] == [0.1, None, 5.0] and e["failed"] is None
