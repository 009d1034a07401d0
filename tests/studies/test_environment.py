"""Tests of studies/environment.py: what a study records about the machine its numbers come from."""

from __future__ import annotations

import importlib.metadata
import json
import sqlite3

import pytest
import torch

import studies.environment as env_module
from studies.environment import environment, environment_differences, environment_summary, store_environment_note
from studies.errors import StoreError
from studies.runner import run_study
from studies.store import ResultStore, environment_id, run_key


def _other(env: dict, **changes) -> dict:
    other = json.loads(json.dumps(env))
    packages = changes.pop("packages", {})
    other.update(changes)
    other["packages"].update(packages)
    return other


def _store_runs_as_if_elsewhere(path, keys, record) -> None:
    # What a store written on another machine holds: its runs point at that machine's record.
    db = sqlite3.connect(path)
    with db:
        db.execute("INSERT OR IGNORE INTO environments (id, record) VALUES (?, ?)", (environment_id(record), json.dumps(record)))
        for key in keys:
            db.execute("UPDATE runs SET environment = ? WHERE key = ?", (environment_id(record), key))
    db.close()


def test_the_record_names_the_instruction_set_torch_dispatches_to_and_the_installed_versions() -> None:
    env = environment()
    assert set(env) == {"python", "machine", "cpu", "cpu_capability", "packages"}
    assert env["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert env["packages"]["torch"] == importlib.metadata.version("torch")
    assert env["packages"]["botorch"] == importlib.metadata.version("botorch")
    assert set(env["packages"]) == set(env_module.PACKAGES)
    assert environment_id(env) == environment_id(json.loads(json.dumps(env)))  # stable through JSON


def test_the_cpu_is_named_by_model_on_x86_and_by_implementer_and_part_on_arm(tmp_path) -> None:
    x86 = tmp_path / "x86"
    x86.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 25\nmodel\t\t: 1\nmodel name\t: AMD EPYC\n\nprocessor\t: 1\nmodel name\t: other\n")
    assert env_module._cpu_model(str(x86)) == "AMD EPYC (cpu family 25, model 1)"
    arm = tmp_path / "arm"
    arm.write_text("\nprocessor\t: 0\nBogoMIPS\t: 50.00\nCPU implementer\t: 0x41\nCPU architecture: 8\nCPU variant\t: 0x3\nCPU part\t: 0xd0c\n")
    named = env_module._cpu_model(str(arm))
    assert "cpu implementer 0x41" in named and "cpu part 0xd0c" in named
    assert env_module._cpu_model(str(tmp_path / "missing")) != ""


def test_a_package_that_is_not_installed_is_recorded_as_none(monkeypatch) -> None:
    monkeypatch.setattr(env_module, "PACKAGES", ("torch", "no-such-distribution-rusopt"))
    packages = environment()["packages"]
    assert packages["no-such-distribution-rusopt"] is None and packages["torch"] is not None


def test_differences_name_each_changed_entry_and_nothing_else() -> None:
    env = environment()
    assert environment_differences(env, env) == []
    other = _other(env, cpu_capability="AVX512", packages={"numpy": "0.0.1"})
    assert environment_differences(other, env) == [
        f"cpu_capability: AVX512 -> {env['cpu_capability']}",
        f"numpy: 0.0.1 -> {env['packages']['numpy']}",
    ]
    assert environment_id(other) != environment_id(env)


def test_the_note_counts_the_runs_from_other_environments_and_names_the_differences() -> None:
    env = environment()
    avx512 = _other(env, cpu_capability="AVX512")
    assert store_environment_note([], env) is None
    assert store_environment_note([(env, 3)], env) is None  # the same environment: nothing to say
    note = store_environment_note([(avx512, 5)], env)
    assert note is not None and "\n" not in note
    assert note.startswith("note: 5 reused run(s) were computed in another environment")
    assert f"cpu_capability: AVX512 -> {env['cpu_capability']}" in note
    many = _other(env, python="0.0", machine="m", cpu="c", cpu_capability="X", packages={"torch": "0", "numpy": "0"})
    note = store_environment_note([(many, 2), (avx512, 1)], env)
    assert note.startswith("note: 3 reused run(s) were computed in 2 other environments") and "; 2 more" in note


def test_each_run_records_the_environment_that_stored_it(tmp_path) -> None:
    path = tmp_path / "r.sqlite"
    configs = [{"x": x} for x in (1, 2, 3)]
    with ResultStore(path, study="t", protocol_version="1") as store:
        assert store.environment == environment()
        for c in configs:
            store.put(run_key(c), c, {"y": 1})
        assert store.other_environments(run_key(c) for c in configs) == []
    avx512 = _other(environment(), cpu_capability="AVX512")
    _store_runs_as_if_elsewhere(path, [run_key(configs[0]), run_key(configs[1])], avx512)
    with ResultStore(path, study="t", protocol_version="1") as store:
        assert store.other_environments(run_key(c) for c in configs) == [(avx512, 2)]
        assert store.other_environments([run_key(configs[2])]) == []  # only the keys asked about
        store.put(run_key(configs[0]), configs[0], {"y": 2})  # recomputed here: it is this machine's now
        assert store.other_environments(run_key(c) for c in configs) == [(avx512, 1)]


def test_a_store_from_before_the_record_opens_and_its_old_runs_count_as_unknown(tmp_path) -> None:
    path = tmp_path / "old.sqlite"
    db = sqlite3.connect(path)
    with db:
        db.executescript(
            "CREATE TABLE meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);"
            "CREATE TABLE runs (key TEXT PRIMARY KEY, config TEXT NOT NULL, status TEXT NOT NULL, result TEXT,"
            " error TEXT, attempts INTEGER NOT NULL, wall_s REAL, finished_at REAL NOT NULL, partial TEXT);"
        )
        db.executemany("INSERT INTO meta VALUES (?, ?)", [("study", "t"), ("protocol_version", "1")])
        db.execute("INSERT INTO runs VALUES (?, ?, 'ok', '{}', NULL, 1, 0.1, 0.0, NULL)", (run_key({"x": 1}), '{"x":1}'))
    db.close()
    with ResultStore(path, study="t", protocol_version="1") as store:
        assert store.get(run_key({"x": 1})).status == "ok"
        assert store.other_environments([run_key({"x": 1})]) == []


def test_a_refused_store_gets_no_environment_table(tmp_path) -> None:
    path = tmp_path / "r.sqlite"
    ResultStore(path, study="t", protocol_version="1").close()
    db = sqlite3.connect(path)
    with db:
        db.execute("DROP TABLE environments")
    db.close()
    with pytest.raises(StoreError, match="protocol version"):
        ResultStore(path, study="t", protocol_version="2")
    db = sqlite3.connect(path)
    tables = {name for (name,) in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    db.close()
    assert "environments" not in tables  # left as it was


def test_a_hand_edited_record_is_skipped_rather_than_crashing(tmp_path) -> None:
    path = tmp_path / "r.sqlite"
    with ResultStore(path, study="t", protocol_version="1") as store:
        store.put(run_key({"x": 1}), {"x": 1}, {"y": 1})
        store.put(run_key({"x": 2}), {"x": 2}, {"y": 1})
    db = sqlite3.connect(path)
    with db:
        db.executemany("INSERT INTO environments VALUES (?, ?)", [("bad1", "[1]"), ("bad2", "not json")])
        db.execute("UPDATE runs SET environment = 'bad1' WHERE key = ?", (run_key({"x": 1}),))
        db.execute("UPDATE runs SET environment = 'bad2' WHERE key = ?", (run_key({"x": 2}),))
    db.close()
    with ResultStore(path, study="t", protocol_version="1") as store:
        assert store.other_environments([run_key({"x": 1}), run_key({"x": 2})]) == []


def _double(config):
    return {"y": 2 * config["x"]}


def test_run_study_says_on_stderr_when_it_reuses_runs_from_another_environment(tmp_path, capsys) -> None:
    path = tmp_path / "r.sqlite"
    configs = [{"x": 1}, {"x": 2}, {"x": 3}]
    with ResultStore(path, study="t", protocol_version="1") as store:
        run_study(_double, configs[:2], store, executor="serial", quiet=True)
        same = run_study(_double, configs[:2], store, executor="serial", quiet=True)
    assert same.other_environments == () and "note:" not in capsys.readouterr().err
    avx512 = _other(environment(), cpu_capability="AVX512")
    _store_runs_as_if_elsewhere(path, [run_key(configs[0])], avx512)
    with ResultStore(path, study="t", protocol_version="1") as store:
        stats = run_study(_double, configs, store, executor="serial", quiet=True)
    err = capsys.readouterr().err
    assert (stats.reused, stats.ran) == (2, 1) and stats.other_environments == ((avx512, 1),)
    assert "note: 1 reused run(s) were computed in another environment" in err and err.count("\n") == 1
    summary = environment_summary(stats.other_environments + stats.other_environments)  # merged
    assert summary == {"environment": environment(), "reused_from_other_environments": [{"environment": avx512, "runs": 2}]}
    assert environment_summary() == {"environment": environment()}


def test_a_worker_reports_the_environment_it_ran_in() -> None:
    from studies.executors import _worker_attempt

    status, result, *_, record = _worker_attempt(_double, {"x": 2}, 0)
    assert (status, result, record) == ("ok", {"y": 4}, environment())


def test_a_run_computed_on_a_node_unlike_the_driver_is_recorded_with_the_node_s_environment(tmp_path, monkeypatch, capsys) -> None:
    import studies.runner as runner_module
    from studies.executors import Outcome, attempt

    avx512 = _other(environment(), cpu_capability="AVX512", packages={"numpy": "0.0"})
    node_of = {1: avx512, 2: None, 3: environment()}  # None: ran in this process

    def cluster(fn, tasks, **_):
        # A Ray cluster whose worker for x = 1 sits on another kind of node.
        for task in tasks:
            yield Outcome(task, *attempt(fn, task.config, 0), environment=node_of[task.config["x"]])

    monkeypatch.setattr(runner_module, "execute", cluster)
    path = tmp_path / "r.sqlite"
    configs = [{"x": 1}, {"x": 2}, {"x": 3}]
    with ResultStore(path, study="t", protocol_version="1") as store:
        stats = run_study(_double, configs, store, executor="ray", quiet=True)
        assert store.other_environments(run_key(c) for c in configs) == [(avx512, 1)]
        assert store.get(run_key({"x": 1})).result == {"y": 2}
    err = capsys.readouterr().err
    assert stats.computed_elsewhere == ((avx512, 1),) and stats.other_environments == ()
    assert err.startswith("note: 1 run(s) were computed by workers in another environment (cpu_capability: AVX512 -> ")
    assert "numpy: 0.0 -> " in err and err.count("\n") == 1
    assert environment_summary(stats.other_environments, stats.computed_elsewhere) == {
        "environment": environment(),
        "computed_in_other_environments": [{"environment": avx512, "runs": 1}],
    }
    # A rerun reuses it, and says so as for any run stored elsewhere.
    with ResultStore(path, study="t", protocol_version="1") as store:
        again = run_study(_double, configs, store, executor="ray", quiet=True)
    assert (again.reused, again.other_environments, again.computed_elsewhere) == (3, ((avx512, 1),), ())
    assert capsys.readouterr().err.startswith("note: 1 reused run(s) were computed in another environment")


def test_a_run_s_environment_must_be_a_record(tmp_path) -> None:
    with ResultStore(tmp_path / "r.sqlite", study="t", protocol_version="1") as store:
        for bad in ("AVX2", {"packages": ["torch"]}, {"packages": {}, "cpu": float("nan")}):
            with pytest.raises(StoreError, match="must be a studies.environment.environment"):
                store.put(run_key({"x": 1}), {"x": 1}, {"y": 1}, environment=bad)
        assert store.get(run_key({"x": 1})) is None  # nothing half-stored
