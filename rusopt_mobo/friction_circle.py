r"""Recommend the centre of the friction circle of the readings' force directions.

Pressed along its axis onto a surface, a probe feels the contact force along the surface normal
tilted by friction. Each reading therefore gives a *force normal*: the pose whose axis points
along the measured force (exact without friction, :func:`studies.force_model.normal_from_force_deg`
computes it from a reading). With Coulomb friction the force leans off the normal by at most
``atan(mu)``, towards wherever the contact slipped as it settled, so the force normals of many
readings lie on (sliding) or inside (sticking) a circle of radius ``atan(mu)`` in angle space
around the true normal, whichever pose each was read at. On a flat phantom and the linear probe
every reading slides (2.86 deg at mu = 0.05, on the side of its tilt; ``tests/studies``): the
force-direction peer is off by that radius, a sinusoid fit of the lateral force averages the
two sides only when the sweep is symmetric about the normal, and a GP of the lateral force sees
two lines ``atan(mu)`` either side of the true one.

:func:`friction_circle_centre` fits the circle (centre and radius, geometric least squares) and
returns its centre; :func:`friction_circle_recommendation` does so for a run's history, as
``run_bo(recommend="friction-circle")``. Two things make the fit well posed on few readings:

* A small penalty on the radius: readings that all slipped the same way give a cluster, which
  circles of any radius through it fit equally well; the penalty takes the smallest, whose
  centre is the cluster (there the friction lean is across the searched axis, so the searched
  coordinate is right). Balanced clusters either side of the normal keep their midpoint.
* In a 1-D search the unsearched angle is pinned where the search holds it (0, the axis is
  taken as aligned): the friction lean still goes in two dimensions (on a rough phantom it is
  often across the searched axis), so the circle is fitted in both, with one centre coordinate
  known.

It needs no model of the objective: the acquisition that chose the readings is unchanged.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np
import torch
from scipy.optimize import least_squares
from torch import Tensor

from rusopt_mobo.errors import InvalidArgumentError
from rusopt_mobo.search_space import SearchSpace

FORCE_NORMAL_KEY = "force_normal_deg"
r"""The key of an evaluation's info that holds its force normal: the ``(in_plane, out_plane)``
angles, degrees, at which the probe axis would point along the measured force."""

RADIUS_PENALTY = 0.25
r"""Weight of the squared radius against the sum of squared distances to the circle (both in
degrees squared). Enough to pick the smallest circle through a cluster, small against the data
term: with ``n_1`` and ``n_2`` readings on the two sides it moves the centre by about
``(n_1 - n_2) / n * r * penalty / (n + penalty)``. A 3-seed check of every benchmark phantom
cell (best's readings, seeds 0-2), mean error over 10-50 readings: 0.13-0.18 deg in 1-D and
0.18-0.20 in 2-D with 0, 0.11 and 0.18-0.19 with 0.25, 0.11-0.16 and 0.19-0.21 with 1."""

_ANGLES = ("in_plane", "out_plane")


def force_normals_of(history: Sequence[Any]) -> Tensor:
    r"""The ``n x 2`` force normals (in-plane, out-plane, degrees) of the successful evaluations.

    Args:
        history: :class:`rusopt_mobo.Evaluation` records; the failed ones are skipped.

    Raises:
        InvalidArgumentError: if a successful evaluation has no force normal, it is not two
            finite angles, or there is no successful evaluation.
    """
    rows = []
    for e in history:
        if e.failed is not None:
            continue
        info: Mapping[str, Any] = e.info or {}
        if FORCE_NORMAL_KEY not in info:
            raise InvalidArgumentError(
                f"evaluation {e.index} has no {FORCE_NORMAL_KEY!r} in its info; "
                "recommend='friction-circle' needs an objective that reports it"
            )
        row = torch.as_tensor(info[FORCE_NORMAL_KEY], dtype=torch.double).reshape(-1)
        if row.numel() != 2 or not bool(torch.isfinite(row).all()):
            raise InvalidArgumentError(
                f"evaluation {e.index} has {FORCE_NORMAL_KEY} {row.tolist()}; need two finite angles (in-plane, out-plane)"
            )
        rows.append(row)
    if not rows:
        raise InvalidArgumentError("no successful evaluation to take force normals from")
    return torch.stack(rows)


def friction_circle_centre(
    points_deg: Tensor,
    *,
    pinned: Mapping[int, float] | None = None,
    radius_penalty: float = RADIUS_PENALTY,
) -> Tensor:
    r"""The centre of the circle that best fits ``points_deg``, with a penalty on its radius.

    Minimises ``sum_i (|p_i - c| - r)^2 + radius_penalty * r^2`` over the centre ``c`` and the
    radius ``r`` (scipy's trust-region least squares from the points' mean).

    Args:
        points_deg: ``n x 2`` points (force normals), degrees, ``n >= 1``.
        pinned: centre coordinates held fixed, ``{index: value}`` (a 1-D search's unsearched
            angle).
        radius_penalty: ``>= 0``; 0 is the plain geometric fit, ill-posed for a cluster.

    Returns:
        The ``2``-vector centre, double.

    Raises:
        InvalidArgumentError: on a shape other than ``n x 2``, non-finite points, a negative
            penalty or a pinned index other than 0 or 1.
    """
    p = torch.as_tensor(points_deg, dtype=torch.double)
    if p.dim() != 2 or p.shape[-1] != 2 or p.shape[0] < 1:
        raise InvalidArgumentError(f"points_deg must be n x 2 with n >= 1; got shape {tuple(p.shape)}")
    if not bool(torch.isfinite(p).all()):
        raise InvalidArgumentError("points_deg must be finite")
    if not (radius_penalty >= 0.0 and np.isfinite(radius_penalty)):
        raise InvalidArgumentError(f"radius_penalty must be finite and >= 0; got {radius_penalty}")
    pinned = dict(pinned or {})
    if any(k not in (0, 1) for k in pinned) or len(pinned) > 1:
        raise InvalidArgumentError(f"pinned takes one coordinate index, 0 or 1; got {sorted(pinned)}")
    pts = p.numpy()
    free = [j for j in (0, 1) if j not in pinned]
    centre0 = pts.mean(axis=0)
    for j, v in pinned.items():
        centre0[j] = float(v)
    radius0 = float(np.linalg.norm(pts - centre0, axis=1).mean())

    def centre_of(q: np.ndarray) -> np.ndarray:
        c = centre0.copy()
        c[free] = q[: len(free)]
        return c

    def residuals(q: np.ndarray) -> np.ndarray:
        distance = np.linalg.norm(pts - centre_of(q), axis=1)
        return np.r_[distance - q[-1], np.sqrt(radius_penalty) * q[-1]]

    fit = least_squares(residuals, np.r_[centre0[free], radius0], method="trf")
    return torch.as_tensor(centre_of(fit.x), dtype=torch.double)


def friction_circle_recommendation(
    history: Sequence[Any], space: SearchSpace, *, radius_penalty: float = RADIUS_PENALTY
) -> Tensor:
    r"""The searched angles of the friction circle's centre over a run's readings, in the bounds.

    Args:
        history: the run's :class:`rusopt_mobo.Evaluation` records (their info carries
            :data:`FORCE_NORMAL_KEY`).
        space: the search space; in 1-D the unsearched angle is pinned at 0.
        radius_penalty: see :func:`friction_circle_centre`.

    Returns:
        A ``d`` double tensor in ``space.names`` order, clipped to the bounds.
    """
    points = force_normals_of(history)
    pinned = {i: 0.0 for i, name in enumerate(_ANGLES) if name not in space.names}
    centre = friction_circle_centre(points, pinned=pinned, radius_penalty=radius_penalty)
    x = torch.stack([centre[_ANGLES.index(name)] for name in space.names])
    bounds = space.bounds_deg
    return torch.minimum(torch.maximum(x, bounds[0]), bounds[1])
