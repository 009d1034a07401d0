"""The arm and the free probe give the same angular errors on the phantoms (sim/robot.py).

The replica runs on the tilted phantom with the same seeds, once with the free probe and once on
the Panda arm (frictionless, default noise): the returned errors agree within the run-to-run noise.
With the default friction the arm's friction is the free probe's in size (mu N) and within 13.6
deg of the slip in direction (the free probe's: 4.9), and ``best`` returns the same errors within
0.5 deg on both arms; the
replica's flat objective amplifies the small differences (README, Bodies: the arm).
"""

from __future__ import annotations

import pytest

from rusopt_mobo import SearchSpace
from sim.probes import get_probe
from sim.scenes import TiltedPhantom
from sim.tissue import TissueContact
from studies.methods import get_method
from studies.normalization import run_normalization


@pytest.mark.slow
@pytest.mark.parametrize("rotation, tilt", [("in-plane", (7.0, 0.0)), ("out-plane", (0.0, -6.0))])
def test_the_panda_and_the_free_probe_agree_on_a_tilted_phantom(rotation, tilt):
    probe = get_probe("linear")
    space = SearchSpace(rotation=rotation, limits_deg=(-15.0, 15.0))
    method = get_method("paper", dim=1, probe=probe)
    for seed in (0, 1):
        errors = {}
        for robot in ("none", "panda"):
            rec = run_normalization(TiltedPhantom(tilt_deg=tilt, tissue=TissueContact(friction=0.0)), probe, space, method, budget=20, seed=seed, robot=robot)
            assert rec["failed_evaluations"] == 0
            errors[robot] = rec["angular_error_deg"]
        assert errors["panda"] == pytest.approx(errors["none"], abs=1.0), errors
        assert errors["panda"] < 3.5


@pytest.mark.slow
@pytest.mark.parametrize("rotation, tilt", [("in-plane", (7.0, 0.0)), ("out-plane", (0.0, -6.0))])
def test_with_friction_best_returns_the_free_probes_errors_on_both_arms(rotation, tilt):
    probe = get_probe("linear")
    space = SearchSpace(rotation=rotation, limits_deg=(-15.0, 15.0))
    method = get_method("best", dim=1, probe=probe, rotation=rotation)
    for seed in (0, 1):
        errors = {
            robot: run_normalization(TiltedPhantom(tilt_deg=tilt), probe, space, method, budget=20, seed=seed, robot=robot)["angular_error_deg"]
            for robot in ("none", "panda", "iiwa")
        }
        assert errors["panda"] == pytest.approx(errors["none"], abs=0.5), errors
        assert errors["iiwa"] == pytest.approx(errors["none"], abs=0.5), errors
