"""studies.force_model: the sinusoid zero crossing and the force-direction normal, against exact data;
the simulator's force normals on the friction circle."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from rusopt_mobo import FORCE_NORMAL_KEY, SearchSpace, get_force_objective
from sim.control import ControlConfig
from sim.frames import R_NOMINAL, probe_rotation
from sim.probes import get_probe
from sim.sensing import NoiseModel
from sim.simulator import ProbeSimulator
from studies.force_objective import SimulatedForceObjective
from studies.paper_run import scene_for
from studies.errors import StudyConfigError
from studies.force_model import normal_from_force_deg, sinusoid_zero_crossing_deg


@pytest.mark.parametrize("theta0", [-12.0, -3.5, 0.0, 4.25, 11.0])
def test_zero_crossing_of_an_exact_sinusoid(theta0: float) -> None:
    angles = np.linspace(-15, 15, 7)
    lateral = 5.0 * np.sin(np.radians(angles - theta0))
    assert sinusoid_zero_crossing_deg(angles, lateral) == pytest.approx(theta0, abs=1e-9)


def test_zero_crossing_is_independent_of_the_sign_of_the_force() -> None:
    angles = np.linspace(-10, 10, 5)
    lateral = -2.0 * np.sin(np.radians(angles - 3.0))
    assert sinusoid_zero_crossing_deg(angles, lateral) == pytest.approx(3.0, abs=1e-9)


def test_zero_crossing_averages_noise() -> None:
    rng = np.random.default_rng(0)
    angles = np.linspace(-15, 15, 31)
    lateral = 5.0 * np.sin(np.radians(angles - 2.0)) + rng.normal(0, 0.01, angles.size)
    assert sinusoid_zero_crossing_deg(angles, lateral) == pytest.approx(2.0, abs=0.05)


@pytest.mark.parametrize("angles, forces", [([1.0], [0.1]), ([1.0, 2.0], [0.1]), ([1.0, float("nan")], [0.1, 0.2])])
def test_zero_crossing_refuses_bad_input(angles, forces) -> None:
    with pytest.raises(StudyConfigError):
        sinusoid_zero_crossing_deg(np.array(angles), np.array(forces))


@pytest.mark.parametrize("pose", [(0.0, 0.0), (5.0, -3.0), (-8.0, 6.0)])
def test_normal_from_an_axial_force_is_the_pose_itself(pose) -> None:
    ip, op = normal_from_force_deg(np.array([0.0, 0.0, 5.0]), *pose, R_NOMINAL)
    assert (ip, op) == pytest.approx(pose, abs=1e-9)


def test_normal_from_a_leaning_force_turns_the_probe_onto_it() -> None:
    # The normal pose (7, -4): the force read at (0, 0) is that axis seen in the probe frame.
    axis = probe_rotation(7.0, -4.0, R_NOMINAL)[:, 2]
    force_probe = probe_rotation(0.0, 0.0, R_NOMINAL).T @ (5.0 * axis)
    assert normal_from_force_deg(force_probe, 0.0, 0.0, R_NOMINAL) == pytest.approx((7.0, -4.0), abs=1e-9)


def test_normal_from_force_refuses_a_pulling_force() -> None:
    with pytest.raises(StudyConfigError, match=r"presses along the probe axis \(f_z > 0\); got f_z = -1 N"):
        normal_from_force_deg(np.array([0.1, 0.0, -1.0]), 0.0, 0.0, R_NOMINAL)
    with pytest.raises(StudyConfigError, match="finite 3-vector"):
        normal_from_force_deg(np.array([0.1, np.nan, 1.0]), 0.0, 0.0, R_NOMINAL)
    assert math.isfinite(normal_from_force_deg(np.array([0.1, 0.0, 1.0]), 0.0, 0.0, R_NOMINAL)[0])


def _force_normals(friction: float, poses) -> list[tuple[float, float]]:
    """Noiseless force normals of the linear probe on the flat phantom (true normal (0, 0))."""
    scene = scene_for({"kind": "planar"}, friction)
    space = SearchSpace("both", (-15.0, 15.0))
    noiseless = NoiseModel(force_sd_n=0.0, torque_sd_nm=0.0)
    with ProbeSimulator(scene, get_probe("linear"), ControlConfig(force_n=5.0), noiseless, seed=0) as sim:
        objective = SimulatedForceObjective(sim, space, get_force_objective("lateral-ratio"))
        return [tuple(objective(torch.tensor(p, dtype=torch.double))[1][FORCE_NORMAL_KEY]) for p in poses]


def test_force_normals_lie_on_the_friction_circle_on_the_side_of_the_tilt() -> None:
    # Coulomb friction: pressed along a tilted axis the face slips down-tilt as it settles, so
    # the force leans atan(mu) off the normal towards the tilt, whatever the tilt's size.
    poses = [(-6.0, 0.0), (-2.0, 0.0), (1.0, 0.0), (4.0, 0.0), (0.0, 3.0), (0.0, -5.0), (3.0, 3.0)]
    for mu in (0.05, 0.1):
        radius = math.degrees(math.atan(mu))
        for pose, normal in zip(poses, _force_normals(mu, poses)):
            assert math.hypot(*normal) == pytest.approx(radius, abs=0.1 * radius)
            assert np.dot(normal, pose) > 0  # on the side the probe is tilted to
