"""The bridge from the simulator to the BO core: probe angles in, an objective value out.

:class:`SimulatedForceObjective` is the callable :func:`rusopt_mobo.run_bo` optimises. It holds the
probe at the proposed angles in a :class:`~sim.simulator.ProbeSimulator`, reads the settled wrench,
and maps the force to a value with a force objective of :mod:`rusopt_mobo.objectives`. A failed
reading (lost contact, probe through the surface, no settling, NaN) becomes
:class:`rusopt_mobo.EvaluationFailed`, which the loop records and does not train on.
A real robot replaces the simulator behind the same callable.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
import torch
from torch import Tensor

from rusopt_mobo import EvaluationFailed, SearchSpace
from rusopt_mobo.friction_circle import FORCE_NORMAL_KEY, PRESSURE_CENTRE_KEY, PRESSURE_CENTRE_SD_KEY
from rusopt_mobo.objectives import centre_of_pressure_m
from rusopt_mobo.residuals import RESIDUALS_KEY
from sim.errors import MeasurementError
from sim.probes import ProbeGeometry
from sim.sensing import NoiseModel, Reading
from sim.simulator import ProbeSimulator
from studies.errors import StudyConfigError
from studies.force_model import normal_from_force_deg


def tip_torque_nm(reading: Reading, probe: ProbeGeometry) -> np.ndarray:
    """The measured moment moved from the wrist sensor to the probe tip, ``(3,)`` N m, probe frame.

    ``m_tip = m_sensor - r x f`` with ``r = (0, 0, sensor_offset)`` from the sensor to the tip.
    """
    r = np.array([0.0, 0.0, probe.sensor_offset_m])
    return np.asarray(reading.torque_nm) - np.cross(r, reading.force_n)


def centre_of_pressure_sd_mm(wrench: Tensor, noise: NoiseModel, probe: ProbeGeometry) -> list[float]:
    """Standard deviation of a reading's centre of pressure from the sensor's noise, ``(x, y)`` mm.

    The tip moment is ``m_sensor - r x f`` (:func:`tip_torque_nm`), so each of its face-plane
    components carries the moment's noise and the lever times a lateral force's,
    ``sd_m^2 = sd_t^2 + (L sd_f)^2``; the centre ``m / f_z`` adds the axial force's, to first
    order ``sd_c^2 = (sd_m^2 + c^2 sd_f^2) / f_z^2``.

    Args:
        wrench: ``[force, moment about the tip]`` of the reading (``f_z > 0``).
        noise: the sensor's noise model.
        probe: the probe (its ``sensor_offset_m``, the lever ``L``).
    """
    fz = float(wrench[2])
    centre = centre_of_pressure_m(wrench).numpy()
    sd_m2 = noise.torque_sd_nm**2 + (probe.sensor_offset_m * noise.force_sd_n) ** 2
    return [1e3 * float(np.sqrt(sd_m2 + (c * noise.force_sd_n) ** 2) / fz) for c in centre]


class SimulatedForceObjective:
    """``objective(x_deg) -> (value, info)`` over a simulated force reading.

    Args:
        simulator: the probe and scene.
        space: the search space (which angles ``x_deg`` holds).
        force_objective: ``... x 3`` forces (N, probe frame) to values, larger is better; or,
            with ``wrench``, ``... x 6`` ``[force, moment about the tip]`` to values.
        wrench: pass the tip wrench instead of the force.
        residuals: optionally, the objective's signed residuals of the same input; each
            evaluation's info then carries them under ``"residuals"`` (for
            ``recommend="residuals"``).

    Every evaluation's info carries the measured force and moment and the reading's force
    normal under ``"force_normal_deg"`` (the in-plane and out-plane angles whose axis points
    along the force), its centre of pressure on the face under ``"centre_of_pressure_mm"`` and
    that centre's standard deviation from the sensor's noise under
    ``"centre_of_pressure_sd_mm"`` (:func:`centre_of_pressure_sd_mm`), for
    ``recommend="friction-circle"``. A reading whose force does not press (``f_z <= 0``)
    fails.
    """

    def __init__(
        self,
        simulator: ProbeSimulator,
        space: SearchSpace,
        force_objective: Callable[[Tensor], Tensor],
        wrench: bool = False,
        residuals: Callable[[Tensor], Tensor] | None = None,
    ) -> None:
        self.simulator = simulator
        self.space = space
        self.force_objective = force_objective
        self.wrench = wrench
        self.residuals = residuals
        self.readings: list[Reading | None] = []

    def measure(self, x_deg: Tensor) -> Reading:
        """The reading at ``x_deg`` (angles in ``space.names`` order), without the objective."""
        angles = self.space.angles_deg(x_deg)
        return self.simulator.measure(angles["in_plane"], angles["out_plane"])

    def __call__(self, x_deg: Tensor) -> tuple[float, dict[str, Any]]:
        try:
            reading = self.measure(x_deg)
        except MeasurementError as exc:
            self.readings.append(None)
            raise EvaluationFailed(str(exc)) from exc
        self.readings.append(reading)
        wrench = torch.as_tensor(np.r_[reading.force_n, tip_torque_nm(reading, self.simulator.probe)], dtype=torch.double)
        x = wrench if self.wrench else wrench[:3]
        angles = self.space.angles_deg(x_deg)
        try:
            normal = normal_from_force_deg(
                np.asarray(reading.force_n), angles["in_plane"], angles["out_plane"], self.simulator.scene.nominal
            )
        except StudyConfigError as exc:  # the force does not press: no usable reading
            self.readings[-1] = None
            raise EvaluationFailed(str(exc)) from exc
        value = float(self.force_objective(x))
        info = {
            "force_n": [float(v) for v in reading.force_n],
            "torque_nm": [float(v) for v in reading.torque_nm],
            "settle_steps": reading.settle_steps,
            FORCE_NORMAL_KEY: [float(v) for v in normal],
            PRESSURE_CENTRE_KEY: [1e3 * float(v) for v in centre_of_pressure_m(wrench)],
            PRESSURE_CENTRE_SD_KEY: centre_of_pressure_sd_mm(wrench, self.simulator.noise, self.simulator.probe),
        }
        if self.residuals is not None:
            info[RESIDUALS_KEY] = [float(v) for v in self.residuals(x)]
        return value, info
