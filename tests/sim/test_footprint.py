"""The collision hull that follows the probe (sim/footprint.py, ``collision="footprint"``).

Statics on concave geometry the fixed patch bridges, the hull's extent at each pose, readings
that do not depend on the poses before, and the errors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from sim.errors import ContactLostError, FootprintError, SceneError
from sim.footprint import FOOTPRINT_MARGIN_M, FOOTPRINT_THICKNESS_M, footprint_hull, skin_points
from sim.frames import angle_between_deg, probe_rotation
from sim.probes import get_probe
from sim.scenes import MeshScene, PlanarPhantom
from sim.sensing import NOISELESS
from sim.simulator import ProbeSimulator
from sim.tissue import TissueContact

FRICTIONLESS = TissueContact(friction=0.0)


def _trough(half_angle_deg: float = 8.0) -> trimesh.Trimesh:
    """Two planes rising at ``half_angle_deg`` either side of the line ``x = 0``: a concave crease."""
    xs = np.linspace(-0.1, 0.1, 81)
    ys = np.linspace(-0.1, 0.1, 41)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    Z = np.abs(X) * math.tan(math.radians(half_angle_deg))
    verts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    idx = np.arange(X.size).reshape(X.shape)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return trimesh.Trimesh(verts, faces, process=False)


def _lateral_ratio(scene, probe: str, in_plane_deg: float, out_plane_deg: float = 0.0) -> tuple[float, float]:
    with ProbeSimulator(scene, get_probe(probe), noise=NOISELESS) as sim:
        f = sim.measure(in_plane_deg, out_plane_deg).true_force_n
    return f[0] / f[2], f[1] / f[2]


@pytest.mark.parametrize("probe", ["linear", "convex"])
@pytest.mark.parametrize("theta", [-15.0, -5.0, 5.0, 15.0])
def test_statics_hold_beside_a_step_the_patch_bridges(plate_with_a_step, probe, theta):
    # The step 35 mm away leans the fixed 45 mm patch by about 7 deg; the footprint's hull is the
    # flat plate until the face reaches the step, so frictionless |fx|/fz is tan(theta) within
    # 5 %, for in-plane tilts toward and away from the step; a positive in-plane tilt pushes the
    # tissue along -x_probe (tests/sim/test_sensing.py).
    scene = MeshScene(mesh=plate_with_a_step(), point_m=(0.0, 0.0, 0.0), collision="footprint", tissue=FRICTIONLESS)
    fx, fy = _lateral_ratio(scene, probe, theta)
    assert fx == pytest.approx(-math.tan(math.radians(theta)), rel=0.05), fx
    assert abs(fy) < 1e-3


def test_the_footprint_does_not_lean_where_the_patch_bridges(plate_with_a_step):
    patch = MeshScene(mesh=plate_with_a_step(), point_m=(0.0, 0.0, 0.0), collision="patch")
    footprint = MeshScene(mesh=plate_with_a_step(), point_m=(0.0, 0.0, 0.0))  # the default
    assert angle_between_deg(patch.collision_normal(), patch.true_normal()) > 5.0
    for probe in ("linear", "convex"):
        assert angle_between_deg(footprint.collision_normal(get_probe(probe)), footprint.true_normal()) < 1e-6
    # And the reading feels it: upright, frictionless, the fixed patch pushes the probe sideways.
    assert abs(_lateral_ratio(MeshScene(mesh=plate_with_a_step(), point_m=(0.0, 0.0, 0.0), tissue=FRICTIONLESS, collision="patch"), "linear", 0.0)[0]) > 0.05
    assert abs(_lateral_ratio(MeshScene(mesh=plate_with_a_step(), point_m=(0.0, 0.0, 0.0), collision="footprint", tissue=FRICTIONLESS), "linear", 0.0)[0]) < 1e-3


@pytest.mark.parametrize("probe", ["linear", "convex"])
def test_a_face_across_a_trough_rests_on_both_sides_symmetrically(probe):
    # A rigid face across a concave crease rests on both slopes: upright it reads no lateral force
    # (the bisector is the crease's normal), and mirrored in-plane tilts read mirrored forces.
    scene = MeshScene(mesh=_trough(), point_m=(0.0, 0.0, 0.0), collision="footprint", tissue=FRICTIONLESS)
    upright = _lateral_ratio(scene, probe, 0.0)
    assert abs(upright[0]) < 2e-3 and abs(upright[1]) < 1e-3
    plus, minus = _lateral_ratio(scene, probe, 4.0)[0], _lateral_ratio(scene, probe, -4.0)[0]
    assert plus < 0.0 and plus == pytest.approx(-minus, abs=2e-3)


@pytest.mark.parametrize("angles", [(0.0, 0.0), (30.0, 0.0), (-20.0, 25.0)])
def test_the_hull_covers_the_prism_under_the_probe(angles):
    scene = MeshScene(mesh=_trough(), point_m=(0.0, 0.0, 0.0), collision="footprint")
    probe = get_probe("linear")
    r = probe_rotation(*angles, scene.nominal)
    hull = scene.posed_hull(r, probe)
    local = (hull.vertices - scene.contact_point_m) @ r
    hx, hy = (h + FOOTPRINT_MARGIN_M for h in probe.footprint_half_m)
    assert np.all(np.abs(local[:, 0]) <= hx + 1e-12) and np.all(np.abs(local[:, 1]) <= hy + 1e-12)
    # ... and reaches its edges (the candidates are 2 mm apart), a solid at least the prism's
    # thickness deep along the axis.
    assert np.abs(local[:, 0]).max() > hx - 0.003 and np.abs(local[:, 1]).max() > hy - 0.003
    assert np.ptp(local[:, 2]) >= FOOTPRINT_THICKNESS_M - 1e-9


def test_a_reading_does_not_depend_on_the_poses_before():
    def scene():
        return MeshScene(mesh=_trough(), point_m=(0.002, 0.0, 0.0), collision="footprint")

    with ProbeSimulator(scene(), get_probe("linear"), noise=NOISELESS) as sim:
        fresh = sim.measure(6.0, -3.0).true_force_n
    with ProbeSimulator(scene(), get_probe("linear"), noise=NOISELESS) as sim:
        sim.measure(-12.0, 9.0)
        sim.measure(0.0, 0.0)
        after = sim.measure(6.0, -3.0).true_force_n
    np.testing.assert_allclose(after, fresh, atol=1e-9)


def test_footprint_errors_are_typed():
    scene = MeshScene(mesh=_trough(), point_m=(0.0, 0.0, 0.0), collision="footprint")
    probe = get_probe("linear")
    r = probe_rotation(0.0, 0.0, scene.nominal)
    points = skin_points(scene.surface_mesh, scene.contact_point_m, r[:, 2], radius_m=0.03)
    with pytest.raises(FootprintError, match="footprint reaches beyond the 30 mm"):
        footprint_hull(points, scene.contact_point_m, probe_rotation(40.0, 0.0, scene.nominal), probe, radius_m=0.03)
    with pytest.raises(ContactLostError, match="fewer than 3 skin points"):
        footprint_hull(points + [0.5, 0.0, 0.0], scene.contact_point_m, r, probe)
    with pytest.raises(SceneError, match="unknown collision geometry 'hull'; allowed: patch, footprint"):
        MeshScene(mesh=_trough(), point_m=(0.0, 0.0, 0.0), collision="hull")
    with pytest.raises(SceneError, match="does not follow the probe"):
        PlanarPhantom().posed_hull(r, probe)


def test_describe_names_the_collision():
    d = MeshScene(mesh=_trough(), point_m=(0.0, 0.0, 0.0), collision="footprint").describe()
    assert d["collision"] == "footprint" and d["footprint_margin_mm"] == FOOTPRINT_MARGIN_M * 1e3 and "patch_radius_mm" not in d
    d = MeshScene(mesh=_trough(), point_m=(0.0, 0.0, 0.0), collision="patch").describe()
    assert d["collision"] == "patch" and "footprint_margin_mm" not in d
    # The rough phantom keeps the fixed patch by default (README, Bodies), meshes take the footprint.
    from sim.scenes import RoughPhantom

    assert RoughPhantom().describe()["collision"] == "patch" and MeshScene(mesh=_trough()).collision == "footprint"


def test_footprint_half_extents():
    assert get_probe("linear").footprint_half_m == (0.02, 0.005)
    assert get_probe("convex").footprint_half_m == (0.01, 0.005)


def test_the_run_record_reads_the_lean_under_its_own_probe():
    # The footprint hull depends on the probe: the convex tip's 20 mm footprint bridges less of a
    # dip than the 40 mm face (a 10 mm dip 39 mm wide, under the contact point).
    from studies.normalization import collision_normal_error_deg

    xs = np.linspace(-0.08, 0.08, 41)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    n = len(xs)
    a = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    faces = np.concatenate([np.column_stack([a, a + n, a + 1]), np.column_stack([a + 1, a + n, a + n + 1])])
    mesh = trimesh.Trimesh(np.column_stack([X.ravel(), Y.ravel(), (0.01 * np.sin(X / 0.02) * np.cos(Y / 0.03)).ravel()]), faces)
    scene = MeshScene(mesh=mesh, point_m=(-0.03, 0.02, -0.0078))
    linear, convex = (collision_normal_error_deg(scene, get_probe(p)) for p in ("linear", "convex"))
    assert linear == pytest.approx(angle_between_deg(scene.collision_normal(get_probe("linear")), scene.true_normal()), abs=1e-6)
    assert convex == pytest.approx(angle_between_deg(scene.collision_normal(get_probe("convex")), scene.true_normal()), abs=1e-6)
    assert convex < linear - 2.0, (linear, convex)
    assert collision_normal_error_deg(scene) == linear  # no probe: the linear one's


def test_no_hull_at_the_nominal_pose_is_refused_before_the_first_reading(monkeypatch):
    # A footprint scene builds the nominal pose's hull in check_probe (the simulator's first
    # step), so a scene with no skin under the probe fails there, as a SceneError, not at the
    # first reading of a run.
    import sim.footprint

    scene = MeshScene(mesh=_trough(), point_m=(0.0, 0.0, 0.0))
    scene.check_probe(get_probe("linear"))  # sound

    def no_skin(*args, **kwargs):
        raise ContactLostError("fewer than 3 skin points lie under the probe's footprint")

    monkeypatch.setattr(sim.footprint, "footprint_hull", no_skin)
    with pytest.raises(SceneError, match="no collision hull under the convex probe at the nominal pose: fewer than 3"):
        ProbeSimulator(scene, get_probe("convex"))


def test_a_reading_does_not_depend_on_the_mesh_files_face_order():
    # The same sphere with its faces (and so its vertices) in another order, as another exporter
    # writes it: at 14.63 deg the linear face rests on a hull facet, where Bullet keeps the first
    # of tied support vertices (-1.11 N against -0.80 N before the hull's vertices were sorted).
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.15)
    order = np.random.default_rng(0).permutation(len(sphere.faces))
    shuffled = trimesh.Trimesh(sphere.vertices[sphere.faces[order]].reshape(-1, 3), np.arange(3 * len(order)).reshape(-1, 3))
    shuffled.merge_vertices()
    readings = []
    for mesh in (sphere, shuffled):
        with ProbeSimulator(MeshScene(mesh=mesh, point_m=(0.0, 0.0, 0.15)), get_probe("linear"), noise=NOISELESS) as sim:
            readings.append(np.concatenate([sim.measure(a, 0.0).true_force_n for a in (14.633497, -17.0, 5.0)]))
    assert not np.array_equal(sphere.faces, shuffled.faces)
    np.testing.assert_array_equal(readings[0], readings[1])
