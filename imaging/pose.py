"""Where the probe is: its orientation and the position of its tip, in the world frame.

The simulator holds the probe on the line through the contact point along the probe axis and
presses it until the force settles; a :class:`~sim.sensing.Reading` gives the angles and the
deepest penetration of the settled contact. :meth:`ProbePose.from_reading` rebuilds the settled
pose from those two by the same ray cast the simulator's approach uses (rays along the probe axis
from the probe's face samples), so the image is taken where the force was read.
:meth:`ProbePose.at_angles` does the same with a given indentation, without a simulator (the
fast path for sweeps and for objectives that need no force).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from imaging.errors import ImagingConfigError, NoContactError
from sim.checks import scalar
from sim.frames import at_angles, check_angles, probe_rotation
from sim.probes import ProbeGeometry

#: Indentation used when no reading gives one: the simulator's settled penetration at 5 N on the
#: phantoms is 0.63 mm at the normal and 1.27 mm tilted (``python -m sim.measure --json``).
DEFAULT_INDENTATION_M = 1.0e-3
#: How far back along the axis the placement rays start, metres.
STANDOFF_M = 0.05
#: The deepest indentation a pose takes, metres: the simulator's ``max_penetration_m``.
MAX_INDENTATION_M = 0.02
#: How far behind its element point every imaging ray starts (the contact gaps,
#: :mod:`imaging.contact`, and the scan lines, :mod:`imaging.raycast`), metres: outside the skin
#: and every structure for any pose within :data:`MAX_TRAVEL_M`.
RAY_BACK_M = 0.03
#: The farthest the face moves along its axis past first contact, metres. The face point that
#: touched first is then that deep in the skin along the axis, so its ray, starting
#: :data:`RAY_BACK_M` behind it, still starts outside: with 20 mm of back a 20 mm indentation at
#: the normal read as "no contact" (its rays started on the skin and met the phantom's floor).
MAX_TRAVEL_M = RAY_BACK_M - 1.0e-3


@dataclass(frozen=True)
class ProbePose:
    """A probe pose in the world frame.

    Attributes:
        rotation: ``3 x 3``; columns are the probe's ``x, y, z`` axes in world coordinates.
        tip_m: ``(3,)`` centre of the face (the tip), world, metres.
        angles_deg: ``(in_plane, out_plane)`` the rotation was built from, degrees (informative).
    """

    rotation: np.ndarray
    tip_m: np.ndarray
    angles_deg: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        # A NaN tip failed deep in the ray cast (RTreeError), and a scaled or mirrored rotation
        # imaged silently as "no contact": check both here, in one line.
        try:
            rotation = np.array(self.rotation, dtype=float)
            tip = np.array(self.tip_m, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ImagingConfigError(f"a probe pose needs a 3 x 3 rotation and a tip of 3 numbers, got {type(self.rotation).__name__} and {type(self.tip_m).__name__}") from None
        if rotation.shape != (3, 3) or not np.all(np.isfinite(rotation)):
            raise ImagingConfigError(f"a probe pose's rotation must be a finite 3 x 3 matrix, got shape {rotation.shape}")
        if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) or np.linalg.det(rotation) < 0:
            raise ImagingConfigError("a probe pose's rotation must be a proper rotation (orthonormal columns, determinant +1)")
        if tip.shape != (3,) or not np.all(np.isfinite(tip)):
            raise ImagingConfigError(f"a probe pose's tip_m must be 3 finite numbers (metres), got {tip.tolist()}")
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(self, "tip_m", tip)

    @property
    def axis(self) -> np.ndarray:
        """``(3,)`` probe axis (beam direction at the face centre), world."""
        return self.rotation[:, 2]

    def to_world(self, points_probe_m: np.ndarray) -> np.ndarray:
        """``... x 3`` points from the probe frame to the world frame, metres."""
        return self.tip_m + np.asarray(points_probe_m) @ self.rotation.T

    def directions_to_world(self, directions_probe: np.ndarray) -> np.ndarray:
        """``... x 3`` directions from the probe frame to the world frame."""
        return np.asarray(directions_probe) @ self.rotation.T

    @classmethod
    def at_angles(cls, scene, probe: ProbeGeometry, in_plane_deg: float, out_plane_deg: float, indentation_m: float = DEFAULT_INDENTATION_M) -> ProbePose:
        """The probe at the angles, pressed ``indentation_m`` past first contact along its axis.

        Args:
            scene: a :class:`sim.scenes.Scene` (its surface mesh, contact point, nominal frame).
            probe: the probe geometry.
            in_plane_deg: rotation about probe ``y``, degrees.
            out_plane_deg: rotation about probe ``x``, degrees.
            indentation_m: depth of the deepest face point below the surface along the surface
                normal (the simulator's penetration), metres, within ``[-0.02, 0.02]``
                (negative: the face is held that far above the skin).

        Raises:
            ImagingConfigError: an angle that is not a real number within [-45, 45] deg
                (:func:`sim.frames.check_angles`; at 180 deg the probe faced out of the body and
                scored highest), or an indentation out of range.
            NoContactError: no ray from the face along the axis meets the surface.
        """
        in_plane_deg, out_plane_deg = check_angles(in_plane_deg, out_plane_deg, error=ImagingConfigError)
        indentation_m = _indentation(indentation_m)
        r = probe_rotation(in_plane_deg, out_plane_deg, scene.nominal)
        axis = r[:, 2]
        start = np.asarray(scene.contact_point_m, dtype=float) - STANDOFF_M * axis
        samples = probe.face_samples()
        origins = start + samples @ r.T
        locations, index_ray, faces = scene.ray_engine.intersects_location(origins, np.tile(axis, (len(origins), 1)), multiple_hits=False)
        if len(locations) == 0:
            raise NoContactError(
                f"no contact at angles ({in_plane_deg:g}, {out_plane_deg:g}) deg: no ray from the probe face along its axis meets the {getattr(scene, 'name', 'scene')} surface"
            )
        t = np.einsum("ij,j->i", locations - origins[index_ray], axis)
        first = int(np.argmin(t))
        # The indentation is measured along the surface normal (as the simulator's penetration
        # is); the probe moves along its axis, so it travels indentation / cos(incidence).
        cos_inc = abs(float(np.asarray(scene.surface_mesh.face_normals[faces[first]]) @ axis))
        travel = indentation_m / max(cos_inc, 1e-6)
        if travel > MAX_TRAVEL_M:
            raise ImagingConfigError(
                f"an indentation of {indentation_m * 1e3:g} mm {at_angles(in_plane_deg, out_plane_deg)}, where the skin is "
                f"{math.degrees(math.acos(min(cos_inc, 1.0))):.1f} deg off the probe axis, moves the face {travel * 1e3:.1f} mm "
                f"along its axis; at most {MAX_TRAVEL_M * 1e3:g} mm (the image's rays start {RAY_BACK_M * 1e3:g} mm behind the face)"
            )
        tip = start + (float(t[first]) + travel) * axis
        return cls(rotation=r, tip_m=tip, angles_deg=(float(in_plane_deg), float(out_plane_deg)))

    @classmethod
    def from_reading(cls, scene, probe: ProbeGeometry, reading) -> ProbePose:
        """The settled pose of a :class:`~sim.sensing.Reading`: its angles and its penetration.

        Raises:
            NoContactError: the reading says the probe was not in contact.
            ImagingConfigError: its penetration is not a number within [0, 20] mm (a rounding
                error below 0 is taken as 0).
        """
        if not reading.contact:
            raise NoContactError(f"the reading {at_angles(*reading.angles_deg)} has no contact: there is no settled pose to image")
        in_deg, out_deg = reading.angles_deg
        depth = _indentation(reading.penetration_m, "the reading's penetration")
        return cls.at_angles(scene, probe, in_deg, out_deg, indentation_m=max(depth, 0.0))


def _indentation(value, what: str = "indentation") -> float:
    """``value`` in metres as a float, if a real number within ``[-20, 20]`` mm."""
    value = scalar(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not abs(float(value)) <= MAX_INDENTATION_M:
        shown = f"{float(value) * 1e3:g} mm" if isinstance(value, numbers.Real) and not isinstance(value, bool) else repr(value)
        raise ImagingConfigError(
            f"{what} must be a number within [-{MAX_INDENTATION_M * 1e3:g}, {MAX_INDENTATION_M * 1e3:g}] mm (negative: lifted off the skin), got {shown}"
        )
    return float(value)
