"""The simulated force objective's readings: where the face bears, on the side rusopt_mobo assumes."""

from __future__ import annotations

import pytest
import torch

from rusopt_mobo import PRESSURE_CENTRE_KEY, SearchSpace, lateral_ratio_objective
from rusopt_mobo.pressure_bracket import BEARING_SIGN, FACE_AXIS, MIN_EDGE_REACH_MM
from sim.probes import get_probe
from sim.scenes import TiltedPhantom
from sim.simulator import ProbeSimulator
from studies.force_objective import SimulatedForceObjective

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
