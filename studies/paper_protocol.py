"""The RUSOpt paper's experimental protocol as data: its cells, their runs, and one run.

The paper (Tables I-III and the human-mesh figure) leaves several choices open. The ones made here,
stated once and reported with every study (``summary.json`` ``settings`` and ``report.md``):

* **Method.** The replica, ``studies.methods.get_method("paper")``: eq. 6 literally with
  epsilon = 1.0 and the cell's lambda (0.3 unless Table III says otherwise), ScaleKernel(RBF) +
  learned Gaussian noise refit by L-BFGS every iteration, EI with xi = 0.45 folded into
  ``best_f``; the returned pose is the argmax of the final GP posterior mean (Algorithm 1 ends
  "re-estimate GP ... return top probe pose").
* **Random initial orientation.** Each run starts at the phantom's centre; its first poses are
  ``n_init = 3`` orientations drawn uniformly within the limits from the run's seed (the paper:
  "initiated with a probe positioned at the center of the phantom and random initial
  orientation").
* **Termination.** The paper names "termination criteria" but not which. Here: a fixed budget of
  ``budget`` = 30 readings. An early stop on a settled recommendation
  (:class:`rusopt_mobo.ConvergenceStop`, 0.25 deg over 5 iterations) was tried and dropped: on
  the replica's flat objective it fired early on wrong poses (planar, in-plane, [-15, 15], 5
  seeds: 4.8 deg mean against 2.3 deg at the full budget). Table III's "sampled points" are
  measured after the fact instead: the readings after which the GP's recommended pose stays
  within ``converged_tol_deg`` = 1 deg of its final value (:func:`samples_to_converge`). The
  paper's counts (50-250) are above our budget; we compare the trend, not the counts.
* **Tilted phantom.** One tilt per run, drawn from the run's seed uniformly in the middle 60 % of
  the searched limits, on the searched axis only (0 on the other), so that the true normal lies
  inside the bounds of the 1-D search (DESIGN.md: "the true optimum lies inside the bounds by
  construction of the protocol"). Planar and rough phantoms have their normal at 0, inside every
  limit of the paper.
* **Rough phantom.** A seeded height field (0.3 mm RMS, 20 mm correlation); run ``r`` uses the
  height field of seed ``r``, so the five runs of a cell touch five different rough patches and
  every cell sees the same five; the true normal is the mean plane's (the paper's ground truth).
* **Force, noise, friction.** f_d = 5 N (``sim.control.ControlConfig``), the default sensor noise
  (0.01 N, 0.5 mN m per axis, seeded by the run), friction 0.05 (``sim.tissue``).
* **Bodies.** The figure's H0-H2 (``sim.bodies``), suprapubic region, linear probe, [-15, 15],
  10 runs per body and rotation. The nominal frame of each 1-D search is turned about the
  unsearched axis onto the skin normal (``BodyScene(align=rotation)``), so that, as on the
  phantoms, the true normal lies on the searched line.
* **Seeds.** Run ``r`` of every cell has seed ``base_seed + r``.

Runs are keyed by their whole configuration (:func:`run_config`), so a cell that two tables share
(Table III's lambda = 0.3 column is Table I's [-15, 15] column) is run once and counted in both.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

PROTOCOL_VERSION = "7"  # 2: the simulator holds the tangential position by a stiff position loop (friction along the slip). 3: a body's ray-cast truth on a mesh edge or vertex is the mean of the triangles there (the bodies' midline seam). 4: bodies collide by the hull of the skin under the probe's footprint, rebuilt at each pose (sim/footprint.py). 5: the footprint hull's points and vertices in a sorted order (a mesh file's face order no longer changes a reading). 6: the tangential position loop carries the weight it moves (a sticking contact no longer keeps part of the carriage's weight as friction). 7: the acquisition's variance floors in the outcome's standardised units (rusopt_mobo.variance_floors; session 33)
TABLES_FILE = os.path.join(os.path.dirname(__file__), "data", "rusopt_paper_tables.json")

SURFACES = ("planar", "tilted", "rough")
ROTATIONS = ("out-plane", "in-plane")
BODIES = ("H0", "H1", "H2")
TABLE_NAMES = {
    "table1": "Table I: linear probe on the phantoms",
    "table2": "Table II: convex probe on the phantoms",
    "table3": "Table III: lambda ablation, linear probe, [-15, 15]",
    "bodies": "Figure: human meshes H0-H2, linear probe, [-15, 15]",
}
TABLES = tuple(TABLE_NAMES)


@dataclass(frozen=True)
class Settings:
    """The protocol's fixed settings (see the module docstring).

    Attributes:
        budget: readings per run.
        converged_tol_deg: a run has converged once its recommended pose stays within this of
            its final value (Table III's "sampled points"), degrees.
        n_init: random initial orientations per run.
        epsilon: eq. 6's epsilon.
        xi: EI's xi.
        force_n: desired contact force f_d, newtons.
        friction: tissue friction coefficient.
        base_seed: run ``r`` has seed ``base_seed + r``.
    """

    budget: int = 30
    converged_tol_deg: float = 1.0
    n_init: int = 3
    epsilon: float = 1.0
    xi: float = 0.45
    force_n: float = 5.0
    friction: float = 0.05
    base_seed: int = 0

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Cell:
    """One cell of one of the paper's tables.

    Attributes:
        table: one of :data:`TABLES`.
        probe: ``"linear"`` or ``"convex"``.
        surface: ``"planar"``, ``"tilted"``, ``"rough"`` or a body name.
        rotation: ``"in-plane"`` or ``"out-plane"``.
        limits: search limits, degrees.
        lam: eq. 6's lambda.
        runs: runs the paper made.
        paper_mean, paper_sd: the paper's mean and SD of the angular error (degrees), if printed.
        paper_samples: the paper's "sampled points" (Table III only).
    """

    table: str
    probe: str
    surface: str
    rotation: str
    limits: tuple[float, float]
    lam: float
    runs: int
    paper_mean: float | None = None
    paper_sd: float | None = None
    paper_samples: int | None = None

    @property
    def label(self) -> str:
        lo, hi = self.limits
        return f"{self.table}/{self.probe}/{self.surface}/{self.rotation}/[{lo:g},{hi:g}]/lambda={self.lam:g}"


def load_paper_tables(path: str = TABLES_FILE) -> dict[str, Any]:
    """The paper's tables as data (the project's copy of ``shared/paper/tables.json``)."""
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


def paper_cells(tables: dict[str, Any] | None = None) -> list[Cell]:
    """Every cell of Tables I-III and the body figure, with the paper's values."""
    t = load_paper_tables() if tables is None else tables
    cells: list[Cell] = []
    for table, probe, key in (("table1", "linear", "table1_linear_probe_phantoms"), ("table2", "convex", "table2_convex_probe_phantoms")):
        tab = t[key]
        for rotation in ROTATIONS:
            for surface in SURFACES:
                row = tab[rotation.replace("-", "_")][surface]
                for k, limits in enumerate(tab["limits"]):
                    cells.append(Cell(table, probe, surface, rotation, tuple(limits), 0.3, tab["runs_per_cell"], row["mean"][k], row["sd"][k]))
    t3 = t["table3_lambda_ablation_linear_probe_limits_-15_15"]
    for surface in SURFACES:
        row = t3[surface]
        for k, lam in enumerate(row["lambda"]):
            for rotation in ROTATIONS:
                mean, sd = row[rotation.replace("-", "_")][k]
                cells.append(Cell("table3", "linear", surface, rotation, (-15.0, 15.0), float(lam), 5, mean, sd, row["sampled_points"][k]))
    hb = t["human_meshes_sim"]
    for body in hb["models"]:
        for rotation in ROTATIONS:
            cells.append(Cell("bodies", "linear", body, rotation, tuple(hb["limits"]), 0.3, hb["runs_per_model_and_rotation"]))
    return [
        Cell(c.table, c.probe, c.surface, c.rotation, (float(c.limits[0]), float(c.limits[1])), c.lam, c.runs, c.paper_mean, c.paper_sd, c.paper_samples)
        for c in cells
    ]


# The --quick protocol: the same code path on a subset of cells, one run each. It keeps every
# table and both rotations, the narrowest and widest limits of Table I (the "grows with the
# limits" trend) and the extreme lambdas of Table III.
_QUICK_LIMITS = {"table1": {(-5.0, 5.0), (-15.0, 15.0)}, "table2": {(-15.0, 15.0)}}
_QUICK_LAMBDAS = {0.0, 0.3, 10.0}


def runs_for(cell: Cell, quick: bool) -> int:
    """How many runs the study makes of ``cell`` (0: not run in ``--quick``)."""
    if not quick:
        return cell.runs
    if cell.table in _QUICK_LIMITS:
        return 1 if cell.limits in _QUICK_LIMITS[cell.table] else 0
    if cell.table == "table3":
        return 1 if cell.surface == "planar" and cell.lam in _QUICK_LAMBDAS else 0
    return 1 if cell.surface == "H0" else 0


def tilt_for_run(limits: tuple[float, float], rotation: str, seed: int) -> tuple[float, float]:
    """The tilted phantom's (in-plane, out-plane) tilt for one run (module docstring)."""
    lo, hi = limits
    u = float(np.random.default_rng([int(seed), 0x7117]).uniform())
    angle = round(lo + (hi - lo) * (0.2 + 0.6 * u), 4)
    return (angle, 0.0) if rotation == "in-plane" else (0.0, angle)


def run_config(cell: Cell, run: int, settings: Settings) -> dict[str, Any]:
    """The full configuration of run ``run`` of ``cell``: everything that determines its result."""
    seed = settings.base_seed + run
    if cell.surface == "planar":
        surface: dict[str, Any] = {"kind": "planar"}
    elif cell.surface == "tilted":
        surface = {"kind": "tilted", "tilt_deg": list(tilt_for_run(cell.limits, cell.rotation, seed))}
    elif cell.surface == "rough":
        surface = {"kind": "rough", "seed": run}
    else:
        surface = {"kind": "body", "body": cell.surface, "region": "suprapubic", "align": cell.rotation}
    return {
        "protocol": PROTOCOL_VERSION,
        "probe": cell.probe,
        "surface": surface,
        "rotation": cell.rotation,
        "limits_deg": list(cell.limits),
        "method": {"name": "paper", "lambda": cell.lam, "epsilon": settings.epsilon, "xi": settings.xi, "recommend": "posterior"},
        "budget": settings.budget,
        "n_init": settings.n_init,
        "force_n": settings.force_n,
        "friction": settings.friction,
        "seed": seed,
    }


def samples_to_converge(recommendations: list[dict[str, Any]], tol_deg: float) -> int | None:
    """Readings after which the recommended pose stays within ``tol_deg`` of the final one.

    Args:
        recommendations: the run's ``recommendations`` (``evaluations``, ``angles_deg``), in order.
        tol_deg: the tolerance on the pose (Euclidean over both angles), degrees.

    Returns:
        The evaluation count, or ``None`` for an empty list.
    """
    if not recommendations:
        return None
    final = recommendations[-1]["angles_deg"]
    converged = None
    for rec in reversed(recommendations):
        a = rec["angles_deg"]
        if np.hypot(a["in_plane"] - final["in_plane"], a["out_plane"] - final["out_plane"]) > tol_deg:
            break
        converged = int(rec["evaluations"])
    return converged


@dataclass
class CellRuns:
    """A cell with the configurations of the runs the study makes of it."""

    cell: Cell
    configs: list[dict[str, Any]] = field(default_factory=list)


def study_plan(settings: Settings, quick: bool, tables: tuple[str, ...] = TABLES) -> list[CellRuns]:
    """Every cell of the selected tables with its run configurations (none for cells skipped)."""
    plan = []
    for cell in paper_cells():
        n = runs_for(cell, quick) if cell.table in tables else 0
        plan.append(CellRuns(cell, [run_config(cell, r, settings) for r in range(n)]))
    return plan
