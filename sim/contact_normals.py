"""A check of the engine's contact normals against the collision surface they lie on.

Bullet's convex-convex narrow phase (GJK with EPA for the penetration) sometimes leaves a contact
point whose normal is nowhere near the surface in the persistent manifold during the approach:
measured with the convex probe's tip on the apex vertex of an icosphere patch (radius 0.3 m, the
tip tilted -0.1 to -0.7 deg in-plane), a contact with a horizontal normal (1, 0, 0) stayed through
the settle, and the reading was a 3.7 N lateral force, 37 deg off the probe axis, where the true
lateral force is below 0.2 N. Bullet keeps manifold points within its contact-breaking threshold
(2 cm, process-wide), far more than these millimetre contacts move; the stale point goes when the
manifold is flushed, and at most poses is not made again at the settled pose.

So the simulators check the window when the probe settles: a contact normal more than
:data:`MAX_CONTACT_NORMAL_DEG` off the surface's normal cone at its point makes them flush the
manifold where the probe is, once, and settle again; if a bad contact is still there, the reading
fails with :class:`~sim.errors.ContactArtifactError` instead of returning a wrong number. Over the
phantoms, meshes and bodies measured (2976 readings, whole settle windows; README, "How it
works"; ``tests/sim/test_contact_normals.py`` has the apex case) every sound reading's normals lie
within 4.26 deg of the surface's, the bad ones 70-90 deg off; two readings kept a bad contact
after the flush and failed. A reading whose window passes is computed exactly as without the
check.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import scipy.optimize
import trimesh

from sim.errors import ContactArtifactError

#: Largest angle, degrees, between a contact's normal and the collision surface's normal cone
#: there (well above the 4.26 deg of any sound reading measured at the default patch, well below
#: the failures' 70-90 deg).
MAX_CONTACT_NORMAL_DEG = 20.0
#: How many times a settled window with a bad contact is flushed and settled again before the
#: reading is refused (read at each settle, so a test can set it to 0).
MAX_FLUSHES = 1
#: Faces whose planes pass within this of the contact's point on the hull support it, metres.
_SUPPORT_TOL_M = 2e-4


class ContactPlanes:
    """The face planes of one convex collision body, world coordinates.

    Bullet collides a convex hull as the hull grown by its collision margin (a rounded shell; 1 mm
    for PyBullet's mesh shapes), so a contact's point on the body lies ``margin`` out along the
    contact normal from the hull; at an edge that offset would leave only one face supporting it.
    The point on the hull is taken as ``point - margin * normal`` (exact for a sound contact).

    Args:
        hull: the body's convex geometry (:meth:`sim.scenes.Scene.collision_hulls`).
        margin_m: the body's collision margin as Bullet grows it, metres (0 for a box, whose
            margin lies inside its faces).
    """

    def __init__(self, hull: trimesh.Trimesh, margin_m: float = 0.0) -> None:
        self.normals = np.asarray(hull.face_normals, dtype=float)
        self.offsets = np.einsum("ij,ij->i", self.normals, np.asarray(hull.triangles[:, 0], dtype=float))
        self.margin_m = float(margin_m)

    def normal_error_deg(self, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Angle between each contact normal and the normal cone of the surface at its point: the
        normals of the faces supporting the point (those whose planes pass within
        ``_SUPPORT_TOL_M`` of the outermost one) and, at an edge or a vertex, every direction
        between them.

        Args:
            points: ``(k, 3)`` contact points on the body (PyBullet's ``positionOnB``).
            normals: ``(k, 3)`` unit contact normals pointing out of the body (``contactNormalOnB``).

        Returns:
            ``(k,)`` angles, degrees.
        """
        on_hull = points - self.margin_m * normals
        heights = on_hull @ self.normals.T - self.offsets  # (k, F): height above each face plane
        support = heights > heights.max(axis=1, keepdims=True) - _SUPPORT_TOL_M
        cosines = np.where(support, normals @ self.normals.T, -1.0).max(axis=1)
        angles = np.degrees(np.arccos(np.clip(cosines, -1.0, 1.0)))
        # At an edge or a vertex any normal in the cone of its faces' normals is sound: measure
        # the angle to that cone (non-negative least squares), only where the nearest face is far.
        for i in np.nonzero(angles > MAX_CONTACT_NORMAL_DEG)[0]:
            weights, _ = scipy.optimize.nnls(self.normals[support[i]].T, normals[i])
            direction = self.normals[support[i]].T @ weights
            norm = np.linalg.norm(direction)
            if norm > 0.0:
                angles[i] = np.degrees(np.arccos(np.clip(direction @ normals[i] / norm, -1.0, 1.0)))
        return angles


def contact_planes(client, hulls: Sequence[trimesh.Trimesh | None], body_ids: Sequence[int]) -> dict[int, ContactPlanes]:
    """The planes of each checked body, by PyBullet body id (``hulls`` aligned with ``body_ids``).

    A mesh body's collision margin is read from the engine (``getDynamicsInfo``); a box's lies
    inside its faces and counts as 0.
    """
    out = {}
    for body, hull in zip(body_ids, hulls):
        if hull is None:
            continue
        shape = client.getCollisionShapeData(body, -1)[0][2]
        margin = client.getDynamicsInfo(body, -1)[11] if shape == client.GEOM_MESH else 0.0
        out[body] = ContactPlanes(hull, margin)
    return out


def worst_normal_error_deg(window: Iterable[Sequence[tuple]], planes: dict[int, ContactPlanes]) -> float:
    """The largest angle between a contact normal of the window and the surface it lies on, degrees
    (0 with no checked contact).

    Args:
        window: the contact points of each step (``getContactPoints`` tuples, the probe as A).
        planes: the checked bodies' planes, by body id (:func:`contact_planes`).
    """
    by_body: dict[int, list[tuple]] = {}
    for contacts in window:
        for point in contacts:
            if point[2] in planes:
                by_body.setdefault(point[2], []).append(point)
    worst = 0.0
    for body, points in by_body.items():
        angles = planes[body].normal_error_deg(np.array([p[6] for p in points]), np.array([p[7] for p in points]))
        worst = max(worst, float(angles.max()))
    return worst


def check_contact_normals(worst_deg: float, where: str) -> None:
    """Refuse a settle window whose worst contact normal (:func:`worst_normal_error_deg`) is far
    off the surface it lies on.

    Args:
        worst_deg: the window's largest angle to the surface's normal cone, degrees.
        where: the pose, for the message (``"at angles (a, b) deg"``).

    Raises:
        ContactArtifactError: naming the angle, the pose and the largest angle allowed.
    """
    if worst_deg > MAX_CONTACT_NORMAL_DEG:
        raise ContactArtifactError(
            f"the engine reported a contact whose normal is {worst_deg:.0f} deg off the surface {where} "
            f"(a narrow-phase failure; allowed: {MAX_CONTACT_NORMAL_DEG:g} deg): the reading is not used"
        )
