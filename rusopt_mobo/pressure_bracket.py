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
the axial force flips the sign of a small offset. Given each offset's standard deviation
(``offset_sds_mm``: ``studies.force_objective`` reports it from the sensor's noise model), a
reading's sign is flipped with probability ``p = Phi(-|s| / sd)``, and it weighs ``log((1 - p) /
p)``; the centre is moved into the bracket only if the signs it contradicts outweigh those the
bracket contradicts by :data:`MIN_LIKELIHOOD_RATIO` (the bracket at least 20 times likelier).
Without SDs every sign weighs the most (:data:`MAX_SIGN_WEIGHT`) and any move into the bracket
is made, as before. At the default sensor noise (0.01 N, 0.5 mN m: an SD of about 0.2 mm) that
changes little; at 20 times it (4.5 mm, the linear face's half-width across it) the signs across
the face are near chance, and a bracket one reading ahead of the fitted centre took a
rough-phantom out-plane run from 0.48 to 14.59 deg. ``benchmarks/bracket_rules.py`` replays this
rule, the unconditional clip and two others over the same readings (README, "Sensor noise").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np
import torch
from scipy.special import log_ndtr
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

MIN_LIKELIHOOD_RATIO = 20.0
r"""How much likelier than the fitted centre's side the bracket must be, under the signs' noise,
for :meth:`PressureBracket.supported_clip` to move the centre into it."""

MAX_SIGN_WEIGHT = float(np.log((1.0 - 1e-12) / 1e-12))
r"""The log-odds weight of a sign the noise cannot flip (no SD given, or an SD of 0): a flip
probability of 1e-12."""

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
        weights: for each of them, the log-odds that its sign is right (module docstring;
            :data:`MAX_SIGN_WEIGHT` without an SD).
    """

    low: float
    high: float
    disagreements: int
    readings: int
    angles_deg: tuple[float, ...] = field(default=(), repr=False, compare=False)
    says_below: tuple[bool, ...] = field(default=(), repr=False, compare=False)
    weights: tuple[float, ...] = field(default=(), repr=False, compare=False)

    def clip(self, angle_deg: float) -> float:
        """The angle moved into the bracket (unchanged if inside)."""
        return float(min(max(angle_deg, self.low), self.high))

    def contradictions(self, angle_deg: float) -> int:
        """How many of the counted readings a threshold at ``angle_deg`` contradicts.

        A reading below the threshold that puts the normal below itself contradicts it, as does
        one above it that puts the normal above; a reading at the threshold counts neither way.
        """
        return int(np.count_nonzero(self._contradicted(angle_deg)))

    def weight_against(self, angle_deg: float) -> float:
        """The summed :attr:`weights` of the readings a threshold at ``angle_deg`` contradicts."""
        w = np.asarray(self.weights, dtype=float) if self.weights else np.full(len(self.angles_deg), MAX_SIGN_WEIGHT)
        return float(np.sum(w[self._contradicted(angle_deg)]))

    def supported_clip(self, angle_deg: float, min_ratio: float = MIN_LIKELIHOOD_RATIO) -> float:
        """:meth:`clip`, where the signs make the bracket ``min_ratio`` times likelier; else ``angle_deg``.

        The signs' log-likelihood of a threshold is minus :meth:`weight_against` (module
        docstring); the bracket's is read just inside the end the angle is moved to. With
        every weight :data:`MAX_SIGN_WEIGHT` (no SDs) any move into the bracket is made.
        """
        target = self.clip(angle_deg)
        if target == angle_deg:
            return target
        span = self.high - self.low
        step = 1e-9 * (span if np.isfinite(span) and span > 0 else 1.0)
        inside = target + step if target == self.low else target - step
        gain = self.weight_against(angle_deg) - self.weight_against(inside)
        return target if gain >= float(np.log(min_ratio)) else float(angle_deg)

    def _contradicted(self, angle_deg: float) -> np.ndarray:
        a, below = np.asarray(self.angles_deg, dtype=float), np.asarray(self.says_below, dtype=bool)
        return ((a < angle_deg) & below) | ((a > angle_deg) & ~below)


def pressure_bracket(
    angles_deg: Sequence[float] | Tensor,
    offsets_mm: Sequence[float] | Tensor,
    bearing_sign: float,
    offset_sds_mm: Sequence[float] | Tensor | None = None,
) -> PressureBracket:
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
        offset_sds_mm: optionally, ``n`` standard deviations of the offsets from the sensor's
            noise (mm, >= 0), for the signs' weights (:meth:`PressureBracket.supported_clip`).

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
    if offset_sds_mm is None:
        sd = np.zeros_like(s)
    else:
        sd = torch.as_tensor(offset_sds_mm, dtype=torch.double).reshape(-1).numpy()
        if sd.shape != s.shape or not np.isfinite(sd).all() or (sd < 0).any():
            raise InvalidArgumentError(f"offset_sds_mm must be {s.size} finite values >= 0, one per offset; got {sd.size}")
    says_below = bearing_sign * s
    keep = says_below != 0.0
    order = np.argsort(a[keep], kind="stable")
    angle, below = a[keep][order], says_below[keep][order] > 0.0
    weight = _sign_weights(np.abs(s[keep][order]), sd[keep][order])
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
        weights=tuple(float(v) for v in weight),
    )


def _sign_weights(size_mm: np.ndarray, sd_mm: np.ndarray) -> np.ndarray:
    """Log-odds that each sign is right, ``log((1 - p) / p)`` with ``p = Phi(-|s| / sd)``."""
    with np.errstate(divide="ignore"):
        z = np.where(sd_mm > 0, size_mm / np.where(sd_mm > 0, sd_mm, 1.0), np.inf)
    log_p = log_ndtr(-z)
    return np.minimum(np.log1p(-np.exp(log_p)) - log_p, MAX_SIGN_WEIGHT)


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
    sds_key: str | None = None,
) -> dict[str, PressureBracket]:
    r"""The bracket of each searched angle from a run's readings (none where the face never bears on an edge).

    Args:
        history: :class:`rusopt_mobo.Evaluation` records; failed ones and those without an
            offset in their info are skipped.
        names: the searched angles (``"in_plane"``, ``"out_plane"``), in the order of each
            record's ``x_deg``.
        offsets_key: the info key of the centre of pressure ``(x, y)``, millimetres.
        min_edge_reach_mm, flat_face_axes: as in :func:`brackets_of_readings`.
        sds_key: the info key of the offsets' standard deviations ``(x, y)``, millimetres, if
            the readings report them (``offset_sds_mm`` of :func:`brackets_of_readings`); a
            reading without one weighs the most.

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
    sds = None
    if sds_key is not None:
        given = [(e.info or {}).get(sds_key) for e in history if e.failed is None and offsets_key in (e.info or {})]
        if any(v is not None for v in given):  # a reading without one weighs the most (SD 0)
            sds = torch.stack([torch.as_tensor((0.0, 0.0) if v is None else v, dtype=torch.double).reshape(-1) for v in given])
    return brackets_of_readings(x, s, names, min_edge_reach_mm, flat_face_axes, offset_sds_mm=sds)


def brackets_of_readings(
    x_deg: Tensor,
    offsets_mm: Tensor,
    names: Sequence[str],
    min_edge_reach_mm: float = MIN_EDGE_REACH_MM,
    flat_face_axes: Sequence[str] | None = None,
    offset_sds_mm: Tensor | None = None,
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
        offset_sds_mm: optionally, ``n x 2`` standard deviations of the offsets from the
            sensor's noise (mm), which weigh each sign (:meth:`PressureBracket.supported_clip`).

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
    sds = None if offset_sds_mm is None else torch.as_tensor(offset_sds_mm, dtype=torch.double)
    if sds is not None and sds.shape != s.shape:
        raise InvalidArgumentError(f"offset_sds_mm must be n x 2 like the offsets {tuple(s.shape)}; got {tuple(sds.shape)}")
    out = {}
    for i, name in enumerate(names):
        if flat is not None and FACE_AXES[FACE_AXIS[name]] not in flat:
            continue
        along = s[:, FACE_AXIS[name]]
        if along.numel() and float(along.abs().max()) >= min_edge_reach_mm:
            out[name] = pressure_bracket(x[:, i], along, BEARING_SIGN[name], None if sds is None else sds[:, FACE_AXIS[name]])
    return out


def _check_names(names: Sequence[str]) -> None:
    for name in names:
        if name not in FACE_AXIS:
            raise InvalidArgumentError(f"unknown angle {name!r}; allowed: {', '.join(FACE_AXIS)}")
