"""The protocol of ``studies.pareto``: scene, objectives, methods, budgets and reference point.

**Scene.** The paper's planar bladder phantom (:mod:`imaging.bladder_phantom`), linear probe,
out-of-plane tilt searched in [-15, 15] deg (``--rotation both`` searches both angles). The
force-based optimum is the surface normal (0 deg); at the normal the pubic arch's acoustic shadow
hides part of the bladder, which an out-of-plane tilt of more than about 7 deg clears. The two
objectives therefore disagree and the Pareto front is a real trade-off.

**Objectives** (both maximised, one settled force reading and one B-mode image per evaluation):

* ``force``: the default method's centre-of-pressure objective of the wrist wrench
  (:func:`rusopt_mobo.centre_of_pressure_objective`: minus the log of the squared misalignment,
  larger is better, at most 13.2 where the face sits square);
* ``image``: the image-quality score of :mod:`imaging` at the settled pose (see
  :mod:`studies.pareto_run`).

Two more outcomes are modelled for constraints (``--constraint``, BoTorch outcome constraints):
``axial_force_n`` (``f_z``, N) and ``contact_fraction`` (coupled share of the array, 0-1).

**Methods at equal budgets.** ``qlognehvi`` (qLogNEHVI), ``qlognparego`` (qLogNParEGO with fresh
random weights per candidate), ``scalarized`` (the same qLogNParEGO acquisition with the
scalarisation fixed at equal weights: a single-objective BO of one augmented Chebyshev
scalarisation) and ``sobol`` (scrambled Sobol search, the random baseline). Every method starts
from the same ``2 (d + 1)`` Sobol points of its seed.

**Reference point and best hypervolume.** A reference sweep (a grid over the search box, one
store entry) is evaluated first; the reference point is ``nadir - 0.1 range`` of its Pareto
front (BoTorch's ``infer_reference_point``) and is passed to every run, so all hypervolumes are
of the same box. The best hypervolume, for the log hypervolume difference, is that of the Pareto
front of the sweep and every run's observations pooled. Observations are noisy (sensor noise,
image noise); hypervolumes are of the observed values.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

PROTOCOL_VERSION = "7"  # 2: the 2-D acquisition maximiser refines to 2e-3 of the range. 3: the simulator holds the tangential position by a stiff position loop (friction along the slip). 4: the B-mode envelope by correctly rounded NumPy operations (cv2.magnitude's bits depended on memory alignment). 5: the tangential position loop carries the weight it moves (a sticking contact no longer keeps part of the carriage's weight as friction). 6: the acquisition's variance floors in the outcome's standardised units (rusopt_mobo.variance_floors; session 33). 7: the built-in multi-objective acquisitions see the outcomes in units of their spread (rusopt_mobo.mobo.outcome_scales; session 35)

METHODS: tuple[str, ...] = ("qlognehvi", "qlognparego", "scalarized", "sobol")
r"""The compared methods; see the module docstring."""

OBJECTIVES: tuple[str, ...] = ("force", "image")
OUTCOMES: tuple[str, ...] = ("force", "image", "axial_force_n", "contact_fraction")

#: Points per axis of the acquisition grid before the L-BFGS polish (rusopt_mobo.maximize_acquisition):
#: coarser than its single-objective default, since each qLogNEHVI value costs 128 MC samples.
GRID_POINTS: dict[int, int] = {1: 201, 2: 41}

#: Acquisition and options of each BO method (``sobol`` has none: ``n_init = budget``).
ACQUISITIONS: dict[str, tuple[str, dict[str, Any]]] = {
    "qlognehvi": ("qlognehvi", {}),
    "qlognparego": ("qlognparego", {}),
    "scalarized": ("qlognparego", {"weights": [0.5, 0.5]}),
}


@dataclass(frozen=True)
class Settings:
    """One study's settings (every field goes into each run's configuration and store key)."""

    surface: str = "planar"
    probe: str = "linear"
    rotation: str = "out-plane"
    limits_deg: tuple[float, float] = (-15.0, 15.0)
    budget: int = 30
    seeds: int = 5
    base_seed: int = 0
    q: int = 1
    noise_n: float = 0.01
    force_n: float = 5.0
    methods: tuple[str, ...] = METHODS
    constraints: tuple[str, ...] = ()
    plugin_methods: tuple[str, ...] = field(default=())
    sweep_points_per_axis: int | None = None

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["limits_deg"] = list(self.limits_deg)
        d["methods"] = list(self.methods)
        d["constraints"] = list(self.constraints)
        d["plugin_methods"] = list(self.plugin_methods)
        return d

    @property
    def dim(self) -> int:
        return 2 if self.rotation == "both" else 1

    @property
    def n_init(self) -> int:
        return 2 * (self.dim + 1)

    @property
    def sweep_points(self) -> int:
        """Grid points per axis of the reference sweep (default 61 in 1-D, 13 in 2-D)."""
        if self.sweep_points_per_axis is not None:
            return self.sweep_points_per_axis
        return 61 if self.dim == 1 else 13


def quick(settings: Settings) -> Settings:
    """The ``--quick`` version: 2 seeds and 12 evaluations, the same code path."""
    from dataclasses import replace

    return replace(settings, seeds=2, budget=12)


def scene_config(settings: Settings) -> dict[str, Any]:
    """What a worker needs to rebuild the scene, probe and sensor."""
    return {
        "surface": settings.surface,
        "probe": settings.probe,
        "rotation": settings.rotation,
        "limits_deg": list(settings.limits_deg),
        "noise_n": settings.noise_n,
        "force_n": settings.force_n,
    }


def sweep_config(settings: Settings) -> dict[str, Any]:
    """The configuration of the reference sweep (one store entry)."""
    return {"kind": "sweep", "protocol": PROTOCOL_VERSION, "points_per_axis": settings.sweep_points,
            "seed": settings.base_seed, "constraints": list(settings.constraints), **scene_config(settings)}


def run_config(settings: Settings, method: str, seed: int, ref_point: list[float]) -> dict[str, Any]:
    """The configuration of one run of one method (one store entry)."""
    if method in ACQUISITIONS:
        acquisition, options = ACQUISITIONS[method]
    elif method == "sobol":
        acquisition, options = None, {}
    else:  # a plug-in acquisition, by its registered name
        acquisition, options = method, {}
    return {
        "kind": "run",
        "protocol": PROTOCOL_VERSION,
        "method": method,
        "acquisition": acquisition,
        "acquisition_options": options,
        "seed": seed,
        "budget": settings.budget,
        "n_init": settings.budget if method == "sobol" else settings.n_init,
        "q": settings.q,
        "grid_points": GRID_POINTS[settings.dim],
        "ref_point": [round(float(v), 10) for v in ref_point],
        "constraints": list(settings.constraints),
        **scene_config(settings),
    }
