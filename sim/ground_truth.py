"""Ground-truth surface normals by ray–mesh intersection (trimesh; Embree when installed).

The paper validates against the normal of the mesh triangle hit by a ray through the contact point
(its §IV-B). We do the same: cast a ray along the nominal probe axis through the contact point and
take the outward normal of the triangle it hits first near that point. A ray that meets an edge
or a vertex (a contact point given as a mesh vertex, a grid line) has no one triangle: there the
normal is the mean of the triangles that share it (equal weights on an edge, angle weights at a
vertex, the usual vertex normal), not whichever triangle the ray engine reported.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

from sim.errors import SceneError
from sim.rays import ray_intersector

#: Ground truths a mesh or body scene can measure the angular error against: ``"ray"`` (the
#: paper's, the triangle under the contact point) or ``"footprint"`` (:func:`vertical_footprint_normal`).
GROUND_TRUTHS = ("ray", "footprint")
#: Linear probe footprint half sizes for the footprint ground truth (along, across), metres.
FOOTPRINT_HALF_M = (0.020, 0.005)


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
    p = np.asarray(point_m, dtype=float)
    norm = float(np.linalg.norm(d)) if d.shape == (3,) else 0.0
    if not (math.isfinite(norm) and norm > 0) or p.shape != (3,) or not np.all(np.isfinite(p)):
        # Both reached the ray engine as an RTreeError.
        raise SceneError(f"a ray needs a finite point and a direction of non-zero length, got point {np.ravel(p).tolist()} and direction {np.ravel(d).tolist()}")
    d = d / norm
    origin = p - standoff_m * d
    engine = intersector if intersector is not None else ray_intersector(mesh)
    locations, faces, offset = ray_hits(engine, origin, d)
    if len(locations) == 0:
        raise SceneError(f"a ray through the contact point {np.round(p, 4).tolist()} m misses the mesh")
    # Back onto the ray asked for: the nudge (if any) is parallel to it, far inside FEATURE_TOL_M.
    locations = locations - offset
    k = int(np.argmin(np.linalg.norm(locations - p, axis=1)))
    hit = np.asarray(locations[k], dtype=float)
    sharing, weights = _faces_at(mesh, int(faces[k]), hit)
    normals = np.asarray(mesh.face_normals[sharing], dtype=float)
    # Each oriented against the ray on its own: a mesh's winding may be mixed.
    normals *= np.where(normals @ d > 0, -1.0, 1.0)[:, None]
    normal = weights @ normals
    if np.linalg.norm(normal) < 1e-9:  # a knife edge (a sheet folded flat): its faces cancel
        normal = normals[int(np.argmax(sharing == faces[k]))]
    return hit, normal / np.linalg.norm(normal), int(faces[k])


#: How far a ray that misses is moved sideways to try again, metres: trimesh's numpy engine can
#: miss a ray running exactly along an edge between two triangles (a contact point on a grid line
#: of a height field: both triangles reject it); well below :data:`FEATURE_TOL_M`, so the hit is
#: still read as on that edge.
NUDGE_M = 1e-7


def ray_hits(engine, origin: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All hits of the ray, retried :data:`NUDGE_M` to each side if it misses.

    Returns:
        ``(locations (n, 3), faces (n,), offset (3,))``: the hits of the ray moved by ``offset``.
    """
    # Two directions at right angles to the ray (any pair will do).
    u = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(d, u)
    for offset in (np.zeros(3), NUDGE_M * u, -NUDGE_M * u, NUDGE_M * v, -NUDGE_M * v):
        locations, _, faces = engine.intersects_location((origin + offset)[None, :], d[None, :], multiple_hits=True)
        if len(locations):
            return np.asarray(locations, dtype=float), np.asarray(faces), offset
    return np.zeros((0, 3)), np.zeros(0, dtype=int), np.zeros(3)


#: A hit closer than this to a triangle's vertex or edge is on that vertex or edge, metres. The
#: numpy engine's hits on the bodies' midline seam lie within 1e-16 m of it; Embree works in
#: float32, whose resolution at body coordinates (under 1 m) is below 1e-7 m.
FEATURE_TOL_M = 1e-6


def _faces_at(mesh: trimesh.Trimesh, face: int, hit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The triangles meeting at ``hit`` on ``face`` and their weights in the normal (sum 1).

    Inside the triangle: itself. On an edge: the triangles sharing it, equally. At a vertex: the
    triangles around it, weighted by their angle there. Vertices are matched by position, so a
    mesh whose duplicate vertices were never merged is read the same.
    """
    tri = mesh.vertices[mesh.faces[face]]

    def at(point: np.ndarray) -> np.ndarray:
        """``(n_faces, 3)``: which corners of every triangle sit on ``point``."""
        ids = np.nonzero(np.linalg.norm(mesh.vertices - point, axis=1) < FEATURE_TOL_M)[0]
        return np.isin(mesh.faces, ids)

    near = np.linalg.norm(tri - hit, axis=1) < FEATURE_TOL_M
    if near.any():
        corner = at(tri[int(np.argmax(near))])
        ring = np.nonzero(corner.any(axis=1))[0]
        angles = np.where(corner[ring], mesh.face_angles[ring], 0.0).sum(axis=1)
        if angles.sum() > 0:
            return ring, angles / angles.sum()
    for i in range(3):
        a, b = tri[i], tri[(i + 1) % 3]
        t = float(np.clip((hit - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0))
        if np.linalg.norm(a + t * (b - a) - hit) < FEATURE_TOL_M:
            shared = np.nonzero(at(a).any(axis=1) & at(b).any(axis=1))[0]
            return shared, np.full(len(shared), 1.0 / len(shared))
    return np.array([face]), np.ones(1)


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
    locations, _, offset = ray_hits(engine, origin, down)
    if len(locations) == 0:
        raise SceneError(f"a vertical ray at x={origin[0]:.3f} y={origin[1]:.3f} m misses the mesh")
    locations = locations - offset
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


def vertical_footprint_normal(mesh: trimesh.Trimesh, point_m: np.ndarray, intersector=None) -> np.ndarray:
    """The ``"footprint"`` ground truth: the mean normal under a vertical linear probe's face.

    On skin rougher than the face is wide (a scanned mesh's noise, a body's small triangles) the
    one triangle under the point may lean far off the surface the face rests on, and this mean is
    nearer it; on a convex surface of flat facets the face lies flush on one facet, the ray's
    (``tests/sim/test_scenes.py``, the README's "The default method").

    Args:
        mesh: the surface, skin facing ``+z``.
        point_m: ``(3,)`` the contact point on it, the footprint's centre.
        intersector: a prebuilt trimesh ray intersector on ``mesh`` (reused on hot paths).

    Returns:
        ``(3,)`` unit :func:`footprint_normal` of 7 x 7 vertical rays over the linear probe's
        40 x 10 mm face (:data:`FOOTPRINT_HALF_M`, the long side along x).
    """
    axes = (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    return footprint_normal(mesh, point_m, np.array([0.0, 0.0, -1.0]), FOOTPRINT_HALF_M, axes, intersector=intersector)


def ground_truth_description(ground_truth: str, ray: np.ndarray, footprint: np.ndarray) -> dict[str, object]:
    """A mesh or body scene's ``describe()`` fields for its ground truths.

    Args:
        ground_truth: the one the angular error is measured against, ``"ray"`` or ``"footprint"``.
        ray: ``(3,)`` unit normal of the triangle under the contact point.
        footprint: ``(3,)`` unit :func:`vertical_footprint_normal`.

    Returns:
        ``ground_truth``, ``ray_normal``, ``footprint_normal`` (rounded to 1e-8) and
        ``ray_vs_footprint_deg``, the angle between them.
    """
    cos = float(np.clip(np.dot(ray, footprint), -1.0, 1.0))
    return {
        "ground_truth": ground_truth,
        "ray_normal": np.round(ray, 8).tolist(),
        "footprint_normal": np.round(footprint, 8).tolist(),
        "ray_vs_footprint_deg": round(math.degrees(math.acos(cos)), 4),
    }
