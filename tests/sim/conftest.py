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


@pytest.fixture(scope="session")
def bodies():
    """``{"H0": Body, "H1": Body, "H2": Body}`` from the on-disk cache (generated on first use)."""
    pytest.importorskip("anny")
    from sim.bodies import load_body
    from sim.phenotypes import NAMED_BODIES

    return {name: load_body(name) for name in NAMED_BODIES}
