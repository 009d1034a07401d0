"""A scene on a human body: the probe scans a region of a supine anny body.

:class:`BodyScene` is a :class:`~sim.scenes.Scene` like the phantoms: the contact point is a
region's point on the skin (:mod:`sim.regions`) or a given point, ground truth is a ray cast on
the body's own mesh, and the body is built in PyBullet as static collision geometry.

Collision geometry (``collision=``), measured on the bodies (``tests/sim/test_body_scene.py``,
the README's Bodies section):

* ``"footprint"`` (default): the convex hull of the skin under the probe's footprint, rebuilt at
  each pose (:mod:`sim.footprint`): it follows concave skin (the lower ribs) that the patch
  bridges, and its rim stays outside the probe's sides at any tilt.
* ``"patch"``: the convex hull of the skin within 45 mm (``patch_radius_m``) of the contact point
  (:class:`sim.scenes._MeshSurface`), built once. Frictionless statics hold on it: the force the
  probe reads points along the skin's normal where it touches, and mirrored out-plane tilts on the
  body's midline give mirrored lateral forces; but a concave feature within 45 mm is bridged
  (14.7 deg at H0's ribs).
* ``"trimesh"``: the whole body as one concave static triangle mesh (Bullet's
  ``btBvhTriangleMeshShape``, ``GEOM_FORCE_CONCAVE_TRIMESH``), the paper's set-up. Kept for
  comparison and for scenes the patch cannot cover; on the bodies it fails the same statics (the
  probe's box meets single triangles and their edges, and Bullet resolves part of the
  penetration sideways), so it is not the default.
* ``"vhacd"``: the skin within 80 mm decomposed into convex pieces by ``pybullet.vhacd`` (V-HACD);
  the probe straddles piece boundaries, where the same sideways resolution appears.

Ground truth (``ground_truth=``): ``"ray"`` (default, the paper's): the normal of the triangle a
vertical ray through the contact point hits; ``"footprint"``: the mean normal of a 7 x 7 grid of
vertical rays over the linear probe's 40 x 10 mm footprint (area-weighted, for curved skin). The
angular error of a run is against :meth:`BodyScene.true_normal`, whichever is chosen; both are in
:meth:`BodyScene.describe`.

Nominal frame (``align=``): ``None`` points the probe straight down (the body's outward vertical,
DESIGN.md section 2). ``"in-plane"`` / ``"out-plane"`` turn that frame about the *unsearched*
axis only, by the true normal's angle on it, so that a 1-D search of the named rotation contains
the normal (the paper's protocol: one axis is searched, the other is already normal, as the
phantoms are tilted on the searched axis only). The searched angle is untouched: the optimum is
still found by the force readings alone.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import trimesh

from sim.clearance import BodyObstacle
from sim.errors import BodyError, SceneError
from sim.frames import R_NOMINAL, rot_x, rot_y
from sim.ground_truth import GROUND_TRUTHS, ground_truth_description, ray_cast_surface, vertical_footprint_normal
from sim.regions import Region, place_region, skin_point_below
from sim.scenes import MAX_POINT_OFFSET_M, MESH_COLLISIONS, _MeshSurface, beyond_mm, bounds_gap_m

COLLISIONS = (*MESH_COLLISIONS, "trimesh", "vhacd")
ALIGNS = (None, "in-plane", "out-plane")
#: Radius of the skin decomposed by V-HACD around the contact point, metres.
VHACD_RADIUS_M = 0.08


def _distance_to_mesh(mesh: trimesh.Trimesh, p: np.ndarray) -> float:
    """Distance from ``p`` to the mesh, metres (searched among the nearest triangle centres)."""
    d = np.linalg.norm(mesh.triangles_center - p, axis=1)
    near = np.argsort(d)[:2000]
    closest = trimesh.triangles.closest_point(mesh.triangles[near], np.tile(p, (len(near), 1)))
    return float(np.linalg.norm(closest - p, axis=1).min())


@dataclass
class BodyScene(_MeshSurface):
    """A supine body (:class:`sim.bodies.Body`) scanned at a region or at a point on its skin.

    Attributes:
        body: the body.
        region: a region name (:data:`sim.regions.REGIONS` or an alias); ignored if ``point_m``.
        point_m: an explicit contact point, world frame, metres (must lie within 5 mm of the
            skin and face up); ``None`` uses ``region``.
        align: ``None``, ``"in-plane"`` or ``"out-plane"`` (module docstring).
        collision: ``"footprint"``, ``"patch"``, ``"trimesh"`` or ``"vhacd"`` (module docstring).
        ground_truth: ``"ray"`` or ``"footprint"`` (module docstring).
        with_table: also build the table under the body as a static box.

    Raises:
        BodyError: unknown region or option, a point off the body or on skin facing sideways.
    """

    body: object = None
    region: str = "suprapubic"
    point_m: tuple[float, float, float] | None = None
    align: str | None = None
    collision: str = "footprint"
    ground_truth: str = "ray"
    with_table: bool = True

    _region: Region | None = field(init=False, default=None, repr=False)

    collisions: ClassVar[tuple[str, ...]] = COLLISIONS

    def __post_init__(self) -> None:
        if self.collision not in COLLISIONS:
            raise BodyError(f"unknown body collision {self.collision!r}; allowed: {', '.join(COLLISIONS)}")
        super().__post_init__()
        self.name = "body"
        if self.body is None:
            raise BodyError("BodyScene needs a body (sim.bodies.load_body)")
        if self.ground_truth not in GROUND_TRUTHS:
            raise BodyError(f"unknown ground truth {self.ground_truth!r}; allowed: {', '.join(GROUND_TRUTHS)}")
        if self.align not in ALIGNS:
            raise BodyError(f"unknown nominal alignment {self.align!r}; allowed: none, in-plane, out-plane")
        mesh = self.body.mesh
        self._engine = self.body.ray_engine
        if self.point_m is None:
            self._region = place_region(self.body, self.region, self._engine)
            contact = self._region.point_m
        else:
            p = np.asarray(self.point_m, dtype=float)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise BodyError(f"contact point must be three finite numbers X Y Z in metres, got {self.point_m}")
            gap = bounds_gap_m(mesh, p)
            if gap > MAX_POINT_OFFSET_M:
                raise BodyError(
                    f"contact point [{', '.join(f'{v:.6g}' for v in p)}] m lies outside the body's "
                    f"bounds by {gap:.4g} m; allowed: within {MAX_POINT_OFFSET_M * 1e3:.0f} mm of its skin"
                )
            dist = _distance_to_mesh(mesh, p)
            if dist > MAX_POINT_OFFSET_M:
                raise BodyError(
                    f"contact point {p.round(4).tolist()} m is {beyond_mm(dist)} mm off the body's skin; "
                    f"allowed: within {MAX_POINT_OFFSET_M * 1e3:.0f} mm of it"
                )
            contact = skin_point_below(mesh, p[:2], self._engine, what="contact point")
            if np.linalg.norm(contact - p) > MAX_POINT_OFFSET_M:
                raise BodyError(f"contact point {p.round(4).tolist()} m is not on the body's front (skin facing up)")
            self.region = "point"
        self._contact = contact
        down = np.array([0.0, 0.0, -1.0])
        self._ray_normal = ray_cast_surface(mesh, contact, down, intersector=self._engine)[1]
        self._footprint_normal = vertical_footprint_normal(mesh, contact, intersector=self._engine)
        self._nominal = self._aligned_nominal()

    # -- Scene API ------------------------------------------------------------------------------
    @property
    def nominal(self) -> np.ndarray:
        """``3 x 3`` nominal probe frame: straight down, or turned about the unsearched axis."""
        return self._nominal

    @property
    def contact_point_m(self) -> np.ndarray:
        return self._contact

    @property
    def surface_mesh(self) -> trimesh.Trimesh:
        return self.body.mesh

    @property
    def ray_engine(self):
        return self._engine

    def true_normal(self) -> np.ndarray:
        """``(3,)`` outward unit normal the angular error is measured against (``ground_truth``)."""
        return (self._ray_normal if self.ground_truth == "ray" else self._footprint_normal).copy()

    def aligned(self, align: str | None) -> BodyScene:
        """The same body and point with another nominal alignment (module docstring)."""
        return BodyScene(
            tissue=self.tissue, body=self.body, region=self.region if self.point_m is None else "suprapubic", point_m=self.point_m,
            align=align, collision=self.collision, ground_truth=self.ground_truth, with_table=self.with_table,
            patch_radius_m=self.patch_radius_m,
        )

    def describe(self) -> dict:
        d = super().describe()
        d.update(self.body.describe())
        d.update(
            region=self.region,
            collision=self.collision,
            nominal="vertical" if self.align is None else f"aligned for {self.align}",
            **ground_truth_description(self.ground_truth, self._ray_normal, self._footprint_normal),
        )
        return d

    # -- internals ------------------------------------------------------------------------------
    def _aligned_nominal(self) -> np.ndarray:
        if self.align is None:
            return R_NOMINAL
        t = R_NOMINAL.T @ (-self.true_normal())  # inward normal in the vertical nominal frame
        if self.align == "in-plane":  # turn about probe x (the out-plane axis) only
            return R_NOMINAL @ rot_x(math.atan2(-t[1], t[2]))
        return R_NOMINAL @ rot_y(math.atan2(t[0], t[2]))

    def _patch_mesh(self) -> trimesh.Trimesh:
        """The skin within 0.1 m (twice a wider patch's radius) of the contact point: the patch is
        cut from it, faster."""
        mesh = self.body.mesh
        near = np.linalg.norm(mesh.triangles_center - self._contact, axis=1) < max(0.1, 2.0 * self.patch_radius_m)
        return mesh.submesh([np.nonzero(near)[0]], append=True)

    def collision_normal(self, probe=None) -> np.ndarray:
        """The patch's or the footprint hull's facet normal on the nominal axis
        (:meth:`sim.scenes._MeshSurface.collision_normal`); with the whole mesh, the mesh's own
        triangle there (:meth:`ray_cast_normal`).

        Raises:
            SceneError: with ``collision="vhacd"`` (its convex pieces are PyBullet's, not kept).
        """
        if self.collision in MESH_COLLISIONS:
            return super().collision_normal(probe)
        if self.collision == "trimesh":
            return self.ray_cast_normal()
        raise SceneError(f"collision_normal is not available for collision={self.collision!r}; allowed: {', '.join((*MESH_COLLISIONS, 'trimesh'))}")

    def arm_obstacle(self) -> BodyObstacle:
        """The whole skin and, with :attr:`with_table`, the table, which an arm must keep clear of."""
        from sim.bodies import table_mesh

        boxes = (tuple(np.asarray(b, dtype=float) for b in table_mesh(self.body).bounds),) if self.with_table else ()
        return BodyObstacle(skin=self.body.mesh, boxes=boxes)

    def collision_hulls(self) -> list[trimesh.Trimesh | None]:
        """The patch with ``collision="patch"`` (the table is not checked); nothing for the
        footprint hull (checked per pose), the whole concave mesh or V-HACD's pieces."""
        return super().collision_hulls() if self.collision == "patch" else []

    def _collision_shapes(self, client):
        shapes = []
        if self.collision in MESH_COLLISIONS:
            shapes = super()._collision_shapes(client)
        elif self.collision == "trimesh":
            shapes = [self._trimesh_shape(client)]
        else:
            shapes = self._vhacd_shapes(client)
        if self.with_table:
            from sim.bodies import TABLE_SIZE_M, table_mesh

            box = table_mesh(self.body)
            half = [s / 2 for s in TABLE_SIZE_M]
            shapes.append((client.createCollisionShape(client.GEOM_BOX, halfExtents=half), tuple(box.bounds.mean(axis=0)), (0.0, 0.0, 0.0, 1.0)))
        return shapes

    def _trimesh_shape(self, client):
        """The whole skin as one concave static triangle mesh (through an OBJ file: PyBullet's
        in-memory vertex list is capped far below the body's 220 000 vertices)."""
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "body.obj")
            self.body.mesh.export(path)
            shape = client.createCollisionShape(client.GEOM_MESH, fileName=path, flags=client.GEOM_FORCE_CONCAVE_TRIMESH)
        return (shape, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))

    def _vhacd_shapes(self, client):
        """V-HACD pieces of the skin near the contact point, extruded 10 mm inward."""
        mesh = self.body.mesh
        c = self._contact
        near = np.linalg.norm(mesh.triangles_center[:, :2] - c[:2], axis=1) < VHACD_RADIUS_M
        near &= mesh.face_normals[:, 2] > 0.0
        patch = mesh.submesh([np.nonzero(near)[0]], append=True)
        shell = trimesh.Trimesh(np.vstack([patch.vertices, patch.vertices - [0.0, 0.0, 0.01]]), process=False)
        n = len(patch.vertices)
        faces = [patch.faces, patch.faces[:, ::-1] + n]
        for a, b in patch.edges[trimesh.grouping.group_rows(patch.edges_sorted, require_count=1)]:
            faces.append(np.array([[a, b, b + n], [a, b + n, a + n]]))
        shell = trimesh.Trimesh(shell.vertices, np.vstack(faces), process=True)
        with tempfile.TemporaryDirectory() as tmp:
            src, dst, log = (os.path.join(tmp, f) for f in ("in.obj", "out.obj", "log.txt"))
            shell.export(src)
            from sim.engine import _silenced_fds

            with _silenced_fds():
                client.vhacd(src, dst, log, resolution=200000, concavity=0.0005, maxNumVerticesPerCH=64)
            parts = trimesh.load(dst, force="scene", split_object=True, group_material=False)
        geoms = list(parts.geometry.values()) if hasattr(parts, "geometry") else [parts]
        if not geoms:
            raise SceneError("V-HACD returned no convex pieces for the skin patch")
        out = []
        for g in geoms:
            centre = g.vertices.mean(axis=0)
            shape = client.createCollisionShape(client.GEOM_MESH, vertices=(g.vertices - centre).tolist())
            out.append((shape, tuple(centre), (0.0, 0.0, 0.0, 1.0)))
        return out
