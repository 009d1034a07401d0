r"""Force objectives: maps from a wrist force reading to a value the BO loop maximises.

Force vectors are ``... x 3`` tensors ``[fx, fy, fz]`` in the probe (sensor) frame, newtons,
with ``fz > 0`` when the probe presses into the surface (DESIGN.md section 2).

The paper's objective (eq. 6) is :func:`paper_force_objective`, implemented literally for the
replica.
:func:`lateral_ratio_objective` is a better-posed alternative; the two are compared by name
through :data:`FORCE_OBJECTIVES`.
"""

from __future__ import annotations

import functools
import inspect
import math
from typing import Any, Callable, Mapping

import torch
from torch import Tensor

from rusopt_mobo.checks import as_real
from rusopt_mobo.errors import EvaluationFailed, InvalidArgumentError

ForceObjective = Callable[[Tensor], Tensor]
r"""A map from ``... x 3`` forces (newtons, probe frame) to ``...`` values, larger is better."""


def as_reading(value: Any, name: str, width: int) -> Tensor:
    r"""A force or wrench reading as a ``... x width`` tensor: a floating-point tensor as is, else
    (an integer tensor, a numpy array, a list) converted to double.

    Raises:
        InvalidArgumentError: if it is not numeric or its last dimension is not ``width``.
    """
    if not isinstance(value, Tensor):
        try:
            value = torch.as_tensor(value, dtype=torch.double)
        except (TypeError, ValueError, RuntimeError):
            raise InvalidArgumentError(
                f"{name} must be a tensor or array of numbers; got {type(value).__name__}"
            ) from None
    if value.shape[-1:] != (width,) or value.dtype == torch.bool or value.is_complex():
        raise InvalidArgumentError(
            f"{name} must have shape ... x {width} (real numbers); got {tuple(value.shape)} {value.dtype}"
        )
    # An integer tensor (torch.tensor([0, 0, 5])) is a reading too; norms and atan2 need floats.
    return value if value.is_floating_point() else value.to(torch.double)


def _finite_reading(force_n: Any) -> Tensor:
    force_n = as_reading(force_n, "force_n", 3)
    if not bool(torch.isfinite(force_n).all()):
        raise EvaluationFailed(f"force reading is not finite: {force_n.tolist()}")
    return force_n


def paper_force_objective(force_n: Tensor, lam: float = 0.3, eps: float = 1.0) -> Tensor:
    r"""RUSOpt eq. 6, literally: ``F = f_z / (f_x f_y + lam * ||f||_2 + eps)``.

    Eq. 6 is the project's name for it (DESIGN.md); in the paper's source it is
    ``\label{eq:objective_fun}``, which compiles as (5), the norm being (6).

    The paper's values are ``lam = 0.3`` and ``eps = 1.0`` (Table III also uses ``lam`` in
    0, 0.5, 10).

    Two properties of the literal form matter when reading results:

    * In a 2-D search (``"both"``) the product ``f_x f_y`` changes sign with the quadrant of the
      misalignment, so the denominator can shrink (even pass through zero) away from the
      normal: the objective is ill-posed there and may peak off-normal.
    * In a 1-D search one lateral component is ~0, so ``f_x f_y ~ 0`` and the whole signal comes
      from ``lam * ||f||_2``: under force control along the probe axis ``||f||`` grows as the
      probe tilts (``||f|| = f_d / cos(theta)`` without friction), so ``F`` falls with
      ``|theta|`` for ``lam > 0`` and is flat (uninformative) for ``lam = 0``.

    No contact check is made: ``f = 0`` gives ``F = 0``, a valid (poor) value.

    Args:
        force_n: ``... x 3`` forces ``[fx, fy, fz]`` in the probe frame, newtons (a tensor, or
            an array or list converted to double).
        lam: penalty on the force norm, dimensionless (:func:`get_force_objective` takes it in
            ``[0, PAPER_MAX_PARAM]``).
        eps: keeps the denominator away from zero, newtons (there, in ``(0, PAPER_MAX_PARAM]``).

    Returns:
        ``...`` objective values, larger is better.

    Raises:
        InvalidArgumentError: if ``force_n`` is not ``... x 3`` numbers.
        EvaluationFailed: if a force is not finite (a failed reading, as for the other
            objectives).
    """
    force_n = _finite_reading(force_n)
    fx, fy, fz = force_n.unbind(-1)
    return fz / (fx * fy + lam * force_n.norm(dim=-1) + eps)


def lateral_ratio_objective(force_n: Tensor, min_axial_n: float = 1e-3) -> Tensor:
    r"""Minus the squared tangent of the force's tilt from the probe axis.

    ``F = -(f_x^2 + f_y^2) / f_z^2``. Smooth, at most 0, and 0 exactly when the measured force
    lies along the probe axis. With friction-free contact the reaction force is along the
    surface normal, so the tangent of the force tilt equals the tangent of the probe's
    misalignment and ``F = -tan^2(misalignment)``: sign-symmetric, with the same maximiser in
    1-D and 2-D searches (unlike eq. 6, see :func:`paper_force_objective`).

    Args:
        force_n: ``... x 3`` forces ``[fx, fy, fz]`` in the probe frame, newtons.
        min_axial_n: the smallest axial force ``f_z`` that counts as contact, newtons.

    Returns:
        ``...`` objective values, ``<= 0``, larger is better.

    Raises:
        InvalidArgumentError: if ``force_n`` is not ``... x 3`` numbers.
        EvaluationFailed: if a force is not finite or ``f_z < min_axial_n`` (no contact).
    """
    force_n = _finite_reading(force_n)
    fx, fy, fz = force_n.unbind(-1)
    if bool((fz < min_axial_n).any()):
        raise EvaluationFailed(
            f"no contact: axial force fz = {float(fz.min()):.4g} N "
            f"< min_axial_n = {min_axial_n:.4g} N"
        )
    return -(fx.square() + fy.square()) / fz.square()


def force_tilt_deg(force_n: Tensor) -> Tensor:
    r"""The angle between the force and the probe axis (+z), degrees.

    Args:
        force_n: ``... x 3`` forces ``[fx, fy, fz]`` in the probe frame, newtons.

    Returns:
        ``...`` angles in ``[0, 180]`` degrees; 0 when the force is along the probe axis.
    """
    fx, fy, fz = as_reading(force_n, "force_n", 3).unbind(-1)
    # atan2 of lateral over axial magnitude: well-conditioned at both 0 and 90 degrees.
    return torch.rad2deg(torch.atan2(torch.hypot(fx, fy), fz))


_AXES = ("xy", "x", "y")  # the face axes a centre-of-pressure objective may count


def centre_of_pressure_m(wrench: Tensor) -> Tensor:
    r"""Where the force acts on the face: ``(x, y) = (-m_y / f_z, m_x / f_z)``, metres.

    Args:
        wrench: ``... x 6`` ``[fx, fy, fz, mx, my, mz]``, probe frame, moments about the tip,
            ``f_z > 0`` (callers check contact).

    Returns:
        ``... x 2`` offsets from the tip along the array (``x``) and across it (``y``).
    """
    fz, mx, my = wrench[..., 2], wrench[..., 3], wrench[..., 4]
    return torch.stack([-my / fz, mx / fz], dim=-1)


def centre_of_pressure_objective(
    wrench: Tensor,
    lever_x_m: float = 0.02,
    lever_y_m: float = 0.005,
    cop_weight_deg: float = 3.0,
    floor_deg: float = 0.1,
    min_axial_n: float = 1e-3,
    axes: str = "xy",
) -> Tensor:
    r"""Minus the log of the squared force tilt plus the weighted squared centre-of-pressure offset.

    ``F = -log(tan^2(tilt) + tan^2(w) ((x / lever_x)^2 + (y / lever_y)^2) + tan^2(floor))`` with
    ``tan^2(tilt) = (f_x^2 + f_y^2) / f_z^2`` and the centre of pressure in the face plane from the
    moment about the probe tip, ``x = -m_y / f_z``, ``y = m_x / f_z`` (from ``m = r x f`` with
    ``r`` in the face plane). The offset term, scaled to the tilt a ``w``-degree lean of the force
    would give, is at most that large, so where it saturates (one edge bearing) the force term
    still orders the poses; the log spreads the small values near the normal over a range the GP
    resolves, and ``floor`` keeps it finite.

    Why the moment: friction lets the contact force lean up to ``atan(mu)`` off the normal, so
    the force direction alone has a dead band around the normal; and on a convex surface a flat
    face touches wherever the surface is parallel to it, so the force stays axial while the face is
    misaligned. The centre of pressure has neither problem: friction acts in the face plane and
    adds no moment about axes in it, and the pressure is centred only when the face sits square
    on the surface. Far from the normal (one edge bearing) the offset saturates and the force term
    keeps the objective informative.

    Args:
        wrench: ``... x 6`` ``[fx, fy, fz, mx, my, mz]`` in the probe frame, forces in newtons,
            moments in N m about the probe tip (the centre of the transducer face).
        lever_x_m: offset that counts as one unit along the array (half the face length for a
            flat face, the tip radius for a convex one), metres.
        lever_y_m: the same across the array (half the face width), metres.
        cop_weight_deg: the force lean, degrees, that a full-lever offset counts as.
        floor_deg: the misalignment, degrees, below which values stop growing.
        min_axial_n: the smallest axial force that counts as contact, newtons.
        axes: the face axes whose terms count: ``"xy"`` (both, a joint search), ``"x"`` (along
            the array: an in-plane search) or ``"y"`` (across it: an out-plane search). A 1-D
            search rotates about one axis, so the other axis's terms do not vanish at its
            optimum when that axis is misaligned; they only add a floor that flattens the
            objective (and, on a line contact, the simulator's arbitrary moment across it).

    Returns:
        ``...`` objective values, larger is better (at most ``-2 log tan(floor)``).

    Raises:
        EvaluationFailed: if the wrench is not finite or ``f_z < min_axial_n``.
    """
    residuals = centre_of_pressure_residuals(wrench, lever_x_m, lever_y_m, cop_weight_deg, min_axial_n, axes)
    floor2 = math.tan(math.radians(floor_deg)) ** 2
    return -torch.log(residuals.square().sum(-1) + floor2)


def centre_of_pressure_residuals(
    wrench: Tensor,
    lever_x_m: float = 0.02,
    lever_y_m: float = 0.005,
    cop_weight_deg: float = 3.0,
    min_axial_n: float = 1e-3,
    axes: str = "xy",
) -> Tensor:
    r"""The four signed residuals of :func:`centre_of_pressure_objective`, all zero at the normal.

    ``r = [f_x / f_z, f_y / f_z, tan(w) x / lever_x, tan(w) y / lever_y]`` with the centre of
    pressure ``x = -m_y / f_z``, ``y = m_x / f_z``; the objective is ``-log(|r|^2 + tan^2 floor)``.
    Each residual crosses zero with a slope at the normal, where the objective only has a flat
    bottom: :mod:`rusopt_mobo.residuals` recommends from them.

    Args:
        wrench: ``... x 6`` ``[fx, fy, fz, mx, my, mz]``, probe frame, moments about the tip.
        lever_x_m, lever_y_m, cop_weight_deg, min_axial_n, axes: as in
            :func:`centre_of_pressure_objective`.

    Returns:
        ``... x 4`` residuals; with ``axes="x"`` the two along the array ``[f_x / f_z, tan(w) x /
        lever_x]``, with ``axes="y"`` the two across it.

    Raises:
        InvalidArgumentError: on ``axes`` other than ``"xy"``, ``"x"``, ``"y"``.
        EvaluationFailed: if the wrench is not finite or ``f_z < min_axial_n``.
    """
    if axes not in _AXES:
        raise InvalidArgumentError(f"axes must be one of {', '.join(map(repr, _AXES))}; got {axes!r}")
    wrench = as_reading(wrench, "wrench", 6)
    if not bool(torch.isfinite(wrench).all()):
        raise EvaluationFailed(f"wrench reading is not finite: {wrench.tolist()}")
    fx, fy, fz = wrench[..., 0], wrench[..., 1], wrench[..., 2]
    if bool((fz < min_axial_n).any()):
        raise EvaluationFailed(f"no contact: axial force fz = {float(fz.min()):.4g} N < min_axial_n = {min_axial_n:.4g} N")
    x, y = centre_of_pressure_m(wrench).unbind(-1)
    w = math.tan(math.radians(cop_weight_deg))
    if axes == "x":
        return torch.stack([fx / fz, w * x / lever_x_m], dim=-1)
    if axes == "y":
        return torch.stack([fy / fz, w * y / lever_y_m], dim=-1)
    return torch.stack([fx / fz, fy / fz, w * x / lever_x_m, w * y / lever_y_m], dim=-1)


WRENCH_OBJECTIVES: dict[str, Callable[..., Tensor]] = {"centre-of-pressure": centre_of_pressure_objective}
r"""Objectives of the full ``... x 6`` wrench at the probe tip, by name."""


RESIDUALS: dict[str, Callable[..., Tensor]] = {"centre-of-pressure": centre_of_pressure_residuals}
r"""The signed residuals behind an objective, by the objective's name (see
:mod:`rusopt_mobo.residuals`)."""


def get_residuals(name: str, **params: Any) -> Callable[[Tensor], Tensor] | None:
    r"""The residual function of the objective ``name`` with its parameters bound, or ``None``
    for an objective without residuals (the force objectives, ``"paper"`` among them).

    Args:
        name: an objective name.
        **params: the objective's parameters; those the residuals do not take (``floor_deg``)
            are dropped.

    Raises:
        InvalidArgumentError: an unknown name (or not a string), or a parameter the objective
            itself does not take (a typo would otherwise be dropped silently).
    """
    function = RESIDUALS.get(_known_name(name))
    if function is None:
        return None
    objective = WRENCH_OBJECTIVES.get(name) or FORCE_OBJECTIVES[name]
    unknown = sorted(set(params) - set(inspect.signature(objective).parameters))
    if unknown:
        raise InvalidArgumentError(
            f"objective {name!r} has no parameter(s) {', '.join(unknown)} for its residuals"
        )
    _check_params(name, objective, params)
    allowed = set(inspect.signature(function).parameters) - {"wrench"}
    return functools.partial(function, **{k: v for k, v in params.items() if k in allowed})


def takes_wrench(name: str) -> bool:
    r"""Whether the named objective takes the ``... x 6`` tip wrench (else ``... x 3`` forces).

    Raises:
        InvalidArgumentError: an unknown name (or not a string).
    """
    return _known_name(name) in WRENCH_OBJECTIVES


FORCE_OBJECTIVES: dict[str, Callable[..., Tensor]] = {
    "paper": paper_force_objective,
    "lateral-ratio": lateral_ratio_objective,
}
r"""Force objectives by name: ``"paper"`` (eq. 6, literal) and ``"lateral-ratio"``."""


def get_force_objective(name: str, **params: Any) -> ForceObjective:
    r"""Look up a force objective by name and bind its parameters.

    Example:
        >>> objective = get_force_objective("paper", lam=0.5)
        >>> objective(torch.tensor([0.0, 0.0, 10.0], dtype=torch.double))

    Args:
        name: a key of :data:`FORCE_OBJECTIVES` or :data:`WRENCH_OBJECTIVES`.
        **params: keyword parameters of that objective (``lam``, ``eps``, ``min_axial_n``).

    Returns:
        A callable ``force_n (... x 3) -> (...)`` with the parameters bound.

    Raises:
        InvalidArgumentError: on an unknown name or a parameter the objective does not take.
    """
    known = {**FORCE_OBJECTIVES, **WRENCH_OBJECTIVES}
    function = known[_known_name(name)]
    allowed = [p for p in inspect.signature(function).parameters if p not in ("force_n", "wrench")]
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise InvalidArgumentError(
            f"force objective {name!r} has no parameter(s) {', '.join(unknown)}; "
            f"allowed: {', '.join(allowed)}"
        )
    _check_params(name, function, params)
    return functools.partial(function, **params)


#: Largest ``lam`` and ``eps`` of eq. 6 (:func:`paper_force_objective`). Table III's largest
#: ``lam`` is 10; at ``lam = 1e308`` the denominator overflowed and every reading was exactly 0,
#: a run ended at an arbitrary pose with no error, and ``eps = 1e308`` left values of 5e-308.
PAPER_MAX_PARAM = 1e6

#: ``(lo, hi, lo open, hi open)`` of the objectives' parameters that have a range: a zero lever
#: divided by zero, a zero floor made a perfect wrench's value infinite (a failed reading),
#: tan(90 deg) has no meaning as a weight or a floor, a negative ``lam`` or ``eps`` can make
#: eq. 6's denominator zero, and a huge one swamps its force terms (:data:`PAPER_MAX_PARAM`).
_PARAM_RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "lam": (0.0, PAPER_MAX_PARAM, False, False),
    "eps": (0.0, PAPER_MAX_PARAM, True, False),
    "lever_x_m": (0.0, math.inf, True, True),
    "lever_y_m": (0.0, math.inf, True, True),
    "floor_deg": (0.0, 90.0, True, True),
    "cop_weight_deg": (0.0, 90.0, False, True),
    "min_axial_n": (0.0, math.inf, True, True),
}


def _known_name(name: Any) -> str:
    known = {**FORCE_OBJECTIVES, **WRENCH_OBJECTIVES}
    if not isinstance(name, str) or name not in known:
        raise InvalidArgumentError(f"unknown force objective {name!r}; allowed: {', '.join(known)}")
    return name


def _check_params(name: str, function: Callable[..., Tensor], params: Mapping[str, Any]) -> None:
    signature = inspect.signature(function).parameters
    for key, value in params.items():
        if isinstance(signature[key].default, str):
            if not isinstance(value, str):
                raise InvalidArgumentError(
                    f"parameter {key}={value!r} of force objective {name!r} must be a string"
                )
            continue  # the objective checks its own choices
        number = as_real(value)
        if number is None or not math.isfinite(number):
            raise InvalidArgumentError(
                f"parameter {key}={value!r} of force objective {name!r} must be a finite number"
            )
        if key in _PARAM_RANGES:
            lo, hi, lo_open, hi_open = _PARAM_RANGES[key]
            if not ((lo < number if lo_open else lo <= number) and (number < hi if hi_open else number <= hi)):
                allowed = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
                raise InvalidArgumentError(
                    f"parameter {key}={value!r} of force objective {name!r} must be in {allowed}"
                )
