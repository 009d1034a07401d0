r"""Bracket the normal by which end of the face bears: the sign of the centre of pressure.

A flat face pressed onto a surface at a tilt bears on the edge that the tilt turns into the
skin; the centre of pressure (from the wrist moment,
:func:`rusopt_mobo.objectives.centre_of_pressure_m`) is then on that side of the tip, and it
changes side only where the face passes the normal. With the probe frame of ``sim.frames``
(``R = N R_x(out_plane) R_y(in_plane)``), a positive in-plane turn moves the face's ``+x`` end
away from the skin and its ``-x`` end into it, and a positive out-plane turn moves the ``+y``
edge into it, so a reading past the normal in the in-plane angle bears at ``x < 0``, and one
past it in the out-plane angle at ``y > 0`` (:data:`BEARING_SIGN`;
``tests/studies/test_force_objective.py`` checks it on the simulator). Each reading therefore
says on which side of its own pose the normal lies, and the readings together bracket it: the
thresholds that fewest readings contradict (:func:`pressure_bracket`).

The side a face bears on is geometry: friction leans the force, not where it acts (it acts in
the face plane and adds no moment about the axes in it), and a face bridging a dip in the skin
flips from one rim to the other where it passes the rims' plane. So the bracket holds where the
friction circle's model does not: on the anny bodies, whose collision patch makes the face
bridge or bear at an end of the array in most readings, the circle's centre fell outside the
bracket by 1-2 deg along the array (its curvature term traded off against friction's lean), and
clipping it into the bracket
(:func:`rusopt_mobo.friction_circle.friction_circle_recommendation`) took best's 2-D error over
best's recorded body readings from 2.12 / 2.20 / 2.32 / 2.23 / 2.51 to 1.92 / 1.67 / 1.51 / 1.25
/ 1.17 deg at 10 / 15 / 20 / 30 / 50 readings (post hoc, scored by the distance in angle space;
the benchmark then measured 2.12 / 2.20 / 2.32 / 2.23 / 2.50 to 1.91 / 1.66 / 1.49 / 1.25 /
1.17); on the flat phantoms, where the circle is right, its centre is mostly inside the bracket
(README, 'Benchmark': within 0.02 deg from 10 readings).

Only a flat face axis brackets. A caller that knows the probe says which are
(``flat_face_axes``; ``studies.methods``' ``best`` does: a convex probe is curved along its
array); otherwise, and as a guard, a face axis along which no reading bears
:data:`MIN_EDGE_REACH_MM` or more from the tip gives no bracket: a convex probe's tip rolls along its array, so its centre of pressure there stays
within 1-3 mm of the tip, and near the normal its sign did not follow the side of the tilt
(a sub-millimetre offset is within the moment sensor's noise over the axial force, and the
128-facet tip moves it in steps): clipping on that axis took the convex probe's 2-D error on
best's recorded tilted-phantom readings from 0.04 to 0.5 deg, and the reach test alone does not
catch every such run: at the corners of a 2-D box (23 deg off the normal) the convex tip's
offset reached 4.5 mm, and that run (the slow test's tilted phantom, seed 2) ended 0.51 deg off
against 0.01.

A clip must outweigh the noise (:meth:`PressureBracket.supported_clip`). The moment's noise over
the axial force flips the sign of a small offset; the readings that contradict the bracket itself
(``disagreements``) count how often that happened in the run. A move into the bracket is made
only if the readings that place the normal beyond the fitted angle outnumber the contradicting
ones by more than that count; a bracket no reading contradicts moves the angle as before. At the
default sensor noise (0.01 N, 0.5 mN m: a centre-of-pressure SD of about 0.2 mm) few runs have
contradictions, but at 20 times it (0.2 N, 4.5 mm, as wide as the linear face's half-width) the
signs across the face are near chance, and a bracket one reading ahead of the fitted centre
took a rough-phantom out-plane run from 0.48 to 14.59 deg.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np
import torch
from torch import Tensor

from rusopt_mobo.errors import InvalidArgumentError

BEARING_SIGN: Mapping[str, float] = {"in_plane": -1.0, "out_plane": 1.0}
r"""Sign of the centre-of-pressure offset along the angle's face axis (``x`` for in-plane, ``y``
for out-plane) of a reading whose angle is past the normal (module docstring)."""

FACE_AXES = ("x", "y")
r"""The face axes: ``x`` along the array, ``y`` across it (the probe frame)."""

FACE_AXIS: Mapping[str, int] = {"in_plane": 0, "out_plane": 1}
r"""The face axis (``0``: ``x``, along the array; ``1``: ``y``, across it) an angle turns the
face about the other of."""

MIN_EDGE_REACH_MM = 4.0
r"""A face axis brackets only if some reading's centre of pressure is at least this far from the
tip along it (millimetres): where the face bears on an edge. The linear probe's readings reach
19-20 mm along its 40 mm array and 4-5 mm across its 10 mm width; the convex probe's 1-3 mm along
its curved array (module docstring)."""


@dataclass(frozen=True)
class PressureBracket:
    r"""Where readings' centres of pressure put the normal on one angle.

    Attributes:
        low: the bracket's lower end, degrees (``-inf`` where no reading bounds it).
        high: its upper end, degrees (``inf`` where no reading bounds it).
        disagreements: the fewest readings any threshold contradicts (0 when the readings
            separate cleanly; where the best gaps are apart, thresholds between them contradict
            more).
        readings: how many readings counted (those with a non-zero offset).
        angles_deg: the counted readings' angles, sorted (for :meth:`contradictions`).
        says_below: for each of them, whether it puts the normal below its angle.
    """

    low: float
    high: float
    disagreements: int
    readings: int
    angles_deg: tuple[float, ...] = field(default=(), repr=False, compare=False)
    says_below: tuple[bool, ...] = field(default=(), repr=False, compare=False)

    def clip(self, angle_deg: float) -> float:
        """The angle moved into the bracket (unchanged if inside)."""
        return float(min(max(angle_deg, self.low), self.high))

    def contradictions(self, angle_deg: float) -> int:
        """How many of the counted readings a threshold at ``angle_deg`` contradicts.

        A reading below the threshold that puts the normal below itself contradicts it, as does
        one above it that puts the normal above; a reading at the threshold counts neither way.
        """
        a, below = np.asarray(self.angles_deg, dtype=float), np.asarray(self.says_below, dtype=bool)
        return int(np.count_nonzero((a < angle_deg) & below) + np.count_nonzero((a > angle_deg) & ~below))

    def supported_clip(self, angle_deg: float) -> float:
        """:meth:`clip`, where the readings carry the move past the noise; else ``angle_deg``.

        The move is carried if the threshold at ``angle_deg`` contradicts more readings than the
        bracket's by more than the bracket's own ``disagreements`` (module docstring): with
        clean signs (none) any move is, as :meth:`clip`.
        """
        target = self.clip(angle_deg)
        if target == angle_deg:
            return target
        excess = self.contradictions(angle_deg) - self.disagreements
        return target if excess > self.disagreements else float(angle_deg)


def pressure_bracket(angles_deg: Sequence[float] | Tensor, offsets_mm: Sequence[float] | Tensor, bearing_sign: float) -> PressureBracket:
    r"""The thresholds on one angle that fewest readings' centre-of-pressure signs contradict.

    A reading at angle ``a`` whose offset ``s`` has ``bearing_sign * s > 0`` says the normal is
    below ``a``; ``< 0``, above. A threshold ``t`` contradicts the readings above it that say
    "below" and those below it that say "above"; the bracket is the hull of the gaps between
    distinct sorted angles with the fewest contradictions (gaps apart, as readings that
    contradict each other give, make a wide bracket: such readings constrain little).

    Args:
        angles_deg: ``n`` angles of the readings on the bracketed axis, degrees.
        offsets_mm: ``n`` centre-of-pressure offsets along that angle's face axis, millimetres.
        bearing_sign: :data:`BEARING_SIGN` of the angle, ``+1`` or ``-1``.

    Returns:
        The :class:`PressureBracket`; ``(-inf, inf)`` when no reading has a non-zero offset.

    Raises:
        InvalidArgumentError: on mismatched or non-finite inputs, or a ``bearing_sign`` other than
            ``+-1``.
    """
    a = torch.as_tensor(angles_deg, dtype=torch.double).reshape(-1).numpy()
    s = torch.as_tensor(offsets_mm, dtype=torch.double).reshape(-1).numpy()
    if a.shape != s.shape:
        raise InvalidArgumentError(f"angles_deg and offsets_mm must match; got {a.size} and {s.size} values")
    if not (np.isfinite(a).all() and np.isfinite(s).all()):
        raise InvalidArgumentError("angles_deg and offsets_mm must be finite")
    if bearing_sign not in (1.0, -1.0):
        raise InvalidArgumentError(f"bearing_sign must be +1 or -1; got {bearing_sign}")
    says_below = bearing_sign * s
    keep = says_below != 0.0
    order = np.argsort(a[keep], kind="stable")
    angle, below = a[keep][order], says_below[keep][order] > 0.0
    if angle.size == 0:
        return PressureBracket(-np.inf, np.inf, 0, 0)
    # A threshold in gap k has the first k sorted readings below it: each of those that says the
    # normal is below it contradicts it, as does each reading above it that says "above".
    wrong_low = np.r_[0, np.cumsum(below)]  # readings below the threshold that say "below"
    wrong_high = np.r_[np.cumsum((~below)[::-1])[::-1], 0]  # readings above it that say "above"
    wrong = wrong_low + wrong_high
    # Readings at the same angle (the maximiser returns a pose again) have no gap between them.
    real = np.r_[True, angle[1:] > angle[:-1], True]
    wrong = np.where(real, wrong, np.iinfo(np.int64).max)
    gaps = np.flatnonzero(wrong == wrong.min())
    edges = np.r_[-np.inf, angle, np.inf]
    return PressureBracket(
        float(edges[gaps.min()]),
        float(edges[gaps.max() + 1]),
        int(wrong.min()),
        int(angle.size),
        angles_deg=tuple(float(v) for v in angle),
        says_below=tuple(bool(v) for v in below),
    )


def check_flat_face_axes(flat_face_axes: Sequence[str] | None) -> tuple[str, ...] | None:
    r"""``flat_face_axes`` as a tuple, or ``None``.

    Raises:
        InvalidArgumentError: if it is a string or holds anything but ``"x"`` and ``"y"``.
    """
    if flat_face_axes is None:
        return None
    if isinstance(flat_face_axes, str) or not isinstance(flat_face_axes, Sequence) or any(a not in FACE_AXES for a in flat_face_axes):
        raise InvalidArgumentError(f"flat_face_axes must be a sequence of face axes from {', '.join(FACE_AXES)}; got {flat_face_axes!r}")
    return tuple(flat_face_axes)


def pressure_brackets(
    history: Sequence[Any],
    names: Sequence[str],
    offsets_key: str,
    min_edge_reach_mm: float = MIN_EDGE_REACH_MM,
    flat_face_axes: Sequence[str] | None = None,
) -> dict[str, PressureBracket]:
    r"""The bracket of each searched angle from a run's readings (none where the face never bears on an edge).

    Args:
        history: :class:`rusopt_mobo.Evaluation` records; failed ones and those without an
            offset in their info are skipped.
        names: the searched angles (``"in_plane"``, ``"out_plane"``), in the order of each
            record's ``x_deg``.
        offsets_key: the info key of the centre of pressure ``(x, y)``, millimetres.
        min_edge_reach_mm, flat_face_axes: as in :func:`brackets_of_readings`.

    Returns:
        ``{name: PressureBracket}`` (:func:`brackets_of_readings`); empty without offsets.

    Raises:
        InvalidArgumentError: on an unknown angle name or face axis, or a reading without as many
            angles as ``names`` or without two offsets.
    """
    check_flat_face_axes(flat_face_axes)
    _check_names(names)
    rows = [(e.index, e.x_deg, e.info[offsets_key]) for e in history if e.failed is None and offsets_key in (e.info or {})]
    if not rows:
        return {}
    for index, x_deg, offset in rows:
        if torch.as_tensor(x_deg).numel() != len(names) or torch.as_tensor(offset).numel() != 2:
            raise InvalidArgumentError(
                f"evaluation {index} has {len(torch.as_tensor(x_deg).reshape(-1))} angles and {offsets_key} "
                f"{torch.as_tensor(offset).reshape(-1).tolist()}; need {len(names)} angles and two offsets"
            )
    x = torch.stack([torch.as_tensor(r[1], dtype=torch.double).reshape(-1) for r in rows])
    s = torch.stack([torch.as_tensor(r[2], dtype=torch.double).reshape(-1) for r in rows])
    return brackets_of_readings(x, s, names, min_edge_reach_mm, flat_face_axes)


def brackets_of_readings(
    x_deg: Tensor,
    offsets_mm: Tensor,
    names: Sequence[str],
    min_edge_reach_mm: float = MIN_EDGE_REACH_MM,
    flat_face_axes: Sequence[str] | None = None,
) -> dict[str, PressureBracket]:
    r"""The bracket of each searched angle from readings' poses and centres of pressure.

    Args:
        x_deg: ``n x d`` searched angles of the readings, degrees, in ``names`` order.
        offsets_mm: ``n x 2`` their centres of pressure ``(x, y)``, millimetres.
        names: the searched angles (``"in_plane"``, ``"out_plane"``).
        min_edge_reach_mm: :data:`MIN_EDGE_REACH_MM`.
        flat_face_axes: the face axes (``"x"``, ``"y"``) along which the face is flat, if the
            caller knows the probe (a convex probe: ``("y",)``); only those bracket. ``None``:
            every axis may, the reach test alone decides.

    Returns:
        ``{name: PressureBracket}`` for the angles whose face axis is flat and some reading
        bears ``min_edge_reach_mm`` along.

    Raises:
        InvalidArgumentError: on an unknown angle name or face axis, a negative or non-finite
            reach, or shapes other than ``n x len(names)`` and ``n x 2``.
    """
    flat = check_flat_face_axes(flat_face_axes)
    _check_names(names)
    if not (np.isfinite(min_edge_reach_mm) and min_edge_reach_mm >= 0.0):
        raise InvalidArgumentError(f"min_edge_reach_mm must be finite and >= 0; got {min_edge_reach_mm}")
    x = torch.as_tensor(x_deg, dtype=torch.double)
    s = torch.as_tensor(offsets_mm, dtype=torch.double)
    if x.dim() != 2 or x.shape[-1] != len(names) or s.shape != (x.shape[0], 2):
        raise InvalidArgumentError(f"need n x {len(names)} angles and n x 2 offsets; got {tuple(x.shape)} and {tuple(s.shape)}")
    out = {}
    for i, name in enumerate(names):
        if flat is not None and FACE_AXES[FACE_AXIS[name]] not in flat:
            continue
        along = s[:, FACE_AXIS[name]]
        if along.numel() and float(along.abs().max()) >= min_edge_reach_mm:
            out[name] = pressure_bracket(x[:, i], along, BEARING_SIGN[name])
    return out


def _check_names(names: Sequence[str]) -> None:
    for name in names:
        if name not in FACE_AXIS:
            raise InvalidArgumentError(f"unknown angle {name!r}; allowed: {', '.join(FACE_AXIS)}")
