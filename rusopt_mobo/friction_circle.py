r"""Recommend the centre of the friction circle of the readings' force normals.

Pressed along its axis onto a surface, a probe feels the contact force along the surface normal
*where the face bears*, tilted by friction. Each reading therefore gives a *force normal*: the
pose whose axis points along the measured force (exact without friction;
:func:`studies.force_model.normal_from_force_deg` computes it from a reading). With Coulomb
friction the force leans off the normal by at most ``atan(mu)``, towards wherever the contact
slipped as it settled, so on a flat surface the force normals of many readings lie on (sliding)
or inside (sticking) a circle of radius ``atan(mu)`` in angle space around the true normal,
whichever pose each was read at. On a flat phantom every linear-probe reading slides (2.86 deg at
mu = 0.05, on the side of its tilt; ``tests/studies/test_force_model.py``): the force-direction
peer is off by that radius, a sinusoid fit of the lateral force averages the two sides only when
the sweep is symmetric about the normal, and a GP of the lateral force sees two lines
``atan(mu)`` either side of the true one.

On a curved surface the face bears off the target point, where the normal differs: a flat face
rolls on a sphere so that the force stays along its axis, whatever the tilt. The moment gives
where it bears, the centre of pressure ``s`` on the face; near the target the normal turns
linearly with it (the surface's curvature). The model of reading ``i`` is therefore

    p_i = c + K s_i + r u_i,   |u_i| = 1,

with ``c`` the normal at the target (the answer), ``K`` a ``2 x 2`` curvature in degrees per
millimetre (0 on a flat surface; a full matrix, since the angles and the face axes have opposite
handedness on one axis and the surface's principal directions need not be the face's), ``r`` the friction radius and ``u_i`` each
reading's unknown slip direction. :func:`fit_friction_circle` fits ``c``, ``K`` and ``r`` by
least squares of ``|p_i - c - K s_i| - r`` (scipy's trust-region solver, from the points' mean):

* a small penalty on the radius: readings that all slipped the same way form a cluster, which
  circles of any radius fit equally well; the penalty takes the smallest, whose centre is the
  cluster (there the lean is across the searched axis, so the searched coordinate is right);
* a small ridge on the curvature: a flat surface's centres of pressure (on a flat face, a step
  with the sign of the tilt, as friction's lean) must not be read as curvature;
* no curvature along a face axis on which the centre of pressure hardly moves (every reading
  bearing at the same place): there ``K s`` would only shift the centre;
* in a 1-D search the unsearched angle is pinned where the search holds it (0, the axis is taken
  as aligned); the circle is still fitted in both angles, since the lean goes in both (on a rough
  phantom it is often across the searched axis).

The recommendation then clips the centre into the bracket the readings' centres of pressure put
the normal in (:mod:`rusopt_mobo.pressure_bracket`): which end of the face bears is geometry,
which friction does not move, and it holds where the model above does not (a face bridging a dip
or bearing at an end of the array in most readings, as on the anny bodies). It does so only
where the signs, weighed by their noise (:data:`PRESSURE_CENTRE_SD_KEY`), make the bracket
likelier than the centre's side
(:meth:`rusopt_mobo.pressure_bracket.PressureBracket.supported_clip`).

:func:`friction_circle_recommendation` does this for a run's history, as
``run_bo(recommend="friction-circle")``. It needs no model of the objective: the acquisition that
chose the readings is unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
import torch
from scipy.optimize import least_squares
from torch import Tensor

from rusopt_mobo.checks import as_real, flat_items, shown
from rusopt_mobo.errors import InvalidArgumentError
from rusopt_mobo.pressure_bracket import brackets_of_readings, check_flat_face_axes
from rusopt_mobo.search_space import SearchSpace

FORCE_NORMAL_KEY = "force_normal_deg"
r"""The key of an evaluation's info that holds its force normal: the ``(in_plane, out_plane)``
angles, degrees, at which the probe axis would point along the measured force."""

PRESSURE_CENTRE_KEY = "centre_of_pressure_mm"
r"""The key of an evaluation's info that holds where the force acts on the face: the centre of
pressure ``(x, y)`` in the probe frame, millimetres from the tip (optional: without it the fit
takes the surface as flat)."""

PRESSURE_CENTRE_SD_KEY = "centre_of_pressure_sd_mm"
r"""The key of an evaluation's info that holds the standard deviation of its centre of pressure
from the sensor's noise, ``(x, y)`` millimetres (optional: it weighs the signs of the bracket,
:meth:`rusopt_mobo.pressure_bracket.PressureBracket.supported_clip`)."""

RADIUS_PENALTY = 0.25
r"""Weight of the squared radius against the sum of squared distances to the circle (both in
degrees squared). Enough to pick the smallest circle through a cluster, small against the data
term: with ``n_1`` and ``n_2`` readings on the two sides it moves the centre by about
``(n_1 - n_2) / n * r * penalty / (n + penalty)``. A 3-seed check of every benchmark phantom
cell (best's readings, seeds 0-2, flat model), mean error over 10-50 readings: 0.13-0.18 deg in
1-D and 0.18-0.20 in 2-D with 0, 0.11 and 0.18-0.19 with 0.25, 0.11-0.16 and 0.19-0.21 with 1."""

CURVATURE_PENALTY = 0.01
r"""Ridge weight on ``(REFERENCE_OFFSET_MM * K)^2`` per curvature entry, degrees squared: the
curvature of a 150 mm sphere (0.38 deg/mm, 7.6 deg over 20 mm) costs 0.58 deg^2 an entry, so
the fit still finds it (``tests/rusopt_mobo/test_friction_circle.py``; with 0.25 it found half
of it). Measured on best's readings with a symmetric ``K`` (before the full matrix): the slow
test's curved meshes (sphere, cylinder, 5 seeds, 40 readings) 1.58 and 0.73 deg with 0.01, 1.63
and 0.63 with 0.25, 2.23 and 2.78 with 1, 10.3 and 14.4 with no curvature term; the phantom
cells (3 seeds, as ``RADIUS_PENALTY``) at 10/15/30 readings 1-D 0.16/0.16/0.12 and 2-D
0.21/0.20/0.18 deg with 0.01, 0.14/0.13/0.10 and 0.20/0.20/0.19 with 0.25. The full ``K``, 0.01:
sphere 1.88, cylinder 0.79."""

REFERENCE_OFFSET_MM = 20.0
r"""The offset the curvature ridge is measured over: half the linear probe's 40 mm array."""

MIN_OFFSET_SPREAD_MM = 2.0
r"""A curvature column is fitted only where the centre of pressure varies: the (population) SD
of the offsets along a face axis must reach this, else that column of ``K`` is held at 0. Where
every reading bears at the same place (the face's end, in a run whose readings bunch away from
the normal; the unsearched axis of a 1-D search), ``K s`` is a constant and the fit used it as a
free shift of the centre: a misleading prior's 40 readings bunched 9 deg off a 150 mm sphere, all
at the array's end (along-array SD 0.4 mm), ran the centre 15 deg off (``studies.priors``,
sphere, seed 0). The threshold is the same on both axes although the face is 40 x 10 mm: in that
run the across-face SD was 1.9 mm, so both columns are held (a per-axis threshold, such as a
share of the face, was not tried). Over best's
readings (commit 1da93e8; the benchmark's phantom cells, 3 seeds, and its anny bodies, 2 seeds), 1-D
mean error at 10 / 15 / 30 / 50 readings, phantoms 0.20 / 0.21 / 0.19 / 0.12 deg without the rule,
0.17 / 0.16 / 0.12 / 0.11 with 2 mm; bodies out-plane 0.98 / 1.06 / 1.20 / 1.64 -> 0.93 / 0.92 /
0.97 / 0.72, in-plane 1.32 / 1.53 / 1.06 / 1.36 -> 1.27 / 1.53 / 1.21 / 1.65; 2-D unchanged
(its offsets spread on both axes). Pooled over phantoms and bodies: 0.44 / 0.48 / 0.42 / 0.47
without the rule, 0.46 / 0.52 / 0.41 / 0.42 with 0.5 mm, 0.51 / 0.52 / 0.46 / 0.42 with 1 mm,
0.40 / 0.42 / 0.36 / 0.38 with 2 mm."""

_ANGLES = ("in_plane", "out_plane")


@dataclass(frozen=True)
class FrictionCircle:
    """A fitted friction circle.

    Attributes:
        centre: ``2``: the normal at the target, ``(in_plane, out_plane)`` degrees.
        radius: the friction lean, degrees.
        curvature: ``2 x 2``: how the normal turns per millimetre of centre-of-pressure offset,
            degrees per millimetre (zeros when fitted without offsets, and in the column of a
            face axis whose offsets did not spread).
    """

    centre: Tensor
    radius: float
    curvature: Tensor

    def corrected(self, points_deg: Tensor, offsets_mm: Tensor | None = None) -> Tensor:
        """The force normals moved back to the target: ``p_i - K s_i`` (on the circle)."""
        p = torch.as_tensor(points_deg, dtype=torch.double)
        return p if offsets_mm is None else p - torch.as_tensor(offsets_mm, dtype=torch.double) @ self.curvature.T


def _info_rows(history: Sequence[Any], key: str, required: bool) -> Tensor | None:
    rows, missing = [], []
    for e in history:
        if e.failed is not None:
            continue
        info: Mapping[str, Any] = e.info or {}
        if key not in info:
            missing.append(e.index)
            continue
        values = [as_real(v) for v in flat_items(info[key])]
        if len(values) != 2 or not all(v is not None and math.isfinite(v) for v in values):
            raise InvalidArgumentError(f"evaluation {e.index} has {key} {shown(info[key])}; need two finite values")
        rows.append(torch.tensor(values, dtype=torch.double))
    if missing and (required or rows):
        raise InvalidArgumentError(
            f"evaluation {missing[0]} has no {key!r} in its info; "
            "recommend='friction-circle' needs an objective that reports it"
            + ("" if required else " for every reading or none")
        )
    return torch.stack(rows) if rows else None


def force_normals_of(history: Sequence[Any]) -> Tensor:
    r"""The ``n x 2`` force normals (in-plane, out-plane, degrees) of the successful evaluations.

    Args:
        history: :class:`rusopt_mobo.Evaluation` records; the failed ones are skipped.

    Raises:
        InvalidArgumentError: if a successful evaluation has no force normal, it is not two
            finite angles, or there is no successful evaluation.
    """
    points = _info_rows(history, FORCE_NORMAL_KEY, required=True)
    if points is None:
        raise InvalidArgumentError("no successful evaluation to take force normals from")
    return points


def pressure_centres_of(history: Sequence[Any]) -> Tensor | None:
    r"""The ``n x 2`` centres of pressure (mm) of the successful evaluations, or ``None`` if none
    reports one.

    Raises:
        InvalidArgumentError: if some successful evaluations report one and others do not, or
            one is not two finite values.
    """
    return _info_rows(history, PRESSURE_CENTRE_KEY, required=False)


def pressure_centre_sds_of(history: Sequence[Any]) -> Tensor | None:
    r"""The ``n x 2`` standard deviations (mm) of the successful evaluations' centres of pressure,
    or ``None`` if none reports one.

    Raises:
        InvalidArgumentError: if some successful evaluations report one and others do not, or one
            is not two finite values >= 0.
    """
    sds = _info_rows(history, PRESSURE_CENTRE_SD_KEY, required=False)
    if sds is not None and bool((sds < 0).any()):
        raise InvalidArgumentError(f"{PRESSURE_CENTRE_SD_KEY} must be >= 0; got {sds[(sds < 0).any(dim=-1)][0].tolist()}")
    return sds


def check_friction_circle_info(history: Sequence[Any], bracket: bool = True) -> None:
    r"""Check the info :func:`friction_circle_recommendation` will read: the force normals, the
    centres of pressure (every reading or none) and, with ``bracket``, their SDs; the loops check
    after each reading, not after the whole budget.

    Raises:
        InvalidArgumentError: as :func:`force_normals_of`, :func:`pressure_centres_of` and
            :func:`pressure_centre_sds_of` do.
    """
    force_normals_of(history)
    pressure_centres_of(history)
    if bracket:
        pressure_centre_sds_of(history)


def fit_friction_circle(
    points_deg: Tensor,
    offsets_mm: Tensor | None = None,
    *,
    pinned: Mapping[int, float] | None = None,
    radius_penalty: float = RADIUS_PENALTY,
    curvature_penalty: float = CURVATURE_PENALTY,
    min_offset_spread_mm: float = MIN_OFFSET_SPREAD_MM,
) -> FrictionCircle:
    r"""Fit ``p_i = c + K s_i + r u_i`` to force normals (module docstring).

    Minimises ``sum_i (|p_i - c - K s_i| - r)^2 + radius_penalty r^2 + curvature_penalty
    sum (REFERENCE_OFFSET_MM K)^2`` over ``c``, ``K`` (only with ``offsets_mm``, and only its
    columns whose offsets spread by ``min_offset_spread_mm``) and ``r``.

    Args:
        points_deg: ``n x 2`` force normals, degrees, ``n >= 1``.
        offsets_mm: ``n x 2`` centres of pressure on the face, mm; ``None``: a flat surface.
        pinned: centre coordinates held fixed, ``{index: value}`` (a 1-D search's unsearched
            angle).
        radius_penalty, curvature_penalty: ``>= 0``; 0 is the plain geometric fit, ill-posed
            for a cluster.
        min_offset_spread_mm: ``>= 0``; a face axis whose offsets have a smaller SD gets no
            curvature (:data:`MIN_OFFSET_SPREAD_MM`); 0 fits every column.

    Raises:
        InvalidArgumentError: on shapes other than ``n x 2``, non-finite values, a negative
            penalty, or a pinned index other than 0 or 1 or a non-finite pinned value.
    """
    p = torch.as_tensor(points_deg, dtype=torch.double)
    if p.dim() != 2 or p.shape[-1] != 2 or p.shape[0] < 1:
        raise InvalidArgumentError(f"points_deg must be n x 2 with n >= 1; got shape {tuple(p.shape)}")
    s = None if offsets_mm is None else torch.as_tensor(offsets_mm, dtype=torch.double)
    if s is not None and s.shape != p.shape:
        raise InvalidArgumentError(f"offsets_mm must have the points' shape {tuple(p.shape)}; got {tuple(s.shape)}")
    if not bool(torch.isfinite(p).all()) or (s is not None and not bool(torch.isfinite(s).all())):
        raise InvalidArgumentError("points_deg and offsets_mm must be finite")
    for name, v in (("radius_penalty", radius_penalty), ("curvature_penalty", curvature_penalty), ("min_offset_spread_mm", min_offset_spread_mm)):
        if not (np.isfinite(v) and v >= 0.0):
            raise InvalidArgumentError(f"{name} must be finite and >= 0; got {v}")
    pinned = dict(pinned or {})
    if any(k not in (0, 1) for k in pinned) or len(pinned) > 1:
        raise InvalidArgumentError(f"pinned takes one coordinate index, 0 or 1; got {sorted(pinned)}")
    if not all(np.isfinite(float(v)) for v in pinned.values()):
        raise InvalidArgumentError(f"pinned values must be finite; got {pinned}")
    pts = p.numpy()
    offsets = None if s is None else s.numpy()
    # An axis on which the face bears at one place carries no curvature, only a shift (above).
    spread = np.ones(2) if offsets is None else (offsets.std(axis=0) >= min_offset_spread_mm).astype(float)
    free = [j for j in (0, 1) if j not in pinned]
    n_k = 0 if offsets is None else 4
    centre0 = pts.mean(axis=0)
    for j, v in pinned.items():
        centre0[j] = float(v)
    radius0 = float(np.linalg.norm(pts - centre0, axis=1).mean())

    def unpack(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        c = centre0.copy()
        c[free] = q[: len(free)]
        k = q[len(free) : len(free) + n_k]
        K = k.reshape(2, 2) * spread if n_k else np.zeros((2, 2))
        return c, K, float(q[-1])

    def residuals(q: np.ndarray) -> np.ndarray:
        c, K, r = unpack(q)
        moved = pts - c if offsets is None else pts - c - offsets @ K.T
        ridge = np.sqrt(curvature_penalty) * REFERENCE_OFFSET_MM * q[len(free) : len(free) + n_k]
        return np.r_[np.linalg.norm(moved, axis=1) - r, np.sqrt(radius_penalty) * r, ridge]

    fit = least_squares(residuals, np.r_[centre0[free], np.zeros(n_k), radius0], method="trf")
    c, K, r = unpack(fit.x)
    return FrictionCircle(
        centre=torch.as_tensor(c, dtype=torch.double),
        radius=abs(r),
        curvature=torch.as_tensor(K, dtype=torch.double),
    )


def friction_circle_recommendation(
    history: Sequence[Any], space: SearchSpace, *, bracket: bool = True, flat_face_axes: Sequence[str] | None = None
) -> Tensor:
    r"""The searched angles of the friction circle's centre over a run's readings, in the bounds.

    Args:
        history: the run's :class:`rusopt_mobo.Evaluation` records (their info carries
            :data:`FORCE_NORMAL_KEY` and, optionally, :data:`PRESSURE_CENTRE_KEY`).
        space: the search space; in 1-D the unsearched angle is pinned at 0.
        bracket: clip each searched angle of the centre into the readings' centre-of-pressure
            bracket (:mod:`rusopt_mobo.pressure_bracket`; only with centres of pressure, only
            on a face axis where the face bore on an edge, and only where the signs, weighed by
            the noise their info's :data:`PRESSURE_CENTRE_SD_KEY` gives, make the bracket
            likelier: :meth:`PressureBracket.supported_clip`).
            ``False``: the centre as fitted.
        flat_face_axes: the face axes (``"x"``, ``"y"``) along which the face is flat, the
            only ones that bracket (a convex probe: ``("y",)``); ``None``: any that bore on an
            edge (:func:`rusopt_mobo.pressure_bracket.brackets_of_readings`).

    Returns:
        A ``d`` double tensor in ``space.names`` order, clipped to the bounds.
    """
    flat_face_axes = check_flat_face_axes(flat_face_axes)
    offsets = pressure_centres_of(history)
    circle = fit_friction_circle(force_normals_of(history), offsets, pinned=pinned_angles(space))
    centre = {name: float(circle.centre[_ANGLES.index(name)]) for name in space.names}
    if bracket and offsets is not None:
        # The same successful readings, in the same order, as the offsets.
        x = torch.stack([torch.as_tensor(e.x_deg, dtype=torch.double).reshape(-1) for e in history if e.failed is None])
        sds = pressure_centre_sds_of(history)
        for name, b in brackets_of_readings(x, offsets, space.names, flat_face_axes=flat_face_axes, offset_sds_mm=sds).items():
            centre[name] = b.supported_clip(centre[name])
    x = torch.tensor([centre[name] for name in space.names], dtype=torch.double)
    bounds = space.bounds_deg
    return torch.minimum(torch.maximum(x, bounds[0]), bounds[1])


def pinned_angles(space: SearchSpace) -> dict[int, float]:
    r"""``{index: 0.0}`` of the angle a search does not move (``(in_plane, out_plane)`` order)."""
    return {i: 0.0 for i, name in enumerate(_ANGLES) if name not in space.names}
