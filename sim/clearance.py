"""How far an arm's links are from the body it scans, which PyBullet does not see whole.

On a body only the skin patch under the probe is collision geometry (:mod:`sim.body_scene`): the
whole 438 720-triangle skin as a concave mesh made every arm link's collision test dearer than
the rest of the step. Nothing then stops an arm's base standing in the patient's hand, or its
elbow dipping into the belly at a steep pose. This module measures that geometrically instead:
points sampled on every link's collision shapes, placed by the arm's forward kinematics, against
the skin's signed distance (nearest skin vertex, signed by its normal; the skin's vertices are
2-3 mm apart, so the distance is good to about that) and against the table, a box.

A point more than :data:`HORIZON_M` from every skin vertex counts as that far out, unless asked
(``deep``, the base's placement) whether it lies deeper inside; the checks only ask whether a
link is inside, or within a margin.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from sim.engine import pybullet

#: Distance beyond which a point is not measured (clear), metres.
HORIZON_M = 0.05
#: Points sampled on each collision shape of a link.
SAMPLES_PER_SHAPE = 120

# The skin's vertex tree takes about a second to build; the scenes of one body share it.
_TREES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _skin_tree(skin: trimesh.Trimesh) -> tuple[cKDTree, np.ndarray, np.ndarray, np.ndarray]:
    if skin not in _TREES:
        vertices = np.asarray(skin.vertices, dtype=float)
        # A vertex on an open sheet's border has no inside beyond it: a point past the border
        # (beside or under a skin-only scan) is measured unsigned there, as outside.
        border = np.zeros(len(vertices), dtype=bool)
        border[skin.edges_sorted[trimesh.grouping.group_rows(skin.edges_sorted, require_count=1)].ravel()] = True
        _TREES[skin] = (cKDTree(vertices), vertices, np.asarray(skin.vertex_normals, dtype=float), border)
    return _TREES[skin]


@dataclass
class BodyObstacle:
    """The skin and the table as a signed distance: positive outside, negative inside.

    Attributes:
        skin: the body's skin mesh, world frame, metres, with outward normals and vertices a few
            millimetres apart (:func:`surface_obstacle` makes one of any mesh). Closed, or an
            open sheet whose inside is behind its normals: past an open border nothing is inside.
        boxes: axis-aligned boxes ``(lo, hi)`` (the table), world frame, metres.
    """

    skin: trimesh.Trimesh
    boxes: tuple[tuple[np.ndarray, np.ndarray], ...] = ()

    def signed_distance(self, points: np.ndarray, deep: bool = False) -> np.ndarray:
        """Signed distance of ``n x 3`` points to the nearest obstacle, metres.

        Args:
            points: ``n x 3`` world points.
            deep: also find points more than :data:`HORIZON_M` inside the skin (slower: an
                unbounded tree query for them); otherwise such points read as :data:`HORIZON_M`.

        Returns:
            ``(n,)`` distances, positive outside, at most :data:`HORIZON_M`.
        """
        tree, vertices, normals, border = _skin_tree(self.skin)
        d, i = tree.query(points, distance_upper_bound=HORIZON_M)
        near = np.isfinite(d)
        out = np.full(len(points), HORIZON_M)
        side = np.einsum("ij,ij->i", points[near] - vertices[i[near]], normals[i[near]])
        out[near] = np.where((side < 0.0) & ~border[i[near]], -d[near], d[near])
        if deep:
            # Far from every vertex is well clear or deep inside (a base in the torso); the
            # unbounded nearest-vertex query tells which, for the far points within the skin's
            # bounds. A link that crosses the skin has points near it, so the readings skip this.
            lo, hi = self.skin.bounds
            far = np.flatnonzero(~near & np.all((points >= lo) & (points <= hi), axis=1))
            if len(far):
                d, i = tree.query(points[far])
                inside = (np.einsum("ij,ij->i", points[far] - vertices[i], normals[i]) < 0.0) & ~border[i]
                out[far[inside]] = -np.maximum(d[inside], HORIZON_M)
        for lo, hi in self.boxes:
            # Inside the box: minus the distance to its nearest face; outside: the distance to it.
            below, above = lo - points, points - hi
            outside = np.linalg.norm(np.maximum(np.maximum(below, above), 0.0), axis=1)
            inside = np.min(np.minimum(points - lo, hi - points), axis=1)
            out = np.minimum(out, np.where(outside > 0.0, outside, -inside))
        return out


#: Longest edge of a mesh scene's obstacle: a coarser mesh's triangles are cut to this, metres (a point
#: on a triangle is then within 4.6 mm of a vertex, inside the readings' 5 mm tolerance).
OBSTACLE_MAX_EDGE_M = 0.008
#: Only the part of a mesh within this of the contact point is an obstacle (an arm's base stands
#: under a metre from it and its links reach no further out), metres.
OBSTACLE_RADIUS_M = 1.5
#: At most about this many obstacle triangles: a larger area is cut to longer edges.
OBSTACLE_MAX_TRIANGLES = 2_000_000


def surface_obstacle(mesh: trimesh.Trimesh, centre: np.ndarray, radius_m: float = OBSTACLE_RADIUS_M) -> BodyObstacle:
    """Any scanned mesh as an arm's obstacle: oriented outward, cropped near the contact, refined.

    A user's mesh may be wound either way and have triangles metres long (a box of 12), while
    :class:`BodyObstacle` signs by vertex normals and measures to the nearest vertex. So the copy
    is wound consistently (trimesh's ``fix_winding``), each connected piece is turned outward (a
    closed piece by the sign of its volume, an open sheet to face ``+z``, where the probe comes
    from), the triangles farther than ``radius_m`` from ``centre`` are dropped, and the rest are
    cut until no edge is longer than :data:`OBSTACLE_MAX_EDGE_M` (longer edges when that would
    pass :data:`OBSTACLE_MAX_TRIANGLES`).

    Args:
        mesh: the scene's mesh, world frame, metres.
        centre: the contact point.
        radius_m: crop radius.

    Returns:
        A :class:`BodyObstacle` (no boxes).
    """
    m = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces), process=False)
    if not m.is_winding_consistent:
        trimesh.repair.fix_winding(m)
    labels = trimesh.graph.connected_component_labels(m.face_adjacency, node_count=len(m.faces))
    tri = m.triangles
    volume = np.bincount(labels, np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0)
    up = np.bincount(labels, m.area_faces * m.face_normals[:, 2])
    open_edges = trimesh.grouping.group_rows(m.edges_sorted, require_count=1)
    is_open = np.bincount(labels[m.edges_face[open_edges]], minlength=len(volume)) > 0
    flip = np.where(is_open, up < 0.0, volume < 0.0)[labels]
    faces = np.where(flip[:, None], m.faces[:, ::-1], m.faces)
    closest = trimesh.triangles.closest_point(tri, np.tile(np.asarray(centre, dtype=float), (len(tri), 1)))
    faces = faces[np.linalg.norm(closest - centre, axis=1) < radius_m]
    longest = np.max(np.linalg.norm(m.vertices[faces] - np.roll(m.vertices[faces], 1, axis=1), axis=2), axis=1)
    estimate = float(np.sum(np.maximum(longest / OBSTACLE_MAX_EDGE_M, 1.0) ** 2))
    edge = OBSTACLE_MAX_EDGE_M * max(1.0, (estimate / OBSTACLE_MAX_TRIANGLES) ** 0.5)
    vertices = m.vertices
    if np.any(longest > edge):  # a fine mesh (a body's) is kept as it is
        vertices, faces = trimesh.remesh.subdivide_to_size(vertices, faces, max_edge=edge, max_iter=20)
    skin = trimesh.Trimesh(vertices, faces, process=True)  # merged duplicate vertices
    skin.remove_unreferenced_vertices()  # the cropped-off part's
    return BodyObstacle(skin=skin)


@lru_cache(maxsize=256)
def _shape_points(geom: int, dims: tuple[float, ...], mesh_file: bytes, n: int) -> np.ndarray | None:
    # Cached: every simulator of an arm samples the same link meshes (read from disk each time).
    if geom == pybullet.GEOM_MESH:
        shape = trimesh.load(mesh_file.decode(), force="mesh")
        shape.apply_scale(np.asarray(dims, dtype=float))
    elif geom == pybullet.GEOM_BOX:
        shape = trimesh.creation.box(extents=dims)
    elif geom == pybullet.GEOM_CYLINDER:
        shape = trimesh.creation.cylinder(radius=dims[1], height=dims[0])
    elif geom == pybullet.GEOM_CAPSULE:
        shape = trimesh.creation.capsule(radius=dims[1], height=dims[0])
    elif geom == pybullet.GEOM_SPHERE:
        shape = trimesh.creation.icosphere(radius=dims[0])
    else:
        return None
    return trimesh.sample.sample_surface(shape, n, seed=0)[0]


class LinkSamples:
    """Points on the collision shapes of a multibody's links, in each link's inertial frame.

    Args:
        client: the PyBullet client the body is in.
        body_id: the multibody (the arm).
        skip: link indices left out (the probe, which is meant to touch the skin).
        names: a name per link index, for messages (``-1`` the base).
    """

    def __init__(self, client, body_id: int, skip: tuple[int, ...] = (), names: dict[int, str] | None = None) -> None:
        self._client, self._body = client, body_id
        self.names = names or {}
        self.points: dict[int, np.ndarray] = {}
        for link in range(-1, client.getNumJoints(body_id)):
            if link in skip:
                continue
            pts = []
            for shape in client.getCollisionShapeData(body_id, link):
                p = _shape_points(shape[2], tuple(shape[3]), shape[4], SAMPLES_PER_SHAPE)
                if p is not None:
                    r = np.asarray(client.getMatrixFromQuaternion(shape[6])).reshape(3, 3)
                    pts.append(p @ r.T + np.asarray(shape[5]))
            if pts:
                self.points[link] = np.vstack(pts)

    def world(self) -> dict[int, np.ndarray]:
        """The points in the world frame, at the body's current joint state."""
        c = self._client
        links = [link for link in self.points if link != -1]
        # Collision shapes are placed in the link's inertial (centre-of-mass) frame, which
        # getLinkStates gives first and getBasePositionAndOrientation gives for the base.
        frames = {link: state[0:2] for link, state in zip(links, c.getLinkStates(self._body, links, computeForwardKinematics=True))}
        if -1 in self.points:
            frames[-1] = c.getBasePositionAndOrientation(self._body)
        return {
            link: p @ np.asarray(c.getMatrixFromQuaternion(frames[link][1])).reshape(3, 3).T + np.asarray(frames[link][0])
            for link, p in self.points.items()
        }

    def clearance(self, obstacle: BodyObstacle, deep: bool = False) -> tuple[float, str]:
        """The smallest signed distance of any link to the obstacle, metres, and that link's name
        (``deep``: see :meth:`BodyObstacle.signed_distance`)."""
        world = self.world()
        if not world:
            return HORIZON_M, ""
        d = obstacle.signed_distance(np.vstack(list(world.values())), deep=deep)  # one tree query
        owner = np.repeat(list(world), [len(p) for p in world.values()])
        k = int(np.argmin(d))
        return float(d[k]), self.names.get(int(owner[k]), f"link {owner[k]}")
