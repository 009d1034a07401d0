"""Physics tests of the force read-outs (sim/sensing.py through sim/simulator.py).

Statics: with friction off the contact force is along the surface normal, so under a tilt theta
of the probe the lateral/axial ratio of the reading is tan(theta), on both axes and both probes,
with the sign following the tilt; the joint force/torque sensor and the summed contact wrench
agree. With friction on the readings repeat exactly and follow the sliding-friction law, and the
friction opposes the slip (Coulomb) at any pose, not only on the axes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.probes import get_probe
from sim.control import ControlConfig
from sim.errors import ConfigError
from sim.frames import probe_rotation, rot_x
from sim.scenes import PlanarPhantom, RoughPhantom, TiltedPhantom
from sim.sensing import (
    NOISELESS,
    NoiseModel,
    Wrench,
    _cross,
    contact_wrench_from_points,
    mean_contact_wrench,
    mean_ft_wrench,
    wrench_from_ft_state,
)
from sim.simulator import ProbeSimulator
from sim.tissue import TissueContact

THETAS = [2.0, 5.0, 10.0, 15.0, 20.0]


@pytest.fixture(scope="module", params=["linear", "convex"])
def frictionless(request):
    sim = ProbeSimulator(PlanarPhantom(tissue=TissueContact(friction=0.0)), get_probe(request.param), noise=NOISELESS)
    yield sim
    sim.close()


@pytest.mark.parametrize("theta", THETAS)
@pytest.mark.parametrize("axis", ["in-plane", "out-plane"])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_lateral_axial_ratio_is_tan_theta(frictionless, theta, axis, sign):
    angles = (sign * theta, 0.0) if axis == "in-plane" else (0.0, sign * theta)
    r = frictionless.measure(*angles)
    f = r.true_force_n
    lateral, other = (f[0], f[1]) if axis == "in-plane" else (f[1], f[0])
    ratio = abs(lateral) / f[2]
    assert ratio == pytest.approx(math.tan(math.radians(theta)), rel=0.05)
    assert abs(other) < 1e-3 * f[2]
    # A positive in-plane tilt (about probe y) makes the probe push the tissue along -x_probe; a
    # positive out-plane tilt (about probe x) along +y_probe.
    expected_sign = -sign if axis == "in-plane" else sign
    assert np.sign(lateral) == expected_sign


@pytest.mark.parametrize("angles", [(0.0, 0.0), (7.0, 0.0), (0.0, -12.0), (4.0, 6.0)])
def test_ft_sensor_agrees_with_summed_contact_wrench(frictionless, angles):
    r = frictionless.measure(*angles)
    np.testing.assert_allclose(r.true_force_n, r.contact_force_n, atol=0.02 * np.linalg.norm(r.true_force_n))
    np.testing.assert_allclose(r.true_torque_nm, r.contact_torque_nm, atol=2e-3)


def test_axial_force_is_the_desired_force(frictionless):
    for angles in [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0)]:
        assert frictionless.measure(*angles).true_force_n[2] == pytest.approx(5.0, rel=0.01)


def test_symmetric_tilts_mirror_each_other(frictionless):
    # The ratio, not the raw forces: the convex tip's facets are not mirror-symmetric, so at +6 deg
    # it can bear on two facet vertices and settle sooner, at another axial force within the
    # controller's settle tolerance (5.006 against 4.977 N); the statics mirror all the same.
    a, b = frictionless.measure(6.0, 0.0).true_force_n, frictionless.measure(-6.0, 0.0).true_force_n
    assert a[0] / a[2] == pytest.approx(-b[0] / b[2], rel=2e-3)
    assert a[1] == pytest.approx(0.0, abs=1e-6) and b[1] == pytest.approx(0.0, abs=1e-6)
    if frictionless.probe.name == "linear":  # a flat face: the raw forces mirror too
        assert a[0] == pytest.approx(-b[0], rel=1e-3)
        assert a[2] == pytest.approx(b[2], rel=1e-3)


def test_lateral_force_grows_monotonically_with_tilt(frictionless):
    lateral = [abs(frictionless.measure(t, 0.0).true_force_n[0]) for t in THETAS]
    assert all(b > a for a, b in zip(lateral, lateral[1:]))


@pytest.mark.parametrize("mu", [0.05, 0.2])
def test_friction_readings_repeat_and_follow_the_sliding_law(mu):
    """With friction the probe slides into contact along its axis; kinetic friction then leans
    the force by atan(mu) against the slide: |f_lat|/f_z = tan(theta - atan(mu)) for theta > atan(mu)."""
    sim = ProbeSimulator(PlanarPhantom(tissue=TissueContact(friction=mu)), get_probe("linear"), noise=NOISELESS)
    first = [sim.measure(t, 0.0).true_force_n for t in (3.0, 15.0, -9.0)]
    again = [sim.measure(t, 0.0).true_force_n for t in (3.0, 15.0, -9.0)]
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    f = sim.measure(15.0, 0.0)
    expected = math.tan(math.radians(15.0) - math.atan(mu))
    assert abs(f.true_force_n[0]) / f.true_force_n[2] == pytest.approx(expected, rel=0.05)
    np.testing.assert_allclose(f.true_force_n, f.contact_force_n, atol=0.02 * np.linalg.norm(f.true_force_n))
    sim.close()


@pytest.mark.parametrize("probe", ["linear", "convex"])
@pytest.mark.parametrize("mu", [0.05, 0.2])
def test_kinetic_friction_opposes_the_slip_off_the_axes(probe, mu, coulomb):
    """Coulomb: the probe slides into contact along its axis, so the tangential part of the force
    it puts on the tissue points along the axis's tangential projection (the slip) and is mu times
    the normal part. On a surface tilted on both axes and at poses off both axes (a probe that could
    move only along its axis got the direction 25-82 deg wrong: sim/control.py)."""
    scene = TiltedPhantom(tilt_deg=(4.0, -3.0), tissue=TissueContact(friction=mu))
    sim = ProbeSimulator(scene, get_probe(probe), noise=NOISELESS)
    n = scene.true_normal()
    for angles in [(15.0, 3.0), (8.0, 8.0), (3.0, 10.0), (-10.0, 6.0), (12.0, -12.0)]:
        r = probe_rotation(*angles, scene.nominal)
        reading = sim.measure(*angles)
        angle, ratio = coulomb(r @ reading.true_force_n, r, n)  # force on the tissue, world frame
        assert angle < 6.0, angles
        assert ratio == pytest.approx(mu, rel=0.02), angles
        # The summed contact wrench (normal plus both friction directions) agrees off the axes
        # too, for both probes: the friction's sign follows the handedness of PyBullet's reported
        # triad (sim.sensing.contact_wrench_from_points). With a fixed sign the convex tip's
        # summed friction pointed the other way, 0.45 N off the sensor at mu = 0.05.
        np.testing.assert_allclose(reading.true_force_n, reading.contact_force_n, atol=0.02 * np.linalg.norm(reading.true_force_n))
        np.testing.assert_allclose(reading.true_torque_nm, reading.contact_torque_nm, atol=2e-3)
    sim.close()


@pytest.mark.parametrize("probe", ["linear", "convex"])
@pytest.mark.parametrize("mu", [0.05, 0.5])
def test_a_probe_at_the_normal_of_a_tilted_phantom_reads_no_lateral_force(probe, mu):
    """Held at the normal and pressed along it, the probe has nothing to push sideways: the
    lateral force is the flat phantom's at the normal (none) whatever the tilt, the friction or the
    direction of gravity. Without the position loop's weight feed-forward the carriage sagged during the
    approach and the sticking contact kept 0.12 N of it at a 10 deg tilt (0.45 N at 40 deg)."""
    level = ProbeSimulator(PlanarPhantom(tissue=TissueContact(friction=mu)), get_probe(probe), noise=NOISELESS)
    flat = level.measure(0.0, 0.0).true_force_n
    level.close()
    assert np.hypot(flat[0], flat[1]) < 1e-3, flat
    for tilt in ((10.0, 0.0), (0.0, -10.0), (40.0, 0.0), (25.0, 25.0)):
        sim = ProbeSimulator(TiltedPhantom(tilt_deg=tilt, tissue=TissueContact(friction=mu)), get_probe(probe), noise=NOISELESS)
        f = sim.measure(*tilt).true_force_n
        sim.close()
        assert np.hypot(f[0], f[1]) < 1e-3, (tilt, f)
        assert f[2] == pytest.approx(5.0, rel=0.01), (tilt, f)  # f_d, within the settle tolerance


def test_unsearched_lateral_force_on_the_rough_phantom_is_small():
    """A 1-D in-plane tilt slides the probe along x; the friction stays along x, so the unsearched
    f_y is the rough facet's share (it was the full mu f_d = 0.25 N before the position loop)."""
    sim = ProbeSimulator(RoughPhantom(seed=0), get_probe("linear"), noise=NOISELESS)
    for theta in (-15.0, -8.0, 8.0, 15.0):
        f = sim.measure(theta, 0.0).true_force_n
        assert abs(f[1]) < 0.03, (theta, f)
    sim.close()


# The explicit step on the 0.8 kg carriage at 1/240 s contracts for c < 2 m / dt = 384 N s/m and
# k < (4 m - 2 dt c) / dt^2: at k = 4e4 N/m that is c < 300.7 N s/m.
@pytest.mark.parametrize("loop", [{"lateral_stiffness_n_per_m": 1e6}, {"lateral_damping_n_s_per_m": 310.0}])
def test_an_unstable_position_loop_is_refused(loop):
    with pytest.raises(ConfigError, match="lateral position loop is unstable"):
        ProbeSimulator(PlanarPhantom(), get_probe("linear"), control=ControlConfig(**loop))


def test_a_loop_just_inside_the_bound_settles_on_the_sliding_law():
    control = ControlConfig(lateral_damping_n_s_per_m=290.0)
    sim = ProbeSimulator(PlanarPhantom(), get_probe("linear"), control=control, noise=NOISELESS)
    f = sim.measure(15.0, 0.0).true_force_n
    assert abs(f[0]) / f[2] == pytest.approx(math.tan(math.radians(15.0) - math.atan(0.05)), rel=0.05)
    sim.close()


@pytest.mark.parametrize(
    "field, value", [("lateral_stiffness_n_per_m", 0.0), ("lateral_damping_n_s_per_m", -1.0), ("settle_lateral_m", 0.0)]
)
def test_bad_position_loop_settings_are_refused(field, value):
    with pytest.raises(ConfigError):
        ControlConfig(**{field: value})


def test_reading_does_not_depend_on_the_previous_pose():
    sim = ProbeSimulator(RoughPhantom(), get_probe("linear"), noise=NOISELESS)
    a = sim.measure(2.0, 1.0).true_force_n
    for angles in [(9.0, 0.0), (-12.0, 4.0)]:
        sim.measure(*angles)
    np.testing.assert_array_equal(a, sim.measure(2.0, 1.0).true_force_n)
    sim.close()


def test_noise_is_seeded():
    scene = PlanarPhantom()
    noise = NoiseModel(force_sd_n=0.05)
    a = ProbeSimulator(scene, get_probe("linear"), noise=noise, seed=7)
    b = ProbeSimulator(scene, get_probe("linear"), noise=noise, seed=7)
    c = ProbeSimulator(scene, get_probe("linear"), noise=noise, seed=8)
    ra, rb, rc = a.measure(3.0, 0.0), b.measure(3.0, 0.0), c.measure(3.0, 0.0)
    np.testing.assert_array_equal(ra.force_n, rb.force_n)
    assert not np.array_equal(ra.force_n, rc.force_n)
    np.testing.assert_array_equal(ra.true_force_n, rc.true_force_n)
    for s in (a, b, c):
        s.close()


def test_noise_model_statistics():
    rng = np.random.default_rng(0)
    model = NoiseModel(force_sd_n=0.1, force_bias_n=(0.2, 0.0, -0.1))
    w = Wrench(force_n=np.zeros(3), torque_nm=np.zeros(3))
    samples = np.array([model.apply(w, rng).force_n for _ in range(4000)])
    np.testing.assert_allclose(samples.mean(axis=0), [0.2, 0.0, -0.1], atol=0.01)
    np.testing.assert_allclose(samples.std(axis=0), 0.1, rtol=0.05)


def test_the_readings_cross_product_is_numpys_bit_for_bit():

    rng = np.random.default_rng(0)
    for shape in ((3,), (7, 3), (2, 5, 3)):
        a, b = rng.normal(size=shape), rng.normal(size=shape) * 1e3
        assert np.array_equal(_cross(a, b), np.cross(a, b))  # exact: readings stay what they were


def test_contact_wrench_of_hand_made_points_and_of_none():
    # Two points of a pybullet getContactPoints result (only the fields read): a normal force and
    # a friction force each, at either side of the sensor, the probe frame turned about x.
    def point(position, normal_force, f1, dir1, f2, dir2):
        row = [0] * 14
        row[5], row[7], row[9], row[10], row[11], row[12], row[13] = position, (0.0, 0.0, 1.0), normal_force, f1, dir1, f2, dir2
        return tuple(row)

    # (dir1, dir2, normal) right-handed: the friction acts on the probe, the opposite on the
    # tissue; left-handed (the third point), PyBullet swapped the bodies: it acts on the tissue.
    pts = [point((0.01, 0.0, 0.0), 2.0, 0.5, (1.0, 0.0, 0.0), 0.0, (0.0, 1.0, 0.0)),
           point((-0.01, 0.0, 0.0), 3.0, 0.0, (1.0, 0.0, 0.0), 0.2, (0.0, 1.0, 0.0)),
           point((0.0, 0.01, 0.0), 1.0, 0.3, (1.0, 0.0, 0.0), 0.0, (0.0, -1.0, 0.0))]
    r = rot_x(math.radians(30.0))
    sensor = np.array([0.002, -0.003, 0.05])
    wrench, n = contact_wrench_from_points(pts, sensor, r)
    on_tissue = [[-0.5, 0.0, -2.0], [0.0, -0.2, -3.0], [0.3, 0.0, -1.0]]
    f_world = np.sum(on_tissue, axis=0)
    t_world = sum(np.cross(np.subtract(p[5], sensor), f) for p, f in zip(pts, on_tissue))
    assert n == 3
    assert np.allclose(wrench.force_n, r.T @ f_world) and np.allclose(wrench.torque_nm, r.T @ t_world)
    none, n = contact_wrench_from_points((), np.zeros(3), r)
    assert n == 0 and not none.force_n.any() and not none.torque_nm.any()


def _per_point(pts, sensor_pos_m, r_world):
    # The per-point loop the array form replaced (np.cross on each point, sums in point order).
    f_world, t_world = np.zeros(3), np.zeros(3)
    for c in pts:
        normal, dir1, dir2 = (np.asarray(c[i], dtype=float) for i in (7, 11, 13))
        swapped = float(np.cross(dir1, dir2) @ normal) < 0.0
        friction = c[10] * dir1 + c[12] * dir2
        f = -c[9] * normal + (friction if swapped else -friction)
        f_world += f
        t_world += np.cross(np.asarray(c[5], dtype=float) - sensor_pos_m, f)
    return r_world.T @ f_world, r_world.T @ t_world


@pytest.fixture(scope="module")
def real_windows():
    """The raw settle windows of real readings: (contact samples, sensor position, rotation) and
    (raw F/T states, probe COM, weight), on a tilted phantom with friction and the rough one."""
    import sim.simulator

    contacts, fts = [], []

    def record_contacts(samples, sensor_pos_m, r_world):
        contacts.append((list(samples), np.array(sensor_pos_m), np.array(r_world)))
        return mean_contact_wrench(samples, sensor_pos_m, r_world)

    def record_ft(raw_ft, com, weight):
        fts.append((np.array(raw_ft), np.array(com), np.array(weight)))
        return mean_ft_wrench(raw_ft, com, weight)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sim.simulator, "mean_contact_wrench", record_contacts)
        mp.setattr(sim.simulator, "mean_ft_wrench", record_ft)
        for scene in (TiltedPhantom(tilt_deg=(6.0, -4.0), tissue=TissueContact(friction=0.4)), RoughPhantom(seed=1)):
            for probe in ("linear", "convex"):
                with ProbeSimulator(scene, get_probe(probe)) as sim_:
                    sim_.measure(-9.0, 3.0)
                    sim_.measure(4.0, -7.0)
    return contacts, fts


def test_contact_wrench_is_the_per_point_sum_bit_for_bit_on_real_contacts(real_windows):
    # The array form must not move a reading by one ulp.
    contacts, _ = real_windows
    samples = [(pts, pos, r) for window, pos, r in contacts for pts in window]
    assert sum(len(pts) > 1 for pts, _, _ in samples) > 0  # several contact points, not just one
    for pts, sensor_pos, r in samples:
        wrench, _ = contact_wrench_from_points(pts, sensor_pos, r)
        force, torque = _per_point(pts, sensor_pos, r)
        assert np.array_equal(wrench.force_n, force) and np.array_equal(wrench.torque_nm, torque)


def test_window_wrenches_are_the_per_sample_means_bit_for_bit(real_windows):
    # A reading converts its settle window in one pass; it must be the mean of the per-sample
    # conversions exactly, on both read-outs, including a window with samples out of contact.
    contacts, fts = real_windows
    assert len(contacts) == len(fts) == 8
    gappy = (contacts[0][0][:3] + [()] + contacts[0][0][3:5] + [()] * 2, *contacts[0][1:])
    for window, pos, r in [*contacts, gappy, ([()] * 4, contacts[0][1], contacts[0][2])]:
        want = Wrench.mean([contact_wrench_from_points(pts, pos, r)[0] for pts in window])
        got = mean_contact_wrench(window, pos, r)
        assert np.array_equal(got.force_n, want.force_n) and np.array_equal(got.torque_nm, want.torque_nm)
    for raw, com, weight in fts:
        assert np.ptp(raw[:, 6]) > 0  # the window's states differ
        want = Wrench.mean([wrench_from_ft_state(row[:6], row[6], com, weight) for row in raw])
        got = mean_ft_wrench(raw, com, weight)
        assert np.array_equal(got.force_n, want.force_n) and np.array_equal(got.torque_nm, want.torque_nm)


def test_a_reading_prints_rounded_away_components_as_zero_not_minus_zero():
    from sim.sensing import Reading

    tiny = np.array([-1e-9, 0.0, 5.0])
    r = Reading(tiny, -tiny, tiny, tiny, tiny, -tiny, True, 4, 30, 6e-4, 1.2, (-0.0, 3.0))
    d = r.as_dict()
    for key in ("force_n", "torque_nm", "contact_force_n", "contact_torque_nm"):
        assert all(math.copysign(1.0, c) > 0.0 for c in d[key] if c == 0.0), (key, d[key])
    assert math.copysign(1.0, d["angles_deg"]["in_plane"]) > 0.0
