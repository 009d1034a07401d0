r"""Probe frames and the angles that parametrise them.

The probe frame (DESIGN.md §2): ``z`` along the probe axis into the body (the beam direction),
``x`` along the transducer array, ``y`` across it. *In-plane* rotation turns the probe about its
``y`` axis (within the imaging plane); *out-plane* rotation tilts the imaging plane, about ``x``.

Angles are relative to a *nominal frame* at the contact point. For phantoms and supine bodies the
nominal frame points the probe straight down: probe ``x`` = world ``x``, probe ``y`` = world
``-y``, probe ``z`` = world ``-z`` (a half turn about world ``x``).

The rotated probe is ``R = R_nominal · R_x(out_plane) · R_y(in_plane)``: first the out-plane tilt
about the nominal ``x``, then the in-plane turn about the tilted probe's own ``y``. In a 1-D search
only one factor is not the identity, so the order matters only for the joint 2-D search.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from sim.checks import scalar
from sim.errors import ConfigError

#: Nominal probe orientation for a surface whose outward normal is world +z (rows: world axes).
R_NOMINAL = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
R_NOMINAL.flags.writeable = False  # shared by every scene and default argument

#: The largest probe angle from the nominal frame, degrees, on either axis: the search spaces'
#: bound (``rusopt_mobo.SearchSpace``) and the CLIs' ``--angles-deg``. Beyond it the free probe
#: turns toward the skin's tangent and, at 180 deg, would face out of the body.
MAX_ANGLE_DEG = 45.0


def check_angles(in_plane_deg: Any, out_plane_deg: Any, error: type[Exception] = ConfigError) -> tuple[float, float]:
    """The two probe angles as floats, if each is a real number within :data:`MAX_ANGLE_DEG`.

    A real number is Python's or numpy's, or a one-element array or tensor; not a bool or a
    string, which ``float()`` would also take.

    Raises:
        error (default :class:`~sim.errors.ConfigError`): in one line, with the angles given.
    """
    out = []
    for value in (in_plane_deg, out_plane_deg):
        value = scalar(value)
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not abs(float(value)) <= MAX_ANGLE_DEG:
            raise error(
                f"probe angles must be real numbers within [-{MAX_ANGLE_DEG:g}, {MAX_ANGLE_DEG:g}] deg; "
                f"got ({_shown(in_plane_deg)}, {_shown(out_plane_deg)})"
            )
        out.append(float(value))
    return out[0], out[1]


def _shown(value: Any) -> str:
    text = repr(value) if isinstance(value, (str, bool)) or value is None else str(value)
    return " ".join(text.split())[:40]


def rot_x(angle_rad: float) -> np.ndarray:
    """``3 x 3`` rotation about ``x`` by ``angle_rad`` (right-handed)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle_rad: float) -> np.ndarray:
    """``3 x 3`` rotation about ``y`` by ``angle_rad`` (right-handed)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def probe_rotation(in_plane_deg: float, out_plane_deg: float, nominal: np.ndarray = R_NOMINAL) -> np.ndarray:
    """World orientation of the probe at the given angles.

    Args:
        in_plane_deg: rotation about the probe ``y`` axis, degrees.
        out_plane_deg: rotation about the probe ``x`` axis, degrees.
        nominal: ``3 x 3`` nominal probe orientation at the contact point (columns: probe axes
            in world coordinates).

    Returns:
        ``3 x 3`` rotation whose columns are the probe's ``x, y, z`` axes in the world frame.

    Raises:
        ConfigError: an angle that is not finite (a NaN gave a rotation of NaN, in silence).
    """
    if not (math.isfinite(in_plane_deg) and math.isfinite(out_plane_deg)):
        raise ConfigError(f"probe angles must be finite, got ({in_plane_deg}, {out_plane_deg}) deg")
    return nominal @ rot_x(math.radians(out_plane_deg)) @ rot_y(math.radians(in_plane_deg))


def probe_axis(in_plane_deg: float, out_plane_deg: float, nominal: np.ndarray = R_NOMINAL) -> np.ndarray:
    """Unit probe axis (beam direction, into the body) in the world frame, shape ``(3,)``."""
    return probe_rotation(in_plane_deg, out_plane_deg, nominal)[:, 2]


def angles_for_axis(axis_world: np.ndarray, nominal: np.ndarray = R_NOMINAL) -> tuple[float, float]:
    """Inverse of :func:`probe_axis`: the ``(in_plane_deg, out_plane_deg)`` that point the probe along ``axis_world``.

    With ``R = N R_x(b) R_y(a)`` the axis in nominal coordinates is
    ``(sin a, -sin b cos a, cos b cos a)``.

    Raises:
        ConfigError: an axis that is not 3 finite numbers of non-zero length (it gave NaN angles).
    """
    axis = np.asarray(axis_world, dtype=float)
    norm = float(np.linalg.norm(axis)) if axis.shape == (3,) else 0.0
    if not (math.isfinite(norm) and norm > 0):
        raise ConfigError(f"an axis must be 3 finite numbers of non-zero length, got {np.ravel(axis).tolist()}")
    a = np.asarray(nominal).T @ (axis / norm)
    in_plane = math.asin(float(np.clip(a[0], -1.0, 1.0)))
    out_plane = math.atan2(-a[1], a[2])
    return math.degrees(in_plane), math.degrees(out_plane)


def angle_between_deg(u: np.ndarray, v: np.ndarray) -> float:
    """Angle between two vectors in degrees, robust near 0 and 180 (atan2 of cross and dot)."""
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    return math.degrees(math.atan2(float(np.linalg.norm(np.cross(u, v))), float(np.dot(u, v))))


def at_angles(in_plane_deg: float, out_plane_deg: float) -> str:
    """``"at angles (a, b) deg"``: a pose in an error message, to 1e-4 deg.

    A proposed pose has sixteen digits (``3.4155346502460553``) that no reader needs; the run's
    history holds the exact angles.
    """
    a, b = (round(float(v), 4) + 0.0 for v in (in_plane_deg, out_plane_deg))  # + 0.0: no -0.0
    return f"at angles ({a}, {b}) deg"


def quaternion_xyzw(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """PyBullet quaternion ``(x, y, z, w)`` of a ``3 x 3`` rotation matrix."""
    q = Rotation.from_matrix(rotation).as_quat()  # scipy's order is (x, y, z, w), as PyBullet's
    return float(q[0]), float(q[1]), float(q[2]), float(q[3])
