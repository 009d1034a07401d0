"""The priors study's protocol: its settings, its surfaces and one JSON configuration per run.

Three conditions at equal budgets, on every surface and seed (``studies.priors``):

* ``none`` — the default method (``best``: the centre-of-pressure wrench objective, LogEI, the
  centre of the readings' friction circle returned) with its scrambled Sobol' initial design;
* ``expert`` — the same, guided by a prior fitted from a :class:`~studies.experts.SimulatedExpert`'s
  demonstrations (or from a demonstrations file): a prior-informed initial design and LogEI
  weighted by the prior with exponent ``beta / n`` in log space (piBO);
* ``misleading`` — the same, with a prior fitted from a
  :class:`~studies.experts.MisleadingExpert`'s tight, wrong cluster.

Every condition sees the same scene, the same seed (sensor noise, BO) and the same budget; the
prior conditions differ from ``none`` only by the prior. Surfaces: the planar phantom, the tilted
phantom tilted by a seeded angle in [-10, 10] deg on each axis (the true normal inside the
limits), the rough phantom (seeded height field), a sphere mesh of radius 150 mm at a point whose
normal is 3-9 deg off vertical in a seeded direction, and, where ``sim.bodies`` is available, a body
region. Demonstrations are drawn with a seed derived from the run's seed, per scene.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from rusopt_mobo import Demonstration

PROTOCOL_VERSION = "11"  # 2: best returns the friction circle's centre. 3: the 2-D acquisition maximiser refines to 2e-3 of the range. 4: no curvature along a face axis whose centres of pressure do not spread. 5: best clips the circle's centre into the centre-of-pressure bracket. 6: the simulator holds the tangential position by a stiff position loop (friction along the slip). 7: a mesh's ray-cast truth on an edge or vertex is the mean of the triangles there (the bodies' midline seam). 8: meshes and bodies collide by the hull of the skin under the probe's footprint, rebuilt at each pose (sim/footprint.py). 9: the footprint hull's points and vertices in a sorted order (a mesh file's face order no longer changes a reading). 10: the tangential position loop carries the weight it moves (a sticking contact no longer keeps part of the carriage's weight as friction). 11: the acquisition's variance floors in the outcome's standardised units (rusopt_mobo.variance_floors; session 33)
CONDITIONS: tuple[str, ...] = ("none", "expert", "misleading")
SURFACES: tuple[str, ...] = ("planar", "tilted", "rough", "sphere")
SPHERE_RADIUS_M = 0.15


@dataclass(frozen=True)
class Settings:
    """Everything a priors study run depends on besides its surface, seed and condition.

    Attributes:
        budget: force readings per run (equal for every condition).
        rotation: ``both`` (the joint 2-D search) or one axis.
        limits_deg: search limits, degrees.
        probe: probe name.
        method: normalisation method (``best``).
        prior_kind: ``gaussian`` or ``kde``.
        beta: piBO's prior confidence (exponent ``beta / n`` after ``n`` readings).
        init_fraction: share of the initial design drawn from the prior.
        min_sd_deg: floor on the fitted prior's standard deviation (Gaussian) or bandwidth (KDE).
        uniform_weight: the prior's defensive uniform share.
        n_demonstrations: demonstrations per run.
        expert_bias_deg, expert_spread_deg: the simulated expert.
        misleading_offset_deg, misleading_spread_deg: the misleading expert.
        friction: probe-skin friction coefficient.
    """

    budget: int = 40
    rotation: str = "both"
    limits_deg: tuple[float, float] = (-15.0, 15.0)
    probe: str = "linear"
    method: str = "best"
    prior_kind: str = "gaussian"
    beta: float = 10.0
    init_fraction: float = 1.0
    min_sd_deg: float = 1.0
    uniform_weight: float = 0.05
    n_demonstrations: int = 8
    expert_bias_deg: tuple[float, float] = (1.0, -1.0)
    expert_spread_deg: float = 2.0
    misleading_offset_deg: float = 10.0
    misleading_spread_deg: float = 0.5
    friction: float = 0.05
    demonstrations: tuple[Demonstration, ...] | None = field(default=None, compare=True)


def surface_config(surface: str, seed: int) -> dict[str, Any]:
    """The JSON description of ``surface`` for run ``seed`` (seeded tilts, heights, points)."""
    if surface == "planar":
        return {"kind": "planar"}
    if surface == "tilted":
        tilt = np.random.default_rng(1000 + seed).uniform(-10.0, 10.0, size=2)
        return {"kind": "tilted", "tilt_deg": [round(float(t), 6) for t in tilt]}
    if surface == "rough":
        return {"kind": "rough", "seed": int(seed)}
    if surface == "sphere":
        rng = np.random.default_rng(3000 + seed)
        tilt, azimuth = math.radians(rng.uniform(3.0, 9.0)), rng.uniform(0.0, 2 * math.pi)
        r = SPHERE_RADIUS_M
        x, y = r * math.sin(tilt) * math.cos(azimuth), r * math.sin(tilt) * math.sin(azimuth)
        z = math.sqrt(r**2 - x**2 - y**2) - r
        return {"kind": "sphere", "radius_m": r, "point_m": [round(v, 9) for v in (x, y, z)]}
    if surface.startswith("body:"):
        _, name, region = (surface.split(":") + [""])[:3]
        return {"kind": "body", "body": name, "region": region or "suprapubic"}
    raise ValueError(f"unknown surface {surface!r}")


def run_config(settings: Settings, surface: str, seed: int, condition: str) -> dict[str, Any]:
    """The configuration of one run: JSON, complete (its key in the store), executor-shippable."""
    demonstrator: dict[str, Any] | None
    if condition == "none":
        demonstrator = None
    elif condition == "expert" and settings.demonstrations is not None:
        demonstrator = {"type": "file", "demonstrations": [asdict(d) for d in settings.demonstrations]}
    elif condition == "expert":
        demonstrator = {
            "type": "expert",
            "bias_deg": list(settings.expert_bias_deg),
            "spread_deg": settings.expert_spread_deg,
            "n": settings.n_demonstrations,
        }
    elif condition == "misleading":
        demonstrator = {
            "type": "misleading",
            "offset_deg": settings.misleading_offset_deg,
            "spread_deg": settings.misleading_spread_deg,
            "n": settings.n_demonstrations,
        }
    else:
        raise ValueError(f"unknown condition {condition!r}; allowed: {', '.join(CONDITIONS)}")
    prior = None
    if demonstrator is not None:
        prior = {
            "kind": settings.prior_kind,
            "beta": settings.beta,
            "init_fraction": settings.init_fraction,
            "min_sd_deg": settings.min_sd_deg,
            "uniform_weight": settings.uniform_weight,
        }
    return {
        "protocol_version": PROTOCOL_VERSION,
        "condition": condition,
        "surface_name": surface,
        "surface": surface_config(surface, seed),
        "seed": int(seed),
        "budget": settings.budget,
        "rotation": settings.rotation,
        "limits_deg": list(settings.limits_deg),
        "probe": settings.probe,
        "method": settings.method,
        "friction": settings.friction,
        "demonstrator": demonstrator,
        "prior": prior,
    }


def study_plan(settings: Settings, surfaces: list[str], seeds: list[int]) -> list[dict[str, Any]]:
    """Every run of the study: surfaces x seeds x conditions."""
    return [run_config(settings, s, seed, c) for s in surfaces for seed in seeds for c in CONDITIONS]
