"""Scan lines through the anatomy: the tissue at every sample and the interfaces they cross.

Each scan line is cast, with trimesh (Embree when installed), against the scene's skin surface
and against all internal structures at once (their meshes concatenated, each face owned by one
structure). Rays start :data:`START_BACK_M` behind their element so they begin outside every
closed structure; a sample lies inside a structure when an odd number of that structure's faces
lie between the ray start and the sample. Samples before the skin are coupling gel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imaging.anatomy import Anatomy
from imaging.errors import AnatomyError
from imaging.pose import RAY_BACK_M
from sim.rays import ray_intersector

#: How far behind its element each line's ray starts, metres (:data:`imaging.pose.RAY_BACK_M`).
START_BACK_M = RAY_BACK_M
#: Medium indices of the renderer: 0 coupling gel, 1 background, 2 + k structure k.
GEL, BACKGROUND = 0, 1


@dataclass(frozen=True)
class LineTrace:
    """The tissues along every scan line.

    Attributes:
        medium: ``(n_samples, n_lines)`` int8 medium index of each sample (see
            :attr:`imaging.anatomy.Anatomy.tissues`).
        cos_incidence: ``(n_samples, n_lines)`` float32 ``|cos|`` of the angle between the line
            and the normal of the interface crossed at that sample, 1 where no face was crossed.
        skin_depth_m: ``(n_lines,)`` depth of the skin along each line from its element, metres
            (negative when the element is pressed in; ``inf`` when the line misses the skin).
    """

    medium: np.ndarray
    cos_incidence: np.ndarray
    skin_depth_m: np.ndarray


class LineTracer:
    """Casts scan lines through one scene's skin and anatomy.

    Args:
        scene: a :class:`sim.scenes.Scene` (its cached ray engine on the surface mesh).
        anatomy: the structures under its skin.
    """

    def __init__(self, scene, anatomy: Anatomy) -> None:
        self.scene = scene
        self.anatomy = anatomy
        mesh, self._owner = anatomy.combined_mesh()
        self._mesh = mesh
        self._engine = ray_intersector(mesh) if mesh is not None else None
        n = len(anatomy.structures)
        if n > 15:
            raise AnatomyError(f"anatomy {anatomy.name!r}: at most 15 structures, got {n}")
        # Painting order: the medium of a set of containing structures is the last one's.
        bits = np.arange(1 << n)
        top = np.zeros(1 << n, dtype=np.int8)
        for k in range(n):
            top[(bits >> k) & 1 == 1] = 2 + k
        self._paint = top

    def trace(self, origins_m: np.ndarray, directions: np.ndarray, depths_m: np.ndarray) -> LineTrace:
        """Trace lines from ``origins_m`` along ``directions``, sampled at ``depths_m``.

        Args:
            origins_m: ``(n_lines, 3)`` ray origins (element centres), world, metres; any set
                of rays (several elevation planes stacked) is fine.
            directions: ``(n_lines, 3)`` unit beam directions, world.
            depths_m: ``(n_samples,)`` increasing sample depths along each line, metres.
        """
        n_lines, n_samples = len(origins_m), len(depths_m)
        starts = origins_m - START_BACK_M * directions
        medium = np.full((n_samples, n_lines), BACKGROUND, dtype=np.int8)
        cos_inc = np.ones((n_samples, n_lines), dtype=np.float32)
        if self._engine is not None:
            loc, ray, face = self._engine.intersects_location(starts, directions, multiple_hits=True)
            if len(loc):
                t = np.einsum("ij,ij->i", loc - starts[ray], directions[ray]) - START_BACK_M
                k = self._owner[face]
                idx = np.searchsorted(depths_m, t)  # first sample at or past the face
                cos = np.abs(np.einsum("ij,ij->i", self._mesh.face_normals[face], directions[ray])).astype(np.float32)
                # Bit k of ``inside`` flips at every face of structure k: a cumulative XOR along
                # the line leaves the bits of the structures that contain each sample.
                flags = np.zeros((n_samples + 1, n_lines), dtype=np.uint16)
                np.bitwise_xor.at(flags, (idx, ray), (1 << k).astype(np.uint16))
                inside = np.bitwise_xor.accumulate(flags, axis=0)[:n_samples]
                hit = inside > 0
                medium[hit] = self._paint[inside[hit]]
                ok = idx < n_samples
                cos_inc[idx[ok], ray[ok]] = cos[ok]
        skin = np.full(n_lines, np.inf)
        loc, ray, face = self.scene.ray_engine.intersects_location(starts, directions, multiple_hits=False)
        if len(loc):
            skin[ray] = np.einsum("ij,ij->i", loc - starts[ray], directions[ray]) - START_BACK_M
            normals = np.asarray(self.scene.surface_mesh.face_normals[face])
            i_skin = np.searchsorted(depths_m, skin[ray])
            ok = i_skin < n_samples
            cos_inc[i_skin[ok], ray[ok]] = np.abs(np.einsum("ij,ij->i", normals[ok], directions[ray[ok]]))
        medium[depths_m[:, None] < skin[None, :]] = GEL
        return LineTrace(medium=medium, cos_incidence=cos_inc, skin_depth_m=skin)
