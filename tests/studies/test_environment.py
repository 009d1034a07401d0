"""Tests of studies/environment.py: what a study records about the machine its numbers come from."""

from __future__ import annotations

import importlib.metadata
import json
import sqlite3

import torch

import studies.environment as env_module
from studies.environment import environment, environment_differences, environment_summary, store_environment_note
from studies.runner import run_study
from studies.store import ResultStore


def _other(env: dict, **changes) -> dict:
    other = json.loads(json.dumps(env))
    packages = changes.pop("packages", {})
    other.update(changes)
    other["packages"].update(packages)
    return other


def test_the_record_names_the_instruction_set_torch_dispatches_to_and_the_installed_versions() -> None:
    env = environment()
    assert set(env) == {"python", "machine", "cpu", "cpu_capability", "packages"}
    assert env["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert env["packages"]["torch"] == importlib.metadata.version("torch")
    assert env["packages"]["botorch"] == importlib.metadata.version("botorch")
    assert set(env["packages"]) == set(env_module.PACKAGES)
    json.dumps(env)  # it goes into summary.json and the store as it is


def test_a_package_that_is_not_installed_is_recorded_as_none(monkeypatch) -> None:
    monkeypatch.setattr(env_module, "PACKAGES", ("torch", "no-such-distribution-rusopt"))
    packages = environment()["packages"]
    assert packages["no-such-distribution-rusopt"] is None and packages["torch"] is not None


def test_differences_name_each_changed_entry_and_nothing_else() -> None:
    env = environment()
    assert environment_differences(env, env) == []
    other = _other(env, cpu_capability="AVX512", packages={"numpy": "0.0.1"})
    assert environment_differences(env, other) == [
        f"cpu_capability: {env['cpu_capability']} -> AVX512",
        f"numpy: {env['packages']['numpy']} -> 0.0.1",
    ]


def test_the_note_appears_only_for_runs_reused_from_another_environment() -> None:
    env = environment()
    other = _other(env, cpu_capability="AVX512")
    assert store_environment_note(other, 0, env) is None  # nothing reused
    assert store_environment_note(None, 5, env) is None  # a store from before the record: unknown
    assert store_environment_note(env, 5, env) is None
    note = store_environment_note(other, 5, env)
    assert note is not None and "\n" not in note
    assert note.startswith("note: 5 reused run(s)") and f"cpu_capability: AVX512 -> {env['cpu_capability']}" in note
    many = _other(env, python="0.0", machine="m", cpu="c", cpu_capability="X", packages={"torch": "0", "numpy": "0"})
    assert "; 2 more" in store_environment_note(many, 1, env)


def test_a_new_store_records_the_environment_it_was_created_in_and_keeps_it(tmp_path) -> None:
    path = tmp_path / "r.sqlite"
    with ResultStore(path, study="t", protocol_version="1") as store:
        assert store.created_environment == environment()
    db = sqlite3.connect(path)
    with db:
        db.execute("UPDATE meta SET value = ? WHERE name = 'environment'", (json.dumps(_other(environment(), cpu_capability="AVX512")),))
    db.close()
    with ResultStore(path, study="t", protocol_version="1") as store:
        assert store.created_environment["cpu_capability"] == "AVX512"  # reopened, not overwritten


def test_a_store_from_before_the_record_opens_with_no_environment(tmp_path) -> None:
    path = tmp_path / "r.sqlite"
    ResultStore(path, study="t", protocol_version="1").close()
    db = sqlite3.connect(path)
    with db:
        db.execute("DELETE FROM meta WHERE name = 'environment'")
    db.close()
    with ResultStore(path, study="t", protocol_version="1") as store:
        assert store.created_environment is None


def _double(config):
    return {"y": 2 * config["x"]}


def test_run_study_says_on_stderr_when_it_reuses_runs_from_another_environment(tmp_path, capsys) -> None:
    path = tmp_path / "r.sqlite"
    configs = [{"x": 1}, {"x": 2}]
    with ResultStore(path, study="t", protocol_version="1") as store:
        run_study(_double, configs[:1], store, executor="serial", quiet=True)
        same = run_study(_double, configs, store, executor="serial", quiet=True)
    assert same.store_environment is None and "note:" not in capsys.readouterr().err
    other = _other(environment(), cpu_capability="AVX512")
    db = sqlite3.connect(path)
    with db:
        db.execute("UPDATE meta SET value = ? WHERE name = 'environment'", (json.dumps(other),))
    db.close()
    with ResultStore(path, study="t", protocol_version="1") as store:
        stats = run_study(_double, configs + [{"x": 3}], store, executor="serial", quiet=True)
    err = capsys.readouterr().err
    assert (stats.reused, stats.ran) == (2, 1) and stats.store_environment == other
    assert "note: 2 reused run(s) come from a results store created in another environment" in err
    assert environment_summary(stats.store_environment) == {"environment": environment(), "store_environment": other}
    assert environment_summary() == {"environment": environment()}
