"""The bulk-query ray engine (sim/rays.py) against trimesh's stock numpy engine: the same hits,
bit for bit, on ray bundles like the probe's approach and the ground truth's."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest
import rtree
import trimesh
from trimesh.ray.ray_triangle import RayMeshIntersector

from sim.rays import BulkRayIntersector, _BulkCandidates, ray_intersector
from sim.scenes import RoughPhantom


def _meshes() -> dict[str, trimesh.Trimesh]:
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    rng = np.random.default_rng(4)
    sphere.vertices += rng.normal(scale=5e-4, size=sphere.vertices.shape)  # no symmetry to hide an order change
    return {
        "rough phantom": RoughPhantom(seed=2).surface_mesh,
        "box": trimesh.creation.box(extents=(0.3, 0.3, 0.1)),
        "noisy sphere": sphere,
    }


def _bundle(rng: np.random.Generator, n: int, parallel: bool) -> tuple[np.ndarray, np.ndarray]:
    # Rays from above the surface, down and tilted up to ~35 deg: parallel (a probe's approach)
    # or each its own direction; a few start inside the meshes or point away from them.
    origins = np.column_stack([rng.uniform(-0.05, 0.05, (n, 2)), rng.uniform(-0.02, 0.25, n)])
    tilt = rng.normal(scale=0.35, size=(1 if parallel else n, 2))
    directions = np.column_stack([tilt, -np.ones(len(tilt))])
    if not parallel:
        directions[: n // 20, 2] = 1.0  # pointing up, away from the surface
    directions = np.broadcast_to(directions / np.linalg.norm(directions, axis=1, keepdims=True), (n, 3)).copy()
    return origins, directions


@pytest.mark.parametrize("parallel", [True, False])
@pytest.mark.parametrize("name", ["rough phantom", "box", "noisy sphere"])
def test_the_bulk_engine_gives_the_stock_engines_hits_bit_for_bit(name, parallel, monkeypatch):
    import sim.rays

    made = []

    class Recording(_BulkCandidates):
        def __init__(self, *args):
            super().__init__(*args)
            made.append(self)

    monkeypatch.setattr(sim.rays, "_BulkCandidates", Recording)
    mesh = _meshes()[name]
    stock, bulk = RayMeshIntersector(mesh), BulkRayIntersector(mesh)
    rng = np.random.default_rng(11)
    hits = 0
    for _ in range(4):
        origins, directions = _bundle(rng, 185, parallel)
        for multiple_hits in (False, True):
            want = stock.intersects_location(origins, directions, multiple_hits=multiple_hits)
            got = bulk.intersects_location(origins, directions, multiple_hits=multiple_hits)
            assert made[-1].misses == 0  # every box was served by the one bulk query
            for w, g in zip(want, got):
                assert np.array_equal(w, g)  # the same hits, in the same order, to the bit
            hits += len(want[0])
        want_id = stock.intersects_id(origins, directions, multiple_hits=True)
        got_id = bulk.intersects_id(origins, directions, multiple_hits=True)
        assert all(np.array_equal(w, g) for w, g in zip(want_id, got_id))
        assert np.array_equal(stock.intersects_first(origins, directions), bulk.intersects_first(origins, directions))
    assert hits > 500  # the bundles do meet the mesh


def test_no_rays_and_rays_that_miss():
    bulk = BulkRayIntersector(trimesh.creation.box(extents=(0.3, 0.3, 0.1)))
    locations, index_ray, index_tri = bulk.intersects_location(np.zeros((0, 3)), np.zeros((0, 3)))
    assert len(locations) == len(index_ray) == len(index_tri) == 0
    up = bulk.intersects_location([[0.0, 0.0, 0.2], [1.0, 1.0, 0.2]], [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    assert len(up[0]) == 0  # one points away, one passes beside the box


def test_a_box_not_queried_up_front_falls_back_to_the_tree():
    # A trimesh that builds its ray boxes otherwise than the bulk query did still gets the tree's
    # answer (only slower); the miss is counted.
    mesh = RoughPhantom(seed=2).surface_mesh
    origins, directions = np.array([[0.0, 0.0, 0.1]]), np.array([[0.0, 0.0, -1.0]])
    candidates = _BulkCandidates(mesh.triangles_tree, origins, directions)
    other = (-0.01, -0.01, -0.01, 0.01, 0.01, 0.01)
    assert sorted(candidates.intersection(other)) == sorted(mesh.triangles_tree.intersection(other))
    assert candidates.misses == 1


def test_a_non_finite_ray_is_refused_as_the_stock_engine_refuses_it():
    # The bulk query would take a NaN box silently (no hits for that ray, the others' hits back);
    # the tree refuses it, so a bad ray stays a loud error, not a missed surface.
    mesh = trimesh.creation.box(extents=(0.3, 0.3, 0.1))
    origins = np.array([[0.0, 0.0, 0.2], [np.nan, 0.0, 0.2]])
    directions = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    with pytest.raises(rtree.exceptions.RTreeError) as stock:
        RayMeshIntersector(mesh).intersects_location(origins, directions)
    with pytest.raises(rtree.exceptions.RTreeError) as bulk:
        BulkRayIntersector(mesh).intersects_location(origins, directions)
    assert str(bulk.value) == str(stock.value)


def test_without_embree_the_engine_is_the_bulk_one(monkeypatch):
    monkeypatch.setitem(sys.modules, "trimesh.ray.ray_pyembree", None)  # import fails, as without embreex
    engine = ray_intersector(trimesh.creation.box())
    assert isinstance(engine, BulkRayIntersector) and isinstance(engine, RayMeshIntersector)


def test_without_the_bulk_query_the_engine_is_trimeshs_own(monkeypatch):
    # rtree's library handle has no bulk query when its libspatialindex lacks it.
    monkeypatch.setitem(sys.modules, "trimesh.ray.ray_pyembree", None)
    monkeypatch.setattr(rtree.core, "rt", types.SimpleNamespace(Index_Intersects_id=rtree.core.rt.Index_Intersects_id))
    engine = ray_intersector(trimesh.creation.box())
    assert type(engine) is RayMeshIntersector
