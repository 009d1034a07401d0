"""Normalisation methods by name: the paper's replica and our default.

A method is a composition (STYLE.md: composition over flags): a force objective, an acquisition
from the registry, a recommendation rule and an initial design. ``studies.normalize --method``
picks one; the paper's parameters (``--lambda``, ``--epsilon``, ``--xi``) reach the replica.

* ``paper`` — the RUSOpt replica: eq. 6 literally (lambda = 0.3, epsilon = 1.0), GP with
  ScaleKernel(RBF) + learned Gaussian noise refit by L-BFGS every iteration, EI with xi = 0.45
  folded into ``best_f``, and the GP's top pose returned (Algorithm 1 ends "re-estimate GP ...
  return top probe pose"). The paper does not say whether the top pose is the best *observed*
  reading or the top of the re-estimated GP; ``--recommend observed`` gives the first reading. With
  sensor noise it is the worse one: the best observed reading is the luckiest draw, and eq. 6's
  signal near the normal (``lambda f_d theta^2 / 2`` in the denominator, 5 mN at 5 deg) is the size
  of one reading's noise (README, measured numbers). In a joint 2-D search the replica still uses eq. 6 literally; there ``fx*fy`` changes
  sign with the quadrant, the denominator can shrink off the normal, and the objective may peak
  away from it: we keep it as the paper wrote it and document the failure, the default method is
  the well-posed alternative.
* ``best`` (default) — LogEI, from a scrambled Sobol' start, on a better-posed objective of the
  whole wrist wrench, :func:`rusopt_mobo.centre_of_pressure_objective`: minus the squared tangent
  of the force's tilt from the probe axis plus the squared offset of the centre of pressure on
  the face (from the moment about the tip). The first term has the same maximiser in 1-D and
  2-D; the second removes the friction dead band and the insensitivity of a flat face on a
  convex surface. The offset term outweighs friction's lean of the force (a full lever counts
  as 10 deg); a 1-D search counts only the terms of the face axis it rotates (``rotation``).
  Those choose the readings. The returned pose is the centre of the readings' friction circle
  (:mod:`rusopt_mobo.friction_circle`): each reading's force points along the normal where the
  face bears, leaned by friction up to ``atan(mu)``, so the poses along the measured forces,
  less a fitted curvature times the centre of pressure, lie on a circle around the normal, whose
  centre a fit of all readings finds to a small fraction of the lean, where the objective's
  maximiser (and a GP's zero of the lateral force) is off by up to the lean.

``ABLATIONS`` are ``best`` with one of those ideas taken out, for the benchmark's ablation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable

from sim.probes import ProbeGeometry
from rusopt_mobo import PAPER_XI, RusoptError, get_force_objective, get_residuals, takes_wrench

METHODS = ("paper", "best")


def _with_params(m: Method, **params: Any) -> dict[str, Any]:
    """``replace`` arguments that change the objective's and the residuals' parameters alike."""
    residual = None if m.residual_params is None else {**m.residual_params, **params}
    return {"objective_params": {**m.objective_params, **params}, "residual_params": residual}


_ABLATION_TABLE: dict[str, tuple[str, Callable[["Method"], dict[str, Any]]]] = {
    "best-unbracketed": (
        "the friction circle's centre returned as fitted, not clipped into the readings' centre-of-pressure bracket",
        lambda m: {"recommend": "friction-circle-unbracketed"},
    ),
    "best-residuals": (
        "the pose where a GP per signed residual expects them to vanish returned instead of the friction circle's centre",
        lambda m: {"recommend": "residuals"},
    ),
    "best-posterior": (
        "the posterior mean's argmax of the objective returned instead of the residuals' zero",
        lambda m: {"recommend": "posterior"},
    ),
    "best-uniform-start": (
        "uniform random initial poses instead of a scrambled Sobol' design",
        lambda m: {"initial_design": "uniform"},
    ),
    "best-ei": ("EI instead of LogEI", lambda m: {"acquisition": "ei"}),
    "best-force-only": (
        "the force-direction objective (lateral-ratio) chooses the readings, no centre-of-pressure moment term",
        lambda m: {"objective": "lateral-ratio", "objective_params": {}, "residual_params": None},
    ),
    "best-both-axes": (
        "1-D searches count both face axes' terms, not only the searched axis's",
        lambda m: _with_params(m, axes="xy"),
    ),
    "best-cop-weight-3": (
        "the centre-of-pressure offset weighted as a 3 deg force lean instead of 10 deg",
        lambda m: _with_params(m, cop_weight_deg=3.0),
    ),
}
ABLATIONS: dict[str, str] = {name: what for name, (what, _) in _ABLATION_TABLE.items()}
r"""``best`` with one idea taken out, by name: what each variant changes (the benchmark's ablation)."""

ONE_D_ABLATIONS = frozenset({"best-both-axes"})
r"""Ablations that differ from ``best`` only in 1-D searches (a joint search counts both axes)."""

BODY_ABLATIONS = ("best-unbracketed",)
r"""Ablations the benchmark also runs on the bodies, where the idea they take out was made for."""


@dataclass(frozen=True)
class Method:
    """A normalisation method.

    Attributes:
        name: the method's name.
        objective: name of the force objective (:data:`rusopt_mobo.FORCE_OBJECTIVES`).
        objective_params: its parameters.
        acquisition: registered acquisition name.
        acquisition_options: options for the acquisition factory.
        recommend: ``"observed"`` (the paper), ``"posterior"``, ``"residuals"``,
            ``"friction-circle"`` or ``"friction-circle-unbracketed"`` (``run_bo``'s ``recommend``).
        residual_params: the residuals' parameters where they differ from the objective's
            (``None``: the objective's).
        n_init: initial poses.
        initial_design: how they are drawn, ``"uniform"`` (the paper's random start) or
            ``"sobol"`` (``run_bo``'s ``initial_design``).
        recommend_options: keyword options of the recommendation (``run_bo``'s
            ``recommend_options``).
    """

    name: str
    objective: str
    objective_params: dict[str, Any] = field(default_factory=dict)
    acquisition: str = "paper_ei"
    acquisition_options: dict[str, Any] = field(default_factory=dict)
    recommend: str = "observed"
    n_init: int = 3
    residual_params: dict[str, Any] | None = None
    initial_design: str = "uniform"
    recommend_options: dict[str, Any] = field(default_factory=dict)

    def force_objective(self):
        return get_force_objective(self.objective, **self.objective_params)

    @property
    def takes_wrench(self) -> bool:
        return takes_wrench(self.objective)

    def residual_function(self):
        """The objective's residuals when the method recommends from them, else ``None``."""
        if self.recommend != "residuals":
            return None
        params = self.objective_params if self.residual_params is None else self.residual_params
        return get_residuals(self.objective, **params)

    def bo_options(self) -> dict[str, Any]:
        """The keyword arguments of :func:`rusopt_mobo.run_bo` this method sets.

        Returns:
            ``n_init``, ``initial_design``, ``acquisition``, ``acquisition_options``,
            ``recommend`` and ``recommend_options``; the caller adds the objective, space,
            budget, seed and any stopping rule.
        """
        return {
            "n_init": self.n_init,
            "initial_design": self.initial_design,
            "acquisition": self.acquisition,
            "acquisition_options": self.acquisition_options,
            "recommend": self.recommend,
            "recommend_options": self.recommend_options,
        }

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "objective": self.objective,
            "objective_params": dict(self.objective_params),
            "acquisition": self.acquisition,
            "acquisition_options": dict(self.acquisition_options),
            "recommend": self.recommend,
            "residual_params": None if self.residual_params is None else dict(self.residual_params),
            "n_init": self.n_init,
            "initial_design": self.initial_design,
            "recommend_options": dict(self.recommend_options),
        }


def get_method(
    name: str,
    *,
    dim: int = 1,
    lam: float = 0.3,
    epsilon: float = 1.0,
    xi: float = PAPER_XI,
    acquisition: str | None = None,
    probe: ProbeGeometry | None = None,
    recommend: str | None = None,
    rotation: str | None = None,
) -> Method:
    """The method called ``name`` with its parameters bound.

    Args:
        name: one of :data:`METHODS` or :data:`ABLATIONS`.
        dim: dimension of the search (the initial design grows with it).
        lam, epsilon: eq. 6's parameters (replica only).
        xi: EI's exploration offset (replica only).
        acquisition: override the method's acquisition with a registered name.
        probe: the probe (sets the centre-of-pressure levers of ``best``).
        recommend: override the returned pose: ``"observed"``, ``"posterior"``,
            ``"friction-circle"``, ``"friction-circle-unbracketed"`` or ``"residuals"``
            (objectives with residuals only).
        rotation: the searched rotation (``SearchSpace.rotation``). A 1-D ``best`` search then
            counts only the terms of the face axis it rotates (``axes`` of
            :func:`rusopt_mobo.centre_of_pressure_objective`); ``None`` counts both axes.

    Raises:
        RusoptError: on an unknown method, a ``rotation`` that contradicts ``dim`` or a
            ``recommend`` the method's objective cannot serve.
    """
    if rotation is not None:
        want = {"in-plane": 1, "out-plane": 1, "both": 2}.get(rotation)
        if want is None:
            raise RusoptError(f"unknown rotation {rotation!r}; allowed: in-plane, out-plane, both")
        if want != dim:
            raise RusoptError(f"rotation {rotation!r} searches {want} angle(s) but dim={dim}")
    if name == "paper":
        m = Method(
            name="paper",
            objective="paper",
            objective_params={"lam": lam, "eps": epsilon},
            acquisition="paper_ei",
            acquisition_options={"xi": xi},
            recommend=recommend or "posterior",
            n_init=3,
        )
    elif name == "best":
        # A flat extent w pressed into compliant tissue moves its centre of pressure by about
        # theta w^2 / (12 depth) per tilt theta, so a lever ~ w^2 gives every flat axis the same
        # sensitivity per degree: levers are (w/2)^2 / 20 mm, i.e. 20 mm along the linear
        # probe's 40 mm array and 1.25 mm across its 10 mm width. A half-width lever (5 mm) made
        # the across-array term 16x weaker, so the force term's spurious minima at +-atan(mu)
        # (friction) won and out-plane runs ended 2-2.6 deg off.
        # A convex face rolls: its centre of pressure sits R sin(theta) off the tip whatever
        # the friction, so the lever R tan(w) gives that term the force ratio's slope
        # (sin(theta)) instead of a tan(w)-times weaker one, with which the friction-biased
        # force term decided (1-D in-plane, convex, 3 seeds, mean error at 15 readings on
        # planar/tilted/rough: 1.17/1.08/0.50 deg with lever R, 0.80/0.64/0.23 with R tan(w)).
        # In a joint 2-D search the across-array lever stays the half-width: a term 16x sharper
        # across the array than along it made the 2-D objective a knife-edge ridge that the
        # GP resolves badly from 40 readings (curved-mesh test, cylinder: 1.24 deg with the
        # half-width, 4.14 deg with 1.25 mm), while the 1-D out-plane search resolves the
        # sharp peak (1.78 -> 0.73 deg).
        length = probe.face_length_m if probe else 0.040
        width = probe.face_width_m if probe else 0.010
        w = math.tan(math.radians(_BEST_COP_WEIGHT_DEG))
        lever_x = probe.tip_radius_m * w if probe is not None and probe.is_convex else _flat_lever(length)
        lever_y = _flat_lever(width) if dim == 1 else width / 2
        # The convex tip meets a surface along a line across the face; PyBullet's contact
        # manifold spreads that line's load unevenly (the across-face centre of pressure reads up
        # to 2.4 mm off on a flat phantom at the normal), so a 2-D convex search weighs that
        # term by the half-width (2-D, 3 seeds x planar/tilted/rough, mean error at 30 readings
        # 1.62 deg with 1.25 mm, 0.99 with 5 mm).
        residual_lever_y = width / 2 if dim == 2 and probe is not None and probe.is_convex else _flat_lever(width)
        # An in-plane search tilts the face along the array (x), an out-plane one across it (y).
        axes = {"in-plane": "x", "out-plane": "y"}.get(rotation or "", "xy")
        m = Method(
            name="best",
            objective="centre-of-pressure",
            objective_params={"lever_x_m": lever_x, "lever_y_m": lever_y, "axes": axes, "cop_weight_deg": _BEST_COP_WEIGHT_DEG},
            acquisition="logei",
            # The friction circle's centre, not the residual GPs' zero: session 4's benchmark had
            # the residual rule at 1-D 0.52/0.28/0.22 and 2-D 1.39/0.91/0.71 deg at 10/15/30
            # readings, the force-model sweep at 0.29/0.26/0.30 and 0.39/0.48/0.33; the circle
            # over the same readings (3 seeds x every phantom cell, seeds 0-2; the circle without
            # its curvature term) 0.11/0.11/0.11 and 0.18/0.19/0.19; with the curvature term (the
            # method as it is) 0.20/0.21/0.19 and 0.22/0.20/0.19, and in the full benchmark the
            # same. Pinning the unsearched angle in 1-D: unpinned (and unpenalised, no curvature),
            # 0.19/0.59/0.23 deg, with runs 5 deg off (a cluster of readings leaning across the
            # searched axis fits circles anywhere).
            recommend="friction-circle",
            n_init=3 if dim == 1 else 5,
            # For the best-residuals ablation's rule. The residuals keep the 1-D levers in 2-D too: their scale does not shape the
            # acquisition's landscape (no ridge), it only weighs the centre-of-pressure zero,
            # which friction does not bias, against the force ratios', which it does
            # (2-D, 3 seeds x planar/tilted/rough, mean error at 15/30 readings: 0.80/1.25 deg
            # with the half-width lever, 0.68/0.72 with 1.25 mm).
            residual_params={"lever_x_m": lever_x, "lever_y_m": residual_lever_y, "axes": axes, "cop_weight_deg": _BEST_COP_WEIGHT_DEG},
            # A scrambled Sobol' start: the residual GPs need readings on both sides of the
            # normal, which three or five uniform draws often do not give. The evidence is
            # mixed: on a 3-seed linear-probe check (planar/tilted/rough, budgets 5-30, three
            # searches) the mean error was 0.74 deg uniform, 0.56 Sobol'; in the full
            # benchmark's ablation (both probes, phantoms only) uniform was better (1-D 0.58 vs
            # 0.93 deg at 15 readings, 2-D 0.88 vs 1.26 at 30); on the curved-mesh test (flat
            # probe on a 120 mm cylinder, 2-D, 5 seeds) uniform failed it, 4.42 vs 2.21 deg.
            # Sobol' is kept for the curved surfaces, which a body is made of. In session 4's
            # benchmark (one-axis terms, 10-deg weight) Sobol' is better on the phantoms too:
            # 1-D 0.28 vs 0.65 deg at 15 readings, 2-D 0.71 vs 0.80 at 30.
            initial_design="sobol",
            # The centre-of-pressure bracket holds along a flat face axis only: the convex tip is
            # curved along its array, where it rolls and its 128-facet arc keeps the centre of
            # pressure flat within +-1 deg of the normal (README, "The default method"); a 2-D run
            # on the tilted phantom (seed 2 of the slow test) that reached 4.5 mm there at the box's
            # corners was clipped 0.5 deg off (0.51 deg against 0.01 without that axis).
            recommend_options={"flat_face_axes": ("y",) if probe is not None and probe.is_convex else ("x", "y")},
        )
    elif name in _ABLATION_TABLE:
        base = get_method("best", dim=dim, probe=probe, rotation=rotation)
        m = replace(base, name=name, **_ABLATION_TABLE[name][1](base))
    else:
        raise RusoptError(f"unknown method {name!r}; allowed: {', '.join(METHODS)}")
    if recommend == "residuals" and get_residuals(m.objective) is None:
        raise RusoptError(
            f"the objective {m.objective!r} of method {name!r} reports no residuals; "
            "allowed --recommend: observed, posterior"
        )
    if recommend is not None and recommend != m.recommend:
        m = replace(m, recommend=recommend)
    if acquisition is not None and acquisition != m.acquisition:
        options = m.acquisition_options if acquisition in ("paper_ei",) else {}
        m = replace(m, acquisition=acquisition, acquisition_options=options)
    if m.recommend_options and not m.recommend.startswith("friction-circle"):
        m = replace(m, recommend_options={})  # they are the friction circle's; other rules take none
    return m


_BEST_COP_WEIGHT_DEG = 10.0
# The force lean a full-lever centre-of-pressure offset counts as in ``best``. Friction leans
# the force up to atan(mu) (2.9 deg at mu = 0.05) either way, the centre of pressure not at all,
# so the offset term must outweigh that lean. Full benchmark's ablation (session 4), mean error
# at 15 readings: 1-D 0.56 deg with 3 deg, 0.28 with 10; 2-D 1.10 vs 0.91 (at 30 readings 0.63
# vs 0.71). A 3-seed 1-D check with the 64-facet tip had 30 deg worse again (0.64 vs 0.33):
# one edge bearing saturates the term and hides the force term's order far from the normal.

_FLAT_LEVER_REFERENCE_M = 0.020  # the lever of the linear probe's 40 mm array: half its length


def _flat_lever(extent_m: float) -> float:
    """Centre-of-pressure lever of a flat face extent: ``(extent / 2)^2 / 20 mm`` (see ``best``)."""
    return (extent_m / 2.0) ** 2 / _FLAT_LEVER_REFERENCE_M
