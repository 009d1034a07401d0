"""The studies' shared command-line checks (studies/study_cli.py), through the studies' own CLIs."""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import studies.store as store
import studies.study_cli as study_cli
from studies.errors import StoreError, StudyConfigError
from studies.study_cli import check_run_seeds

REPO = Path(__file__).resolve().parents[2]

TOP = str(2**63 - 1)  # the largest --seed any CLI takes


def test_run_seeds_that_no_single_run_could_be_given_are_refused():
    check_run_seeds([0, 2**63 - 1])
    check_run_seeds([])
    with pytest.raises(StudyConfigError, match=r"reach 9223372036854775808, beyond 2\*\*63 - 1"):
        check_run_seeds([2**63 - 1, 2**63])


@pytest.mark.parametrize(
    "study, argv",
    [
        ("body_replica", ["--bodies", "H0", "--seeds", "2", "--budget", "4"]),
        ("noise_sweep", ["--seeds", "2", "--budget", "4"]),
        ("unsearched_tilt", ["--seeds", "2", "--budget", "4"]),
        ("pareto", ["--seeds", "2"]),
        ("priors", ["--seeds", "2"]),
    ],
)
def test_a_study_whose_second_run_would_pass_2_to_the_63_exits_2_before_running(study, argv, tmp_path, capsys):
    module = importlib.import_module(f"studies.{study}")
    entry = getattr(module, "cli", None) or getattr(module, "run")
    with pytest.raises(SystemExit) as info:
        entry([*argv, "--seed", TOP, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1
    assert "SEED + run index) reach 9223372036854775808" in err
    assert not (tmp_path / "out").exists()  # refused before anything is written


@pytest.mark.parametrize("study", ["normalize", "pareto", "priors", "noise_sweep", "unsearched_tilt"])
@pytest.mark.parametrize(
    "limits, said",
    [
        (["5", "5"], "--limits 5 5: limits_deg must satisfy lo < hi; got (5.0, 5.0)"),
        (["-50", "10"], "--limits -50 10: limits_deg (-50.0, 10.0) outside the allowed [-45.0, 45.0] degrees"),
    ],
)
def test_every_study_refuses_bad_limits_in_the_search_spaces_words(study, limits, said, tmp_path, capsys):
    # One rule, one wording: a grid study searching several rotations checks --limits as the
    # 1-D and 2-D studies do (study_cli.check_limits goes through search_space_from_flags).
    module = importlib.import_module(f"studies.{study}")
    entry = getattr(module, "cli", None) or getattr(module, "run")
    out = [] if study == "normalize" else ["--out", str(tmp_path / "out")]
    with pytest.raises(SystemExit) as info:
        entry(["--limits", *limits, *out])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1
    assert err.endswith(f"error: {said}\n"), err
    assert not (tmp_path / "out").exists()


STORED_STUDIES = ["reproduce_paper", "pareto", "priors", "benchmark", "noise_sweep", "unsearched_tilt", "body_replica"]


def _entry(study: str):
    module = importlib.import_module(f"studies.{study}")
    entry = getattr(module, "cli", None) or getattr(module, "run", None)
    if entry is None:  # studies.benchmark: its __main__ calls run_cli itself
        from rusopt_mobo.errors import RusoptError
        from sim.cli import run_cli
        from sim.errors import SimError
        from studies.errors import StudyError

        return lambda argv: run_cli(module.PROG, module.main, argv, errors=(SimError, RusoptError, StudyError))
    return entry


@pytest.mark.parametrize("study", STORED_STUDIES)
def test_a_ray_address_nothing_listens_at_is_refused_before_the_out_dir_is_made(study, tmp_path, capsys):
    # Before, the store and the plan were made first and ray.init found the address dead after.
    pytest.importorskip("ray")
    with pytest.raises(SystemExit) as info:
        _entry(study)(["--executor", "ray", "--address", "127.0.0.1:1", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1
    assert "cannot reach Ray at --address '127.0.0.1:1'" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("study", ["reproduce_paper", "noise_sweep"])
def test_the_ray_executor_without_ray_is_refused_in_one_line(study, tmp_path, capsys, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    with pytest.raises(SystemExit) as info:
        _entry(study)(["--executor", "ray", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.endswith("error: --executor ray needs Ray: pip install -e '.[ray]'\n"), err
    assert not (tmp_path / "out").exists()


def test_the_workers_a_study_records_are_the_ones_it_runs_not_the_ones_asked(monkeypatch):
    import argparse

    import studies.executors as executors

    monkeypatch.setattr(executors, "default_workers", lambda: 2)
    # serial runs one at a time whatever --workers says; process and a local Ray are capped at
    # the usable CPUs; a Ray cluster schedules its own, so the count asked is what runs.
    assert executors.pool_size("serial", 999) == 1
    assert executors.pool_size("process", 999) == 2 and executors.pool_size("process", None) == 2
    assert executors.pool_size("process", 1) == 1
    assert executors.pool_size("ray", 999) == 2 and executors.pool_size("ray", 999, "auto") == 999
    args = argparse.Namespace(executor="process", workers=999, address=None)
    assert study_cli.workers_used(args) == 2


# --out: read-only files and a second process on the same directory (session 28)
# ---------------------------------------------------------------------------------------------


def test_a_read_only_file_in_out_is_refused_before_any_run(tmp_path, monkeypatch):
    # Root may write a file whatever its mode, so the test makes os.access say read-only.
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    real_access = study_cli.os.access
    monkeypatch.setattr(study_cli.os, "access", lambda p, mode: False if str(p).endswith("summary.json") else real_access(p, mode))
    with pytest.raises(StoreError, match=r"summary.json is not writable; make it writable or give another directory"):
        study_cli.prepare_out(str(out), "priors")


def test_a_second_process_on_the_same_out_is_refused_while_the_first_holds_it(tmp_path):
    out = str(tmp_path / "out")
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from studies.study_cli import prepare_out; "
         "prepare_out(sys.argv[1], 'priors'); print('held', flush=True); time.sleep(60)", out],
        cwd=REPO, stdout=subprocess.PIPE, text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(StoreError, match=rf"--out '{out}' is in use by another study process \(pid {holder.pid}\)"):
            study_cli.prepare_out(out, "priors")
    finally:
        holder.kill()
        holder.wait()
    # The lock goes with its process, however it ended; this process takes it (twice is once) ...
    study_cli.prepare_out(out, "priors")
    study_cli.prepare_out(out, "priors")
    assert os.path.realpath(out) in store._HELD_LOCKS
    store.release_out_dir(out)
    assert os.path.realpath(out) not in store._HELD_LOCKS


def test_a_study_releases_its_lock_when_it_returns_or_raises(tmp_path):
    # In-process (a notebook): a refusal after prepare_out (a store of another study, say) left
    # the lock held until the interpreter ended, and another process was refused the directory.
    out = str(tmp_path / "out")

    @store.releasing_out_locks
    def main(fail: bool) -> int:
        study_cli.prepare_out(out, "priors")
        assert os.path.realpath(out) in store._HELD_LOCKS  # held while the study runs
        if fail:
            raise StoreError("refused after prepare_out")
        return 0

    assert main(False) == 0 and os.path.realpath(out) not in store._HELD_LOCKS
    with pytest.raises(StoreError, match="refused after prepare_out"):
        main(True)
    assert os.path.realpath(out) not in store._HELD_LOCKS and main.__name__ == "main"


class _AfterPrepareOut(Exception):
    """Raised by the test below once a study's ``--out`` is prepared (and locked)."""


@pytest.mark.parametrize("study", ["benchmark", "body_replica", "noise_sweep", "pareto", "priors", "reproduce_paper", "unsearched_tilt"])
def test_every_study_main_releases_its_lock(study, tmp_path, monkeypatch):
    # Session 33 put a helper between @releasing_out_locks and benchmark's and body_replica's
    # main, so those two held --out's lock after returning; only a slow body test saw it.
    module = importlib.import_module(f"studies.{study}")
    real = study_cli.prepare_out

    def prepare_then_stop(*args, **kwargs):
        real(*args, **kwargs)
        raise _AfterPrepareOut

    monkeypatch.setattr(study_cli, "prepare_out", prepare_then_stop)  # the grid studies call it there
    if hasattr(module, "prepare_out"):
        monkeypatch.setattr(module, "prepare_out", prepare_then_stop)
    out = tmp_path / "out"
    with pytest.raises(_AfterPrepareOut):
        module.main(["--quick", "--out", str(out)])
    assert (out / store.LOCK_FILE).exists()  # the lock was taken ...
    assert os.path.realpath(out) not in store._HELD_LOCKS  # ... and released when main raised


# The grid studies keep their runs in a results store (session 28; before, a rerun computed all)
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "study, argv, runs",
    [
        ("noise_sweep", ["--noise-n", "0", "0.05", "--method", "best", "--probe", "linear", "--rotation", "in-plane", "--surface", "planar", "--seeds", "1", "--budget", "4"], 2),
        # 8 s: the same grid path as noise_sweep's; CI's -m slow run keeps it (session 36: the
        # default run took 10 min 7 s in .ci/run on a slow day).
        pytest.param(
            "unsearched_tilt",
            ["--unsearched-deg", "0.5", "--method", "best", "--probe", "linear", "--rotation", "in-plane", "--seeds", "2", "--budget", "4"],
            2,
            marks=pytest.mark.slow,
        ),
        # 20 s (anny bodies): CI's -m slow run keeps it, the default run stays under 10 min.
        pytest.param("body_replica", ["--bodies", "H0", "--seeds", "1", "--budget", "4"], 2, marks=pytest.mark.slow),
    ],
)
def test_a_grid_study_rerun_reuses_its_stored_runs_whatever_the_executor(study, argv, runs, tmp_path, capsys):
    if study == "body_replica":
        pytest.importorskip("anny")
    module = importlib.import_module(f"studies.{study}")
    out = tmp_path / "out"
    assert module.main([*argv, "--out", str(out), "--json", "--executor", "process", "--workers", "2"]) == 0
    first = json.loads(capsys.readouterr().out)
    table = (out / "runs.csv").read_text()
    assert first["store"] == {"reused": 0, "ran": runs} and table.count("\n") == runs + 1
    assert os.path.realpath(out) not in store._HELD_LOCKS  # released when the study returned
    assert module.main([*argv, "--out", str(out), "--json", "--executor", "serial"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["store"] == {"reused": runs, "ran": 0}
    assert (out / "runs.csv").read_text() == table  # the same rows, from the store
    # A changed flag is another run: nothing of the first is reused for it.
    assert module.main([*argv[:-1], "5", "--out", str(out), "--json", "--executor", "serial"]) == 0
    assert json.loads(capsys.readouterr().out)["store"] == {"reused": 0, "ran": runs}


def test_a_folder_of_someone_elses_files_is_refused_and_a_studys_own_is_not(tmp_path):
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "report.md").write_text("my notes")
    (notes / ".DS_Store").write_text("")
    # It was written over: report.md replaced by the study's.
    with pytest.raises(StoreError, match=r"holds files that are no study's outputs \(report.md\); give a new or empty directory"):
        study_cli.prepare_out(str(notes), "priors", lock=False)
    assert (notes / "report.md").read_text() == "my notes"
    hidden = tmp_path / "hidden"
    hidden.mkdir()
    (hidden / ".lock").write_text("")  # a study killed before its store was made
    assert study_cli.prepare_out(str(hidden), "priors", lock=False) == str(hidden)
    resumed = tmp_path / "resumed"
    resumed.mkdir()
    (resumed / "results.sqlite").write_bytes(b"")
    (resumed / "report.md").write_text("the study's own")
    assert study_cli.prepare_out(str(resumed), "priors", lock=False) == str(resumed)

