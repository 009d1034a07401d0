"""The SQLite results store: round trip, refusal of foreign stores, durability under SIGKILL."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time

import pytest

from studies.errors import StoreError
from studies.store import ResultStore, canonical_json, run_key


def test_key_is_canonical_and_sensitive() -> None:
    a = {"seed": 1, "limits": [-15, 15], "m": {"x": 1, "y": 2}}
    b = {"m": {"y": 2, "x": 1}, "limits": [-15, 15], "seed": 1}
    assert run_key(a) == run_key(b)
    assert run_key(a) != run_key({**a, "seed": 2})
    assert canonical_json(a) == canonical_json(b)


def test_round_trip_and_replace(tmp_path) -> None:
    path = tmp_path / "r.sqlite"
    cfg = {"seed": 3}
    with ResultStore(path, study="s", protocol_version="1") as store:
        store.put(run_key(cfg), cfg, None, status="failed", error="ValueError: x", attempts=2)
        assert store.keys(status="failed") == {run_key(cfg)}
        store.put(run_key(cfg), cfg, {"angular_error_deg": 1.5}, wall_s=0.1)
        assert len(store) == 1
    with ResultStore(path, study="s", protocol_version="1") as store:
        row = store.get(run_key(cfg))
        assert row.status == "ok" and row.result == {"angular_error_deg": 1.5} and row.config == cfg
        assert store.get(run_key({"seed": 4})) is None


def test_key_must_match_config(tmp_path) -> None:
    with ResultStore(tmp_path / "r.sqlite", study="s", protocol_version="1") as store:
        with pytest.raises(StoreError, match="key does not match"):
            store.put("abc", {"seed": 1}, {})


@pytest.mark.parametrize("study, version", [("other", "1"), ("s", "2")])
def test_foreign_store_is_refused(tmp_path, study, version) -> None:
    ResultStore(tmp_path / "r.sqlite", study="s", protocol_version="1").close()
    with pytest.raises(StoreError, match="was written by study 's' protocol version '1'"):
        ResultStore(tmp_path / "r.sqlite", study=study, protocol_version=version)


def test_not_a_database_is_refused(tmp_path) -> None:
    bad = tmp_path / "r.sqlite"
    bad.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(StoreError, match="cannot be opened"):
        ResultStore(bad, study="s", protocol_version="1")


def test_sigkill_mid_write_loses_nothing_committed(tmp_path) -> None:
    """A writer killed at a random moment leaves a consistent store with every acknowledged run."""
    path = tmp_path / "r.sqlite"
    ack = tmp_path / "ack.txt"
    script = textwrap.dedent(
        f"""
        import sys
        from studies.store import ResultStore, run_key
        store = ResultStore({str(path)!r}, study="s", protocol_version="1")
        with open({str(ack)!r}, "a", buffering=1) as ack:
            for i in range(100000):
                cfg = {{"seed": i}}
                store.put(run_key(cfg), cfg, {{"value": i, "pad": "x" * 2000}})
                ack.write(f"{{i}}\\n")
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=os.getcwd(), env={**os.environ, "PYTHONPATH": os.getcwd()})
    deadline = time.time() + 60
    while (not ack.exists() or len(ack.read_text().split()) < 50) and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    acknowledged = [int(x) for x in ack.read_text().split()]
    assert len(acknowledged) >= 50
    assert sqlite3.connect(path).execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    with ResultStore(path, study="s", protocol_version="1") as store:
        stored = {row.result["value"] for row in store.runs()}
    # Every acknowledged put is there; at most the one in flight beyond them.
    assert set(acknowledged) <= stored
    assert len(stored) <= len(acknowledged) + 1


def test_an_sqlite_file_of_something_else_is_refused(tmp_path) -> None:
    path = tmp_path / "results.sqlite"
    with sqlite3.connect(path) as db:
        db.execute("CREATE TABLE patients (id INTEGER)")
    with pytest.raises(StoreError, match="without a results store's meta table .tables: patients."):
        ResultStore(path, study="t", protocol_version="1")
    with sqlite3.connect(path) as db:  # and nothing was added to it
        assert [n for (n,) in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")] == ["patients"]


def test_a_failed_run_keeps_its_partial_readings_and_an_ok_run_has_none(tmp_path) -> None:
    path = tmp_path / "r.sqlite"
    cfg = {"seed": 5}
    partial = {"evaluations": 2, "history": [{"index": 0, "value": 1.0}, {"index": 1, "value": None}]}
    with ResultStore(path, study="s", protocol_version="1") as store:
        store.put(run_key(cfg), cfg, None, status="failed", error="RuntimeError: broke", partial=partial)
        with pytest.raises(StoreError, match="only a failed run"):
            store.put(run_key(cfg), cfg, {"angular_error_deg": 1.0}, partial=partial)
    with ResultStore(path, study="s", protocol_version="1") as store:
        assert store.get(run_key(cfg)).partial == partial
        assert [r.partial for r in store.runs()] == [partial]
        # A success replacing the failure (--retry-failed) drops the partial readings with it.
        store.put(run_key(cfg), cfg, {"angular_error_deg": 1.0})
        assert store.get(run_key(cfg)).partial is None


def test_a_store_written_before_the_partial_column_opens_and_keeps_its_runs(tmp_path) -> None:
    path = tmp_path / "old.sqlite"
    cfg = {"seed": 1}
    db = sqlite3.connect(path)
    db.executescript(
        """
        CREATE TABLE meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
        CREATE TABLE runs (key TEXT PRIMARY KEY, config TEXT NOT NULL,
            status TEXT NOT NULL CHECK (status IN ('ok', 'failed')), result TEXT, error TEXT,
            attempts INTEGER NOT NULL, wall_s REAL, finished_at REAL NOT NULL);
        """
    )
    db.executemany("INSERT INTO meta VALUES (?, ?)", [("study", "s"), ("protocol_version", "1")])
    db.execute(
        "INSERT INTO runs VALUES (?, ?, 'ok', ?, NULL, 1, 0.5, 1.0)",
        (run_key(cfg), canonical_json(cfg), canonical_json({"angular_error_deg": 2.0})),
    )
    db.commit()
    db.close()
    # Refused (another protocol version): left as it was, without the new column.
    with pytest.raises(StoreError, match="protocol version"):
        ResultStore(path, study="s", protocol_version="2")
    db = sqlite3.connect(path)
    assert "partial" not in {row[1] for row in db.execute("PRAGMA table_info(runs)")}
    db.close()
    with ResultStore(path, study="s", protocol_version="1") as store:
        row = store.get(run_key(cfg))
        assert row.result == {"angular_error_deg": 2.0} and row.partial is None
        store.put(run_key({"seed": 2}), {"seed": 2}, None, status="failed", error="E: x", partial={"evaluations": 0})
        assert store.get(run_key({"seed": 2})).partial == {"evaluations": 0}
