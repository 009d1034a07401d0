"""One entry of ``studies.pareto`` from its configuration (a worker's entry point).

:func:`run_pareto_config` is module-level and takes only the JSON configuration of
:mod:`studies.pareto_protocol` (``kind`` ``"sweep"`` or ``"run"``), so any executor can ship it to
a worker process or a Ray node. It returns every evaluation (angles, outcomes, feasibility) and,
for a run, the hypervolume after each evaluation, all JSON-ready for the store.
"""

from __future__ import annotations

import sys
import time
from contextlib import redirect_stdout
from typing import Any

import torch

from rusopt_mobo import EvaluationFailed, OutcomeConstraint, SearchSpace, load_plugin, run_mobo
from studies.errors import StudyConfigError
from studies.pareto_protocol import OBJECTIVES, OUTCOMES
from studies.scan_objective import open_scan_objective


def _evaluation_record(space: SearchSpace, x_deg: torch.Tensor, values: dict | None, failed: str | None, feasible: bool) -> dict[str, Any]:
    return {
        "angles_deg": {k: round(v, 6) for k, v in space.angles_deg(x_deg).items()},
        "values": None if values is None else {k: float(v) for k, v in values.items()},
        "failed": failed,
        "feasible": bool(feasible),
    }


def _feasible(values: dict[str, float], config: dict[str, Any]) -> bool:
    constraints = [OutcomeConstraint.parse(c) for c in config.get("constraints", [])]
    return all(bool(c.satisfied(torch.tensor(values[c.outcome]))) for c in constraints)


def run_pareto_config(config: dict[str, Any]) -> dict[str, Any]:
    """:func:`_run_pareto_config` with stdout sent to stderr: a plug-in that prints, in a worker
    process whose stdout is the study's, would break ``--json``'s one line."""
    with redirect_stdout(sys.stderr):
        return _run_pareto_config(config)


def _run_pareto_config(config: dict[str, Any]) -> dict[str, Any]:
    """Run one sweep or one MOBO run of the Pareto study.

    Args:
        config: from :func:`studies.pareto_protocol.sweep_config` or
            :func:`~studies.pareto_protocol.run_config`; a run may name ``plugins`` to import
            first (its acquisition is a plug-in's).

    Returns:
        ``evaluations`` (one record per evaluation: ``angles_deg``, ``values`` of every outcome or
        ``None``, ``failed``, ``feasible``), ``wall_s``, and for a run ``hypervolume`` (after each
        evaluation, against the configuration's reference point) and ``ref_point``.

    Raises:
        StudyConfigError: on an unknown ``kind``.
    """
    t0 = time.perf_counter()
    space = SearchSpace(config["rotation"], tuple(config["limits_deg"]))
    for plugin in config.get("plugins", []):
        load_plugin(plugin)
    kind = config.get("kind")
    with open_scan_objective(config, seed=int(config["seed"])) as objective:
        if kind == "sweep":
            n = int(config["points_per_axis"])
            lo, hi = space.limits_deg
            axis = torch.linspace(lo, hi, n, dtype=torch.double)
            grid = torch.cartesian_prod(*([axis] * space.dim)).reshape(-1, space.dim)
            records = []
            for x in grid:
                try:
                    values, _ = objective(x)
                except EvaluationFailed as exc:  # recorded, as the loop records it
                    records.append(_evaluation_record(space, x, None, str(exc), False))
                    continue
                records.append(_evaluation_record(space, x, values, None, _feasible(values, config)))
            return {"evaluations": records, "wall_s": round(time.perf_counter() - t0, 3)}
        if kind != "run":
            raise StudyConfigError(f"unknown configuration kind {kind!r}; allowed: sweep, run")
        kwargs: dict[str, Any] = {}
        if config["acquisition"] is not None:
            kwargs = {"acquisition": config["acquisition"], "acquisition_options": dict(config["acquisition_options"])}
        result = run_mobo(
            objective,
            space,
            outcomes=OUTCOMES,
            objectives=OBJECTIVES,
            budget=int(config["budget"]),
            n_init=int(config["n_init"]),
            q=int(config["q"]),
            ref_point=config["ref_point"],
            constraints=list(config["constraints"]) or None,
            grid_points=int(config["grid_points"]),
            seed=int(config["seed"]),
            **kwargs,
        )
    return {
        "evaluations": [_evaluation_record(space, e.x_deg, e.values, e.failed, e.feasible) for e in result.history],
        "hypervolume": [float(h) for h in result.hypervolume],
        "ref_point": result.ref_point.tolist(),
        "fit_s": [round(t, 4) for t in result.timings["fit_s"]],
        "acq_s": [round(t, 4) for t in result.timings["acq_s"]],
        "wall_s": round(time.perf_counter() - t0, 3),
    }
