"""Shared pieces of the sim tests: the named bodies (generated or read from the cache once) and
Coulomb's law checked against a reading."""

from __future__ import annotations

import math

import numpy as np
import pytest


def friction_against_slip(force_on_tissue_world: np.ndarray, r_probe: np.ndarray, normal: np.ndarray) -> tuple[float, float]:
    """How a settled force obeys Coulomb for a probe that slid in along its axis.

    Returns:
        ``(angle_deg, ratio)``: the angle between the force's tangential part and the slip (the
        probe axis's tangential projection), and the tangential over the normal part's size.
    """
    normal_part = (force_on_tissue_world @ normal) * normal
    tangential = force_on_tissue_world - normal_part
    slip = r_probe[:, 2] - (r_probe[:, 2] @ normal) * normal
    cos = tangential @ slip / (np.linalg.norm(tangential) * np.linalg.norm(slip))
    return math.degrees(math.acos(min(cos, 1.0))), float(np.linalg.norm(tangential) / np.linalg.norm(normal_part))


@pytest.fixture
def coulomb():
    """:func:`friction_against_slip`, for the tests (conftest modules are not importable here)."""
    return friction_against_slip


def _plate_with_a_step(step_x_m: float = 0.035, step_m: float = 0.01):
    """A flat plate (top at z = 0) with a block ``step_m`` high beyond ``x = step_x_m``: concave
    skin a fixed 45 mm patch bridges and a 40 mm face does not reach."""
    import trimesh

    plate = trimesh.creation.box(extents=(0.2, 0.2, 0.02))
    plate.apply_translation((0.0, 0.0, -0.01))
    block = trimesh.creation.box(extents=(0.1 - step_x_m, 0.2, step_m))
    block.apply_translation(((0.1 + step_x_m) / 2, 0.0, step_m / 2))
    return trimesh.util.concatenate([plate, block])


@pytest.fixture
def plate_with_a_step():
    """:func:`_plate_with_a_step`, for the scene and footprint tests."""
    return _plate_with_a_step


@pytest.fixture(scope="session")
def bodies():
    """``{"H0": Body, "H1": Body, "H2": Body}`` from the on-disk cache (generated on first use)."""
    pytest.importorskip("anny")
    from sim.bodies import load_body
    from sim.phenotypes import NAMED_BODIES

    return {name: load_body(name) for name in NAMED_BODIES}
