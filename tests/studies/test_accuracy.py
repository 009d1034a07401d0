"""Accuracy of the normalisers on the paper's phantoms (slow: tens of BO runs).

The replica's cells follow the paper's protocol at limits [-15, 15]: 5 seeds per cell, the tilted
phantom tilted by a seeded angle in [-10, 10] deg on the searched axis (0 on the other) so that
the true normal lies inside the limits. Target: the paper's level, mean <= 3.5 deg per cell.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from rusopt_mobo import SearchSpace
from sim.probes import get_probe
from sim.scenes import MeshScene, PlanarPhantom, RoughPhantom, TiltedPhantom
from studies.methods import get_method
from studies.normalization import run_normalization
from studies.runtime import configure_torch

SEEDS = range(5)
BUDGET = 30


def protocol_scene(surface: str, rotation: str, seed: int):
    if surface == "planar":
        return PlanarPhantom()
    if surface == "rough":
        return RoughPhantom(seed=seed)
    tilt = float(np.random.default_rng(1000 + seed).uniform(-10.0, 10.0))
    return TiltedPhantom(tilt_deg=(tilt, 0.0) if rotation == "in-plane" else (0.0, tilt))


def cell_errors(method_name: str, surface: str, rotation: str, probe_name: str) -> list[float]:
    configure_torch()
    space = SearchSpace(rotation=rotation, limits_deg=(-15.0, 15.0))
    probe = get_probe(probe_name)
    method = get_method(method_name, dim=space.dim, probe=probe, rotation=space.rotation)
    return [
        run_normalization(protocol_scene(surface, rotation, s), probe, space, method, budget=BUDGET, seed=s)["angular_error_deg"]
        for s in SEEDS
    ]


@pytest.mark.slow
@pytest.mark.parametrize("probe", ["linear", "convex"])
@pytest.mark.parametrize("rotation", ["in-plane", "out-plane"])
@pytest.mark.parametrize(
    "surface",
    [
        "planar",
        "tilted",
        pytest.param(
            "rough",
            marks=pytest.mark.xfail(
                strict=True,
                reason="eq. 6 literally: in a 1-D search the maximiser moves by f_perp/lambda rad, and the rough "
                "phantom's collision facet under the face (0.35-0.70 deg off the mean plane, the ground truth) leaves an "
                "unsearched force f_perp of up to 0.04 N: 0.03 N is 5.7 deg at lambda = 0.3 (README, 'The replica on the "
                "paper's protocol')",
            ),
        ),
    ],
)
def test_replica_reaches_the_papers_level(surface, rotation, probe):
    errors = cell_errors("paper", surface, rotation, probe)
    assert np.mean(errors) <= 3.5, errors


@pytest.mark.slow
@pytest.mark.parametrize("probe", ["linear", "convex"])
@pytest.mark.parametrize("surface", ["tilted", "rough"])
def test_default_method_in_2d_on_phantoms(surface, probe):
    configure_torch()
    space = SearchSpace(rotation="both", limits_deg=(-15.0, 15.0))
    p = get_probe(probe)
    method = get_method("best", dim=2, probe=p)
    errors = []
    for s in SEEDS:
        rng = np.random.default_rng(2000 + s)
        scene = TiltedPhantom(tilt_deg=tuple(rng.uniform(-10.0, 10.0, 2))) if surface == "tilted" else RoughPhantom(seed=s)
        errors.append(run_normalization(scene, p, space, method, budget=40, seed=s)["angular_error_deg"])
    assert np.mean(errors) <= 3.5, errors


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["sphere", "cylinder"])
def test_default_method_in_2d_on_curved_meshes(shape):
    """A flat probe on a convex mesh: the force stays nearly axial while the face is misaligned,
    so this checks the centre-of-pressure term."""
    configure_torch()
    if shape == "sphere":
        radius = 0.15
        mesh = trimesh.creation.icosphere(subdivisions=5, radius=radius)
    else:
        radius = 0.12
        mesh = trimesh.creation.cylinder(radius=radius, height=0.4, sections=256)
        mesh.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (1.0, 0.0, 0.0)))
    mesh.apply_translation((0.0, 0.0, -radius))
    space = SearchSpace(rotation="both", limits_deg=(-15.0, 15.0))
    probe = get_probe("linear")
    method = get_method("best", dim=2, probe=probe)
    errors = []
    for s in SEEDS:
        rng = np.random.default_rng(3000 + s)
        # A point whose normal is 3-9 deg off vertical, in a seeded direction.
        tilt, azimuth = math.radians(rng.uniform(3.0, 9.0)), rng.uniform(0.0, 2 * math.pi)
        x, y = radius * math.sin(tilt) * math.cos(azimuth), radius * math.sin(tilt) * math.sin(azimuth)
        if shape == "cylinder":
            x, y = radius * math.sin(tilt) * (1 if math.cos(azimuth) > 0 else -1), 0.05 * math.sin(azimuth)
        z = math.sqrt(radius**2 - x**2 - (y**2 if shape == "sphere" else 0.0)) - radius
        scene = MeshScene(mesh=mesh, point_m=(x, y, z))
        errors.append(run_normalization(scene, probe, space, method, budget=40, seed=s)["angular_error_deg"])
    assert np.mean(errors) <= 3.5, errors
