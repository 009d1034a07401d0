"""How rigid a tissue contact may be (sim/tissue.py): the check and the statics behind it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.control import ControlConfig
from sim.errors import ConfigError
from sim.probes import get_probe
from sim.robot import make_simulator
from sim.scenes import PlanarPhantom
from sim.sensing import NOISELESS
from sim.tissue import DEFAULT_DAMPING_N_S_PER_M, MAX_CONTACT_RIGIDITY_N_S_PER_M, TissueContact, check_contact_rigidity

H = ControlConfig().timestep_s
#: The stiffest contact allowed at the default damping.
STIFFEST = (MAX_CONTACT_RIGIDITY_N_S_PER_M - DEFAULT_DAMPING_N_S_PER_M) / H


def test_the_stiffest_contact_allowed_passes_and_a_little_more_is_refused():
    check_contact_rigidity(TissueContact(), H)
    check_contact_rigidity(TissueContact(stiffness_n_per_m=STIFFEST), H)
    with pytest.raises(ConfigError, match=rf"is 404 N s/m, allowed up to 400 \(stiffness <= {STIFFEST:.0f} N/m at damping 40 N s/m\)$"):
        check_contact_rigidity(TissueContact(stiffness_n_per_m=STIFFEST * 1.01), H)


def test_an_absurd_stiffness_is_refused_with_a_readable_number():
    # {:.0f} printed 1e308 N/m's rigidity as a 306-digit number.
    with pytest.raises(ConfigError, match=r"is 4\.167e\+305 N s/m, allowed up to 400") as info:
        check_contact_rigidity(TissueContact(stiffness_n_per_m=1e308), H)
    assert len(str(info.value)) < 300


def test_damping_alone_can_make_the_contact_too_rigid():
    with pytest.raises(ConfigError, match=r"is 4008 N s/m, allowed up to 400 \(damping below 400 N s/m\)$"):
        check_contact_rigidity(TissueContact(damping_n_s_per_m=4000.0), H)


@pytest.mark.parametrize("robot", ["none", "panda"])
def test_both_simulators_refuse_a_rigid_contact_before_building_a_scene(robot):
    with pytest.raises(ConfigError, match="too rigid"):
        make_simulator(robot, PlanarPhantom(tissue=TissueContact(stiffness_n_per_m=1e6)), get_probe("linear"), noise=NOISELESS)


def _centre_of_pressure_offset_mm(tissue: TissueContact) -> tuple[float, float]:
    """The linear face pressed flat on the planar phantom: ``(|torque| / f_z in mm, |f_x| / f_z)``."""
    with make_simulator("none", PlanarPhantom(tissue=tissue), get_probe("linear"), noise=NOISELESS) as sim:
        r = sim.measure(0.0, 0.0)
    return float(np.hypot(*r.torque_nm[:2]) / r.force_n[2] * 1e3), abs(float(r.force_n[0])) / float(r.force_n[2])


def test_a_flat_face_bears_centrally_up_to_the_stiffest_contact_allowed():
    # Statics: a flat face pressed square on a plane bears at its centre. Bullet's softness
    # 1/(h k + c) is what lets it share the load; the offset grows with h k + c and stays within
    # 1 mm (2.5 % of the 40 mm face) up to the limit.
    offsets = [
        _centre_of_pressure_offset_mm(tissue)
        for tissue in (TissueContact(), TissueContact(damping_n_s_per_m=200.0), TissueContact(stiffness_n_per_m=STIFFEST))
    ]
    cop = [o for o, _ in offsets]
    assert cop[0] < 0.05 and cop[0] < cop[1] < cop[2] < 1.0, cop
    assert all(lateral < 1e-3 for _, lateral in offsets)


def test_tilt_statics_hold_at_the_stiffest_contact_allowed():
    tissue = TissueContact(friction=0.0, stiffness_n_per_m=STIFFEST)
    with make_simulator("none", PlanarPhantom(tissue=tissue), get_probe("linear"), noise=NOISELESS) as sim:
        r = sim.measure(10.0, 0.0)
    assert abs(r.force_n[0]) / r.force_n[2] == pytest.approx(math.tan(math.radians(10.0)), rel=0.05)
