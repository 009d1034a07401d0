"""Executors: same numbers under serial, process and Ray; a raising run is retried then recorded."""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from studies.environment import environment
from studies.errors import ExecutorError
from studies.executors import ORPHAN_POLL_S, Task, execute
from studies.paper_protocol import Settings, study_plan
from studies.paper_run import run_paper_config
from studies.store import run_key

REPO = Path(__file__).resolve().parents[2]


def _tasks(n: int = 3) -> list[Task]:
    settings = Settings(budget=5)
    plan = study_plan(settings, quick=True, tables=("table2",))
    configs = [c for cr in plan for c in cr.configs][:n]
    return [Task(run_key(c), c) for c in configs]


def _errors(outcomes) -> dict[str, float]:
    return {o.task.key: o.result["angular_error_deg"] for o in outcomes if o.status == "ok"}


@pytest.fixture(scope="module")
def serial_errors() -> dict[str, float]:
    outcomes = list(execute(run_paper_config, _tasks(), executor="serial"))
    assert all(o.status == "ok" for o in outcomes)
    return _errors(outcomes)


@pytest.mark.slow  # 8-25 s: CI's -m slow run keeps it (the default run stays under 10 min)
def test_process_pool_gives_the_serial_numbers(serial_errors) -> None:
    outcomes = list(execute(run_paper_config, _tasks(), executor="process", workers=2))
    assert _errors(outcomes) == serial_errors
    assert len(serial_errors) == 3
    assert all(o.environment == environment() for o in outcomes)  # each worker says where it ran


@pytest.mark.slow  # end to end, 15-35 s: CI's -m slow run keeps it (the default run stays under 10 min)
@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="Ray extra not installed (CI installs it)")
def test_ray_gives_the_serial_numbers(serial_errors) -> None:
    outcomes = list(execute(run_paper_config, _tasks(), executor="ray", workers=2))
    assert _errors(outcomes) == serial_errors
    assert all(o.environment == environment() for o in outcomes)  # a node's own record, here this machine's


@pytest.mark.slow  # 8-25 s: CI's -m slow run keeps it (the default run stays under 10 min)
@pytest.mark.parametrize("executor", ["serial", "process"])
def test_a_raising_run_is_retried_then_failed(executor) -> None:
    good = _tasks(1)[0]
    bad_cfg = {**good.config, "surface": {"kind": "no-such-surface"}}
    outcomes = list(execute(run_paper_config, [Task(run_key(bad_cfg), bad_cfg), good], executor=executor, workers=2))
    by_key = {o.task.key: o for o in outcomes}
    bad = by_key[run_key(bad_cfg)]
    assert bad.status == "failed" and bad.attempts == 2
    assert bad.error.startswith("StudyConfigError: unknown surface kind 'no-such-surface'")
    assert by_key[good.key].status == "ok"


def test_bad_executor_arguments() -> None:
    with pytest.raises(ExecutorError, match="not one of serial, process, ray"):
        list(execute(run_paper_config, _tasks(1), executor="threads"))
    with pytest.raises(ExecutorError, match="workers must be >= 1"):
        list(execute(run_paper_config, _tasks(1), executor="process", workers=0))
    with pytest.raises(ExecutorError, match="ray executor only"):
        list(execute(run_paper_config, _tasks(1), executor="process", address="auto"))


def test_a_cluster_address_nothing_listens_at_fails_fast() -> None:
    # ray.init retried for minutes, printing "Failed to connect to GCS" every few seconds.
    from studies.executors import check_reachable

    with pytest.raises(ExecutorError, match=r"cannot reach Ray at --address '127.0.0.1:1'"):
        check_reachable("127.0.0.1:1", timeout_s=2.0)
    with pytest.raises(ExecutorError, match="port 'x' is not a number"):
        check_reachable("ray://host:x")
    check_reachable("auto")  # left to Ray


def test_workers_are_capped_at_the_usable_cpus(monkeypatch) -> None:
    import studies.executors as executors

    seen = []
    monkeypatch.setattr(executors, "_process", lambda fn, tasks, workers, retries: iter(seen.append(workers) or ()))
    monkeypatch.setattr(executors, "default_workers", lambda: 2)
    list(execute(len, [Task(str(k), {"k": k}) for k in range(50)], executor="process", workers=100_000))
    assert seen == [2]


def test_partial_record_prefers_the_normalisation_s_record_and_is_strict_json() -> None:
    import numpy as np
    import torch

    from rusopt_mobo import Evaluation
    from studies.executors import partial_record
    from studies.store import canonical_json

    plain = RuntimeError("nothing measured")
    assert partial_record(plain) is None
    exc = RuntimeError("broke")
    exc.partial_history = (Evaluation(0, torch.tensor([1.5]), 0.25, {"force_n": np.array([0.0, float("inf"), 5.0])}),)
    from_history = partial_record(exc)
    assert from_history == {
        "evaluations": 1,
        "history": [{"index": 0, "x_deg": [1.5], "value": 0.25, "info": {"force_n": [0.0, None, 5.0]}, "failed": None}],
    }
    exc.partial_record = {"evaluations": 1, "history": [{"angles_deg": np.float64(2.0)}], "error": "RuntimeError: broke"}
    assert partial_record(exc) == {"evaluations": 1, "history": [{"angles_deg": 2.0}], "error": "RuntimeError: broke"}
    canonical_json(from_history)  # allow_nan=False: raises on a NaN or inf left in


class _Unreadable:
    def tolist(self):
        raise RuntimeError("cannot be read back")


def _fails_with_unreadable_readings(config):
    exc = ValueError("broke mid-run")
    exc.partial_history = (_Unreadable(),)
    raise exc


def test_readings_that_cannot_be_recorded_still_leave_the_failure_stored() -> None:
    from studies.executors import attempt

    status, result, error, attempts, _, partial = attempt(_fails_with_unreadable_readings, {}, retries=0)
    assert (status, result, attempts, partial) == ("failed", None, 1, None)
    assert error.startswith("ValueError: broke mid-run")


ORPHANED_STUDY = '''
import os, signal, sys, threading, time
from studies.executors import Task, execute

def slow_run(config):
    with open(config["pid_file"], "w") as stream:
        stream.write(str(os.getpid()))
    time.sleep(120)
    return {}

def kill_self_once_running(pid_file):
    while not os.path.exists(pid_file) or not open(pid_file).read():
        time.sleep(0.05)
    os.kill(os.getpid(), signal.SIGKILL)  # killed outright: nothing can stop the pool

if __name__ == "__main__":
    threading.Thread(target=kill_self_once_running, args=(sys.argv[1],), daemon=True).start()
    from orphaned_study import slow_run as run  # importable by the spawned worker
    list(execute(run, [Task("k", {"pid_file": sys.argv[1]})], executor="process", workers=1))
'''


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stream:
            return stream.read().split(")")[-1].split()[0] != "Z"  # a zombie has exited
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads process states from /proc")
def test_a_worker_exits_when_its_study_is_killed_outright(tmp_path) -> None:
    # Before: the worker ran its run to the end for no one, then blocked on the dead queue.
    (tmp_path / "orphaned_study.py").write_text(ORPHANED_STUDY)
    pid_file = tmp_path / "worker.pid"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), str(tmp_path)]))
    study = subprocess.run([sys.executable, str(tmp_path / "orphaned_study.py"), str(pid_file)], env=env, timeout=120)
    assert study.returncode == -signal.SIGKILL
    worker = int(pid_file.read_text())
    deadline = time.monotonic() + 10 * ORPHAN_POLL_S + 5
    while _alive(worker) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(worker)


INFLIGHT_RUNS = '''
import os, time

def run(config):
    if config.get("pid_file"):
        with open(config["pid_file"], "w") as stream:
            stream.write(str(os.getpid()))
        time.sleep(config["sleep_s"])
        open(config["done_file"], "w").close()
    return {}
'''


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads process states from /proc")
def test_a_study_that_stops_taking_outcomes_does_not_wait_for_the_runs_in_flight(tmp_path, monkeypatch) -> None:
    # studies.runner raises KeyboardInterrupt between runs (a Ctrl-C a C callback swallowed): the
    # pool then saw GeneratorExit, not the interrupt, and waited for the run in flight to end.
    (tmp_path / "inflight_runs.py").write_text(INFLIGHT_RUNS)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(REPO), str(tmp_path)]))  # the spawned workers'
    from inflight_runs import run

    pid_file, done_file = tmp_path / "slow.pid", tmp_path / "slow.done"
    slow = {"pid_file": str(pid_file), "done_file": str(done_file), "sleep_s": 30}
    outcomes = execute(run, [Task("fast", {}), Task("slow", slow)], executor="process", workers=2)
    assert next(outcomes).task.key == "fast"
    while not pid_file.exists() or not pid_file.read_text():
        time.sleep(0.05)
    outcomes.close()  # what run_study's loop does to the generator when it raises
    assert not done_file.exists()  # the slow run was stopped, not waited for
    worker = int(pid_file.read_text())
    deadline = time.monotonic() + 10
    while _alive(worker) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(worker)


@pytest.mark.slow  # a Ray instance of its own, 15-30 s
@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="Ray extra not installed (CI installs it)")
def test_runs_on_ray_workers_unlike_the_driver_are_recorded_with_the_workers_environment(tmp_path, capsys) -> None:
    import ray

    from studies.runner import run_study
    from studies.store import ResultStore

    if environment()["cpu_capability"] == "DEFAULT":
        pytest.skip("this CPU already runs torch's scalar kernels: no other kind of worker to make")
    # Workers told to dispatch as a CPU without AVX would (torch's scalar kernels): a node of
    # another kind, on this machine.
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": {"ATEN_CPU_CAPABILITY": "default"}})
    try:
        with ResultStore(tmp_path / "r.sqlite", study="t", protocol_version="1") as store:
            stats = run_study(run_paper_config, [t.config for t in _tasks(2)], store, executor="ray", quiet=True)
            stored = store.other_environments(t.key for t in _tasks(2))
    finally:
        ray.shutdown()
    node = {**environment(), "cpu_capability": "DEFAULT"}
    assert stats.failed == 0 and stats.computed_elsewhere == ((node, 2),) == tuple(stored)
    err = capsys.readouterr().err
    assert f"note: 2 run(s) were computed by workers in another environment (cpu_capability: DEFAULT -> {environment()['cpu_capability']})" in err
