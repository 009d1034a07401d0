"""One run of the paper's protocol, from its configuration (a worker's entry point).

:func:`run_paper_config` is module-level and takes only the JSON configuration of
:func:`studies.paper_protocol.run_config`, so any executor can ship it to a worker process or a
Ray node. It returns a compact JSON result (the store keeps it): the angular error, the readings,
the returned pose, and the GP's recommendation after each fit (for convergence curves and
Table III's "sampled points").
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from rusopt_mobo import SearchSpace
from sim.control import ControlConfig
from sim.probes import get_probe
from sim.scenes import PlanarPhantom, RoughPhantom, Scene, TiltedPhantom
from sim.tissue import TissueContact
from studies.errors import StudyConfigError
from studies.methods import get_method
from studies.normalization import run_normalization


def scene_for(surface: dict[str, Any], friction: float) -> Scene:
    """The scene a run's ``surface`` entry describes."""
    tissue = TissueContact(friction=friction)
    kind = surface.get("kind")
    if kind == "planar":
        return PlanarPhantom(tissue=tissue)
    if kind == "tilted":
        return TiltedPhantom(tissue=tissue, tilt_deg=tuple(surface["tilt_deg"]))
    if kind == "rough":
        return RoughPhantom(tissue=tissue, seed=int(surface["seed"]))
    if kind == "body":
        try:
            from sim.bodies import body_scene
        except ImportError as exc:
            raise StudyConfigError(f"body scenes need sim.bodies and anny: {exc}") from None
        return body_scene(surface["body"], region=surface["region"], tissue=tissue, align=surface.get("align"))
    raise StudyConfigError(f"unknown surface kind {kind!r}; allowed: planar, tilted, rough, body")


def run_paper_config(config: dict[str, Any], plot_path: str | None = None) -> dict[str, Any]:
    """Run one configuration of the paper's protocol.

    Args:
        config: a configuration from :func:`studies.paper_protocol.run_config`.
        plot_path: also write the run's GP posterior/acquisition picture there.

    Returns:
        ``angular_error_deg``, ``evaluations``, ``failed_evaluations``, ``best_angles_deg``,
        ``true_normal``, ``estimated_normal``, ``forces_at_best_n``, ``stopped``,
        ``recommendations`` and ``wall_s``.
    """
    m = config["method"]
    probe = get_probe(config["probe"])
    method = get_method(
        m["name"], dim=1, lam=m["lambda"], epsilon=m["epsilon"], xi=m["xi"], probe=probe, recommend=m["recommend"],
        rotation=config["rotation"],
    )
    if method.n_init != config["n_init"]:
        method = replace(method, n_init=int(config["n_init"]))
    record = run_normalization(
        scene_for(config["surface"], config["friction"]),
        probe,
        SearchSpace(config["rotation"], tuple(config["limits_deg"])),
        method,
        budget=int(config["budget"]),
        seed=int(config["seed"]),
        control=ControlConfig(force_n=float(config["force_n"])),
        track_recommendations=True,
        plot_path=plot_path,
    )
    keys = (
        "angular_error_deg",
        "evaluations",
        "failed_evaluations",
        "best_angles_deg",
        "true_normal",
        "estimated_normal",
        "forces_at_best_n",
        "stopped",
        "recommendations",
        "wall_s",
    )
    return {k: record[k] for k in keys}
