"""The contact-normal check (sim/contact_normals.py): the cone test itself, and the narrow-phase
failure it catches, where the settled reading was a large lateral force the surface cannot give."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from sim.cli import run_cli
from sim.contact_normals import MAX_CONTACT_NORMAL_DEG, ContactPlanes, check_contact_normals, worst_normal_error_deg
from sim.errors import ContactArtifactError
from sim.measure import PROG, main
from sim.probes import get_probe
from sim.scenes import MeshScene, PlanarPhantom, RoughPhantom
from sim.sensing import NoiseModel
import sim.simulator as simulator_module
from sim.simulator import ProbeSimulator
from sim.tissue import DEFAULT_FRICTION


def test_a_normal_is_measured_against_the_cone_of_the_faces_at_its_point():
    planes = ContactPlanes(trimesh.creation.box(extents=(1.0, 1.0, 1.0)))
    points = np.array([[0.1, 0.2, 0.5], [0.1, 0.2, 0.5], [0.5, 0.0, 0.5], [0.5, 0.0, 0.5], [0.5, 0.5, 0.5]])
    s = math.sqrt(0.5)
    normals = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [s, 0.0, s], [0.0, 1.0, 0.0], [1.0, 1.0, 1.0] / np.sqrt(3.0)])
    # Top face: its normal is sound, a horizontal one is not; on the x-z edge any normal between
    # +x and +z is sound, +y is not; at the corner the diagonal is.
    np.testing.assert_allclose(planes.normal_error_deg(points, normals), [0.0, 90.0, 0.0, 90.0, 0.0], atol=1e-6)


def test_the_check_refuses_a_window_with_one_bad_contact_and_ignores_unchecked_bodies():
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    planes = {7: ContactPlanes(box)}  # body 8: not checked (contact_planes leaves a None hull out)
    good = (0, 0, 7, -1, -1, (0.0, 0.0, 0.5), (0.0, 0.0, 0.5), (0.0, 0.0, 1.0), -0.001, 5.0)
    bad = good[:7] + ((1.0, 0.0, 0.0),) + good[8:]
    check_contact_normals(worst_normal_error_deg([(good,), (good, good)], planes), "here")
    check_contact_normals(worst_normal_error_deg([(bad[:2] + (8,) + bad[3:],)], planes), "here")  # body 8 is not checked
    with pytest.raises(ContactArtifactError, match=r"90 deg off the surface here"):
        check_contact_normals(worst_normal_error_deg([(good,), (good, bad)], planes), "here")


@pytest.fixture(scope="module")
def apex_simulator():
    """The convex probe on the apex vertex of an icosphere (radius 0.3 m), noise free, on the fixed
    patch (where Bullet left the stale contact; the footprint hull: the last test here)."""
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.3)
    scene = MeshScene(mesh=sphere, point_m=(0.0, 0.0, 0.3), source="icosphere", collision="patch")
    with ProbeSimulator(scene, get_probe("convex"), noise=NoiseModel(force_sd_n=0.0)) as sim:
        yield sim


@pytest.fixture(scope="module")
def stale_apex(apex_simulator):
    """Skip unless this Bullet build leaves the stale contact at the apex, (-0.5, 0) deg (the tests
    that use it check the handling of that failure, not the failure itself)."""
    first = []
    measure = simulator_module.worst_normal_error_deg

    def record(window, planes):
        first.append(measure(window, planes))
        return first[-1]

    simulator_module.worst_normal_error_deg = record
    try:
        apex_simulator.measure(-0.5, 0.0)
    finally:
        simulator_module.worst_normal_error_deg = measure
    if first[0] <= MAX_CONTACT_NORMAL_DEG:
        pytest.skip("this Bullet build leaves no stale contact at the icosphere's apex")


def _within_statics(reading, tilt_deg: float) -> bool:
    # The contact normal is within ~1.3 deg of the axis here (the patch's facets at the apex), so
    # the lateral force is bounded by the tilt and that lean plus the friction cone.
    fx, fy, fz = reading.true_force_n
    return math.hypot(fx, fy) / fz <= math.tan(math.radians(abs(tilt_deg) + 1.5) + math.atan(DEFAULT_FRICTION))


def test_a_stale_contact_that_survives_is_refused_not_read(apex_simulator, stale_apex, monkeypatch):
    # Bullet's narrow phase leaves a contact with a horizontal normal in the manifold here; without
    # the flush the settled reading was fx = -3.7 N at fz = 5 N (37 deg off the axis).
    monkeypatch.setattr("sim.contact_normals.MAX_FLUSHES", 0)  # no flush
    with pytest.raises(ContactArtifactError, match=r"8\d deg off the surface at angles \(-0.5, 0.0\) deg"):
        apex_simulator.measure(-0.5, 0.0)


def _count_flushes(monkeypatch, cls) -> list[int]:
    calls = [0]
    flush = cls._flush_contacts

    def counted(self, *args):
        calls[0] += 1
        return flush(self, *args)

    monkeypatch.setattr(cls, "_flush_contacts", counted)
    return calls


def test_the_stale_contact_is_flushed_and_the_reading_is_sound(apex_simulator, stale_apex, monkeypatch):
    calls = _count_flushes(monkeypatch, ProbeSimulator)
    reading = apex_simulator.measure(-0.5, 0.0)
    assert calls[0] == 2  # before the approach, as every reading, and once at the first settle
    assert _within_statics(reading, -0.5), reading.true_force_n
    calls[0] = 0
    apex_simulator.measure(0.5, 0.0)
    assert calls[0] == 1  # a sound window: no second flush


def test_the_arm_flushes_the_stale_contact_too(stale_apex, monkeypatch):
    from sim.robot import ArmSimulator, get_arm

    calls = _count_flushes(monkeypatch, ArmSimulator)
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.3)
    scene = MeshScene(mesh=sphere, point_m=(0.0, 0.0, 0.3), source="icosphere", collision="patch")
    flushed = 0
    with ArmSimulator(scene, get_probe("convex"), get_arm("iiwa"), noise=NoiseModel(force_sd_n=0.0)) as arm:
        for tilt in np.arange(-1.0, 1.01, 0.25):
            calls[0] = 0
            reading = arm.measure(float(tilt), 0.0)
            flushed += calls[0] > 1
            assert _within_statics(reading, float(tilt)), (tilt, reading.true_force_n)
    assert flushed > 0


def test_every_reading_on_the_apex_is_inside_the_friction_cone(apex_simulator):
    for tilt in np.arange(-3.0, 3.01, 0.25):
        reading = apex_simulator.measure(float(tilt), 0.0)
        assert _within_statics(reading, float(tilt)), (tilt, reading.true_force_n)


def test_sound_windows_lie_on_the_surface_they_touch(monkeypatch):
    # A misplaced hull (a wrong tilt, a body's id mapped to another hull) reads degrees off here.
    worst = []
    measure = simulator_module.worst_normal_error_deg

    def spy(window, planes):
        worst.append(measure(window, planes))
        return worst[-1]

    monkeypatch.setattr(simulator_module, "worst_normal_error_deg", spy)
    for scene in (PlanarPhantom(tilt_deg=(7.0, -4.0)), RoughPhantom(seed=2)):
        for probe in ("linear", "convex"):
            with ProbeSimulator(scene, get_probe(probe)) as sim:
                for a in (-15.0, -0.5, 0.0, 7.0, 15.0):
                    worst.clear()
                    assert sim.measure(a, -4.0).contact
                    assert len(worst) == 1 and worst[0] < 1.0, (scene.name, probe, a, worst)


def test_a_sharp_ridge_is_read_not_refused():
    # A 90-deg roof: the face rests on its edge, whose normals span 45 deg each side, and Bullet's
    # witness points lie on the 1 mm margin's rounding; none of that is a failure.
    verts = np.array([[-0.1, -0.2, -0.1], [0, -0.2, 0], [0.1, -0.2, -0.1], [-0.1, 0.2, -0.1], [0, 0.2, 0], [0.1, 0.2, -0.1]])
    roof = trimesh.Trimesh(verts, np.array([[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]]))
    roof.fix_normals()
    scene = MeshScene(mesh=roof, point_m=(0.0, 0.0, 0.0), source="roof")
    for probe in ("linear", "convex"):
        with ProbeSimulator(scene, get_probe(probe), noise=NoiseModel(force_sd_n=0.0)) as sim:
            for tilt in (5.0, 10.0, 20.0, 30.0):
                reading = sim.measure(tilt, 0.0)
                fx, _, fz = reading.true_force_n
                assert abs(fx) / fz < 0.05, (probe, tilt, reading.true_force_n)  # the edge pushes along the axis


def test_the_cli_refuses_the_reading_in_one_line(stale_apex, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("sim.contact_normals.MAX_FLUSHES", 0)  # no flush
    path = tmp_path / "sphere.stl"
    trimesh.creation.icosphere(subdivisions=5, radius=0.3).export(path)
    argv = ["--surface", "mesh", "--mesh", str(path), "--point", "0", "0", "0.3", "--probe", "convex", "--angles-deg", "-0.5", "0", "--collision", "patch", "--json"]
    with pytest.raises(SystemExit) as info:
        run_cli(PROG, main, argv)
    assert info.value.code == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and err.startswith(f"{PROG}: error: ")
    assert f"allowed: {MAX_CONTACT_NORMAL_DEG:g} deg" in err


def test_a_body_checks_its_patch_and_not_its_table(bodies):
    from sim.body_scene import BodyScene

    scene = BodyScene(body=bodies["H1"], region="right-lower-quadrant", collision="patch")
    with ProbeSimulator(scene, get_probe("linear")) as sim:
        assert len(sim.surface_ids) == 2 and list(sim._contact_planes) == sim.surface_ids[:1]  # the patch, not the table
        planes = sim._contact_planes[sim.surface_ids[0]]
        assert planes.margin_m == pytest.approx(0.001)  # PyBullet's mesh margin, read from the engine
        assert sim.measure(3.0, -2.0).contact
    # The footprint hull is placed per pose: its planes replace the last pose's, the table stays unchecked.
    scene = BodyScene(body=bodies["H1"], region="right-lower-quadrant")
    with ProbeSimulator(scene, get_probe("linear")) as sim:
        assert len(sim.surface_ids) == 1 and sim._contact_planes == {}  # the table alone
        assert sim.measure(3.0, -2.0).contact
        first = sim._posed.body_id
        assert list(sim._contact_planes) == [first] and first not in sim.surface_ids
        sim.measure(-5.0, 4.0)
        assert list(sim._contact_planes) == [sim._posed.body_id]
        assert sim._contact_planes[sim._posed.body_id].margin_m == pytest.approx(0.001)
    assert BodyScene(body=bodies["H1"], region="right-lower-quadrant", collision="trimesh").collision_hulls() == []


def test_the_footprint_hull_reads_the_apex_within_statics(monkeypatch):
    # The hull under the footprint is a new body at every pose; Bullet still leaves the stale
    # contact during the approach at some apex poses (at +0.25 deg here), and the flush clears it:
    # every reading of the sweep is sound and within the statics bound.
    calls = _count_flushes(monkeypatch, ProbeSimulator)
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.3)
    scene = MeshScene(mesh=sphere, point_m=(0.0, 0.0, 0.3), source="icosphere")
    assert scene.collision == "footprint"
    flushed = 0
    with ProbeSimulator(scene, get_probe("convex"), noise=NoiseModel(force_sd_n=0.0)) as sim:
        for tilt in np.arange(-1.0, 1.01, 0.25):
            calls[0] = 0
            reading = sim.measure(float(tilt), 0.0)
            flushed += calls[0] - 1
            assert _within_statics(reading, float(tilt)), (tilt, reading.true_force_n)
    assert flushed <= 2
