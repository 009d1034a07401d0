"""The simulated force objective's readings: where the face bears, on the side rusopt_mobo assumes."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from rusopt_mobo import PRESSURE_CENTRE_KEY, PRESSURE_CENTRE_SD_KEY, SearchSpace, lateral_ratio_objective
from rusopt_mobo.objectives import centre_of_pressure_m
from rusopt_mobo.pressure_bracket import BEARING_SIGN, FACE_AXIS, MIN_EDGE_REACH_MM
from sim.probes import get_probe
from sim.scenes import TiltedPhantom
from sim.sensing import NOISELESS, NoiseModel, Wrench
from sim.simulator import ProbeSimulator
from studies.force_objective import SimulatedForceObjective, centre_of_pressure_sd_mm, tip_torque_nm

TILT = (6.0, -4.0)  # the phantom's normal, probe angles (in-plane, out-plane), degrees


@pytest.fixture(scope="module")
def offsets_mm() -> dict[tuple[str, float], float]:
    """The centre-of-pressure offset along each angle's face axis, 3 and 8 deg either side of the normal."""
    out = {}
    space = SearchSpace("both", (-15.0, 15.0))
    with ProbeSimulator(TiltedPhantom(tilt_deg=TILT), get_probe("linear"), seed=0) as sim:
        objective = SimulatedForceObjective(sim, space, lateral_ratio_objective)
        for name in ("in_plane", "out_plane"):
            for step in (-8.0, -3.0, 3.0, 8.0):
                x = list(TILT)
                x[FACE_AXIS[name]] += step
                _, info = objective(torch.tensor(x, dtype=torch.double))
                out[(name, step)] = info[PRESSURE_CENTRE_KEY][FACE_AXIS[name]]
    return out


@pytest.mark.parametrize("name", ["in_plane", "out_plane"])
def test_past_the_normal_the_face_bears_on_the_side_of_bearing_sign(offsets_mm, name) -> None:
    # The sign pressure_bracket reads each reading by, measured on the simulator: on a tilted
    # phantom it flips where the probe passes the phantom's normal, not at 0, on both face axes.
    for step in (3.0, 8.0):
        past, short = offsets_mm[(name, step)], offsets_mm[(name, -step)]
        assert BEARING_SIGN[name] * past > 0 > BEARING_SIGN[name] * short
    # Further off the linear face bears on an edge (about 19 mm along its array, 4-5 mm across
    # it; 3 deg across, the compliant tissue still carries the whole 10 mm width): past the reach
    # a face axis needs to bracket.
    assert min(abs(offsets_mm[(name, 8.0)]), abs(offsets_mm[(name, -8.0)])) >= MIN_EDGE_REACH_MM


@pytest.mark.parametrize("offset_mm", [(0.0, 0.0), (15.0, -4.0)])
def test_the_centre_of_pressure_sd_is_the_sensor_noise_propagated(offset_mm) -> None:
    # Monte Carlo through the sensor model and the tip transform, against the first-order formula.
    probe = get_probe("linear")
    noise = NoiseModel(force_sd_n=0.1, torque_sd_nm=0.005)
    force = np.array([0.3, -0.2, 5.0])
    tip_moment = np.array([offset_mm[1] * 1e-3 * force[2], -offset_mm[0] * 1e-3 * force[2], 0.0])  # m = r x f, r in the face
    r = np.array([0.0, 0.0, probe.sensor_offset_m])
    true = Wrench(force_n=force, torque_nm=tip_moment + np.cross(r, force))  # what the wrist reads
    rng = np.random.default_rng(0)
    centres = []
    for _ in range(20000):
        noisy = noise.apply(true, rng)
        reading = SimpleNamespace(force_n=noisy.force_n, torque_nm=noisy.torque_nm)  # the fields tip_torque_nm reads
        w = torch.as_tensor(np.r_[reading.force_n, tip_torque_nm(reading, probe)], dtype=torch.double)
        centres.append(1e3 * centre_of_pressure_m(w).numpy())
    centres = np.array(centres)
    assert centres.mean(axis=0) == pytest.approx(offset_mm, abs=0.05)
    wrench = torch.as_tensor(np.r_[force, tip_moment], dtype=torch.double)
    predicted = centre_of_pressure_sd_mm(wrench, noise, probe)
    assert centres.std(axis=0) == pytest.approx(predicted, rel=0.03)
    assert centre_of_pressure_sd_mm(wrench, NOISELESS, probe) == [0.0, 0.0]


def test_every_reading_reports_its_centre_s_sd() -> None:
    space = SearchSpace("both", (-15.0, 15.0))
    with ProbeSimulator(TiltedPhantom(tilt_deg=TILT), get_probe("linear"), seed=0) as sim:
        _, info = SimulatedForceObjective(sim, space, lateral_ratio_objective)(torch.tensor([2.0, 1.0], dtype=torch.double))
    # Default noise: 0.5 mN m and 0.1 m x 0.01 N over f_z, 0.22 mm, and the axial force's noise
    # times the offset on top: 4 deg short of the normal in-plane the face bears ~19 mm along x.
    fz = info["force_n"][2]
    sd_x, sd_y = info[PRESSURE_CENTRE_SD_KEY]
    cx, cy = info[PRESSURE_CENTRE_KEY]
    assert abs(cx) > 15.0 > 3.0 > abs(cy)
    assert sd_y == pytest.approx(1e3 * math.hypot(5e-4, 0.1 * 0.01, cy * 1e-5) / fz, rel=1e-6)
    assert sd_x == pytest.approx(1e3 * math.hypot(5e-4, 0.1 * 0.01, cx * 1e-5) / fz, rel=1e-6)
    assert sd_x > sd_y
