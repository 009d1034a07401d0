"""Two force-only normalisers without a surrogate: Jiang et al.'s force model and the force direction.

* :func:`sinusoid_zero_crossing_deg` — Jiang et al. (IEEE TIE 2021, "Automatic normal positioning
  of robotic ultrasound probe based only on confidence map optimization and force measurement"):
  sweep one rotation, fit the lateral force to a sinusoid of the angle and take its zero
  crossing. Under force control the lateral force at a tilt ``theta`` off the normal
  ``theta_0`` is ``f_d sin(theta - theta_0)`` (no friction), i.e. ``a sin(theta) + b cos(theta)``
  with ``theta_0 = atan2(-b, a)``: a linear least-squares fit.
* :func:`normal_from_force_deg` — one reading: with no friction the contact force is along the
  surface normal, so the probe axis that points along the measured force is normal to the surface.

Both are peers in ``studies.benchmark`` (:mod:`studies.peers`); both are exact without friction
and biased by it (friction lets the force lean up to ``atan(mu)`` off the normal).
"""

from __future__ import annotations

import math

import numpy as np

from sim.frames import angles_for_axis, probe_rotation
from studies.errors import StudyConfigError


def sinusoid_zero_crossing_deg(angles_deg: np.ndarray, lateral_force_n: np.ndarray) -> float:
    """The zero crossing of the least-squares sinusoid ``a sin(theta) + b cos(theta)``, degrees.

    Args:
        angles_deg: ``n`` swept angles of one rotation, degrees, ``n >= 2``.
        lateral_force_n: ``n`` lateral forces (the probe-frame component in the plane of that
            rotation: ``f_x`` for in-plane, ``f_y`` for out-plane), newtons.

    Returns:
        ``theta_0`` in ``(-90, 90]`` degrees, the angle where the fitted lateral force vanishes.

    Raises:
        StudyConfigError: on fewer than 2 readings, mismatched shapes or non-finite values.
    """
    t = np.radians(np.asarray(angles_deg, dtype=float).ravel())
    f = np.asarray(lateral_force_n, dtype=float).ravel()
    if t.shape != f.shape or t.size < 2:
        raise StudyConfigError(f"a sinusoid fit needs >= 2 matched readings; got {t.size} angles and {f.size} forces")
    if not (np.isfinite(t).all() and np.isfinite(f).all()):
        raise StudyConfigError("a sinusoid fit needs finite angles and forces")
    (a, b), *_ = np.linalg.lstsq(np.c_[np.sin(t), np.cos(t)], f, rcond=None)
    # a sin t + b cos t = R sin(t - t0) with sin(-t0) R = b, cos(t0) R = a: t0 = atan2(-b, a).
    theta0 = math.degrees(math.atan2(-b, a))
    # The sinusoid also vanishes 180 deg away; take the crossing with the right slope near 0.
    if theta0 > 90.0:
        theta0 -= 180.0
    elif theta0 <= -90.0:
        theta0 += 180.0
    return theta0


def normal_from_force_deg(
    force_n: np.ndarray, in_plane_deg: float, out_plane_deg: float, nominal: np.ndarray
) -> tuple[float, float]:
    """The probe angles whose axis points along a measured force (frictionless contact).

    Args:
        force_n: ``(3,)`` measured force in the probe frame, newtons (``f_z > 0`` pressing).
        in_plane_deg, out_plane_deg: the pose the force was read at, degrees.
        nominal: ``3 x 3`` the scene's nominal probe frame (columns in world coordinates).

    Returns:
        ``(in_plane_deg, out_plane_deg)`` of the estimated normal pose.

    Raises:
        StudyConfigError: if the force is not finite or does not press (``f_z <= 0``).
    """
    f = np.asarray(force_n, dtype=float)
    if f.shape != (3,) or not np.isfinite(f).all():
        raise StudyConfigError(f"the force direction needs a finite 3-vector force; got {f.tolist()}")
    if f[2] <= 0:
        raise StudyConfigError(f"the force direction needs a force that presses along the probe axis (f_z > 0); got f_z = {f[2]:.3g} N in {np.round(f, 4).tolist()}")
    axis_world = probe_rotation(in_plane_deg, out_plane_deg, nominal) @ (f / np.linalg.norm(f))
    return angles_for_axis(axis_world, nominal)
