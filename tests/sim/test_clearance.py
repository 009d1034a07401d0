"""Tests of sim/clearance.py and of the arm keeping clear of the body (sim/robot.py)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from sim.clearance import HORIZON_M, OBSTACLE_MAX_EDGE_M, BodyObstacle, surface_obstacle


def test_the_skin_distance_is_signed_by_the_outward_normal():
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.2)  # vertices about 4 mm apart
    obstacle = BodyObstacle(skin=sphere)
    directions = trimesh.sample.sample_surface_sphere(50, seed=1)
    for depth in (-0.02, -0.01, 0.01, 0.02):
        d = obstacle.signed_distance(directions * (0.2 + depth))
        np.testing.assert_allclose(d, depth, atol=0.003)
    assert np.all(obstacle.signed_distance(directions * 0.5) == HORIZON_M)  # beyond the horizon: clear


def test_a_box_counts_inside_and_outside():
    far_skin = trimesh.creation.icosphere(radius=0.1).apply_translation((10.0, 0.0, 0.0))
    obstacle = BodyObstacle(skin=far_skin, boxes=((np.array([-1.0, -0.4, -0.05]), np.array([1.0, 0.4, 0.0])),))
    points = np.array([[0.0, 0.0, -0.01], [0.0, 0.39, -0.025], [0.0, 0.0, 0.02], [0.0, 0.5, 0.0]])
    np.testing.assert_allclose(obstacle.signed_distance(points), [-0.01, -0.01, 0.02, 0.05], atol=1e-12)


def test_a_box_phantom_has_no_obstacle_beyond_its_physics():
    from sim.scenes import PlanarPhantom

    assert PlanarPhantom().arm_obstacle() is None


@pytest.fixture(scope="module")
def h1(bodies):
    return bodies["H1"]


def test_the_arm_stands_clear_of_the_body_where_its_own_offset_would_not(h1):
    from sim.body_scene import BodyScene
    from sim.probes import get_probe
    from sim.robot import BASE_CLEARANCE_M, ArmSimulator, get_arm

    arm = get_arm("panda")
    scene = BodyScene(body=h1, region="suprapubic")
    # Where the arm's own offset stands, its base is in the patient's hand (see _place_base).
    fixed = ArmSimulator(scene, get_probe("linear"), arm, base_offset_m=arm.base_offset_m)
    try:
        fixed.measure(0.0, 0.0)
        inside, link = fixed._links.clearance(fixed._obstacle)
    except Exception as exc:  # the reading itself is refused for it
        inside, link = -1.0, str(exc)
    finally:
        fixed.close()
    assert inside < 0.0, link
    placed = ArmSimulator(scene, get_probe("linear"), arm)
    try:
        offset = placed.base_position - scene.contact_point_m
        assert not np.allclose(offset, arm.base_offset_m)
        reading = placed.measure(0.0, 0.0)
        assert reading.contact and abs(reading.force_n[2] - 5.0) < 0.2
        clear, link = placed._links.clearance(placed._obstacle)
        assert clear >= BASE_CLEARANCE_M - 0.003, (clear, link)  # pressing moves the arm by millimetres
    finally:
        placed.close()


def test_a_reading_with_a_link_inside_the_body_is_refused(h1):
    from sim.body_scene import BodyScene
    from sim.errors import ArmCollisionError, ReachabilityError
    from sim.probes import get_probe
    from sim.robot import ArmSimulator, get_arm

    arm = get_arm("panda")
    scene = BodyScene(body=h1, region="right-lower-quadrant")
    # At the arm's own offset (given, so not moved) its shoulder is in the patient's left hand.
    sim = ArmSimulator(scene, get_probe("linear"), arm, base_offset_m=arm.base_offset_m)
    try:
        with pytest.raises(ArmCollisionError, match=r"link panda_link\d would be [\d.]+ mm inside the body at angles \(0\.0, 0\.0\) deg") as info:
            sim.measure(0, 0)
        assert isinstance(info.value, ReachabilityError)  # a failed reading the loops skip
    finally:
        sim.close()
    placed = ArmSimulator(scene, get_probe("linear"), arm)  # placed: the same reading is taken
    try:
        assert placed.measure(0, 0).contact
    finally:
        placed.close()


def test_deep_inside_is_found_only_when_asked():
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.2)
    obstacle = BodyObstacle(skin=sphere)
    points = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.14], [0.0, 0.0, 0.16], [0.0, 0.0, 0.3]])
    np.testing.assert_allclose(obstacle.signed_distance(points, deep=True), [-0.2, -0.06, -0.04, 0.05], atol=0.003)
    # The readings' quick check: far from every vertex reads as the horizon, in or out.
    np.testing.assert_allclose(obstacle.signed_distance(points), [0.05, 0.05, -0.04, 0.05], atol=0.003)


def test_link_points_lie_in_pybullets_own_boxes_of_the_links():
    from sim.clearance import LinkSamples
    from sim.engine import connect
    from sim.probes import get_probe
    from sim.robot import get_arm, probe_urdf

    c = connect()
    try:
        import tempfile

        for name in ("panda", "iiwa"):
            with tempfile.TemporaryDirectory() as tmp:
                rid = c.loadURDF(probe_urdf(get_arm(name), get_probe("linear"), tmp), useFixedBase=True)
            for j in range(7):
                c.resetJointState(rid, j, 0.3 * (j + 1))  # off the zero pose: frames that differ
            samples = LinkSamples(c, rid)
            for link, p in samples.world().items():
                lo, hi = (np.asarray(v) for v in c.getAABB(rid, link))
                assert bool(np.all((p >= lo - 1e-3) & (p <= hi + 1e-3))), (name, link)
    finally:
        c.disconnect()


# -- any mesh as an obstacle (sim.clearance.surface_obstacle) ------------------------------------


def test_a_coarse_inside_out_box_is_refined_and_turned_outward():
    box = trimesh.creation.box(extents=(0.6, 0.4, 0.2))
    box.invert()  # wound inward, as some exporters write
    obstacle = surface_obstacle(box, centre=np.array([0.0, 0.0, 0.1]))
    assert np.max(obstacle.skin.edges_unique_length) <= OBSTACLE_MAX_EDGE_M + 1e-12
    # Over the middle of a 0.6 m face (its 12 triangles' nearest vertex is 0.3 m off) and in it.
    points = np.array([[0.013, -0.021, 0.103], [0.013, -0.021, 0.09], [0.29, 0.0, 0.05], [0.31, 0.0, 0.05]])
    np.testing.assert_allclose(obstacle.signed_distance(points), [0.003, -0.01, -0.01, 0.01], atol=0.0025)


def test_an_open_sheet_faces_the_probe_and_has_no_inside_past_its_border():
    sheet = trimesh.creation.box(extents=(0.3, 0.3, 0.01))
    sheet = trimesh.Trimesh(sheet.vertices, sheet.faces[sheet.face_normals[:, 2] > 0.5])  # the top only
    sheet = trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(sheet.vertices, sheet.faces, max_edge=0.01))
    flipped = sheet.faces.copy()
    flipped[::3] = flipped[::3, ::-1]  # mixed winding
    obstacle = surface_obstacle(trimesh.Trimesh(sheet.vertices, flipped, process=False), centre=np.array([0.0, 0.0, 0.005]))
    points = np.array([[0.0, 0.0, 0.02], [0.0, 0.0, -0.005], [0.02, 0.03, -0.02], [0.17, 0.0, -0.01]])
    d = obstacle.signed_distance(points)
    np.testing.assert_allclose(d[:3], [0.015, -0.01, -0.025], atol=0.004)
    assert d[3] > 0.0  # beside and below the sheet's edge: outside, not under the skin


@pytest.mark.slow  # 8-25 s: CI's -m slow run keeps it (the default run stays under 10 min)
def test_a_body_given_as_a_mesh_file_gets_the_arm_placed_clear_of_it(h1):
    from sim.body_scene import BodyScene
    from sim.probes import get_probe
    from sim.robot import BASE_CLEARANCE_M, ArmSimulator, get_arm
    from sim.scenes import MeshScene

    arm = get_arm("panda")
    point = BodyScene(body=h1, region="suprapubic").contact_point_m
    scene = MeshScene(mesh=h1.mesh.copy(), point_m=tuple(point))  # the skin alone, as a user's file
    body = BodyObstacle(skin=h1.mesh)  # measured against the body itself, not the scene's copy
    sim = ArmSimulator(scene, get_probe("linear"), arm)
    try:
        assert not np.allclose(sim.base_position - scene.contact_point_m, arm.base_offset_m)
        assert sim.measure(0.0, 0.0).contact
        clear, link = sim._links.clearance(body)
        # At its own offset the shoulder is 7.6 mm inside the hand (the body-scene test above).
        assert clear >= BASE_CLEARANCE_M - 0.004, (clear, link)
    finally:
        sim.close()
