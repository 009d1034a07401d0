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


#: The keys each surface kind's entry needs besides ``kind``.
SURFACE_KEYS: dict[str, tuple[str, ...]] = {"planar": (), "tilted": ("tilt_deg",), "rough": ("seed",), "body": ("body", "region")}


def scene_for(surface: dict[str, Any] | str, friction: float) -> Scene:
    """The scene a run's ``surface`` entry describes (a bare kind for one without parameters).

    Raises:
        StudyConfigError: an unknown kind, or an entry without the keys its kind needs
            (:data:`SURFACE_KEYS`; a bare ``"tilted"`` raised ``KeyError: 'tilt_deg'``).
    """
    if isinstance(surface, str):
        surface = {"kind": surface}
    if not isinstance(surface, dict):
        raise StudyConfigError(f"a surface entry is a dict with 'kind' (one of {', '.join(SURFACE_KEYS)}), got {type(surface).__name__}")
    kind = surface.get("kind")
    missing = [k for k in SURFACE_KEYS.get(kind, ()) if k not in surface]
    if missing:
        raise StudyConfigError(f"surface {kind!r} needs {', '.join(repr(k) for k in missing)} in its entry, e.g. {_example(kind)}")
    tissue = TissueContact(friction=friction)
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
    raise StudyConfigError(f"unknown surface kind {kind!r}; allowed: {', '.join(SURFACE_KEYS)}")


def config_key(config: Any, key: str) -> Any:
    """``config[key]``, or a :class:`StudyConfigError` naming the missing key (not a ``KeyError``)."""
    if not isinstance(config, dict) or key not in config:
        have = sorted(config) if isinstance(config, dict) else type(config).__name__
        raise StudyConfigError(f"the configuration needs {key!r}; it has {have}")
    return config[key]


def _example(kind: str) -> str:
    return {"tilted": "{'kind': 'tilted', 'tilt_deg': [10, 0]}", "rough": "{'kind': 'rough', 'seed': 0}", "body": "{'kind': 'body', 'body': 'H0', 'region': 'suprapubic'}"}[kind]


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
