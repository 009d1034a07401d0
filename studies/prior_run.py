"""One run of the priors study from its configuration (a worker's entry point).

:func:`run_prior_config` is module-level and takes only the JSON configuration of
:func:`studies.prior_protocol.run_config`, so any executor (serial, processes, Ray) can ship it.
It builds the scene, draws the demonstrations (or takes the file's), fits the prior, runs the
default method with or without piBO, and returns a compact JSON result: the final angular error,
the method's recommendation after every fit (the convergence curve) and where the prior pointed.
"""

from __future__ import annotations

import json
from functools import lru_cache
from typing import Any

import trimesh

from rusopt_mobo import Demonstration, PriorGuidance, SearchSpace, fit_prior, select_demonstrations
from rusopt_mobo.errors import RusoptError
from sim.errors import SimError
from sim.probes import get_probe
from sim.scenes import MeshScene, Scene
from sim.tissue import TissueContact
from studies.experts import MisleadingExpert, SimulatedExpert
from studies.methods import get_method
from studies.normalization import angular_error_deg, run_normalization
from studies.paper_run import scene_for as paper_scene_for


@lru_cache(maxsize=4)
def _sphere(radius_m: float) -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=5, radius=radius_m)
    mesh.apply_translation((0.0, 0.0, -radius_m))
    return mesh


def scene_for(surface: dict[str, Any], friction: float) -> Scene:
    """The scene a run's ``surface`` entry describes (the paper's kinds, plus ``sphere``)."""
    if surface.get("kind") == "sphere":
        mesh = _sphere(float(surface["radius_m"])).copy()
        return MeshScene(mesh=mesh, point_m=tuple(surface["point_m"]), tissue=TissueContact(friction=friction))
    return paper_scene_for(surface, friction)


def demonstrations_for(config: dict[str, Any], scene: Scene, space: SearchSpace) -> list[Demonstration]:
    """The demonstrations of a run's ``demonstrator`` entry (simulated, or the file's for this scene)."""
    spec = config["demonstrator"]
    seed = int(config["seed"])
    if spec["type"] == "expert":
        expert = SimulatedExpert(bias_deg=tuple(spec["bias_deg"]), spread_deg=float(spec["spread_deg"]))
        return expert.demonstrate(scene, space, int(spec["n"]), seed=10_000 + seed)
    if spec["type"] == "misleading":
        expert = MisleadingExpert(offset_deg=float(spec["offset_deg"]), spread_deg=float(spec["spread_deg"]))
        return expert.demonstrate(scene, space, int(spec["n"]), seed=20_000 + seed)
    if spec["type"] == "file":
        demos = [Demonstration(**d) for d in spec["demonstrations"]]
        return select_demonstrations(demos, scene=scene.name)
    raise ValueError(f"unknown demonstrator type {spec['type']!r}")


def prior_for(config: dict[str, Any], scene: Scene, space: SearchSpace) -> tuple[PriorGuidance | None, dict[str, Any] | None]:
    """A run's piBO guidance and what is recorded of its prior, or ``(None, None)`` without one.

    Raises:
        DemonstrationError: the demonstrations cannot make a prior (none for the scene, every
            quality 0).
    """
    if config["prior"] is None:
        return None, None
    p = config["prior"]
    demos = demonstrations_for(config, scene, space)
    options = {"uniform_weight": float(p["uniform_weight"])}
    options["min_sd_deg" if p["kind"] == "gaussian" else "min_bandwidth_deg"] = float(p["min_sd_deg"])
    prior = fit_prior(demos, space, p["kind"], **options)
    guidance = PriorGuidance(prior, beta=float(p["beta"]), init_fraction=float(p["init_fraction"]))
    mean = space.angles_deg(prior.mean_deg)
    info = {
        "mean_deg": {k: round(v, 6) for k, v in mean.items()},
        "mean_error_deg": round(angular_error_deg(scene, mean["in_plane"], mean["out_plane"]), 6),
        "demonstrations": len(demos),
    }
    return guidance, info


def check_plan(configs: list[dict[str, Any]]) -> None:
    """Build every distinct scene of a study plan, and every prior of a demonstrations file,
    before any run: a bad body or region, or demonstrations that make no prior, fail here, in
    one line, instead of in every run of a condition (which then drops out of the tables).

    Raises:
        SimError, RusoptError: prefixed with the surface.
    """
    scenes: dict[str, Scene] = {}
    for config in configs:
        label = json.dumps(config["surface"], sort_keys=True)
        try:
            if label not in scenes:
                scenes[label] = scene_for(config["surface"], float(config["friction"]))
            if config["prior"] is not None and config["demonstrator"]["type"] == "file":
                prior_for(config, scenes[label], SearchSpace(config["rotation"], tuple(config["limits_deg"])))
        except (SimError, RusoptError) as exc:
            raise type(exc)(f"surface {_surface_name(config['surface'])}: {exc}") from None


def _surface_name(surface: dict[str, Any]) -> str:
    if surface.get("kind") == "body":
        return f"body:{surface['body']}:{surface['region']}"
    return str(surface.get("kind"))


def run_prior_config(config: dict[str, Any]) -> dict[str, Any]:
    """Run one configuration of the priors study.

    Args:
        config: a configuration from :func:`studies.prior_protocol.run_config`.

    Returns:
        ``angular_error_deg`` (final, degrees), ``recommendations`` (the method's recommended pose
        and its angular error after each fit), ``evaluations``, ``failed_evaluations``,
        ``initial_errors_deg`` (angular error of each initial-design pose), ``prior`` (``None``, or
        the fitted prior's mean pose and its angular error), ``error_floor_deg`` (the smallest error
        any pose of the searched space has: above 0 when a 1-D search leaves a tilt on the other
        axis) and ``wall_s``.
    """
    space = SearchSpace(config["rotation"], tuple(config["limits_deg"]))
    probe = get_probe(config["probe"])
    scene = scene_for(config["surface"], float(config["friction"]))
    method = get_method(config["method"], dim=space.dim, probe=probe, rotation=space.rotation)
    guidance, prior_info = prior_for(config, scene, space)
    record = run_normalization(
        scene,
        probe,
        space,
        method,
        budget=int(config["budget"]),
        seed=int(config["seed"]),
        track_recommendations=True,
        prior=guidance,
    )
    n_init = method.n_init
    return {
        "angular_error_deg": record["angular_error_deg"],
        "evaluations": record["evaluations"],
        "failed_evaluations": record["failed_evaluations"],
        "n_init": n_init,
        "recommendations": [
            {"evaluations": r["evaluations"], "angular_error_deg": r["angular_error_deg"]} for r in record["recommendations"]
        ],
        "initial_errors_deg": [h["angular_error_deg"] for h in record["history"][:n_init]],
        "prior": prior_info,
        "error_floor_deg": record["error_floor_deg"],
        "wall_s": record["wall_s"],
    }


def error_by_evaluation(result: dict[str, Any], budget: int) -> list[float | None]:
    """The recommended pose's angular error after ``k = 1 .. budget`` readings, degrees.

    ``None`` before the first fit (the initial design); after a fit the value holds until the
    next one (a failed reading adds an evaluation without a new recommendation).
    """
    by_n = {int(r["evaluations"]): float(r["angular_error_deg"]) for r in result["recommendations"]}
    out: list[float | None] = []
    current = None
    for k in range(1, budget + 1):
        current = by_n.get(k, current)
        out.append(current)
    return out


def evaluations_to(errors: list[float | None], tol_deg: float) -> int | None:
    """The first ``k`` (readings) at which the recommendation is within ``tol_deg``, else ``None``."""
    return next((k for k, e in enumerate(errors, start=1) if e is not None and e <= tol_deg), None)
