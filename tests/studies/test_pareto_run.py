"""Tests of studies/pareto_run.py: a sweep and a short run from their configurations."""

from dataclasses import replace

import pytest

from studies.errors import StudyConfigError
from studies.pareto_protocol import Settings, run_config, sweep_config
from studies.pareto_run import run_pareto_config


def test_sweep_records_every_grid_point():
    cfg = sweep_config(replace(Settings(), sweep_points_per_axis=3, constraints=("axial_force_n>=4.5",)))
    result = run_pareto_config(cfg)
    angles = [e["angles_deg"]["out_plane"] for e in result["evaluations"]]
    assert angles == [-15.0, 0.0, 15.0]
    for e in result["evaluations"]:
        assert set(e["values"]) == {"force", "image", "axial_force_n", "contact_fraction"}
        assert e["feasible"] == (e["values"]["axial_force_n"] >= 4.5) and e["failed"] is None
    # The force objective is best at the normal.
    forces = [e["values"]["force"] for e in result["evaluations"]]
    assert forces[1] == max(forces)


def test_run_returns_a_hypervolume_per_evaluation():
    cfg = run_config(replace(Settings(), budget=5), "qlognparego", 0, [3.0, 0.1])
    result = run_pareto_config(cfg)
    assert len(result["evaluations"]) == len(result["hypervolume"]) == 5
    # One fit before the fifth reading and one on all five (run_mobo's returned model).
    assert result["ref_point"] == [3.0, 0.1] and len(result["fit_s"]) == 2


def test_unknown_kind_is_refused():
    cfg = {**sweep_config(Settings()), "kind": "survey"}
    with pytest.raises(StudyConfigError, match="unknown configuration kind 'survey'"):
        run_pareto_config(cfg)
