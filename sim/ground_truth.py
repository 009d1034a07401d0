"""Ground-truth surface normals by ray–mesh intersection (trimesh; Embree when installed).

The paper validates against the normal of the mesh triangle hit by a ray through the contact point
(its §IV-B). We do the same: cast a ray along the nominal probe axis through the contact point and
take the outward normal of the triangle it hits first near that point.
"""

from __future__ import annotations

import numpy as np
import trimesh

from sim.errors import SceneError


def ray_intersector(mesh: trimesh.Trimesh):
    """trimesh's fastest available ray engine for ``mesh`` (Embree via embreex if importable)."""
    try:
        from trimesh.ray.ray_pyembree import RayMeshIntersector  # needs embreex

        return RayMeshIntersector(mesh)
    except Exception:  # embreex missing or failing to load: fall back to the pure-numpy engine
        from trimesh.ray.ray_triangle import RayMeshIntersector

        return RayMeshIntersector(mesh)


def ray_cast_surface(
    mesh: trimesh.Trimesh,
    point_m: np.ndarray,
    direction: np.ndarray,
    standoff_m: float = 0.5,
    intersector=None,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Hit point and outward normal of the surface along a ray through ``point_m``.

    The ray starts ``standoff_m`` before ``point_m`` (against ``direction``) and the hit nearest to
    ``point_m`` is kept, so points on the far side of a closed mesh are ignored.

    Args:
        mesh: the surface, world coordinates, metres.
        point_m: ``(3,)`` point near the surface.
        direction: ``(3,)`` ray direction (the nominal probe axis, into the body).
        standoff_m: how far back the ray starts.
        intersector: a prebuilt trimesh ray intersector (reused on hot paths).

    Returns:
        ``(hit_m (3,), outward_normal (3,), face_index)``; the normal is oriented against
        ``direction`` (outward for a ray going into the body).

    Raises:
        SceneError: if the ray misses the mesh.
    """
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    p = np.asarray(point_m, dtype=float)
    origin = p - standoff_m * d
    engine = intersector if intersector is not None else ray_intersector(mesh)
    locations, _, faces = engine.intersects_location(origin[None, :], d[None, :], multiple_hits=True)
    if len(locations) == 0:
        raise SceneError(f"a ray through the contact point {np.round(p, 4).tolist()} m misses the mesh")
    k = int(np.argmin(np.linalg.norm(locations - p, axis=1)))
    normal = np.asarray(mesh.face_normals[faces[k]], dtype=float)
    if float(normal @ d) > 0:  # winding points inward: outward is against the ray
        normal = -normal
    return np.asarray(locations[k], dtype=float), normal / np.linalg.norm(normal), int(faces[k])


def topmost_hit(mesh: trimesh.Trimesh, xy_m, intersector=None) -> tuple[np.ndarray, np.ndarray, int]:
    """The first surface a vertical ray from above the mesh meets at world ``(x, y)``.

    What a probe coming down from ``+z`` touches first (a closed mesh's underside never is).

    Returns:
        ``(hit_m (3,), outward_normal (3,), face_index)``, oriented as :func:`ray_cast_surface`'s.

    Raises:
        SceneError: if the vertical misses the mesh.
    """
    down = np.array([0.0, 0.0, -1.0])
    origin = np.array([float(xy_m[0]), float(xy_m[1]), float(mesh.bounds[1][2]) + 0.05])
    engine = intersector if intersector is not None else ray_intersector(mesh)
    locations, _, _ = engine.intersects_location(origin[None, :], down[None, :], multiple_hits=True)
    if len(locations) == 0:
        raise SceneError(f"a vertical ray at x={origin[0]:.3f} y={origin[1]:.3f} m misses the mesh")
    # Re-cast through the topmost hit so its normal is oriented like every other ground truth.
    return ray_cast_surface(mesh, locations[int(np.argmax(locations[:, 2]))], down, standoff_m=0.01, intersector=engine)


def footprint_normal(
    mesh: trimesh.Trimesh,
    point_m: np.ndarray,
    direction: np.ndarray,
    half_extent_m: tuple[float, float],
    axes: tuple[np.ndarray, np.ndarray],
    n: int = 7,
    intersector=None,
) -> np.ndarray:
    """Mean outward normal of the rays cast over a probe footprint (an ``n x n`` grid).

    Args:
        mesh: the surface.
        point_m: ``(3,)`` footprint centre.
        direction: ``(3,)`` ray direction.
        half_extent_m: half sizes of the footprint along ``axes``.
        axes: two unit vectors spanning the footprint, perpendicular to ``direction``.
        n: rays per side.
        intersector: a prebuilt trimesh ray intersector on ``mesh`` (reused on hot paths).

    Returns:
        ``(3,)`` unit mean normal of the hit triangles (each ray weighs the same, so the mean is
        area-weighted over the footprint).
    """
    engine = intersector if intersector is not None else ray_intersector(mesh)
    u = np.linspace(-half_extent_m[0], half_extent_m[0], n)
    v = np.linspace(-half_extent_m[1], half_extent_m[1], n)
    normals = []
    for a in u:
        for b in v:
            q = np.asarray(point_m) + a * axes[0] + b * axes[1]
            try:
                normals.append(ray_cast_surface(mesh, q, direction, intersector=engine)[1])
            except SceneError:
                continue
    if not normals:
        raise SceneError("no ray over the probe footprint hits the mesh")
    m = np.mean(normals, axis=0)
    return m / np.linalg.norm(m)
