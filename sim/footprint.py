"""Collision geometry that follows the probe: the convex hull of the skin under its footprint.

A rigid probe pressed along its axis can touch only skin inside the prism its cross-section
sweeps along that axis. On concave skin (a body's lower ribs, a step) a fixed convex patch around
the contact point (:class:`sim.scenes._MeshSurface`, ``collision="patch"``) bridges dips the
probe never reaches; here the hull is rebuilt at every pose from the skin points inside that
prism, grown by :data:`FOOTPRINT_MARGIN_M` so that its rim stays outside the probe's sides.
For a flat face the support of those points in the face's direction is the support of the skin
under it, so the face rests where it would on the skin itself; a dip narrower than the footprint
is still bridged (a rigid face bridges it too). Convex-convex contact keeps the statics of the
patch (``tests/sim/test_footprint.py``).

:func:`skin_points` cuts the candidate points once per scene; :func:`footprint_hull` selects and
hulls them for one pose; :class:`PosedCollision` keeps the hull's body in a PyBullet client.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import trimesh

from sim.contact_normals import ContactPlanes, contact_planes
from sim.errors import ContactLostError, FootprintError, SceneError

if TYPE_CHECKING:
    from sim.probes import ProbeGeometry
    from sim.scenes import Scene

#: How far the hull reaches beyond the probe's sides, metres: more than Bullet's 1 mm collision
#: margin and the millimetres the position loop lets the probe slide.
FOOTPRINT_MARGIN_M = 0.004
#: Radius of skin (3-D, from the contact point) the candidate points are cut from, metres: a
#: 40 mm face tilted 45 deg on both axes reaches about 40 mm along the skin.
FOOTPRINT_RADIUS_M = 0.08
#: Longest triangle edge among the candidate points, metres (a 10 mm face spans five).
FOOTPRINT_MAX_EDGE_M = 0.002
#: How far the hull is extruded along the probe axis, into the body, metres.
FOOTPRINT_THICKNESS_M = 0.01


def skin_points(mesh: trimesh.Trimesh, centre: np.ndarray, axis: np.ndarray, radius_m: float = FOOTPRINT_RADIUS_M) -> np.ndarray:
    """Points of ``mesh`` within ``radius_m`` of ``centre``, no farther apart than
    :data:`FOOTPRINT_MAX_EDGE_M` (a far side of the body is dropped per pose, by depth).

    Args:
        mesh: the surface (world coordinates, metres).
        centre: ``(3,)`` the contact point.
        axis: ``(3,)`` the nominal probe axis (into the body).
        radius_m: radius of the cut, metres.

    Raises:
        SceneError: no triangle or fewer than 3 points near the contact point.
    """
    from sim.scenes import surface_points_near  # the patch's cut, finer

    verts = surface_points_near(mesh, centre, axis, radius_m, max_edge_m=FOOTPRINT_MAX_EDGE_M)
    verts = verts[np.linalg.norm(verts - centre, axis=1) < radius_m]
    if len(verts) < 3:
        raise SceneError("fewer than 3 mesh vertices lie near the contact point")
    # Sorted and unique: Qhull keeps or drops the points on a flat facet (a cut triangle's) by
    # their input order, so the mesh file's face order would otherwise change the hull.
    return np.unique(verts, axis=0)


def footprint_hull(
    points: np.ndarray,
    centre: np.ndarray,
    rotation: np.ndarray,
    probe: ProbeGeometry,
    margin_m: float = FOOTPRINT_MARGIN_M,
    radius_m: float = FOOTPRINT_RADIUS_M,
) -> trimesh.Trimesh:
    """The convex hull of the skin points under the probe held at ``rotation``.

    Keeps the points inside the prism the probe's cross-section
    (:attr:`~sim.probes.ProbeGeometry.footprint_half_m`, grown by ``margin_m``) sweeps along its
    axis through ``centre``, and not deeper than :data:`FOOTPRINT_THICKNESS_M` below the contact
    along the axis (a far side of the body), then adds their copies
    :data:`FOOTPRINT_THICKNESS_M` along the axis: a solid whose sides are parallel to the probe's.

    Args:
        points: candidate skin points (:func:`skin_points`), world frame, metres.
        centre: ``(3,)`` the contact point, on the probe's axis.
        rotation: ``3 x 3`` probe frame (columns: probe x, y, axis) in the world.
        probe: the probe.
        margin_m: how far beyond the probe's sides the hull reaches, metres.
        radius_m: the radius ``points`` were cut to (a footprint reaching it is refused).

    Raises:
        ContactLostError: fewer than 3 skin points under the footprint.
        FootprintError: the footprint reaches the edge of the cut (the candidates do not cover
            the skin the probe could touch).
    """
    rel = points - centre
    local = rel @ rotation
    hx, hy = (h + margin_m for h in probe.footprint_half_m)
    inside = (np.abs(local[:, 0]) <= hx) & (np.abs(local[:, 1]) <= hy) & (local[:, 2] < FOOTPRINT_THICKNESS_M)
    top = points[inside]
    if len(top) < 3:
        raise ContactLostError("fewer than 3 skin points lie under the probe's footprint")
    if np.linalg.norm(rel[inside], axis=1).max() > radius_m - 2 * FOOTPRINT_MAX_EDGE_M:
        raise FootprintError(f"the probe's footprint reaches beyond the {radius_m * 1e3:.0f} mm of skin cut around the contact point")
    return trimesh.convex.convex_hull(np.vstack([top, top + FOOTPRINT_THICKNESS_M * rotation[:, 2]]))


class PosedCollision:
    """The body of a scene's collision geometry that follows the probe, in one PyBullet client.

    :meth:`place` replaces it by the hull for the next pose (:meth:`sim.scenes.Scene.posed_hull`)
    before that pose's reading; the scene's other bodies (a table) stay. PyBullet does not free a
    collision shape (``removeCollisionShape`` refuses one a removed body used, and frees none:
    "TODO: dealloc" in its log), so each pose's hull stays in the process: about 10 MB per 1000
    readings on H0's ribs, kept after the client closes (README, Bodies). A run of tens of
    readings does not notice; a simulator kept for 10^5 readings would.

    Args:
        client: the PyBullet client (a ``BulletClient``).
        scene: the scene; its :attr:`~sim.scenes.Scene.follows_probe` is true.
        probe: the probe whose footprint the hull covers.
        static_planes: contact planes of the scene's static bodies (:func:`sim.contact_normals.contact_planes`).
    """

    def __init__(self, client, scene: Scene, probe: ProbeGeometry, static_planes: dict[int, ContactPlanes]) -> None:
        self._client, self._scene, self._probe = client, scene, probe
        self._static_planes = static_planes
        self.body_id: int | None = None

    def place(self, rotation: np.ndarray) -> dict[int, ContactPlanes]:
        """Build the hull for the probe at ``rotation`` in place of the last one.

        Returns:
            The contact planes of every checked body, the new hull's included.

        Raises:
            ContactLostError, FootprintError: no hull under the footprint (:func:`footprint_hull`).
        """
        hull = self._scene.posed_hull(rotation, self._probe)
        c = self._client
        if self.body_id is not None:
            c.removeBody(self.body_id)
            self.body_id = None
        # In one order whatever the mesh file's face order: Bullet's support mapping keeps the
        # first of tied vertices, so a permuted STL of the same sphere read -1.11 N against
        # -0.80 N at a tilt where the face rests on a hull facet (now the same reading).
        vertices = hull.vertices[np.lexsort(hull.vertices.T[::-1])]
        centre = vertices.mean(axis=0)
        shape = c.createCollisionShape(c.GEOM_MESH, vertices=(vertices - centre).tolist())
        self.body_id = self._scene.static_body(c, shape, tuple(centre), (0.0, 0.0, 0.0, 1.0))
        return {**self._static_planes, **contact_planes(c, [hull], [self.body_id])}
