"""The studies' shared command-line checks (studies/study_cli.py), through the studies' own CLIs."""

from __future__ import annotations

import importlib

import pytest

from studies.errors import StudyConfigError
from studies.study_cli import check_run_seeds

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
