"""Scenes and ground truth (sim/scenes.py, sim/ground_truth.py): analytic vs ray-cast normals."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import trimesh

from sim.errors import SceneError
from sim.frames import angle_between_deg, angles_for_axis, probe_axis, probe_rotation
from sim.scenes import PATCH_RADIUS_M, MeshScene, PlanarPhantom, RoughPhantom, TiltedPhantom, beyond_mm
from sim.tissue import TissueContact


@pytest.mark.parametrize("tilt", [(0.0, 0.0), (10.0, 0.0), (0.0, -12.0), (7.0, 5.0), (-20.0, 15.0)])
def test_tilted_analytic_normal_matches_ray_cast(tilt):
    scene = TiltedPhantom(tilt_deg=tilt)
    assert angle_between_deg(scene.true_normal(), scene.ray_cast_normal()) < 1e-6


@pytest.mark.parametrize("tilt", [(10.0, 0.0), (0.0, -12.0), (7.0, 5.0)])
def test_tilt_angles_are_the_probe_angles_of_the_normal(tilt):
    scene = TiltedPhantom(tilt_deg=tilt)
    assert angle_between_deg(probe_axis(*tilt), -scene.true_normal()) < 1e-9
    np.testing.assert_allclose(angles_for_axis(-scene.true_normal()), tilt, atol=1e-9)


def test_rough_phantom_is_seeded_and_has_a_flat_mean_plane():
    a, b, c = RoughPhantom(seed=1), RoughPhantom(seed=1), RoughPhantom(seed=2)
    np.testing.assert_array_equal(a.heights_m, b.heights_m)
    assert not np.array_equal(a.heights_m, c.heights_m)
    assert a.heights_m.std() == pytest.approx(a.rms_m, rel=1e-6)
    np.testing.assert_array_equal(a.true_normal(), [0.0, 0.0, 1.0])
    # The local normal at the contact differs from the mean plane's (that is the point of it).
    assert angle_between_deg(a.ray_cast_normal(), a.true_normal()) > 0.0
    assert abs(a.contact_point_m[2]) < 5 * a.rms_m


def test_mesh_scene_normal_on_a_sphere():
    r = 0.15
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=r)
    sphere.apply_translation((0.0, 0.0, -r))
    x, y = 0.03, -0.02
    z = math.sqrt(r * r - x * x - y * y) - r
    scene = MeshScene(mesh=sphere, point_m=(x, y, z))
    analytic = np.array([x, y, z + r]) / r
    # A face normal differs from the sphere's by at most about the angle a triangle subtends.
    facet_deg = math.degrees(sphere.edges_unique_length.mean() / r)
    assert angle_between_deg(scene.true_normal(), analytic) < facet_deg


@pytest.mark.parametrize("slope_deg, refused", [(58.0, False), (62.0, True), (89.0, True)])
def test_a_mesh_point_steeper_than_the_body_regions_allow_is_refused(slope_deg, refused):
    # Skin more than 60 deg from horizontal faces sideways: a face coming down from +z would reach
    # past the sphere's outline, which the edge check called "the edge" of a closed sphere.
    r = 0.15
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=r)
    a = math.radians(slope_deg)
    point = (r * math.sin(a), 0.0, r * math.cos(a))
    if not refused:
        tilt = angle_between_deg(MeshScene(mesh=sphere, point_m=point).true_normal(), [0.0, 0.0, 1.0])
        assert tilt == pytest.approx(slope_deg, abs=1.0)
        return
    with pytest.raises(SceneError, match=r"there is \d+\.\d deg from horizontal; allowed: up to 60 \(the probe comes down from \+z"):
        MeshScene(mesh=sphere, point_m=point)


def _polygonal_cylinder(radius: float, sections: int) -> trimesh.Trimesh:
    """A cylinder of ``sections`` flat facets, its axis along y, its top at z = radius."""
    cyl = trimesh.creation.cylinder(radius=radius, height=0.4, sections=sections)
    cyl.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [1.0, 0.0, 0.0]))
    return cyl


def test_footprint_ground_truth_is_the_smooth_normal_under_facets_narrower_than_the_face():
    # 48 facets of 7.5 deg, 15.7 mm wide: the 40 mm face spans more than two of them. The ray
    # truth is the one facet under the point (up to half a facet's angle off the round cylinder);
    # the footprint's mean is the round cylinder's normal there.
    r = 0.12
    cyl = _polygonal_cylinder(r, 48)
    ray_off, foot_off = [], []
    for deg in range(1, 15):
        t = math.radians(deg)
        smooth = np.array([math.sin(t), 0.0, math.cos(t)])
        ray = MeshScene(mesh=cyl, point_m=tuple(r * smooth))
        foot = MeshScene(mesh=cyl, point_m=tuple(r * smooth), ground_truth="footprint")
        d = foot.describe()
        assert d["ground_truth"] == "footprint" and ray.describe()["ground_truth"] == "ray"
        assert np.allclose(d["ray_normal"], ray.true_normal(), atol=1e-8)
        assert np.allclose(d["footprint_normal"], foot.true_normal(), atol=1e-8)
        assert d["ray_vs_footprint_deg"] == pytest.approx(angle_between_deg(ray.true_normal(), foot.true_normal()), abs=1e-3)
        ray_off.append(angle_between_deg(ray.true_normal(), smooth))
        foot_off.append(angle_between_deg(foot.true_normal(), smooth))
    assert max(ray_off) > 3.0  # the facet: up to 3.75 deg off
    assert max(foot_off) < 0.6, foot_off


def _noisy_sphere(radius: float, noise_m: float, seed: int = 0) -> trimesh.Trimesh:
    """An icosphere (5.7 mm triangles at 150 mm) with seeded radial vertex noise, top at z = 0."""
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=radius)
    scale = 1.0 + np.random.default_rng(seed).normal(0.0, noise_m / radius, size=(len(sphere.vertices), 1))
    noisy = trimesh.Trimesh(sphere.vertices * scale, sphere.faces)
    noisy.apply_translation((0.0, 0.0, -radius))
    return noisy


@pytest.mark.parametrize("collision", ["patch", "footprint"])
def test_which_ground_truth_the_collision_patch_is_nearer_depends_on_the_mesh(collision):
    # Skin rougher than the face (0.4 mm of noise on 5.7 mm triangles): the face rests on the
    # highest bumps, nearer the mean under it than the one triangle under the point. On a convex
    # surface of flat facets (a 48-facet cylinder) it lies flush on one facet, the ray's (README,
    # "The default method": the runs against either truth).
    to_footprint, to_ray = [], []
    for seed in range(5):
        mesh = _noisy_sphere(0.15, 0.0004, seed)
        for deg in (3.0, 6.0, 9.0):
            t = math.radians(deg)
            d = (rough := MeshScene(mesh=mesh, point_m=(0.15 * math.sin(t), 0.0, 0.15 * (math.cos(t) - 1.0)), collision=collision)).describe()
            to_footprint.append(angle_between_deg(rough.collision_normal(), d["footprint_normal"]))
            to_ray.append(angle_between_deg(rough.collision_normal(), d["ray_normal"]))
    # Measured: 2.2 vs 5.9 deg on average on the patch, the footprint nearer at all 15 points;
    # 2.5 vs 5.5 on the footprint's hull, at 14.
    assert np.mean(to_footprint) < 0.5 * np.mean(to_ray), (to_footprint, to_ray)
    assert sum(f < r for f, r in zip(to_footprint, to_ray)) >= 13
    t = math.radians(7.0)
    faceted = MeshScene(
        mesh=_polygonal_cylinder(0.12, 48), point_m=(0.12 * math.sin(t), 0.0, 0.12 * math.cos(t)), ground_truth="footprint", collision=collision
    )
    d = faceted.describe()
    assert d["ray_vs_footprint_deg"] > 3.0
    assert angle_between_deg(faceted.collision_normal(), d["ray_normal"]) < 0.1


def test_footprint_ground_truth_on_a_plane_is_the_plane_and_a_bad_name_is_refused():
    plane = trimesh.creation.box((0.3, 0.3, 0.05))
    plane.apply_translation((0.0, 0.0, -0.025))
    plane.apply_transform(trimesh.transformations.rotation_matrix(math.radians(8.0), [0.0, 1.0, 0.0]))
    scene = MeshScene(mesh=plane, point_m=(0.0, 0.0, 0.0), ground_truth="footprint")
    assert scene.describe()["ray_vs_footprint_deg"] == pytest.approx(0.0, abs=1e-4)
    assert angle_between_deg(scene.true_normal(), [math.sin(math.radians(8.0)), 0.0, math.cos(math.radians(8.0))]) < 1e-4
    with pytest.raises(SceneError, match="unknown ground truth 'smooth'; allowed: ray, footprint"):
        MeshScene(mesh=plane, point_m=(0.0, 0.0, 0.0), ground_truth="smooth")


def test_a_face_over_the_edge_of_an_open_mesh_is_refused_before_a_reading():
    from sim.probes import get_probe
    from sim.simulator import ProbeSimulator

    sheet = trimesh.creation.box((0.3, 0.3, 0.01))
    sheet.apply_translation((0.0, 0.0, -0.005))
    sheet.update_faces(sheet.face_normals[:, 2] > 0.5)  # the top alone: an open scan's patch
    sheet.remove_unreferenced_vertices()
    linear, convex = get_probe("linear"), get_probe("convex")
    near_edge = MeshScene(mesh=sheet, point_m=(0.14, 0.0, 0.0), source="sheet.stl")
    # The linear face reaches 20 mm along x: 10 mm over; the convex tip's 10 mm stays on it.
    with pytest.raises(SceneError, match=r"the linear probe's face would hang over the edge of 'sheet.stl' \(10 of its 45 face points"):
        ProbeSimulator(near_edge, linear)
    near_edge.check_probe(convex)
    MeshScene(mesh=sheet, point_m=(0.125, 0.0, 0.0)).check_probe(linear)
    # Along y the face is 10 mm wide: 3 mm from the edge is on it, 5 mm over is not.
    MeshScene(mesh=sheet, point_m=(0.0, 0.145, 0.0)).check_probe(linear)
    with pytest.raises(SceneError, match="hang over the edge"):
        MeshScene(mesh=sheet, point_m=(0.0, 0.149, 0.0)).check_probe(linear)


def test_an_off_mesh_distance_never_reads_as_the_limit():
    """5.04 mm from the surface against the 5 mm limit: the message says 5.04, not 5.0."""
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    with pytest.raises(SceneError, match=r"is 5\.04 mm from the mesh .*; allowed: within 5 mm"):
        MeshScene(mesh=box, point_m=(0.0, 0.0, 0.05 - 0.00504))
    assert beyond_mm(0.0051) == "5.1" and beyond_mm(0.005000004) == "5.000004" and beyond_mm(0.0994) == "99.4"


def test_mesh_scene_rejects_a_point_off_the_mesh():
    sphere = trimesh.creation.icosphere(radius=0.1)
    # Inside the bounding box, at the centre: the closest-point distance (to a flat facet of the
    # icosphere, under its 100 mm radius).
    with pytest.raises(SceneError, match=r"is 99.5 mm from the mesh"):
        MeshScene(mesh=sphere, point_m=(0.0, 0.0, 0.0))
    with pytest.raises(SceneError, match=r"lies outside the bounds of the mesh .* by 0.2 m; allowed: within 5 mm"):
        MeshScene(mesh=sphere, point_m=(0.0, 0.0, 0.3))
    # Far outside: no overflow warning, and the point as given (it read [inf, 0.0, 0.0]).
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SceneError, match=r"contact point \[1e\+308, 0, 0\] m lies outside the bounds"):
            MeshScene(mesh=sphere, point_m=(1e308, 0.0, 0.0))


def test_mesh_scene_refuses_a_point_on_the_underside_of_a_closed_mesh():
    # The ray-cast normal is oriented against the ray whatever the winding, so only the surface
    # above tells the underside from the top: the probe coming down meets the top first.
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    with pytest.raises(SceneError, match="under another surface"):
        MeshScene(mesh=sphere, point_m=(0.01, 0.0, -0.0995))
    top = MeshScene(mesh=sphere, point_m=(0.01, 0.0, 0.0995))
    assert top.contact_point_m[2] > 0.09
    assert top.true_normal()[2] > 0.9


def _box(extents, top_z=0.0):
    box = trimesh.creation.box(extents=extents)  # 12 triangles
    box.apply_translation((0.0, 0.0, top_z - extents[2] / 2))
    return box


def test_mesh_scene_refuses_a_point_snapped_far_along_the_vertical():
    # 2 mm from the wall of a 0.3 m box, so close enough to the mesh, but 30 mm below its top:
    # the vertical snap would have moved it onto the top face.
    box = _box((0.3, 0.3, 0.1))
    with pytest.raises(SceneError, match=r"is 30\.0 mm below the surface .* along the vertical"):
        MeshScene(mesh=box, point_m=(0.148, 0.0, -0.03))
    assert MeshScene(mesh=box, point_m=(0.148, 0.0, -0.004)).contact_point_m[2] == pytest.approx(0.0)


def test_mesh_scene_refuses_a_mesh_in_millimetres():
    with pytest.raises(SceneError, match=r"spans 300 m; .* at most 10 m \(a mesh in millimetres\?"):
        MeshScene(mesh=_box((300.0, 300.0, 100.0)), point_m=(10.0, 10.0, 0.0))


def test_a_few_large_triangles_make_a_small_patch():
    """A 3 m box of 12 triangles: cut whole to 4 mm it took 2 GB; only its patch is cut now."""
    scene = MeshScene(mesh=_box((3.0, 3.0, 0.1)), point_m=(0.0, 0.0, 0.0), collision="patch")
    hull = scene.patch_hull
    lateral = np.linalg.norm(hull.vertices[:, :2], axis=1)
    assert lateral.max() < 0.046 and len(hull.vertices) < 2000
    assert angle_between_deg(scene.collision_normal(), [0.0, 0.0, 1.0]) < 1e-9


def test_mesh_file_with_a_non_finite_vertex_is_refused(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 0\nf 1 2 3\nf 2 3 4\n")
    with pytest.raises(SceneError, match="has 1 vertices with non-finite coordinates"):
        MeshScene.from_file(str(path), (0.1, 0.1, 0.0))


def test_mesh_file_errors(tmp_path):
    with pytest.raises(SceneError, match="does not exist"):
        MeshScene.from_file(str(tmp_path / "none.obj"), (0, 0, 0))
    bad = tmp_path / "bad.stl"
    bad.write_bytes(b"\x00\x01 not a mesh")
    with pytest.raises(SceneError):
        MeshScene.from_file(str(bad), (0, 0, 0))


def test_a_format_trimesh_does_not_read_is_named_with_the_allowed_ones(tmp_path):
    path = tmp_path / "scan.foo"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(SceneError, match=r"trimesh does not read '\.foo' files; allowed: \.obj, \.stl"):
        MeshScene.from_file(str(path), (0.1, 0.1, 0.0))
    path.rename(tmp_path / "scan.tar.gz")  # a suffix of two parts is one of trimesh's formats
    with pytest.raises(SceneError, match="does not parse as GZ"):
        MeshScene.from_file(str(tmp_path / "scan.tar.gz"), (0.1, 0.1, 0.0))


def test_a_file_that_does_not_parse_says_which_format_it_was_read_as(tmp_path):
    # trimesh's own message for a face naming a missing vertex is "index 2 is out of bounds ...".
    path = tmp_path / "short.obj"
    path.write_text("v 0 0 0\nv 1 0\nf 1 2 3\n")
    with pytest.raises(SceneError, match=r"'.*short\.obj': it does not parse as OBJ \(trimesh: "):
        MeshScene.from_file(str(path), (0.1, 0.1, 0.0))


@pytest.mark.parametrize("tilt", [(50.0, 0.0), (0.0, float("nan"))])
def test_bad_tilt(tilt):
    with pytest.raises(SceneError):
        TiltedPhantom(tilt_deg=tilt)


@pytest.mark.parametrize("kw", [{"friction": -0.1}, {"stiffness_n_per_m": 0.0}, {"friction": float("inf")}])
def test_bad_tissue(kw):
    with pytest.raises(ValueError):
        TissueContact(**kw)


def test_collision_normal_of_a_box_phantom_is_its_true_normal():
    scene = TiltedPhantom(tilt_deg=(6.0, -3.0), tissue=TissueContact(friction=0.0))
    assert np.allclose(scene.collision_normal(), scene.true_normal())
    # ... and what a frictionless, noiseless reading is pushed back along, at any pose.
    from sim.probes import get_probe
    from sim.sensing import NOISELESS
    from sim.simulator import ProbeSimulator

    with ProbeSimulator(scene, get_probe("linear"), noise=NOISELESS) as sim:
        reading = sim.measure(2.0, 1.0)
    push = -probe_rotation(2.0, 1.0, scene.nominal) @ np.asarray(reading.true_force_n)
    assert angle_between_deg(push, scene.collision_normal()) < 0.05


@pytest.mark.parametrize("seed", [2, 3])
def test_rough_phantom_collision_normal_is_what_a_frictionless_reading_feels(seed):
    # The probe meets the convex patch, not the mean plane: pressed untilted, without friction or
    # noise, the force points along the patch's facet under the contact, which leans off the
    # ground truth (the mean plane's +z).
    from sim.probes import get_probe
    from sim.sensing import NOISELESS
    from sim.simulator import ProbeSimulator

    scene = RoughPhantom(seed=seed, tissue=TissueContact(friction=0.0))
    with ProbeSimulator(scene, get_probe("linear"), noise=NOISELESS) as sim:
        reading = sim.measure(0.0, 0.0)
    # The reading is the force the probe exerts on the tissue: the tissue pushes back along -f.
    push = -probe_rotation(0.0, 0.0, scene.nominal) @ np.asarray(reading.true_force_n)
    normal = scene.collision_normal()
    assert angle_between_deg(push, normal) < 0.05
    assert angle_between_deg(normal, scene.true_normal()) > 0.3


def test_sphere_collision_normal_follows_the_sphere():
    mesh = trimesh.creation.icosphere(subdivisions=5, radius=0.15)
    mesh.apply_translation((0.0, 0.0, -0.15))
    point = np.array([0.15 * math.sin(math.radians(6.0)), 0.0, 0.15 * math.cos(math.radians(6.0)) - 0.15])
    scene = MeshScene(mesh=mesh, point_m=tuple(point), collision="patch")
    # The patch is the sphere's surface itself (locally convex): the normal is one of the patch
    # hull's facets, and within a facet's angular size of the analytic normal.
    normal = scene.collision_normal()
    assert np.isclose(np.abs(scene.patch_hull.face_normals @ normal).max(), 1.0)
    assert angle_between_deg(normal, (point - np.array([0.0, 0.0, -0.15])) / 0.15) < 1.0


def test_patch_radius_sets_what_the_patch_bridges(plate_with_a_step):
    # At the default 45 mm the hull reaches the step 35 mm away and bridges it (its facet under
    # the contact leans toward the step); at 30 mm the patch is the flat plate alone.
    wide = MeshScene(mesh=plate_with_a_step(), point_m=(0.0, 0.0, 0.0), collision="patch")
    narrow = MeshScene(mesh=plate_with_a_step(), point_m=(0.0, 0.0, 0.0), patch_radius_m=0.03, collision="patch")
    assert wide.patch_radius_m == PATCH_RADIUS_M and wide.describe()["patch_radius_mm"] == 45.0
    assert narrow.describe()["patch_radius_mm"] == 30.0
    assert angle_between_deg(wide.collision_normal(), wide.true_normal()) > 5.0
    assert angle_between_deg(narrow.collision_normal(), narrow.true_normal()) < 1e-6
    for scene in (wide, narrow):
        lateral = np.linalg.norm(scene.patch_hull.vertices[:, :2], axis=1)
        assert scene.patch_radius_m - 0.005 < lateral.max() < scene.patch_radius_m


def test_a_frictionless_reading_feels_only_the_patch(plate_with_a_step):
    # Statics on the narrow patch: the force is pushed back along the plate's normal, which the
    # step 35 mm away does not change; on the wide one it leans with the bridged facet.
    from sim.probes import get_probe
    from sim.sensing import NOISELESS
    from sim.simulator import ProbeSimulator

    pushes = {}
    for radius in (0.03, 0.045):
        scene = MeshScene(
            mesh=plate_with_a_step(), point_m=(0.0, 0.0, 0.0), patch_radius_m=radius, tissue=TissueContact(friction=0.0), collision="patch"
        )
        with ProbeSimulator(scene, get_probe("linear"), noise=NOISELESS) as sim:
            reading = sim.measure(0.0, 0.0)
        pushes[radius] = -probe_rotation(0.0, 0.0, scene.nominal) @ np.asarray(reading.true_force_n)
        assert angle_between_deg(pushes[radius], scene.collision_normal()) < 0.05
    assert angle_between_deg(pushes[0.03], [0.0, 0.0, 1.0]) < 0.05
    assert pushes[0.045][0] < 0.0  # bridged facet rises toward +x: the push leans to -x


@pytest.mark.parametrize("radius", [0.005, 0.2, float("nan"), float("inf"), "wide", "0.03", True, None])
def test_bad_patch_radius(radius):
    with pytest.raises(SceneError, match=r"patch radius must be a number of metres in \[0.01, 0.1\]"):
        RoughPhantom(patch_radius_m=radius)


def _height_field(fn, size_m: float = 0.16, step_m: float = 0.004) -> trimesh.Trimesh:
    """A square height field ``z = fn(x, y)`` triangulated on a regular grid, skin facing +z."""
    xs = np.linspace(-size_m / 2, size_m / 2, int(round(size_m / step_m)) + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    n = len(xs)
    a = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    faces = np.concatenate([np.column_stack([a, a + n, a + 1]), np.column_stack([a + 1, a + n, a + n + 1])])
    return trimesh.Trimesh(np.column_stack([X.ravel(), Y.ravel(), fn(X, Y).ravel()]), faces)


def _waves(x, y):
    return 0.01 * np.sin(x / 0.02) * np.cos(y / 0.03)


def test_collision_normal_is_the_facet_a_probe_meets_over_a_deep_dip():
    # In a 10 mm deep trough the 45 mm hull bridges the skin by more than half its 10 mm prism:
    # the hit nearest the contact point was the hull's far side (the skin's own shape, 0.2 deg
    # off the truth), while the probe rests on the bridge; the frictionless push says which.
    from sim.probes import get_probe
    from sim.sensing import NOISELESS
    from sim.simulator import ProbeSimulator

    x, y = -0.03, 0.02
    scene = MeshScene(mesh=_height_field(_waves), point_m=(x, y, float(_waves(x, y))), tissue=TissueContact(friction=0.0), collision="patch")
    with ProbeSimulator(scene, get_probe("linear"), noise=NOISELESS) as sim:
        reading = sim.measure(0.0, 0.0)
    push = -probe_rotation(0.0, 0.0, scene.nominal) @ np.asarray(reading.true_force_n)
    assert angle_between_deg(push, scene.collision_normal()) < 0.05
    assert angle_between_deg(scene.collision_normal(), scene.true_normal()) > 5.0


def test_a_contact_point_on_a_grid_line_of_a_mesh_file(tmp_path, monkeypatch):
    # Read from STL (float32 vertices), the numpy ray engine misses a vertical ray along the edge
    # between two triangles at y = 0; the ray is retried a tenth of a micrometre to the side,
    # and the hit is still on the edge: the normal is the mean of the two triangles'.
    import sim.ground_truth

    path = tmp_path / "waves.stl"
    _height_field(_waves).export(path)
    x = -0.025
    point = (x, 0.0, float(_waves(x, 0.0)))
    scene = MeshScene.from_file(str(path), point)
    sides = [MeshScene.from_file(str(path), (x, dy, point[2])).true_normal() for dy in (-1e-5, 1e-5)]
    assert angle_between_deg(sides[0], sides[1]) > 0.01  # two triangles meet there
    assert angle_between_deg(scene.true_normal(), sides[0] + sides[1]) < 1e-6
    mesh = trimesh.load(path)  # processed as trimesh loads by default: this one misses unnudged
    monkeypatch.setattr(sim.ground_truth, "NUDGE_M", 0.0)
    if not isinstance(scene.ray_engine, trimesh.ray.ray_triangle.RayMeshIntersector):
        pytest.skip("Embree is installed: the miss is the numpy engine's")
    with pytest.raises(SceneError, match="no surface"):
        MeshScene(mesh=mesh, point_m=point)
    monkeypatch.undo()
    assert angle_between_deg(MeshScene(mesh=mesh, point_m=point).true_normal(), scene.true_normal()) < 1e-4


def test_a_patch_narrower_than_the_probe_is_refused_before_the_scene_is_built():
    from sim.probes import get_probe
    from sim.simulator import ProbeSimulator

    linear, convex = get_probe("linear"), get_probe("convex")
    assert linear.reach_m == pytest.approx(math.hypot(0.020, 0.005))
    scene = RoughPhantom(patch_radius_m=0.015)
    scene.check_probe(convex)  # 11.2 mm: held
    with pytest.raises(SceneError, match=r"patch radius 15 mm is smaller than the linear probe's reach.*at least 20.62 mm"):
        ProbeSimulator(scene, linear)
    RoughPhantom(patch_radius_m=0.02062).check_probe(linear)  # the least radius the message names
    TiltedPhantom().check_probe(linear)  # a box holds any probe


def _sphere_scene(point=(0.0, 0.0, 0.1)) -> MeshScene:
    return MeshScene(mesh=trimesh.creation.icosphere(subdivisions=4, radius=0.1), point_m=point)


@pytest.mark.parametrize(
    ("make", "attribute", "value"),
    [
        (lambda: TiltedPhantom(tilt_deg=(5.0, 3.0)), "tilt_deg", (10.0, 0.0)),
        (lambda: RoughPhantom(seed=1), "seed", 2),
        (lambda: RoughPhantom(seed=1), "tissue", TissueContact(friction=0.5)),
        (_sphere_scene, "point_m", (0.01, 0.0, 0.1)),
    ],
)
def test_a_built_scene_refuses_a_new_attribute_value_and_replace_builds_another(make, attribute, value):
    import dataclasses

    scene = make()
    before = scene.describe()
    with pytest.raises(SceneError, match=f"fixed once built, so '{attribute}' cannot be set"):
        setattr(scene, attribute, value)
    # The refused value changed neither the description nor the geometry behind it.
    assert scene.describe() == before
    other = dataclasses.replace(scene, **{attribute: value})
    assert other.describe() != before or attribute == "tissue"
    if attribute == "tissue":
        assert other.tissue.friction == 0.5 and scene.tissue.friction != 0.5


def test_a_tilt_given_to_replace_moves_the_normal_as_well_as_the_description():
    import dataclasses

    moved = dataclasses.replace(TiltedPhantom(tilt_deg=(5.0, 3.0)), tilt_deg=(-4.0, 7.0))
    assert np.allclose(angles_for_axis(-moved.true_normal()), (-4.0, 7.0), atol=1e-9)
    assert np.allclose(angles_for_axis(-moved.ray_cast_normal()), (-4.0, 7.0), atol=1e-6)


def test_arrays_a_scene_hands_out_are_read_only_and_a_callers_array_stays_writable():
    rough = RoughPhantom(seed=2)
    arrays = [rough.contact_point_m, rough.heights_m, rough.nominal]
    arrays += [PlanarPhantom().contact_point_m, TiltedPhantom(tilt_deg=(5.0, 0.0)).contact_point_m]  # were writable
    for array in arrays:
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
    point = np.array([0.0, 0.0, 0.1])
    sphere = _sphere_scene(point)
    point[0] = 0.05  # the caller's array is still theirs
    assert sphere.point_m[0] == 0.0 and sphere.contact_point_m[0] == pytest.approx(0.0, abs=1e-12)
    # A copy is the caller's to change.
    copied = rough.contact_point_m.copy()
    copied[0] = 1.0
    assert rough.contact_point_m[0] == pytest.approx(0.0, abs=1e-12)


def test_a_pickled_scene_comes_back_sealed_with_the_same_geometry():
    import pickle

    rough = RoughPhantom(seed=4)
    back = pickle.loads(pickle.dumps(rough))
    assert np.array_equal(back.heights_m, rough.heights_m) and np.array_equal(back.contact_point_m, rough.contact_point_m)
    for array in (back.heights_m, back.contact_point_m):  # pickle had given them back writable
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
    with pytest.raises(SceneError, match="fixed once built"):
        back.rms_m = 0.001
