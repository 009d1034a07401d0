"""The vector objective of ``studies.pareto``: one scan, a force score and an image score.

:class:`ScanObjective` is the callable :func:`rusopt_mobo.run_mobo` optimises. Each call holds the
probe at the angles in the simulator, reads the settled wrench (the force score, as
:class:`~studies.force_objective.SimulatedForceObjective` computes it) and scores the B-mode image
taken at the settled pose (the image score). It returns the study's four outcomes:

* ``force``: the centre-of-pressure objective of the wrench (minus a log misalignment, larger
  is better);
* ``image``: the image-quality score (larger is better);
* ``axial_force_n``: ``f_z`` of the reading, N (for a constraint such as ``axial_force_n>=4.5``);
* ``contact_fraction``: coupled share of the array, 0-1 (for ``contact_fraction>=0.9``).

A failed reading raises :class:`rusopt_mobo.EvaluationFailed` (the loop records it and does not
train on it). A real robot with a wrist sensor and an ultrasound machine replaces both halves.
"""

from __future__ import annotations

import contextlib
from typing import Any, Callable, Iterator

from torch import Tensor

from rusopt_mobo import SearchSpace, get_force_objective
from sim.probes import ProbeGeometry
from sim.sensing import Reading
from studies.force_objective import SimulatedForceObjective

ImageScorer = Callable[[Reading, float, float], tuple[float, float, dict[str, Any]]]
r"""``scorer(reading, in_plane_deg, out_plane_deg) -> (quality, contact_fraction, info)``."""


def force_score(probe: ProbeGeometry):
    """The default method's centre-of-pressure objective with the probe's levers (as ``best``)."""
    lever_x = probe.tip_radius_m if probe.is_convex else probe.face_length_m / 2
    return get_force_objective("centre-of-pressure", lever_x_m=lever_x, lever_y_m=probe.face_width_m / 2)


class ScanObjective:
    """``objective(x_deg) -> (outcomes, info)`` over one simulated scan.

    Args:
        force: the force half (simulator, search space and the force score, wrench mode).
        image: scores the image at the settled pose of a reading.
    """

    def __init__(self, force: SimulatedForceObjective, image: ImageScorer) -> None:
        self.force = force
        self.image = image

    @property
    def space(self) -> SearchSpace:
        return self.force.space

    def __call__(self, x_deg: Tensor) -> tuple[dict[str, float], dict[str, Any]]:
        value, info = self.force(x_deg)  # raises EvaluationFailed on a failed reading
        reading = self.force.readings[-1]
        angles = self.space.angles_deg(x_deg)
        quality, contact, image_info = self.image(reading, angles["in_plane"], angles["out_plane"])
        outcomes = {
            "force": float(value),
            "image": float(quality),
            "axial_force_n": float(reading.force_n[2]),
            "contact_fraction": float(contact),
        }
        return outcomes, {**info, "image": image_info}


@contextlib.contextmanager
def open_scan_objective(config: dict[str, Any], seed: int) -> Iterator[ScanObjective]:
    """Build the scan objective a study configuration describes; close the simulator after.

    Args:
        config: with ``surface`` (a kind, or a surface entry: :func:`studies.paper_run.scene_for`),
            ``probe``, ``rotation``, ``limits_deg``, ``noise_n``, ``force_n``.
        seed: seeds the sensor noise and the image noise.

    Raises:
        StudyConfigError: a missing key, or a surface entry without its kind's parameters.
    """
    from sim.control import ControlConfig
    from sim.probes import get_probe
    from sim.sensing import NoiseModel
    from sim.simulator import ProbeSimulator
    from sim.tissue import DEFAULT_FRICTION
    from studies.paper_run import config_key, scene_for
    from studies.scan_image import image_scorer

    probe = get_probe(config_key(config, "probe"))
    scene = scene_for(config_key(config, "surface"), friction=float(config.get("friction", DEFAULT_FRICTION)))
    space = SearchSpace(config_key(config, "rotation"), tuple(config_key(config, "limits_deg")))
    noise_n = float(config_key(config, "noise_n"))
    noise = NoiseModel(force_sd_n=noise_n, torque_sd_nm=noise_n * NoiseModel.torque_sd_nm / NoiseModel.force_sd_n)
    with ProbeSimulator(scene, probe, ControlConfig(force_n=float(config_key(config, "force_n"))), noise, seed=seed) as sim:
        force = SimulatedForceObjective(sim, space, force_score(probe), wrench=True)
        yield ScanObjective(force, image_scorer(scene, probe, seed))
