"""The arm (sim/robot.py): same readings as the free probe on phantoms, Coulomb friction, the
inverse kinematics' null space, reachability errors."""

from __future__ import annotations

import numpy as np
import pytest

from sim.control import ControlConfig
from sim.errors import ConfigError, ReachabilityError, RobotError
from sim.frames import probe_rotation, quaternion_xyzw
from sim.probes import get_probe
from sim.robot import ArmSimulator, get_arm, make_simulator
from sim.scenes import PlanarPhantom, TiltedPhantom
from sim.sensing import NOISELESS
from sim.tissue import TissueContact


@pytest.mark.parametrize("robot", ["panda", "iiwa"])
def test_the_arm_reads_what_the_free_probe_reads_on_a_tilted_phantom(robot):
    scene = TiltedPhantom(tilt_deg=(6.0, 0.0), tissue=TissueContact(friction=0.0))
    poses = [(-10.0, 0.0), (6.0, 0.0), (12.0, 0.0), (0.0, 8.0)]
    with make_simulator("none", scene, get_probe("linear"), noise=NOISELESS) as free:
        ref = [free.measure(*a).true_force_n for a in poses]
    with make_simulator(robot, scene, get_probe("linear"), noise=NOISELESS) as arm:
        got = [arm.measure(*a) for a in poses]
    for r, g in zip(ref, got):
        np.testing.assert_allclose(g.true_force_n, r, atol=0.01)
        # The arm's own two read-outs agree too (joint sensor vs summed contacts).
        np.testing.assert_allclose(g.contact_force_n, g.true_force_n, atol=0.01)


def test_a_far_base_is_a_reachability_error_not_a_reading():
    scene = TiltedPhantom(tilt_deg=(0.0, 0.0))
    with pytest.raises(ReachabilityError, match="panda arm cannot"):
        with ArmSimulator(scene, get_probe("linear"), get_arm("panda"), base_offset_m=(0.0, -1.6, -0.1)) as arm:
            arm.measure(0.0, 0.0)


@pytest.mark.slow  # end to end, 15-35 s: CI's -m slow run keeps it (the default run stays under 10 min)
@pytest.mark.parametrize("robot", ["panda", "iiwa"])
def test_the_arm_reaches_every_pose_of_the_widest_search_space(robot):
    """Limits may go to +-45 deg on both axes. Until session 11 the iiwa's elbow hit its limit from
    out-plane 12 deg (its base stood where the Panda's does) and the Panda missed (45, 30) deg,
    where damped least squares from the rest pose alone ends at a joint limit."""
    grid = np.arange(-45.0, 46.0, 15.0)
    with make_simulator(robot, PlanarPhantom(), get_probe("linear"), noise=NOISELESS) as arm:
        for a in grid:
            for b in grid:
                assert arm.measure(float(a), float(b)).contact


def test_unknown_robot():
    with pytest.raises(RobotError, match="unknown robot 'ur5'; allowed: none, panda, iiwa"):
        get_arm("ur5")


@pytest.mark.parametrize("robot", ["panda", "iiwa"])
@pytest.mark.parametrize("probe", ["linear", "convex"])
@pytest.mark.parametrize("mu", [0.05, 0.2])
def test_the_arms_friction_is_mu_times_the_normal_force_along_the_slip(robot, probe, mu, coulomb):
    """As the free probe's (tests/sim/test_sensing.py), on a surface tilted on both axes and at
    poses off both axes. Before the wrist stage and the separate changeDynamics calls the arm read
    0.25-0.50 of mu N (the probe kept PyBullet's default friction, 0.5) at 4-143 deg off the slip;
    the stage leaves up to 13.6 deg (the free probe: 4.9)."""
    scene = TiltedPhantom(tilt_deg=(4.0, -3.0), tissue=TissueContact(friction=mu))
    n = scene.true_normal()
    with make_simulator(robot, scene, get_probe(probe), noise=NOISELESS) as arm:
        for angles in [(15.0, 3.0), (8.0, 8.0), (3.0, 10.0), (-10.0, 6.0), (12.0, -12.0)]:
            r = probe_rotation(*angles, scene.nominal)
            reading = arm.measure(*angles)
            # The arm's two read-outs agree with friction on (its URDF link's compound shape
            # reverses Bullet's internal body order: the friction sign follows the triad).
            np.testing.assert_allclose(reading.contact_force_n, reading.true_force_n, atol=0.005)
            angle, ratio = coulomb(r @ reading.true_force_n, r, n)  # force on the tissue, world frame
            assert angle < 15.0, angles
            assert ratio == pytest.approx(mu, rel=0.05), angles


def test_the_inverse_kinematics_follows_the_rest_pose():
    """PyBullet uses the joint limits and the rest pose (null space) only when each list has one
    entry per degree of freedom, the wrist stage's and the sensor's included; shorter lists are
    silently ignored (the arm passed 7 of 8 until session 10). From the same start, the arm's
    solve for the same probe pose then moves with the rest pose it is given."""
    with ArmSimulator(PlanarPhantom(), get_probe("linear"), get_arm("panda"), noise=NOISELESS) as arm:
        c, rig = arm._client, arm.rig_id
        dofs = sum(1 for j in range(c.getNumJoints(rig)) if c.getJointInfo(rig, j)[2] != c.JOINT_FIXED)
        assert len(arm._lower) == len(arm._upper) == len(arm._ranges) == len(arm._rest) == dofs == 10
        r = probe_rotation(6.0, -4.0)
        sensor = arm.scene.contact_point_m - r[:, 2] * (arm.probe.sensor_offset_m + 0.01)

        def solve(rest: list[float]) -> np.ndarray:
            arm._rest = rest
            for j, q in zip(arm.arm_joints, arm.arm.rest_pose):
                c.resetJointState(rig, j, q)
            return np.array(arm._solve_ik(sensor, quaternion_xyzw(r), r, "in the test", teleport=True))

        default = list(arm._rest)
        moved = [q + 0.5 if i < 7 else q for i, q in enumerate(default)]
        assert np.abs(solve(default) - solve(moved)).max() > 0.005


def test_an_unstable_wrist_stage_is_refused():
    with pytest.raises(ConfigError, match="lateral position loop is unstable"):
        ArmSimulator(PlanarPhantom(), get_probe("linear"), get_arm("iiwa"), control=ControlConfig(lateral_stiffness_n_per_m=1e6))
