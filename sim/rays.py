"""The ray engine every scene, ground truth and scan line casts with (trimesh; Embree when installed).

Without Embree, trimesh's numpy engine finds each ray's candidate triangles by one r-tree query a
ray from Python (``rtree.Index.intersection``); a settled reading casts 45-185 rays for the
probe's approach, and those queries were up to half its time. :class:`BulkRayIntersector` is that
engine with the broad phase done in one bulk query (``rtree.Index.intersection_v``) for all the
rays of a call: the same boxes against the same tree give the same candidates in the same order,
so every hit, and every reading, is bit for bit what the stock engine gives (tests/sim/test_rays.py).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
import rtree
import trimesh
from trimesh.ray import ray_triangle


def ray_intersector(mesh: trimesh.Trimesh) -> Any:
    """trimesh's fastest available ray engine for ``mesh``.

    Returns:
        Embree's (``trimesh.ray.ray_pyembree``, via embreex) if importable; else a
        :class:`BulkRayIntersector`, or trimesh's stock numpy engine when the libspatialindex
        that rtree is bound to lacks the bulk query. All answer ``intersects_id``,
        ``intersects_location`` and ``intersects_first`` alike.
    """
    try:
        from trimesh.ray.ray_pyembree import RayMeshIntersector  # needs embreex

        return RayMeshIntersector(mesh)
    except Exception:  # embreex missing or failing to load: fall back to the numpy engine
        pass
    # rtree binds the bulk query only if its libspatialindex has it (a system library can be
    # older than the one in rtree's wheel).
    if hasattr(rtree.core.rt, "Index_Intersects_id_v"):
        return BulkRayIntersector(mesh)
    return ray_triangle.RayMeshIntersector(mesh)


class _BulkCandidates:
    """An r-tree stand-in for :func:`trimesh.ray.ray_triangle.ray_triangle_id`.

    That function asks its tree for ``bounds`` and then for each ray's box by ``intersection``:
    the boxes of one call's rays are queried in bulk up front and served by value; any other box
    (a trimesh that builds them otherwise, a non-finite ray) goes to the real tree.

    Args:
        tree: the mesh's r-tree of triangle bounds (``mesh.triangles_tree``).
        ray_origins: ``(n, 3)`` float64 ray origins.
        ray_directions: ``(n, 3)`` float64 ray directions.
    """

    def __init__(self, tree: rtree.index.Index, ray_origins: np.ndarray, ray_directions: np.ndarray) -> None:
        self._tree = tree
        self.bounds = tree.bounds
        #: Boxes asked for that were not queried up front.
        self.misses = 0
        self._by_box: dict[bytes, np.ndarray] = {}
        if len(ray_origins) == 0:
            return
        boxes = ray_triangle.ray_bounds(ray_origins=ray_origins, ray_directions=ray_directions, bounds=tree.bounds)
        if not np.isfinite(boxes).all():
            # The bulk query takes a NaN box silently; the tree refuses it, as the stock engine does.
            return
        ids, counts = tree.intersection_v(boxes[:, :3], boxes[:, 3:])
        counts = counts.astype(np.int64)
        ends = np.cumsum(counts)
        self._by_box = {box.tobytes(): ids[end - n : end] for box, n, end in zip(boxes, counts, ends)}

    def intersection(self, bounds: np.ndarray) -> Iterable[int]:
        """Ids of the triangles whose bounds meet the box ``bounds`` (minima, then maxima)."""
        ids = self._by_box.get(np.asarray(bounds, dtype=np.float64).tobytes())
        if ids is None:
            self.misses += 1
            return self._tree.intersection(bounds)
        return ids


class BulkRayIntersector(ray_triangle.RayMeshIntersector):
    """trimesh's numpy ray engine with one bulk r-tree query per call (module docstring)."""

    def intersects_id(
        self,
        ray_origins: np.ndarray,
        ray_directions: np.ndarray,
        return_locations: bool = False,
        multiple_hits: bool = True,
        **kwargs,
    ) -> tuple[np.ndarray, ...]:
        """As :meth:`trimesh.ray.ray_triangle.RayMeshIntersector.intersects_id`: triangle and ray
        indices of the hits, and their locations if ``return_locations``."""
        ray_origins = np.asanyarray(ray_origins, dtype=np.float64)
        ray_directions = np.asanyarray(ray_directions, dtype=np.float64)
        index_tri, index_ray, locations = ray_triangle.ray_triangle_id(
            triangles=self.mesh.triangles,
            ray_origins=ray_origins,
            ray_directions=ray_directions,
            tree=_BulkCandidates(self.mesh.triangles_tree, ray_origins, ray_directions),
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
