"""The benchmark's protocol as data: its scenarios, conditions and run configurations.

Choices, stated once and reported with the study (``summary.json`` ``settings``, ``report.md``):

* **Peers** (:mod:`studies.peers`): ``best`` and eight others on the same simulator, noise model,
  contact force and budgets. Each run is one peer on one scenario with one seed and answers at
  every budget of ``budgets`` (sequential peers from one run, grid-like peers once per budget).
* **Main section.** Phantoms planar, tilted and rough; linear and convex probes; 1-D in-plane,
  1-D out-plane and joint 2-D (``both``) searches within [-15, 15] deg; ``runs`` seeds each.
  Tilted: per run a tilt drawn from the seed in the middle 60 % of the limits on every searched
  axis (0 on the other), so the true normal lies inside the bounds (DESIGN.md §2); rough: the
  height field of seed ``r`` for run ``r``. Default sensor noise (0.01 N, 0.5 mN m), friction
  0.05, f_d = 5 N.
* **Robustness section.** ``best`` and ``paper`` only, the linear probe on the three phantoms,
  in-plane and 2-D, under 3x the default sensor noise and under friction 0.5.
* **Table I section.** ``best`` on the paper's Table I protocol (linear probe, planar/tilted/rough,
  in- and out-plane, the seven limits, ``table1_runs`` runs a cell; :mod:`studies.paper_protocol`)
  at a budget of 15 readings per 1-D run, run by :func:`studies.paper_run.run_paper_config`.
* **Ablation section.** ``best`` with one idea taken out (:data:`studies.methods.ABLATIONS`) on
  the main section's scenarios and seeds, compared with ``best``'s main-section runs; the
  variants are not peers. Variants that change only 1-D searches
  (:data:`studies.methods.ONE_D_ABLATIONS`) skip the 2-D ones. The variants made for the bodies
  (:data:`studies.methods.BODY_ABLATIONS`) also run on the bodies section's scenarios and seeds
  when that section runs, compared with ``best``'s body runs.
* **Bodies section** (when the ``bodies`` extra, anny, is installed; not in ``--quick``). Every
  peer on the anny bodies H0, H1 and H2 at the suprapubic region (the paper's bladder scan), the
  linear probe, the three searches, ``body_runs`` seeds each. A 1-D search holds the unsearched
  axis aligned with the normal (the body scene's ``align``), a 2-D one starts vertical. Ground
  truth: the body scene's ray-cast normal.
* **Initial design.** Model-based peers start from ``n_init`` = 3 random poses in 1-D and 5 in
  2-D (``best``'s own), drawn from the run's seed.
* **Seeds.** Run ``r`` of every scenario has seed ``base_seed + r``; every peer sees the same
  scene, noise stream seed and initial-design seed in run ``r``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from studies import paper_protocol
from studies.errors import StudyConfigError
from studies.methods import ABLATIONS, BODY_ABLATIONS, ONE_D_ABLATIONS
from studies.peers import PEERS
from studies.runtime import bodies_unavailable

PROTOCOL_VERSION = "14"  # 2: Table I runs use best's own recommendation rule; ablation section. 3: best counts the searched axis in 1-D, centre-of-pressure weight 10 deg, a 128-facet convex tip; 1-D-only ablations. 4: best returns the friction circle's centre. 5: the 2-D acquisition maximiser refines to 2e-3 of the range; runs report the collision normal's error; 3 body seeds. 6: the friction circle fits no curvature along a face axis whose centres of pressure do not spread. 7: best clips the circle's centre into the centre-of-pressure bracket; best-unbracketed, also on the bodies. 8: the bracket only along the probe's flat face axes (not a convex probe's array). 9: the simulator holds the tangential position by a stiff position loop (friction along the slip). 10: a body's ray-cast truth on a mesh edge or vertex is the mean of the triangles there (the bodies' midline seam). 11: meshes and bodies collide by the hull of the skin under the probe's footprint, rebuilt at each pose (sim/footprint.py). 12: the footprint hull's points and vertices in a sorted order (a mesh file's face order no longer changes a reading). 13: the tangential position loop carries the weight it moves (a sticking contact no longer keeps part of the carriage's weight as friction). 14: the residual rule's fits start cold at every fit (best-residuals no longer depends on the recorder the benchmark passes as a stopping rule)
SECTIONS = ("main", "robustness", "table1", "ablation", "bodies")
BODIES = ("H0", "H1", "H2")
BODY_REGION = "suprapubic"
SURFACES = ("planar", "tilted", "rough")
PROBES = ("linear", "convex")
ROTATIONS = ("in-plane", "out-plane", "both")
CONDITIONS = {
    "default": {"noise_scale": 1.0, "friction": 0.05},
    "noise-3x": {"noise_scale": 3.0, "friction": 0.05},
    "friction-0.5": {"noise_scale": 1.0, "friction": 0.5},
}
r"""Sensor-noise multiplier and friction coefficient of each condition."""


@dataclass(frozen=True)
class Settings:
    """The benchmark's fixed settings.

    Attributes:
        budgets: readings at which every peer answers.
        headline_budget: the budget of the top-level numbers in ``summary.json``.
        limits_deg: search limits on every searched axis, degrees.
        runs: seeds per scenario (main and robustness sections).
        table1_runs: runs per cell of the Table I section (the paper: 5).
        body_runs: seeds per body and search of the bodies section.
        table1_budget: readings per 1-D run in the Table I section.
        force_n: desired contact force, newtons.
        base_seed: run ``r`` has seed ``base_seed + r``.
    """

    budgets: tuple[int, ...] = (5, 10, 15, 20, 30, 50)
    headline_budget: int = 15
    limits_deg: tuple[float, float] = (-15.0, 15.0)
    runs: int = 3
    table1_runs: int = 5
    body_runs: int = 3
    table1_budget: int = 15
    force_n: float = 5.0
    base_seed: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in self.__dict__.items()}


QUICK = Settings(budgets=(5, 10, 15), runs=1, table1_runs=1)
r"""``--quick``: three budgets, one seed, a subset of scenarios (:func:`study_plan`)."""


def tilt_for_run(limits: tuple[float, float], rotation: str, seed: int) -> tuple[float, float]:
    """The tilted phantom's ``(in-plane, out-plane)`` tilt for one run, degrees.

    1-D searches use :func:`studies.paper_protocol.tilt_for_run`; a 2-D search tilts both axes,
    each drawn in the middle 60 % of the limits.
    """
    if rotation != "both":
        return paper_protocol.tilt_for_run(limits, rotation, seed)
    lo, hi = limits
    u = np.random.default_rng([int(seed), 0x2D7]).uniform(size=2)
    a, b = (round(lo + (hi - lo) * (0.2 + 0.6 * float(v)), 4) for v in u)
    return a, b


def surface_for(surface: str, rotation: str, limits: tuple[float, float], run: int, seed: int) -> dict[str, Any]:
    """A run's ``surface`` entry (:func:`studies.paper_run.scene_for` builds the scene)."""
    if surface == "planar":
        return {"kind": "planar"}
    if surface == "tilted":
        return {"kind": "tilted", "tilt_deg": list(tilt_for_run(limits, rotation, seed))}
    if surface.startswith("body-"):
        return {"kind": "body", "body": surface[len("body-") :], "region": BODY_REGION, "align": None if rotation == "both" else rotation}
    if surface == "rough":
        return {"kind": "rough", "seed": run}
    raise StudyConfigError(f"unknown benchmark surface {surface!r}; allowed: planar, tilted, rough, body-NAME")


def peer_config(
    peer: str, surface: str, probe: str, rotation: str, run: int, settings: Settings, condition: str = "default", section: str = "main"
) -> dict[str, Any]:
    """The full configuration of one peer run: everything that determines its result."""
    seed = settings.base_seed + run
    limits = tuple(float(v) for v in settings.limits_deg)
    return {
        "protocol": PROTOCOL_VERSION,
        "section": section,
        "peer": peer,
        "surface": surface_for(surface, rotation, limits, run, seed),
        "surface_name": surface,
        "probe": probe,
        "rotation": rotation,
        "limits_deg": list(limits),
        "budgets": list(settings.budgets),
        "n_init": 3 if rotation != "both" else 5,
        "force_n": settings.force_n,
        "condition": condition,
        **CONDITIONS[condition],
        "seed": seed,
    }


def table1_configs(settings: Settings, quick: bool) -> list[dict[str, Any]]:
    """``best`` on the Table I protocol: the paper's run configurations with the method swapped."""
    paper_settings = replace(paper_protocol.Settings(), budget=settings.table1_budget, base_seed=settings.base_seed)
    out = []
    for cell in paper_protocol.paper_cells():
        if cell.table != "table1":
            continue
        if quick and cell.limits not in {(-5.0, 5.0), (-15.0, 15.0)}:
            continue
        for r in range(settings.table1_runs):
            cfg = paper_protocol.run_config(cell, r, paper_settings)
            cfg["method"] = {**cfg["method"], "name": "best", "recommend": None}  # best's own rule
            out.append({"protocol": PROTOCOL_VERSION, "section": "table1", "paper_config": cfg})
    return out


def study_plan(settings: Settings, quick: bool, sections: tuple[str, ...] = SECTIONS, peers: tuple[str, ...] = tuple(PEERS)) -> list[dict[str, Any]]:
    """Every run configuration of the selected sections (the ablation needs ``best`` selected).

    ``quick`` keeps the linear probe, the tilted and rough phantoms, in-plane and 2-D searches;
    robustness on the tilted phantom only; Table I at the narrowest and widest limits.
    """
    surfaces = ("tilted", "rough") if quick else SURFACES
    probes = ("linear",) if quick else PROBES
    rotations = ("in-plane", "both") if quick else ROTATIONS
    configs: list[dict[str, Any]] = []
    if "main" in sections:
        for surface in surfaces:
            for probe in probes:
                for rotation in rotations:
                    for r in range(settings.runs):
                        configs += [peer_config(p, surface, probe, rotation, r, settings) for p in peers]
    if "robustness" in sections:
        for condition in ("noise-3x", "friction-0.5"):
            for surface in ("tilted",) if quick else SURFACES:
                for rotation in ("in-plane", "both"):
                    for r in range(settings.runs):
                        configs += [
                            peer_config(p, surface, "linear", rotation, r, settings, condition, "robustness")
                            for p in ("best", "paper")
                            if p in peers
                        ]
    if "table1" in sections and "best" in peers:
        configs += table1_configs(settings, quick)
    if "bodies" in sections and not quick and bodies_available():
        for body in BODIES:
            for rotation in ROTATIONS:
                for r in range(settings.body_runs):
                    configs += [peer_config(p, f"body-{body}", "linear", rotation, r, settings, section="bodies") for p in peers]
    if "ablation" in sections and "best" in peers and "bodies" in sections and not quick and bodies_available():
        for body in BODIES:
            for rotation in ROTATIONS:
                for r in range(settings.body_runs):
                    configs += [peer_config(v, f"body-{body}", "linear", rotation, r, settings, section="ablation") for v in BODY_ABLATIONS]
    if "ablation" in sections and "best" in peers:
        for surface in surfaces:
            for probe in probes:
                for rotation in rotations:
                    for r in range(settings.runs):
                        configs += [
                            peer_config(v, surface, probe, rotation, r, settings, section="ablation")
                            for v in ABLATIONS
                            if rotation != "both" or v not in ONE_D_ABLATIONS
                        ]
    return configs


def bodies_available() -> bool:
    """Whether the anny bodies can be built (the ``bodies`` extra)."""
    return bodies_unavailable() is None
