"""The ray engine every scene, ground truth and scan line casts with (trimesh; Embree when installed).

Without Embree, trimesh's numpy engine finds each ray's candidate triangles by one r-tree query a
ray from Python (``rtree.Index.intersection``); a settled reading casts 45-185 rays for the
probe's approach, and those queries were up to half its time. :class:`BulkRayIntersector` is that
engine with the broad phase done in one bulk query (``rtree.Index.intersection_v``) for all the
rays of a call: the same boxes against the same tree give the same candidates in the same order,
so every hit, and every reading, is bit for bit what the stock engine gives (tests/sim/test_rays.py).
"""

from __future__ import annotations

import numpy as np
import trimesh
from trimesh.ray import ray_triangle


def ray_intersector(mesh: trimesh.Trimesh):
    """trimesh's fastest available ray engine for ``mesh``: Embree (via embreex) if importable,
    else :class:`BulkRayIntersector`."""
    try:
        from trimesh.ray.ray_pyembree import RayMeshIntersector  # needs embreex

        return RayMeshIntersector(mesh)
    except Exception:  # embreex missing or failing to load: fall back to the numpy engine
        return BulkRayIntersector(mesh)


class _BulkCandidates:
    """An r-tree stand-in for :func:`trimesh.ray.ray_triangle.ray_triangle_id`, which asks it for
    ``bounds`` and then for each ray's box by ``intersection``: the boxes of one call's rays are
    queried in bulk up front and served by value; any other box goes to the real tree."""

    def __init__(self, tree, ray_origins: np.ndarray, ray_directions: np.ndarray) -> None:
        self._tree = tree
        self.bounds = tree.bounds
        #: Boxes asked for that were not queried up front (a trimesh that builds them otherwise).
        self.misses = 0
        self._by_box: dict[bytes, np.ndarray] = {}
        if len(ray_origins) == 0:
            return
        boxes = ray_triangle.ray_bounds(ray_origins=ray_origins, ray_directions=ray_directions, bounds=tree.bounds)
        ids, counts = tree.intersection_v(boxes[:, :3], boxes[:, 3:])
        ends = np.cumsum(counts.astype(np.int64))
        self._by_box = {box.tobytes(): ids[end - n : end] for box, n, end in zip(boxes, counts.astype(np.int64), ends)}

    def intersection(self, bounds):
        ids = self._by_box.get(np.asarray(bounds, dtype=np.float64).tobytes())
        if ids is None:
            self.misses += 1
            return self._tree.intersection(bounds)
        return ids


class BulkRayIntersector(ray_triangle.RayMeshIntersector):
    """trimesh's numpy ray engine with one bulk r-tree query per call (module docstring)."""

    #: The broad phase of the last call (its ``misses`` tell whether the bulk query served it).
    last_candidates: _BulkCandidates | None = None

    def intersects_id(self, ray_origins, ray_directions, return_locations=False, multiple_hits=True, **kwargs):
        """As :meth:`trimesh.ray.ray_triangle.RayMeshIntersector.intersects_id`."""
        ray_origins = np.asanyarray(ray_origins, dtype=np.float64)
        ray_directions = np.asanyarray(ray_directions, dtype=np.float64)
        candidates = _BulkCandidates(self.mesh.triangles_tree, ray_origins, ray_directions)
        self.last_candidates = candidates
        index_tri, index_ray, locations = ray_triangle.ray_triangle_id(
            triangles=self.mesh.triangles,
            ray_origins=ray_origins,
            ray_directions=ray_directions,
            tree=candidates,
            multiple_hits=multiple_hits,
            triangles_normal=self.mesh.face_normals,
        )
        if not return_locations:
            return index_tri, index_ray
        if len(index_tri) == 0:
            return index_tri, index_ray, locations
        # The stock engine's de-duplication: a ray through an edge hits both triangles there.
        unique = trimesh.grouping.unique_rows(np.column_stack((locations, index_ray)))[0]
        return index_tri[unique], index_ray[unique], locations[unique]
