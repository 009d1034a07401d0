"""The accuracy checks of the foundation issue: which scenes, seeds and budgets they run.

Three protocols, each a cell of seeded BO runs whose mean angular error is held to the paper's
level (3.5 deg) by ``tests/studies/test_accuracy.py`` and printed by
``python benchmarks/accuracy_cells.py``:

* :func:`cell_errors`: the paper's 1-D protocol at limits [-15, 15], budget 30, 5 seeds: the
  planar phantom, the tilted phantom tilted by a seeded angle in [-10, 10] deg on the searched
  axis (0 on the other, so the true normal lies inside the limits) and the rough phantom with
  the run's seed as its surface seed.
* :func:`phantom_2d_errors`: the default method in 2-D (``--rotation both``), budget 40, on a
  phantom tilted by a seeded angle in [-10, 10] deg on both axes, or on the rough phantom.
* :func:`curved_mesh_errors`: the default method in 2-D, budget 40, linear probe, on a sphere
  (radius 150 mm) or a cylinder (radius 120 mm), at a point whose normal is 3-9 deg off
  vertical in a seeded direction.
"""

from __future__ import annotations

import math
from typing import Callable, Iterable

import numpy as np
import trimesh

from rusopt_mobo import SearchSpace
from sim.probes import get_probe
from sim.scenes import MeshScene, PlanarPhantom, RoughPhantom, Scene, TiltedPhantom
from studies.methods import get_method
from studies.normalization import run_normalization
from studies.runtime import configure_torch

#: The seeds of every cell.
SEEDS = range(5)
#: Readings per run in the paper's 1-D protocol.
BUDGET = 30
#: Readings per run in the 2-D checks.
BUDGET_2D = 40
#: The paper's level, mean angular error per cell, degrees.
TARGET_DEG = 3.5
SURFACES = ("planar", "tilted", "rough")
SURFACES_2D = ("tilted", "rough")
#: The curved meshes' radii, metres.
SHAPE_RADIUS_M = {"sphere": 0.15, "cylinder": 0.12}
SHAPES = tuple(SHAPE_RADIUS_M)


def protocol_scene(surface: str, rotation: str, seed: int) -> Scene:
    """The scene of run ``seed`` in the paper's 1-D protocol (``surface`` in :data:`SURFACES`)."""
    if surface == "planar":
        return PlanarPhantom()
    if surface == "rough":
        return RoughPhantom(seed=seed)
    if surface != "tilted":
        raise ValueError(f"unknown surface {surface!r}; expected one of {SURFACES}")
    tilt = float(np.random.default_rng(1000 + seed).uniform(-10.0, 10.0))
    return TiltedPhantom(tilt_deg=(tilt, 0.0) if rotation == "in-plane" else (0.0, tilt))


def phantom_2d_scene(surface: str, seed: int) -> Scene:
    """The scene of run ``seed`` in the 2-D phantom check (``surface`` in :data:`SURFACES_2D`)."""
    if surface == "rough":
        return RoughPhantom(seed=seed)
    if surface != "tilted":
        raise ValueError(f"unknown surface {surface!r}; expected one of {SURFACES_2D}")
    rng = np.random.default_rng(2000 + seed)
    return TiltedPhantom(tilt_deg=tuple(float(t) for t in rng.uniform(-10.0, 10.0, 2)))


def curved_mesh(shape: str) -> tuple[trimesh.Trimesh, float]:
    """The convex mesh of the 2-D mesh check and its radius (m), its top at ``z = 0``."""
    radius = _radius(shape)
    if shape == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=5, radius=radius)
    else:
        mesh = trimesh.creation.cylinder(radius=radius, height=0.4, sections=256)
        mesh.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (1.0, 0.0, 0.0)))
    mesh.apply_translation((0.0, 0.0, -radius))
    return mesh, radius


def _radius(shape: str) -> float:
    if shape not in SHAPE_RADIUS_M:
        raise ValueError(f"unknown shape {shape!r}; expected one of {SHAPES}")
    return SHAPE_RADIUS_M[shape]


def curved_mesh_scene(shape: str, seed: int, mesh: trimesh.Trimesh | None = None) -> MeshScene:
    """Run ``seed``'s scene on :func:`curved_mesh`: a point whose normal is 3-9 deg off vertical,
    in a seeded direction (on the cylinder, tilted across its axis and moved along it); ``mesh``
    is :func:`curved_mesh`'s, built here if not given."""
    radius = _radius(shape)
    rng = np.random.default_rng(3000 + seed)
    tilt, azimuth = math.radians(rng.uniform(3.0, 9.0)), rng.uniform(0.0, 2 * math.pi)
    x, y = radius * math.sin(tilt) * math.cos(azimuth), radius * math.sin(tilt) * math.sin(azimuth)
    if shape == "cylinder":
        x, y = radius * math.sin(tilt) * (1 if math.cos(azimuth) > 0 else -1), 0.05 * math.sin(azimuth)
    z = math.sqrt(radius**2 - x**2 - (y**2 if shape == "sphere" else 0.0)) - radius
    return MeshScene(mesh=curved_mesh(shape)[0] if mesh is None else mesh, point_m=(x, y, z))


def _errors(scenes: Iterable[tuple[int, Callable[[], Scene]]], probe_name: str, space: SearchSpace, method_name: str, budget: int, on_run: Callable[[], None] | None) -> list[float]:
    configure_torch()
    probe = get_probe(probe_name)
    method = get_method(method_name, dim=space.dim, probe=probe, rotation=space.rotation)
    errors = []
    for seed, make_scene in scenes:
        errors.append(run_normalization(make_scene(), probe, space, method, budget=budget, seed=seed)["angular_error_deg"])
        if on_run is not None:
            on_run()
    return errors


def cell_errors(
    method_name: str, surface: str, rotation: str, probe_name: str, seeds: Iterable[int] = SEEDS, on_run: Callable[[], None] | None = None, budget: int = BUDGET
) -> list[float]:
    """Angular errors (deg) of one cell of the paper's 1-D protocol, one per seed.

    Args:
        method_name: ``"paper"`` (the replica) or ``"best"``.
        surface: one of :data:`SURFACES`.
        rotation: ``"in-plane"`` or ``"out-plane"``.
        probe_name: ``"linear"`` or ``"convex"``.
        seeds: the runs' seeds (also the rough phantom's surface seed).
        on_run: called after each run (a progress bar's update).
        budget: readings per run (default :data:`BUDGET`, the protocol's; another budget is a
            measurement beside the protocol, not the check).
    """
    space = SearchSpace(rotation=rotation, limits_deg=(-15.0, 15.0))
    scenes = [(s, lambda s=s: protocol_scene(surface, rotation, s)) for s in seeds]
    return _errors(scenes, probe_name, space, method_name, budget, on_run)


def phantom_2d_errors(
    surface: str, probe_name: str, seeds: Iterable[int] = SEEDS, method_name: str = "best", on_run: Callable[[], None] | None = None, budget: int = BUDGET_2D
) -> list[float]:
    """Angular errors (deg) of a 2-D search of ``budget`` readings on :func:`phantom_2d_scene`, one per seed."""
    space = SearchSpace(rotation="both", limits_deg=(-15.0, 15.0))
    scenes = [(s, lambda s=s: phantom_2d_scene(surface, s)) for s in seeds]
    return _errors(scenes, probe_name, space, method_name, budget, on_run)


def curved_mesh_errors(
    shape: str, seeds: Iterable[int] = SEEDS, method_name: str = "best", on_run: Callable[[], None] | None = None, budget: int = BUDGET_2D
) -> list[float]:
    """Angular errors (deg) of a 2-D linear-probe search of ``budget`` readings on :func:`curved_mesh_scene`, one per seed."""
    mesh, _ = curved_mesh(shape)
    space = SearchSpace(rotation="both", limits_deg=(-15.0, 15.0))
    scenes = [(s, lambda s=s: curved_mesh_scene(shape, s, mesh)) for s in seeds]
    return _errors(scenes, "linear", space, method_name, budget, on_run)
