"""One run of the benchmark, from its configuration (a worker's entry point).

:func:`run_benchmark_config` is module-level and takes only a JSON configuration of
:mod:`studies.benchmark_protocol`, so any executor (serial, processes, Ray) can ship it. A peer
run returns, per budget, the angular error of the peer's answer, the readings it took and its
time split into the peer's own compute and the force readings; a Table I run returns
:func:`studies.paper_run.run_paper_config`'s record.
"""

from __future__ import annotations

from typing import Any

from rusopt_mobo import SearchSpace
from sim.control import ControlConfig
from sim.probes import get_probe
from sim.sensing import NoiseModel
from sim.simulator import ProbeSimulator
from studies.errors import StudyConfigError
from studies.force_objective import SimulatedForceObjective
from studies.methods import Method
from studies.normalization import angular_error_deg, collision_normal_error_deg
from studies.paper_run import run_paper_config, scene_for
from studies.peers import PeerContext, run_peer
from studies.runtime import configure_torch

_DEFAULT_NOISE = NoiseModel()


def run_benchmark_config(config: dict[str, Any]) -> dict[str, Any]:
    """Run one configuration of the benchmark.

    Args:
        config: from :func:`studies.benchmark_protocol.peer_config` or
            :func:`studies.benchmark_protocol.table1_configs`.

    Returns:
        For a peer run: ``by_budget`` (budget -> ``angular_error_deg``, ``evaluations``,
        ``angles_deg``, ``compute_ms``, ``evaluation_ms``) and ``collision_normal_error_deg``
        (the angle between the scene's collision normal at the contact and its ground truth,
        :meth:`sim.scenes.Scene.collision_normal`). For a Table I run: the paper run's
        record (``angular_error_deg``, ``evaluations`` ...).

    Raises:
        StudyConfigError: on an unknown section.
    """
    configure_torch()
    section = config.get("section")
    if section == "table1":
        return run_paper_config(config["paper_config"])
    if section not in ("main", "robustness", "ablation", "bodies"):
        raise StudyConfigError(f"unknown benchmark section {section!r}; allowed: main, robustness, table1, ablation, bodies")
    probe = get_probe(config["probe"])
    scene = scene_for(config["surface"], float(config["friction"]))
    space = SearchSpace(config["rotation"], tuple(config["limits_deg"]))
    scale = float(config["noise_scale"])
    noise = NoiseModel(force_sd_n=_DEFAULT_NOISE.force_sd_n * scale, torque_sd_nm=_DEFAULT_NOISE.torque_sd_nm * scale)
    seed = int(config["seed"])
    with ProbeSimulator(scene, probe, ControlConfig(force_n=float(config["force_n"])), noise, seed=seed) as sim:

        def new_objective(method: Method) -> SimulatedForceObjective:
            sim.reset(seed)
            return SimulatedForceObjective(sim, space, method.force_objective(), wrench=method.takes_wrench, residuals=method.residual_function())

        ctx = PeerContext(new_objective, space, probe, scene.nominal, seed, int(config["n_init"]))
        answers = run_peer(config["peer"], ctx, config["budgets"])
    by_budget = {}
    for a in answers:
        angles = space.angles_deg(a.x_deg)
        by_budget[str(a.budget)] = {
            "angular_error_deg": round(angular_error_deg(scene, angles["in_plane"], angles["out_plane"]), 6),
            "evaluations": a.evaluations,
            "angles_deg": {k: round(v, 6) for k, v in angles.items()},
            "compute_ms": round(1e3 * a.compute_s, 3),
            "evaluation_ms": round(1e3 * a.evaluation_s, 3),
        }
    return {"by_budget": by_budget, "collision_normal_error_deg": collision_normal_error_deg(scene, probe)}
