"""sim.ground_truth: the ray-cast normal inside a triangle, on an edge and at a vertex."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from sim.frames import angle_between_deg
from sim.ground_truth import ray_cast_surface
from sim.scenes import MeshScene


@pytest.fixture(scope="module")
def sphere() -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=3, radius=0.1)


def _inward(p: np.ndarray) -> np.ndarray:
    return -p / np.linalg.norm(p)


def test_inside_a_triangle_the_normal_is_that_triangles(sphere):
    face = 123
    centre = sphere.triangles_center[face]
    hit, normal, index = ray_cast_surface(sphere, centre, -sphere.face_normals[face])
    assert index == face and np.allclose(hit, centre, atol=1e-9)
    assert angle_between_deg(normal, sphere.face_normals[face]) < 1e-6


def test_at_a_vertex_the_normal_is_the_angle_weighted_vertex_normal(sphere):
    # A ray along the radius through a vertex: which of its five or six triangles the engine
    # reports is arbitrary, and each leans 2.8 deg or more off the sphere's radial normal.
    for v in (0, 5, 77, 300, 641):
        p = sphere.vertices[v]
        _, normal, face = ray_cast_surface(sphere, p, _inward(p))
        assert angle_between_deg(sphere.face_normals[face], -_inward(p)) > 1.0
        assert angle_between_deg(normal, sphere.vertex_normals[v]) < 1e-6


def test_on_an_edge_the_normal_bisects_its_two_triangles(sphere):
    a, b = sphere.edges_unique[10]
    mid = sphere.vertices[[a, b]].mean(axis=0)
    _, normal, _ = ray_cast_surface(sphere, mid, _inward(mid))
    pair = sphere.face_normals[np.nonzero(np.isin(sphere.faces, [a, b]).sum(axis=1) == 2)[0]]
    assert len(pair) == 2 and angle_between_deg(pair[0], pair[1]) > 1.0
    assert angle_between_deg(normal, pair[0]) == pytest.approx(angle_between_deg(normal, pair[1]), abs=1e-9)
    assert angle_between_deg(normal, pair.sum(axis=0)) < 1e-6


def test_unmerged_vertices_and_mixed_winding_read_the_same(sphere):
    # A triangle soup (every triangle its own three vertices), half the triangles wound inward.
    soup = trimesh.Trimesh(sphere.triangles.reshape(-1, 3), np.arange(3 * len(sphere.faces)).reshape(-1, 3), process=False)
    soup.faces[::2] = soup.faces[::2, ::-1]
    for v in (5, 300):
        p = sphere.vertices[v]
        assert angle_between_deg(ray_cast_surface(soup, p, _inward(p))[1], sphere.vertex_normals[v]) < 1e-6


def test_a_mesh_scene_at_a_vertex_has_the_vertex_normal_as_truth(tmp_path, sphere):
    # The top of a sphere placed on its pole vertex: the truth is straight up, not a facet's lean.
    path = tmp_path / "dome.stl"
    sphere.export(path)
    pole = sphere.vertices[int(np.argmax(sphere.vertices[:, 2]))]
    scene = MeshScene.from_file(str(path), tuple(pole))
    assert angle_between_deg(scene.true_normal(), [0.0, 0.0, 1.0]) < 1e-6
