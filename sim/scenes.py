"""Scenes the probe scans: the paper's bladder phantom (planar, tilted, rough) and any mesh.

A scene knows its surface geometry (a trimesh mesh in world coordinates, metres), the contact
point, the nominal probe frame there and the ground-truth outward normal, and builds itself as
static collision geometry in a PyBullet client. Skin faces world ``+z`` (supine).
"""

from __future__ import annotations

import math
import numbers
import os
from abc import ABCMeta, abstractmethod
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import trimesh

from sim.checks import integer, real, vector
from sim.errors import MeasurementError, SceneError
from sim.frames import R_NOMINAL, quaternion_xyzw
from sim.ground_truth import GROUND_TRUTHS, ground_truth_description, ray_cast_surface, ray_hits, topmost_hit, vertical_footprint_normal
from sim.rays import ray_intersector
from sim.regions import MAX_SKIN_TILT_DEG, skin_tilt_deg
from sim.tissue import TissueContact

if TYPE_CHECKING:
    from sim.clearance import BodyObstacle
    from sim.probes import ProbeGeometry

SURFACES = ("planar", "tilted", "rough", "mesh")

#: Phantom block (the paper's bladder phantom is about this size), metres.
PHANTOM_SIZE_M = (0.30, 0.30, 0.10)
#: How far a given mesh contact point may lie from the surface.
MAX_POINT_OFFSET_M = 0.005
#: The largest mesh extent accepted, metres: a body is about 2 m; a mesh of hundreds of "metres"
#: is almost always in millimetres.
MAX_MESH_EXTENT_M = 10.0
#: A mesh contact point with a surface more than this above it is occluded from the probe.
OCCLUSION_TOL_M = 1e-4


#: The planar and tilted phantoms' contact point, the world origin (read-only, as scenes hand out).
_ORIGIN = np.zeros(3)
_ORIGIN.flags.writeable = False


def _read_only(value):
    """``value``, or a read-only copy of it if it is a writable array.

    A caller's in-place edit of an array the scene hands out would move the scene; a copy, so that
    an array the caller passed in stays theirs to write.
    """
    if isinstance(value, np.ndarray) and value.flags.writeable:
        value = value.copy()
        value.flags.writeable = False
    return value


class _SealedOnceBuilt(ABCMeta):
    """Seals a scene once its constructor (and every ``__post_init__``) has returned."""

    def __call__(cls, *args, **kwargs):
        scene = super().__call__(*args, **kwargs)
        object.__setattr__(scene, "_sealed", True)
        return scene


@dataclass
class Scene(metaclass=_SealedOnceBuilt):
    """A static surface with a contact point.

    A scene is fixed once built: its geometry, contact point and ground truth are computed in the
    constructor, so an attribute set afterwards (``scene.tilt_deg = ...``) would change
    :meth:`describe` but not the surface a probe meets. Setting one raises :class:`SceneError`;
    build another (``dataclasses.replace(scene, tilt_deg=(5.0, 0.0))``). The arrays it hands out
    (:attr:`contact_point_m`, :attr:`nominal`, a rough phantom's ``heights_m``) are read-only.

    Attributes:
        tissue: friction and compliance of the surface.
    """

    tissue: TissueContact = field(default_factory=TissueContact)

    name: str = field(init=False, default="scene")

    def __setattr__(self, name: str, value) -> None:
        if self.__dict__.get("_sealed", False):
            raise SceneError(
                f"a {type(self).__name__} is fixed once built, so {name!r} cannot be set; "
                f"build another: dataclasses.replace(scene, {name}=...)"
            )
        super().__setattr__(name, _read_only(value))

    def __setstate__(self, state: dict) -> None:
        # pickle restores __dict__ without __setattr__: its arrays would come back writable.
        self.__dict__.update({name: _read_only(value) for name, value in state.items()})

    @property
    def nominal(self) -> np.ndarray:
        """``3 x 3`` nominal probe orientation at the contact point (probe straight down)."""
        return R_NOMINAL

    @property
    @abstractmethod
    def contact_point_m(self) -> np.ndarray:
        """``(3,)`` contact point in world coordinates, metres."""

    @property
    @abstractmethod
    def surface_mesh(self) -> trimesh.Trimesh:
        """The surface as a triangle mesh in world coordinates."""

    @abstractmethod
    def true_normal(self) -> np.ndarray:
        """``(3,)`` ground-truth outward unit normal at the contact point."""

    def ray_cast_normal(self) -> np.ndarray:
        """Outward normal of the triangle hit by a ray along the nominal axis (trimesh)."""
        axis = self.nominal[:, 2]
        return ray_cast_surface(self.surface_mesh, self.contact_point_m, axis, intersector=self.ray_engine)[1]

    def collision_normal(self, probe: ProbeGeometry | None = None) -> np.ndarray:
        """``(3,)`` outward normal of the collision geometry where the nominal axis meets it
        (``probe``: the probe whose footprint a hull that follows the probe covers).

        What a flat face pressed at the contact point can feel: the phantoms' boxes are their
        analytic surfaces, so this is :meth:`true_normal`; a mesh scene collides with a convex
        patch whose facet there may lean off the mesh's own normal (the rough phantom's highest
        bumps, a body's bridged skin): the angle between the two is a gap between what a force
        reading senses and the ground truth (not a bound on any method's error: a method that
        averages readings over many poses may land closer).
        """
        return self.true_normal()

    def check_probe(self, probe: ProbeGeometry) -> None:
        """Refuse a probe the scene's collision geometry cannot hold; a box phantom holds any.

        Raises:
            SceneError: (a mesh scene) the collision patch is narrower than the probe's reach.
        """

    def arm_obstacle(self) -> BodyObstacle | None:
        """What an arm must keep clear of besides its collision geometry in PyBullet, or ``None``.

        ``None`` here: a box phantom is whole in PyBullet, so the arm's links collide with it
        there. A mesh scene is not (only the patch under the probe is): it returns its mesh as a
        :class:`sim.clearance.BodyObstacle` (:func:`sim.clearance.surface_obstacle`), and a body
        (:class:`sim.body_scene.BodyScene`) its skin and table.
        """
        return None

    @abstractmethod
    def _collision_shapes(self, client) -> list[tuple[int, tuple, tuple]]:
        """``[(collision shape id, base position, base orientation), ...]`` in ``client``; a
        subclass that changes them changes :meth:`collision_hulls` to match."""

    def collision_hulls(self) -> list[trimesh.Trimesh | None]:
        """The convex collision geometry of the bodies :meth:`build` creates, in their order, world
        coordinates: what :mod:`sim.contact_normals` checks the engine's contact normals against.

        ``None`` (or a list shorter than the bodies) leaves a body unchecked: one that is not a
        single convex piece known here. The default checks nothing.
        """
        return []

    @cached_property
    def ray_engine(self):
        """A trimesh ray intersector on :attr:`surface_mesh` (Embree when installed), built once."""
        return ray_intersector(self.surface_mesh)

    def build(self, client) -> list[int]:
        """Create the scene's fixed collision geometry as static bodies in a PyBullet client;
        returns their body ids (a hull that follows the probe, :attr:`follows_probe`, is not among
        them: :class:`sim.footprint.PosedCollision` places it per pose)."""
        return [self.static_body(client, shape, pos, orn) for shape, pos, orn in self._collision_shapes(client)]

    def static_body(self, client, shape: int, position: tuple, orientation: tuple) -> int:
        """A static body of collision shape ``shape`` with the tissue's contact properties."""
        body = client.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=shape, basePosition=position, baseOrientation=orientation)
        client.changeDynamics(
            body,
            -1,
            lateralFriction=self.tissue.friction,
            spinningFriction=0.0,
            rollingFriction=0.0,
            contactStiffness=self.tissue.stiffness_n_per_m,
            contactDamping=self.tissue.damping_n_s_per_m,
        )
        return body

    @property
    def follows_probe(self) -> bool:
        """Whether part of the collision geometry depends on the probe's pose (:meth:`posed_hull`);
        ``False`` here: the scene is built once."""
        return False

    def posed_hull(self, rotation: np.ndarray, probe: ProbeGeometry) -> trimesh.Trimesh:
        """The convex collision hull for ``probe`` held at ``rotation`` (world coordinates), for a
        scene that :attr:`follows_probe`.

        Raises:
            SceneError: the scene's collision geometry is built once (:meth:`build`).
        """
        raise SceneError(f"the {self.name} scene's collision geometry does not follow the probe; it is built once")

    def describe(self) -> dict:
        """JSON-ready description (degrees and metres)."""
        return {"surface": self.name, "contact_point_m": self.contact_point_m.round(6).tolist()}


def _tilt_rotation(in_plane_deg: float, out_plane_deg: float) -> np.ndarray:
    """Rotation that turns world ``+z`` into the outward normal of a surface tilted by the angles.

    The tilt angles are defined so that the probe is normal to the tilted surface exactly at
    probe angles ``(in_plane_deg, out_plane_deg)``: the inward normal equals :func:`probe_axis`.
    """
    # Conjugating the probe rotation by the nominal frame maps +z to -probe_axis.
    from sim.frames import rot_x, rot_y

    r = rot_x(math.radians(out_plane_deg)) @ rot_y(math.radians(in_plane_deg))
    return R_NOMINAL @ r @ R_NOMINAL.T


@dataclass
class PlanarPhantom(Scene):
    """A flat phantom block, top face at ``z = 0``, contact point at its centre."""

    tilt_deg: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        self.name = "planar"
        # Two real numbers (sim.checks): (5,) and "5" were TypeErrors, (True, 0) a 1 deg tilt.
        self.tilt_deg = vector("tilt_deg", self.tilt_deg, 2, 45.0, error=SceneError, unit=" deg")
        self._rotation = _tilt_rotation(*self.tilt_deg)
        sx, sy, sz = PHANTOM_SIZE_M
        box = trimesh.creation.box(extents=(sx, sy, sz))
        box.apply_translation((0.0, 0.0, -sz / 2))
        t = np.eye(4)
        t[:3, :3] = self._rotation
        box.apply_transform(t)
        self._mesh = box

    @property
    def contact_point_m(self) -> np.ndarray:
        return _ORIGIN

    @property
    def surface_mesh(self) -> trimesh.Trimesh:
        return self._mesh

    def true_normal(self) -> np.ndarray:
        """Analytic: the block's top-face normal, rotated by the tilt."""
        return self._rotation[:, 2].copy()

    def _collision_shapes(self, client):
        sx, sy, sz = PHANTOM_SIZE_M
        shape = client.createCollisionShape(client.GEOM_BOX, halfExtents=(sx / 2, sy / 2, sz / 2))
        centre = self._rotation @ np.array([0.0, 0.0, -sz / 2])
        return [(shape, tuple(centre), quaternion_xyzw(self._rotation))]

    def collision_hulls(self) -> list[trimesh.Trimesh | None]:
        """The block, exactly the box :meth:`_collision_shapes` builds."""
        return [self._mesh]

    def describe(self) -> dict:
        d = super().describe()
        d["tilt_deg"] = {"in_plane": self.tilt_deg[0], "out_plane": self.tilt_deg[1]}
        return d


@dataclass
class TiltedPhantom(PlanarPhantom):
    """The planar phantom tilted so that its normal sits at probe angles ``tilt_deg``."""

    tilt_deg: tuple[float, float] = (8.0, 8.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.name = "tilted"


#: Default radius of the patch of a mesh that is built as collision geometry around the contact
#: point (``_MeshSurface.patch_radius_m``; its trade-off is measured by
#: ``benchmarks/patch_radius.py``).
PATCH_RADIUS_M = 0.045
#: The patch radii a mesh scene accepts, metres: from about half the convex probe's footprint
#: (several of the patch's 4 mm edges across) to 100 mm (wider than any probe's reach at 45 deg).
PATCH_RADIUS_LIMITS_M = (0.01, 0.1)
#: How far the collision patch is extruded into the body.
PRISM_THICKNESS_M = 0.01
#: A mesh scene's collision geometries: ``"patch"``, the convex hull of the surface within
#: ``patch_radius_m`` of the contact, built once; ``"footprint"``, the hull of the surface under
#: the probe's footprint, rebuilt at each pose (:mod:`sim.footprint`).
MESH_COLLISIONS = ("patch", "footprint")


def check_patch_reach(radius_m: float, probe: ProbeGeometry) -> None:
    """Refuse a collision patch radius below the probe's reach (:meth:`_MeshSurface.check_probe`).

    Raises:
        SceneError: naming the radius, the probe and the least radius allowed.
    """
    if radius_m < probe.reach_m:
        least_mm = math.ceil(probe.reach_m * 1e5) / 100  # rounded up: the number given is allowed
        raise SceneError(
            f"patch radius {radius_m * 1e3:g} mm is smaller than the {probe.name} probe's reach, "
            f"half its face's diagonal: the face would overhang the collision patch; allowed: at least {least_mm:g} mm"
        )


#: The mesh files :meth:`MeshScene.from_file` names in its errors (trimesh reads them, and
#: archives of them; its other formats, such as point clouds and 2-D drawings, hold no triangles).
MESH_FILE_TYPES = ".obj, .stl, .ply, .off, .glb, .gltf (or a .zip / .tar.gz of one)"


def beyond_mm(distance_m: float, limit_m: float = MAX_POINT_OFFSET_M) -> str:
    """``distance_m`` in millimetres with as many decimals as it takes to read above ``limit_m``
    (5.04 mm against a 5 mm limit is "5.04", not "5.0")."""
    for decimals in range(1, 7):
        text = f"{distance_m * 1e3:.{decimals}f}"
        if float(text) > limit_m * 1e3:
            return text
    return f"{distance_m * 1e3:.6g}"


def bounds_gap_m(mesh: trimesh.Trimesh, point: np.ndarray) -> float:
    """How far ``point`` lies outside the mesh's axis-aligned bounds along the worst axis, metres.

    A lower bound on its distance to the mesh when positive (inside the box it is negative or
    0), checked before a closest-point query: a point far outside (1e308) would overflow
    trimesh's arithmetic and read as inf.
    """
    lo, hi = mesh.bounds
    return float(np.max(np.maximum(lo - point, point - hi)))


@dataclass
class _MeshSurface(Scene):
    """PyBullet build for triangle-mesh surfaces: a convex hull of the surface near the contact.

    ``collision="patch"``: the patch around the contact, built once (below). ``"footprint"``: the
    hull of the surface under the probe's footprint, rebuilt at each pose (:mod:`sim.footprint`;
    the default of :class:`MeshScene` and :class:`sim.body_scene.BodyScene`, while
    :class:`RoughPhantom` keeps the patch: README, Bodies).

    Bullet's contact between a convex probe and a concave triangle mesh is unreliable at soft
    (millimetre) penetration: a triangle has no thickness and the solver often resolves the
    penetration sideways, through a triangle's edge. Measured on a flat triangulated grid with
    5 mm cells, friction 0 and 2000 N/m: |fx|/fz = 0.55 at 5 deg of in-plane tilt (tan 5 deg =
    0.087) and |fx| = 0.9 N with the probe untilted; splitting the surface
    into one convex prism per triangle still gave twice the true ratio where the tilted edge
    crosses a prism boundary. Convex-convex contact with one large convex body is exact (the box
    phantoms' statics hold to 1e-4), so the collision geometry is the convex hull of the surface
    within ``patch_radius_m`` of the contact point (in the tangent plane), extruded
    :data:`PRISM_THICKNESS_M` inward. On a locally convex patch (a curved body, a plane) that is
    the surface itself; on a rough or locally concave one it is the surface a rigid flat face
    rests on (the plane of the highest bumps), and a concave dip narrower than the patch is
    bridged. Ground truth is always computed on the real mesh.

    Attributes:
        patch_radius_m: radius of the patch, metres, within :data:`PATCH_RADIUS_LIMITS_M`
            (default :data:`PATCH_RADIUS_M`). Narrower bridges less concave skin but brings the
            hull's rim within reach of a steeply tilted face (README, Bodies;
            ``benchmarks/patch_radius.py``).
        collision: ``"patch"`` or ``"footprint"`` (:data:`MESH_COLLISIONS`).
    """

    patch_radius_m: float = PATCH_RADIUS_M
    collision: str = "patch"

    #: The collision geometries the scene builds (a body adds the whole mesh and V-HACD's).
    collisions: ClassVar[tuple[str, ...]] = MESH_COLLISIONS

    def __post_init__(self) -> None:
        if self.collision not in self.collisions:
            raise SceneError(f"unknown collision geometry {self.collision!r}; allowed: {', '.join(self.collisions)}")
        lo, hi = PATCH_RADIUS_LIMITS_M
        given = self.patch_radius_m
        radius = float(given) if isinstance(given, numbers.Real) and not isinstance(given, bool) else math.nan
        if not lo <= radius <= hi:
            raise SceneError(
                f"patch radius must be a number of metres in [{lo:g}, {hi:g}] ({lo * 1e3:.0f}-{hi * 1e3:.0f} mm), "
                f"got {self.patch_radius_m!r}"
            )
        self.patch_radius_m = radius

    def describe(self) -> dict:
        d = super().describe()
        d["collision"] = self.collision
        if self.collision == "patch":
            d["patch_radius_mm"] = round(self.patch_radius_m * 1e3, 6)
        elif self.collision == "footprint":
            from sim.footprint import FOOTPRINT_MARGIN_M

            d["footprint_margin_mm"] = round(FOOTPRINT_MARGIN_M * 1e3, 6)
        return d

    def check_probe(self, probe: ProbeGeometry) -> None:
        """Refuse a patch narrower than the probe's reach (:attr:`ProbeGeometry.reach_m`); a
        footprint hull covers any probe.

        The face would overhang the hull even untilted, and on its rim the force points anywhere
        (at 25 mm the linear face's end reached the rim at 45 deg: README, Bodies).

        Raises:
            SceneError: naming the radius, the probe and the least radius allowed; or, with
                ``collision="footprint"``, no hull under the probe at the nominal pose (built
                here, so that the error comes before the first reading).
        """
        if self.collision == "patch":
            check_patch_reach(self.patch_radius_m, probe)
        elif self.collision == "footprint":
            try:
                self.posed_hull(self.nominal, probe)
            except MeasurementError as exc:
                raise SceneError(f"no collision hull under the {probe.name} probe at the nominal pose: {exc}") from None

    @property
    def follows_probe(self) -> bool:
        """``True`` with ``collision="footprint"`` (:meth:`posed_hull`)."""
        return self.collision == "footprint"

    def posed_hull(self, rotation: np.ndarray, probe: ProbeGeometry) -> trimesh.Trimesh:
        """The hull of the surface under ``probe``'s footprint at ``rotation``
        (:func:`sim.footprint.footprint_hull`), with ``collision="footprint"``.

        Raises:
            SceneError: the scene's collision is the fixed patch.
            ContactLostError, FootprintError: no hull under the footprint.
        """
        if not self.follows_probe:
            return super().posed_hull(rotation, probe)
        from sim.footprint import footprint_hull

        return footprint_hull(self._footprint_points, self.contact_point_m, rotation, probe)

    @cached_property
    def _footprint_points(self) -> np.ndarray:
        from sim.footprint import skin_points

        return skin_points(self._patch_mesh(), self.contact_point_m, self.nominal[:, 2])

    def _patch_mesh(self) -> trimesh.Trimesh:
        """The mesh the collision patch is cut from (a subclass may hand a local crop)."""
        return self.surface_mesh

    @cached_property
    def patch_hull(self) -> trimesh.Trimesh:
        """The collision patch: the convex hull described in the class docstring, built once."""
        mesh = self._patch_mesh()
        c = self.contact_point_m
        n = self.nominal[:, 2]  # nominal probe axis (into the body)
        radius = self.patch_radius_m
        verts = surface_points_near(mesh, c, n, radius)
        rel = verts - c
        lateral = rel - np.outer(rel @ n, n)
        near = np.linalg.norm(lateral, axis=1) < radius
        # Keep the skin side only: vertices within the patch and not far below the contact point.
        near &= (rel @ n) < PRISM_THICKNESS_M
        if np.count_nonzero(near) < 3:
            raise SceneError("fewer than 3 mesh vertices lie near the contact point")
        top = verts[near]
        pts = np.vstack([top, top + PRISM_THICKNESS_M * n])
        return trimesh.convex.convex_hull(pts)

    def collision_hulls(self) -> list[trimesh.Trimesh | None]:
        """The collision patch (:attr:`patch_hull`), the one body :meth:`_collision_shapes` builds
        (none with ``collision="footprint"``: the posed hull is checked per pose)."""
        return [self.patch_hull] if self.collision == "patch" else []

    def arm_obstacle(self) -> BodyObstacle:
        """The whole mesh, oriented outward and refined (:func:`sim.clearance.surface_obstacle`):
        PyBullet holds only the patch, so an arm's links could otherwise pass through the rest."""
        return self._surface_obstacle

    @cached_property
    def _surface_obstacle(self) -> BodyObstacle:
        from sim.clearance import surface_obstacle

        return surface_obstacle(self.surface_mesh, self.contact_point_m)

    def _collision_shapes(self, client):
        if self.collision != "patch":
            return []
        hull = self.patch_hull
        centre = hull.vertices.mean(axis=0)
        shape = client.createCollisionShape(client.GEOM_MESH, vertices=(hull.vertices - centre).tolist())
        return [(shape, tuple(centre), (0.0, 0.0, 0.0, 1.0))]

    def collision_normal(self, probe: ProbeGeometry | None = None) -> np.ndarray:
        """Outward normal of the collision hull's facet on the nominal axis through the contact:
        the facet a probe coming down that axis meets first.

        The hull is the patch, or with ``collision="footprint"`` the footprint hull of ``probe``
        (default: the linear probe) at the nominal pose. The ray enters the convex hull once; that
        entry, not the hit nearest to the contact point, is what the probe touches. Under a
        bridged dip deeper than half the prism (:data:`PRISM_THICKNESS_M`) the nearest hit is the
        hull's far side, the skin's own shape shifted inward, which reads as no lean at all.
        """
        n = self.nominal[:, 2]  # into the body
        if self.collision == "patch":
            hull = self.patch_hull
        else:
            from sim.probes import LINEAR

            hull = self.posed_hull(self.nominal, probe or LINEAR)
        origin = self.contact_point_m - 0.5 * n
        engine = ray_intersector(hull)
        locations, _, offset = ray_hits(engine, origin, n)
        locations = locations - offset
        if len(locations) == 0:
            raise SceneError(f"the nominal axis through the contact point {np.round(self.contact_point_m, 4).tolist()} m misses the collision patch")
        entry = locations[int(np.argmin((locations - origin) @ n))]
        # Re-cast through the entry: ray_cast_surface orients the normal and averages at an edge.
        return ray_cast_surface(hull, entry, n, standoff_m=0.01, intersector=engine)[1]


#: Longest triangle edge in the collision patch's point set, metres.
PATCH_MAX_EDGE_M = 0.004
#: Above this many triangles (estimated) the patch is refined only where it lies in the patch.
_PATCH_MAX_TRIANGLES = 200_000


def surface_points_near(
    mesh: trimesh.Trimesh, centre: np.ndarray, axis: np.ndarray, radius: float, max_edge_m: float = PATCH_MAX_EDGE_M
) -> np.ndarray:
    """Points of the triangles of ``mesh`` that reach within ``radius`` of ``centre``, cut into
    pieces no longer than ``max_edge_m`` (:func:`_patch_vertices`), so that a long triangle (a
    cylinder's side, a coarse body mesh) still contributes points near the contact. The collision
    patch and the footprint's candidate points (:func:`sim.footprint.skin_points`) are cut so.

    Raises:
        SceneError: no triangle of the mesh lies within ``radius``.
    """
    closest = trimesh.triangles.closest_point(mesh.triangles, np.tile(centre, (len(mesh.faces), 1)))
    faces = mesh.faces[np.linalg.norm(closest - centre, axis=1) < radius]
    if len(faces) == 0:
        raise SceneError("no triangle of the mesh lies near the contact point")
    return _patch_vertices(mesh.vertices, faces, centre, axis, radius, max_edge_m=max_edge_m)


def _patch_vertices(
    vertices: np.ndarray, faces: np.ndarray, centre: np.ndarray, axis: np.ndarray, radius: float, max_edge_m: float = PATCH_MAX_EDGE_M
) -> np.ndarray:
    """Points of the triangles ``faces`` no farther apart than ``max_edge_m`` (default
    :data:`PATCH_MAX_EDGE_M`).

    Small triangles (a body's, the rough phantom's) are cut whole by trimesh's
    ``subdivide_to_size``. A triangle metres long (a coarse box, a plane of a few triangles) would
    be cut into millions of pieces that way, nearly all outside the patch: it is cut in four
    level by level, keeping only the pieces whose projection on the tangent plane comes within
    ``radius`` of the contact point (the only points the patch keeps).
    """
    tri = vertices[faces]
    longest = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    if float(np.sum(np.maximum(longest / max_edge_m, 1.0) ** 2)) <= _PATCH_MAX_TRIANGLES:
        verts, _ = trimesh.remesh.subdivide_to_size(vertices, faces, max_edge=max_edge_m, max_iter=12)
        return verts
    v, f = np.asarray(vertices, dtype=float), np.asarray(faces)
    while True:
        tri = v[f]
        longest = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
        if not np.any(longest > max_edge_m):
            return v[np.unique(f)]
        v, f = trimesh.remesh.subdivide(v, f, face_index=np.flatnonzero(longest > max_edge_m))
        flat = v[f] - np.einsum("fkj,j->fk", v[f] - centre, axis)[..., None] * axis  # on the tangent plane
        closest = trimesh.triangles.closest_point(flat, np.tile(centre, (len(f), 1)))
        f = f[np.linalg.norm(closest - centre, axis=1) < radius]


@dataclass
class RoughPhantom(_MeshSurface):
    """A phantom with a seeded random height field of millimetre bumps on a flat mean plane.

    Like the paper's ballistic-gel layer. The height field is white noise smoothed by a Gaussian of
    ``correlation_m``, scaled to ``rms_m`` and with its least-squares plane removed, so the mean
    plane is exactly ``z = 0`` and the true normal is ``+z`` (as in the paper: the rough phantom's
    normal is the mean plane's, not the local bump's).
    """

    seed: int = 0
    rms_m: float = 0.0003
    correlation_m: float = 0.02
    size_m: float = 0.12
    resolution_m: float = 0.005

    def __post_init__(self) -> None:
        super().__post_init__()
        self.name = "rough"
        # Ranges (sim.checks): a negative rms flipped the bumps, a negative correlation read as
        # 0, rms=True made 1 m bumps, and a 0 resolution or a bad seed raised bare errors.
        self.seed = integer("seed", self.seed, 0, 2**63 - 1, error=SceneError)
        self.rms_m = real("rms_m", self.rms_m, 0.0, 0.01, error=SceneError, unit=" m")
        self.correlation_m = real("correlation_m", self.correlation_m, 0.0, 1.0, error=SceneError, unit=" m")
        self.size_m = real("size_m", self.size_m, 0.0, 2.0, lo_open=True, error=SceneError, unit=" m")
        self.resolution_m = real("resolution_m", self.resolution_m, 1e-4, self.size_m / 2, error=SceneError, unit=" m (at least two cells across size_m)")
        if self.size_m / self.resolution_m > 2000:
            raise SceneError(f"size_m / resolution_m must be at most 2000 cells across, got {self.size_m / self.resolution_m:g}")
        from scipy.ndimage import gaussian_filter

        n = int(round(self.size_m / self.resolution_m)) + 1
        rng = np.random.default_rng(self.seed)
        h = gaussian_filter(rng.standard_normal((n, n)), self.correlation_m / self.resolution_m, mode="wrap")
        xs = np.linspace(-self.size_m / 2, self.size_m / 2, n)
        X, Y = np.meshgrid(xs, xs, indexing="ij")
        A = np.column_stack([X.ravel(), Y.ravel(), np.ones(X.size)])
        coef, *_ = np.linalg.lstsq(A, h.ravel(), rcond=None)
        h = h - (A @ coef).reshape(h.shape)
        h *= self.rms_m / h.std()
        self.heights_m = h
        verts = np.column_stack([X.ravel(), Y.ravel(), h.ravel()])
        idx = np.arange(n * n).reshape(n, n)
        a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
        faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
        self._mesh = trimesh.Trimesh(verts, faces, process=False)
        hit, _, _ = ray_cast_surface(self._mesh, np.zeros(3), np.array([0.0, 0.0, -1.0]))
        self._contact = hit

    @property
    def contact_point_m(self) -> np.ndarray:
        return self._contact

    @property
    def surface_mesh(self) -> trimesh.Trimesh:
        return self._mesh

    def true_normal(self) -> np.ndarray:
        """The mean plane's normal, ``+z`` (the paper's ground truth for the rough phantom)."""
        return np.array([0.0, 0.0, 1.0])

    def check_probe(self, probe: ProbeGeometry) -> None:
        """Refuse a phantom narrower than the probe's reach, as well as a too narrow patch.

        Raises:
            SceneError: ``size_m / 2`` below the probe's reach: a 30 mm phantom read no lateral
                force at 15 deg, the face resting on its rim.
        """
        super().check_probe(probe)
        if self.size_m / 2 < probe.reach_m:
            least_mm = math.ceil(2 * probe.reach_m * 1e5) / 100
            raise SceneError(f"rough phantom size {self.size_m * 1e3:g} mm is narrower than the {probe.name} probe's reach; allowed: at least {least_mm:g} mm")

    def describe(self) -> dict:
        d = super().describe()
        d.update(seed=self.seed, rms_mm=self.rms_m * 1e3, correlation_mm=self.correlation_m * 1e3)
        return d


@dataclass
class MeshScene(_MeshSurface):
    """Any mesh trimesh reads, supine (skin facing ``+z``), scanned at a point in its coordinates.

    The mesh's own coordinates are the world coordinates (metres; a mesh spanning more than
    :data:`MAX_MESH_EXTENT_M` is refused as one in millimetres). The contact point is snapped to
    the surface along the vertical (the nominal axis): it must lie within
    :data:`MAX_POINT_OFFSET_M` of the mesh and of the surface along the vertical (a point beside a
    steep side is refused, not moved onto the face above it), and the surface must be the first a
    probe coming down from ``+z`` meets (a point on a closed mesh's underside is refused).

    Attributes:
        mesh: the surface, metres.
        point_m: the contact point, mesh coordinates.
        source: the file it came from (named in errors and in :meth:`describe`).
        ground_truth: ``"ray"`` (default, the paper's): the normal of the triangle hit by that
            vertical ray; ``"footprint"``: the mean normal under the linear probe's face there
            (:func:`sim.ground_truth.vertical_footprint_normal`: nearer what the face rests on
            where the skin is rougher than the face is wide). :meth:`describe` has both and the
            angle between them.
        collision: ``"footprint"`` (default: the hull under the probe's footprint, which follows
            concave skin) or ``"patch"`` (:class:`_MeshSurface`).
    """

    mesh: trimesh.Trimesh | None = None
    point_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    source: str = "<mesh>"
    ground_truth: str = "ray"
    collision: str = "footprint"

    def __post_init__(self) -> None:
        super().__post_init__()
        self.name = "mesh"
        if self.ground_truth not in GROUND_TRUTHS:
            raise SceneError(f"unknown ground truth {self.ground_truth!r}; allowed: {', '.join(GROUND_TRUTHS)}")
        if not isinstance(self.mesh, trimesh.Trimesh):
            # A path given as the mesh was an AttributeError: files go through from_file.
            raise SceneError(f"mesh must be a trimesh.Trimesh (for a file: MeshScene.from_file), got {type(self.mesh).__name__} {self.mesh!r:.60}")
        if len(self.mesh.faces) == 0:
            raise SceneError(f"mesh {self.source!r} has no triangles")
        faces = np.asarray(self.mesh.faces)
        if faces.min() < 0 or faces.max() >= len(self.mesh.vertices) or not np.all(np.isfinite(self.mesh.vertices)):
            # An out-of-range face index was an IndexError, and a NaN vertex read as a mesh in mm.
            raise SceneError(f"mesh {self.source!r} has faces indexing past its {len(self.mesh.vertices)} vertices or vertices that are not finite")
        extent = float(np.max(self.mesh.extents))
        if not extent <= MAX_MESH_EXTENT_M:
            raise SceneError(
                f"mesh {self.source!r} spans {extent:.3g} m; a body or phantom in metres spans at most "
                f"{MAX_MESH_EXTENT_M:g} m (a mesh in millimetres? scale it by 0.001)"
            )
        p = np.asarray(vector("contact point", self.point_m, 3, error=SceneError, unit=" m"))
        gap = bounds_gap_m(self.mesh, p)
        if gap > MAX_POINT_OFFSET_M:
            raise SceneError(
                f"contact point [{', '.join(f'{v:.6g}' for v in p)}] m lies outside the bounds of the "
                f"mesh {self.source!r} by {gap:.4g} m; allowed: within "
                f"{MAX_POINT_OFFSET_M * 1e3:.0f} mm of its surface"
            )
        _, dist, _ = trimesh.proximity.closest_point(self.mesh, p[None, :])
        if float(dist[0]) > MAX_POINT_OFFSET_M:
            raise SceneError(
                f"contact point {p.round(4).tolist()} m is {beyond_mm(float(dist[0]))} mm from the mesh {self.source!r}; "
                f"allowed: within {MAX_POINT_OFFSET_M * 1e3:.0f} mm of its surface"
            )
        down = np.array([0.0, 0.0, -1.0])
        try:
            # The first use of the cached intersector (Scene.ray_engine): built once per scene.
            hit, normal, _ = ray_cast_surface(self.mesh, p, down, intersector=self.ray_engine)
        except SceneError:
            raise SceneError(f"contact point {p.round(4).tolist()} m: no surface of {self.source!r} above or below it") from None
        # Close to the mesh is not enough: a point near a steep side (a box's wall) would be
        # snapped along the vertical onto whatever lies above or below it.
        snap = float(abs(hit[2] - p[2]))
        if snap > MAX_POINT_OFFSET_M:
            raise SceneError(
                f"contact point {p.round(4).tolist()} m is {beyond_mm(snap)} mm {'below' if hit[2] > p[2] else 'above'} the surface "
                f"of {self.source!r} along the vertical (the probe's axis); allowed: within {MAX_POINT_OFFSET_M * 1e3:.0f} mm "
                "(a point on a steep side? give one on the upper, skin side)"
            )
        # The normal is oriented against the ray whatever the winding, so a point on a closed mesh's
        # underside would pass the check above; the probe comes down from +z and meets the top first.
        above = float(topmost_hit(self.mesh, hit[:2], self.ray_engine)[0][2] - hit[2])
        if above > OCCLUSION_TOL_M:
            raise SceneError(
                f"contact point {p.round(4).tolist()} m lies {above * 1e3:.1f} mm under another surface of {self.source!r}; "
                "the probe comes down from +z: give a point on the mesh's upper (skin) side"
            )
        # As for a body's regions: skin steeper than this faces sideways, and a face coming down
        # from +z would reach past the mesh's outline (a sphere's side read as "over the edge").
        tilt = skin_tilt_deg(normal)  # the normal faces the ray's origin, +z
        if tilt > MAX_SKIN_TILT_DEG:
            raise SceneError(
                f"contact point {p.round(4).tolist()} m: the surface of {self.source!r} there is {tilt:.1f} deg from horizontal; "
                f"allowed: up to {MAX_SKIN_TILT_DEG:.0f} (the probe comes down from +z: give a point where the skin faces up more)"
            )
        self._contact = hit
        self._normal = normal
        self._footprint_normal = vertical_footprint_normal(self.mesh, hit, intersector=self.ray_engine)

    @classmethod
    def from_file(
        cls,
        path: str,
        point_m,
        tissue: TissueContact | None = None,
        patch_radius_m: float = PATCH_RADIUS_M,
        ground_truth: str = "ray",
        collision: str = "footprint",
    ) -> MeshScene:
        """Load a mesh file (any format trimesh reads) and place the contact point on it."""
        if os.path.isdir(path):
            raise SceneError(f"mesh file {path!r} is a directory; give a mesh file (any format trimesh reads)")
        if not os.path.exists(path):
            raise SceneError(f"mesh file {path!r} does not exist")
        if not os.path.isfile(path):
            # /dev/null, a FIFO or a socket: reading one would hang or read nothing.
            raise SceneError(f"mesh file {path!r} is not a regular file; give a mesh file (any format trimesh reads)")
        if not os.path.splitext(path)[1]:
            raise SceneError(f"cannot read mesh file {path!r}: it has no extension to tell its format; allowed: {MESH_FILE_TYPES}")
        formats = trimesh.available_formats()
        if not any(path.lower().endswith("." + f) for f in formats):
            raise SceneError(
                f"cannot read mesh file {path!r}: trimesh does not read {os.path.splitext(path)[1]!r} files; allowed: {MESH_FILE_TYPES}"
            )
        try:
            loaded = trimesh.load(path, force="mesh", process=False)
        except Exception as exc:  # trimesh raises many types for unreadable files
            # Its message alone ("index 2 is out of bounds ...") does not say it was the parse.
            detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            kind = os.path.splitext(path)[1].lstrip(".").upper()
            raise SceneError(f"cannot read mesh file {path!r}: it does not parse as {kind} (trimesh: {detail})") from None
        if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
            # trimesh reads a PLY renamed .stl as an empty STL, not as a parse error.
            kind = os.path.splitext(path)[1].lstrip(".").upper()
            raise SceneError(f"mesh file {path!r} holds no triangles read as {kind} (is it really {kind}?)")
        bad = int(np.count_nonzero(~np.isfinite(loaded.vertices).all(axis=1)))
        if bad:
            raise SceneError(f"mesh file {path!r} has {bad} vertices with non-finite coordinates")
        faces = np.asarray(loaded.faces)
        out_of_range = faces[(faces < 0) | (faces >= len(loaded.vertices))]
        if out_of_range.size:
            raise SceneError(
                f"mesh file {path!r} has faces that name vertex {int(out_of_range[0])}; "
                f"it has vertices 0-{len(loaded.vertices) - 1}"
            )
        loaded.process()  # what trimesh.load does by default: merge duplicate vertices
        n_faces = len(loaded.faces)
        # Zero-area triangles touch nothing and make trimesh's point queries divide by zero.
        loaded.update_faces(loaded.nondegenerate_faces())
        loaded.remove_unreferenced_vertices()
        if len(loaded.faces) == 0:
            what = "its one triangle is" if n_faces == 1 else f"all its {n_faces} triangles are"
            raise SceneError(f"mesh file {path!r} holds no triangles with an area: {what} degenerate (narrower than 10 nm)")
        return cls(
            tissue=tissue or TissueContact(),
            patch_radius_m=patch_radius_m,
            mesh=loaded,
            point_m=tuple(point_m),
            source=path,
            ground_truth=ground_truth,
            collision=collision,
        )

    @property
    def contact_point_m(self) -> np.ndarray:
        return self._contact

    @property
    def surface_mesh(self) -> trimesh.Trimesh:
        return self.mesh

    def true_normal(self) -> np.ndarray:
        """``(3,)`` outward unit normal the angular error is measured against (``ground_truth``)."""
        return (self._normal if self.ground_truth == "ray" else self._footprint_normal).copy()

    def check_probe(self, probe: ProbeGeometry) -> None:
        """The patch's reach check, and refuse a contact point where the probe's face would hang
        over the mesh's edge (an open scan's border).

        Over the edge the face meets the border's rim, not skin: on a wavy 300 mm sheet a run
        with the linear face 10 mm over the edge ended 13.4 deg off, against 0.5 deg 30 mm further
        in (README, "The default method"). Checked at the nominal pose: a vertical ray through
        each point of the face (:meth:`~sim.probes.ProbeGeometry.face_samples`) must meet the
        mesh.

        Raises:
            SceneError: naming the point, the probe and how many of its face's points have no
                surface under them.
        """
        super().check_probe(probe)
        samples = probe.face_samples()
        origins = self._contact + samples @ self.nominal.T
        origins[:, 2] = float(self.mesh.bounds[1][2]) + 0.05
        down = np.array([0.0, 0.0, -1.0])
        # One batch; only its misses are retried one by one, nudged (a ray along an edge).
        hit = self.ray_engine.intersects_any(origins, np.tile(down, (len(origins), 1)))
        missed = sum(len(ray_hits(self.ray_engine, o, down)[0]) == 0 for o in origins[~hit])
        if missed:
            raise SceneError(
                f"contact point {np.round(self._contact, 4).tolist()} m: the {probe.name} probe's face would hang over the edge of "
                f"{self.source!r} ({missed} of its {len(samples)} face points have no surface under them, seen from +z); "
                "give a point farther inside the mesh's outline"
            )

    def describe(self) -> dict:
        d = super().describe()
        d["mesh"] = self.source
        d.update(ground_truth_description(self.ground_truth, self._normal, self._footprint_normal))
        return d
