"""The results store: an embedded SQLite database of finished runs, keyed by configuration.

Every study writes each finished run (or its failure) here the moment it finishes, one
transaction per run, so a study killed at any moment (even SIGKILL) loses only the runs in flight:
SQLite's journal (WAL mode, ``synchronous=FULL``) makes each commit atomic and durable, and a
half-written transaction is rolled back the next time the database is opened. Rerunning a study
looks up each run's key first and computes only what is missing.

A run's key is the SHA-256 of its configuration as canonical JSON (sorted keys, no spaces), so any
change of any parameter, seed included, is a different run. The store also records which study
and which protocol version wrote it; opening it for another study or version is refused
(:class:`~studies.errors.StoreError`) instead of silently mixing results of different protocols.
Each run also records the computing environment of the process that computed it (the worker's,
which on a Ray cluster is a node's own; :func:`studies.environment.environment`;
:meth:`ResultStore.other_environments`): a run from
another machine is reused, since the protocol is the same, but the study says so
(:func:`studies.environment.store_environment_note`).

Only the study's main process writes; workers return their results to it (see
:mod:`studies.executors`).

Example:
    >>> store = ResultStore("results/demo/results.sqlite", study="demo", protocol_version="1")
    >>> key = run_key({"seed": 0, "limits": [-15, 15]})
    >>> store.put(key, {"seed": 0, "limits": [-15, 15]}, {"angular_error_deg": 1.2})
    >>> store.get(key).result["angular_error_deg"]
    1.2
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import sqlite3
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator

from studies.environment import environment
from studies.errors import StoreError

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY,
    config TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    result TEXT,
    error TEXT,
    attempts INTEGER NOT NULL,
    wall_s REAL,
    finished_at REAL NOT NULL,
    partial TEXT,
    environment TEXT
);
"""


def run_key(config: dict[str, Any]) -> str:
    """The key of a run: SHA-256 of its configuration as canonical JSON."""
    return hashlib.sha256(canonical_json(config).encode()).hexdigest()


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no whitespace: equal configurations give equal text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def environment_id(record: dict[str, Any]) -> str:
    """The store's name of an environment record: SHA-256 of its canonical JSON, 16 hex digits."""
    return hashlib.sha256(canonical_json(record).encode()).hexdigest()[:16]


def _is_environment_record(record: Any) -> bool:
    # The shape studies.environment.environment() returns (what put takes and a hand edit may break).
    return isinstance(record, dict) and isinstance(record.get("packages", {}), dict)


@dataclass(frozen=True)
class StoredRun:
    """One row of the store.

    Attributes:
        key: the run's key (:func:`run_key` of ``config``).
        config: the run's configuration.
        status: ``"ok"`` or ``"failed"``.
        result: the run's JSON result (``None`` when failed).
        error: ``"ErrorType: message"`` of the last attempt when failed.
        attempts: how many times the run was tried.
        wall_s: wall time of the successful (or last) attempt, seconds.
        partial: when failed, what the last attempt measured before it failed
            (:func:`studies.executors.partial_record`), else ``None``.
    """

    key: str
    config: dict[str, Any]
    status: str
    result: dict[str, Any] | None
    error: str | None
    attempts: int
    wall_s: float | None
    partial: dict[str, Any] | None = None

    @property
    def readings_before_failure(self) -> int | None:
        """How many readings a failed run took before it failed (kept in ``partial``), else ``None``."""
        return None if self.partial is None else self.partial.get("evaluations")


#: The lock file in ``--out`` that one study process holds while it computes there.
LOCK_FILE = ".lock"
_HELD_LOCKS: dict[str, Any] = {}


def lock_out_dir(out: str) -> None:
    """Take ``out``'s lock for this process, or refuse if another process holds it.

    Two runs of a study on one ``--out`` would both compute every missing run (the store dedupes
    rows, not work) and overwrite each other's summary. A study takes the lock before its first
    run (:func:`studies.study_cli.prepare_out`) and keeps it until its ``main`` returns or raises
    (:func:`releasing_out_locks`), outputs written, so a study called in-process (a notebook)
    does not hold it afterwards. A lock this process already holds is kept; without ``fcntl``
    (Windows) nothing is locked.

    Raises:
        StoreError: another process holds the lock (its pid named), or the lock file cannot be opened.
    """
    key = os.path.realpath(out)
    if key in _HELD_LOCKS:
        return
    try:
        import fcntl
    except ImportError:
        return
    path = os.path.join(out, LOCK_FILE)
    try:
        stream = open(path, "a+")
    except OSError as exc:
        raise StoreError(f"--out {out!r}: cannot open its lock file {LOCK_FILE}: {exc.strerror}") from None
    try:
        fcntl.flock(stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        stream.seek(0)
        holder = stream.read().strip() or "unknown"
        stream.close()
        raise StoreError(
            f"--out {out!r} is in use by another study process (pid {holder}); wait for it to end or give another directory"
        ) from None
    stream.seek(0)
    stream.truncate()
    stream.write(str(os.getpid()))
    stream.flush()
    _HELD_LOCKS[key] = stream


def release_out_dir(out: str) -> None:
    """Release ``out``'s lock if this process holds it (closing the file releases the flock)."""
    stream = _HELD_LOCKS.pop(os.path.realpath(out), None)
    if stream is not None:
        stream.close()


def releasing_out_locks(main: Callable[..., int]) -> Callable[..., int]:
    """Decorate a study's ``main`` so that the ``--out`` locks it took are released when it
    returns or raises (a refusal after :func:`studies.study_cli.prepare_out` included)."""

    @functools.wraps(main)
    def wrapped(*args: Any, **kwargs: Any) -> int:
        before = set(_HELD_LOCKS)
        try:
            return main(*args, **kwargs)
        finally:
            for key in set(_HELD_LOCKS) - before:
                release_out_dir(key)

    return wrapped


class ResultStore:
    """A study's SQLite results store (see the module docstring).

    Args:
        path: the database file (created with its directory's contents untouched otherwise).
        study: the study's name, recorded on creation and checked on every open.
        protocol_version: the protocol's version, recorded and checked likewise.

    Attributes:
        environment: this process's :func:`~studies.environment.environment`, recorded with every
            run it stores unless :meth:`put` is given the one the run was computed in.

    Raises:
        StoreError: the file cannot be created or opened, is not a results store, or was written
            by another study or protocol version.
    """

    def __init__(self, path: str | os.PathLike[str], study: str, protocol_version: str) -> None:
        self.path = os.fspath(path)
        self.study = study
        self.protocol_version = str(protocol_version)
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            tables = {name for (name,) in self._db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            if tables and "meta" not in tables:
                # Someone else's database under our file name: adding our tables to it would hide that.
                raise StoreError(
                    f"results store {self.path!r} is an SQLite database without a results store's meta table "
                    f"(tables: {', '.join(sorted(tables))}); use another --out directory"
                )
            self._db.executescript(_SCHEMA)
            meta = dict(self._db.execute("SELECT name, value FROM meta").fetchall())
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"results store {self.path!r} cannot be opened as an SQLite database: {exc}") from None
        if not meta:
            with self._transaction():
                self._db.executemany(
                    "INSERT INTO meta (name, value) VALUES (?, ?)",
                    [("study", study), ("protocol_version", self.protocol_version), ("created_at", repr(time.time()))],
                )
        elif meta.get("study") != study or meta.get("protocol_version") != self.protocol_version:
            raise StoreError(
                f"results store {self.path!r} was written by study {meta.get('study')!r} protocol version "
                f"{meta.get('protocol_version')!r}, not {study!r} version {self.protocol_version!r}; "
                "use another --out directory or delete the store"
            )
        # Only a store that is ours is migrated: a refused one is left as it was.
        columns = {row[1] for row in self._db.execute("PRAGMA table_info(runs)")}
        # Written before failed runs kept their readings, or before runs recorded their
        # environment: the columns are new and nullable, so the store's runs stay valid as they are.
        for column, what in (("partial", "failed runs' readings"), ("environment", "runs' environments")):
            if column not in columns:
                try:
                    self._db.execute(f"ALTER TABLE runs ADD COLUMN {column} TEXT")
                except sqlite3.DatabaseError as exc:
                    raise StoreError(f"results store {self.path!r} predates {what} and cannot be upgraded: {exc}") from None
        self.environment = environment()
        self._environment_id = environment_id(self.environment)
        try:
            self._db.execute("CREATE TABLE IF NOT EXISTS environments (id TEXT PRIMARY KEY, record TEXT NOT NULL)")
            self._db.execute(
                "INSERT OR IGNORE INTO environments (id, record) VALUES (?, ?)", (self._environment_id, canonical_json(self.environment))
            )
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"results store {self.path!r} cannot record this environment: {exc}") from None

    def _transaction(self):
        return _Transaction(self._db)

    def get(self, key: str) -> StoredRun | None:
        """The stored run with this key, or ``None``."""
        row = self._db.execute(
            "SELECT key, config, status, result, error, attempts, wall_s, partial FROM runs WHERE key = ?", (key,)
        ).fetchone()
        return None if row is None else _row_to_run(row)

    def keys(self, status: str | None = None) -> set[str]:
        """Keys of the stored runs, optionally only those with ``status``."""
        if status is None:
            return {k for (k,) in self._db.execute("SELECT key FROM runs")}
        return {k for (k,) in self._db.execute("SELECT key FROM runs WHERE status = ?", (status,))}

    def put(
        self,
        key: str,
        config: dict[str, Any],
        result: dict[str, Any] | None,
        *,
        status: str = "ok",
        error: str | None = None,
        attempts: int = 1,
        wall_s: float | None = None,
        partial: dict[str, Any] | None = None,
        environment: dict[str, Any] | None = None,
    ) -> None:
        """Store one finished run in its own transaction (replacing a failed one with that key).

        ``partial`` (a failed run's readings before it failed) is kept only with ``status="failed"``.
        ``environment`` is the record of the process that computed the run (a Ray node's,
        :attr:`studies.executors.Outcome.environment`); ``None`` means this process's.
        """
        if status not in ("ok", "failed"):
            raise StoreError(f"run status {status!r} is not one of 'ok', 'failed'")
        if partial is not None and status != "failed":
            raise StoreError("only a failed run has partial readings")
        if key != run_key(config):
            raise StoreError("the key does not match the configuration (use studies.store.run_key)")
        env_id = self._environment_id
        if environment is not None:
            try:
                if not _is_environment_record(environment):
                    raise TypeError
                env_id = environment_id(environment)
            except (TypeError, ValueError):  # not a record, or not JSON (NaN, objects)
                raise StoreError(f"a run's environment must be a studies.environment.environment() record, got {type(environment).__name__}") from None
        with self._transaction():
            if env_id != self._environment_id:
                self._db.execute(
                    "INSERT OR IGNORE INTO environments (id, record) VALUES (?, ?)", (env_id, canonical_json(environment))
                )
            self._db.execute(
                "INSERT OR REPLACE INTO runs (key, config, status, result, error, attempts, wall_s, finished_at, partial, environment) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    key,
                    canonical_json(config),
                    status,
                    None if result is None else canonical_json(result),
                    error,
                    int(attempts),
                    wall_s,
                    time.time(),
                    None if partial is None else canonical_json(partial),
                    env_id,
                ),
            )

    def other_environments(self, keys: Iterable[str]) -> list[tuple[dict[str, Any], int]]:
        """The environments other than this process's in which runs among ``keys`` were stored.

        Returns:
            ``(environment record, number of those runs)`` pairs, most runs first. Runs stored
            before the store recorded environments are not counted (their environment is unknown),
            nor is a record that no longer reads as one (a hand-edited store).
        """
        wanted = set(keys)
        counts: dict[str, int] = {}
        for key, env_id in list(self._db.execute(
            "SELECT key, environment FROM runs WHERE environment IS NOT NULL AND environment != ?", (self._environment_id,)
        )):
            if key in wanted:
                counts[env_id] = counts.get(env_id, 0) + 1
        out = []
        for env_id, n in sorted(counts.items(), key=lambda item: (-item[1], item[0])):
            row = self._db.execute("SELECT record FROM environments WHERE id = ?", (env_id,)).fetchone()
            try:
                record = None if row is None else json.loads(row[0])
            except ValueError:
                record = None
            if _is_environment_record(record):
                out.append((record, n))
        return out

    def runs(self) -> Iterator[StoredRun]:
        """Every stored run, in the order they finished."""
        for row in self._db.execute(
            "SELECT key, config, status, result, error, attempts, wall_s, partial FROM runs ORDER BY finished_at, key"
        ):
            yield _row_to_run(row)

    def __len__(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    def close(self) -> None:
        """Close the database (every ``put`` is already committed)."""
        self._db.close()

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Transaction:
    """``BEGIN IMMEDIATE`` ... ``COMMIT`` (``ROLLBACK`` on error) on an autocommit connection."""

    def __init__(self, db: sqlite3.Connection) -> None:
        self._db = db

    def __enter__(self) -> None:
        self._db.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type, exc, tb) -> None:
        self._db.execute("ROLLBACK" if exc_type else "COMMIT")


def _row_to_run(row: tuple) -> StoredRun:
    key, config, status, result, error, attempts, wall_s, partial = row
    return StoredRun(
        key=key,
        config=json.loads(config),
        status=status,
        result=None if result is None else json.loads(result),
        error=error,
        attempts=attempts,
        wall_s=wall_s,
        partial=None if partial is None else json.loads(partial),
    )
