"""The priors study's summary, report and CSV, from the stored runs.

Definitions (also in ``report.md``):

* ``error_by_evaluation``: after ``k`` force readings, the angular error of the pose the method
  returns from those ``k`` readings (``best``: the centre of their friction circle,
  :mod:`rusopt_mobo.friction_circle`); from the first fit, after the initial design (``n_init``
  readings), to the budget. Mean and SD over runs.
* ``evaluations_to_1deg`` / ``evaluations_to_3deg``: the first ``k`` at which that error is
  within 1 (3) deg. A run that never gets there counts as ``budget + 1`` (censored) in the mean
  and SD; ``reached`` says how many runs did get there.
* ``final_error_deg``: the error at the full budget.

Must show: with the expert prior, fewer evaluations to 1 deg than without (mean over runs), and
with the misleading prior a final error no worse than without by more than
:data:`MISLEADING_MARGIN_DEG`.
"""

from __future__ import annotations

import csv
from typing import Any, Sequence

import numpy as np

from studies.normalization import FLOOR_TOLERANCE_DEG
from studies.prior_protocol import CONDITIONS
from studies.prior_run import error_by_evaluation, evaluations_to
from studies.sample_stats import mean_sd, mean_sd_text

MISLEADING_MARGIN_DEG = 0.5
r"""How much worse than no prior the misleading prior's mean final error may be, degrees."""

TOLERANCES_DEG: tuple[float, ...] = (1.0, 3.0)


def _r(value: float | None, digits: int = 6) -> float | None:
    # The runs' own precision (runs.csv); the tables round once, from these. At 3 decimals a mean
    # of 0.064901 was stored as 0.065 and printed as 0.07, and the checks compared rounded means.
    return None if value is None else round(float(value), digits)


def _condition_summary(rows: Sequence[tuple[dict, dict]], budget: int) -> dict[str, Any]:
    curves = [error_by_evaluation(result, budget) for _, result in rows]
    summary: dict[str, Any] = {"runs": len(rows)}
    mean_curve, sd_curve = [], []
    for k in range(budget):
        m, s = mean_sd([c[k] for c in curves if c[k] is not None])
        mean_curve.append(_r(m))
        sd_curve.append(_r(s))
    summary["error_by_evaluation"] = {
        "evaluations": list(range(1, budget + 1)),
        "mean_deg": mean_curve,
        "sd_deg": sd_curve,
    }
    for tol in TOLERANCES_DEG:
        hits = [evaluations_to(c, tol) for c in curves]
        m, s = mean_sd([budget + 1 if h is None else h for h in hits])
        summary[f"evaluations_to_{tol:g}deg"] = {
            "mean": _r(m),
            "sd": _r(s),
            "reached": sum(h is not None for h in hits),
            "runs": len(hits),
            "censored_at": budget + 1,
            "per_run": hits,
        }
    m, s = mean_sd([float(result["angular_error_deg"]) for _, result in rows])
    summary["final_error_deg"] = {"mean": _r(m), "sd": _r(s)}
    priors = [result["prior"]["mean_error_deg"] for _, result in rows if result.get("prior")]
    if priors:
        m, s = mean_sd(priors)
        summary["prior_mean_error_deg"] = {"mean": _r(m), "sd": _r(s)}
    return summary


def build_summary(
    runs: Sequence[tuple[dict[str, Any], dict[str, Any]]],
    *,
    settings: dict[str, Any],
    surfaces: Sequence[str],
    seeds: Sequence[int],
    failed: int,
    command: str,
) -> dict[str, Any]:
    """The study's ``summary.json`` from its ``(config, result)`` pairs (finished runs only).

    Args:
        runs: the finished runs.
        settings: the study's settings (recorded).
        surfaces, seeds: what was run.
        failed: runs that failed after their retry (not in ``runs``).
        command: the command line that produced it (recorded beside the numbers).
    """
    budget = int(settings["budget"])
    by_condition = {c: [(cfg, res) for cfg, res in runs if cfg["condition"] == c] for c in CONDITIONS}
    conditions = {c: _condition_summary(rows, budget) for c, rows in by_condition.items() if rows}
    by_surface: dict[str, Any] = {}
    for surface in surfaces:
        by_surface[surface] = {}
        for c in CONDITIONS:
            rows = [(cfg, res) for cfg, res in by_condition[c] if cfg["surface_name"] == surface]
            if rows:
                s = _condition_summary(rows, budget)
                by_surface[surface][c] = {
                    "runs": s["runs"],
                    "evaluations_to_1deg": {k: s["evaluations_to_1deg"][k] for k in ("mean", "sd", "reached")},
                    "evaluations_to_3deg": {k: s["evaluations_to_3deg"][k] for k in ("mean", "sd", "reached")},
                    "final_error_deg": s["final_error_deg"],
                }
    # The same for every run on a surface (one scene, one space); runs stored before it was recorded lack it.
    floors = {
        surface: max((float(res["error_floor_deg"]) for cfg, res in runs if cfg["surface_name"] == surface and res.get("error_floor_deg") is not None), default=None)
        for surface in surfaces
    }
    must_show: dict[str, Any] = {}
    if {"none", "expert"} <= conditions.keys():
        none_m = conditions["none"]["evaluations_to_1deg"]["mean"]
        expert_m = conditions["expert"]["evaluations_to_1deg"]["mean"]
        must_show["expert_fewer_evaluations_to_1deg"] = {
            "none_mean": none_m,
            "expert_mean": expert_m,
            "holds": bool(expert_m < none_m),
        }
    if {"none", "misleading"} <= conditions.keys():
        none_f = conditions["none"]["final_error_deg"]["mean"]
        mis_f = conditions["misleading"]["final_error_deg"]["mean"]
        must_show["misleading_final_error_within_margin"] = {
            "none_mean_deg": none_f,
            "misleading_mean_deg": mis_f,
            "margin_deg": MISLEADING_MARGIN_DEG,
            "difference_deg": _r(mis_f - none_f),
            "holds": bool(mis_f <= none_f + MISLEADING_MARGIN_DEG),
        }
    return {
        "study": "priors",
        "command": command,
        "settings": settings,
        "surfaces": list(surfaces),
        "seeds": list(seeds),
        "runs": len(runs),
        "failed_runs": failed,
        "conditions": conditions,
        "by_surface": by_surface,
        "error_floor_deg": {k: (None if v is None else _r(v)) for k, v in floors.items()},
        "must_show": must_show,
    }


def write_runs_csv(runs: Sequence[tuple[dict[str, Any], dict[str, Any]]], path: str) -> None:
    """One row per run: condition, surface, seed, final error, evaluations to 1 and 3 deg, prior."""
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(
            ["condition", "surface", "seed", "final_error_deg", "evaluations_to_1deg", "evaluations_to_3deg", "prior_mean_error_deg", "failed_evaluations", "wall_s"]
        )
        for cfg, res in runs:
            curve = error_by_evaluation(res, int(cfg["budget"]))
            prior = res.get("prior") or {}
            writer.writerow(
                [
                    cfg["condition"],
                    cfg["surface_name"],
                    cfg["seed"],
                    res["angular_error_deg"],
                    evaluations_to(curve, 1.0) or "",
                    evaluations_to(curve, 3.0) or "",
                    prior.get("mean_error_deg", ""),
                    res["failed_evaluations"],
                    res["wall_s"],
                ]
            )


def _fmt(entry: dict[str, Any] | None, digits: int = 2) -> str:
    entry = entry or {}
    return mean_sd_text(entry.get("mean"), entry.get("sd"), digits, missing="-")


def render_report(summary: dict[str, Any]) -> str:
    """``report.md``: what was run, the three conditions side by side, per surface, the checks."""
    s = summary["settings"]
    lines = [
        "# Priors study: no prior vs expert prior vs misleading prior (piBO)",
        "",
        f"Command: `{summary['command']}`",
        "",
        f"Method `{s['method']}` ({s['rotation']} in [{s['limits_deg'][0]:g}, {s['limits_deg'][1]:g}] deg, {s['probe']} probe), "
        f"budget {s['budget']} readings for every condition, surfaces {', '.join(summary['surfaces'])}, "
        f"seeds {', '.join(str(x) for x in summary['seeds'])} ({summary['runs']} runs, {summary['failed_runs']} failed).",
        f"Prior: {s['prior_kind']} fitted from {s['n_demonstrations']} demonstrations (sd floor {s['min_sd_deg']:g} deg, "
        f"uniform share {s['uniform_weight']:g}), piBO exponent beta / n with beta = {s['beta']:g} in log space on LogEI, "
        f"initial design {s['init_fraction'] * 100:.0f} % from the prior. Simulated expert: bias {tuple(s['expert_bias_deg'])} deg, "
        f"spread {s['expert_spread_deg']:g} deg; misleading expert: {s['misleading_offset_deg']:g} deg off the truth, spread "
        f"{s['misleading_spread_deg']:g} deg.",
        "",
        "Error after k readings = angular error of the pose the method returns from those k readings (`best`: the centre "
        "of their friction circle). Evaluations to 1 / 3 deg = the first k where it is within 1 / 3 deg; a run that never gets there counts "
        "as budget + 1. Mean ± SD over runs.",
        "",
        "| condition | evaluations to 1 deg | reached | evaluations to 3 deg | reached | final error (deg) | prior mean's error (deg) |",
        "|---|---|---|---|---|---|---|",
    ]
    for c, entry in summary["conditions"].items():
        e1, e3 = entry["evaluations_to_1deg"], entry["evaluations_to_3deg"]
        lines.append(
            f"| {c} | {_fmt(e1, 1)} | {e1['reached']}/{e1['runs']} | {_fmt(e3, 1)} | {e3['reached']}/{e3['runs']} | "
            f"{_fmt(entry['final_error_deg'])} | {_fmt(entry.get('prior_mean_error_deg'))} |"
        )
    floors = summary.get("error_floor_deg", {})
    lines += [
        "",
        "Per surface (evaluations to 1 deg / final error, deg; error floor = the smallest error any pose of the searched space has):",
        "",
        "| surface | " + " | ".join(summary["conditions"]) + " | error floor (deg) |",
        "|---" * (2 + len(summary["conditions"])) + "|",
    ]
    for surface, per in summary["by_surface"].items():
        cells = [f"{_fmt(per[c]['evaluations_to_1deg'], 1)} / {_fmt(per[c]['final_error_deg'])}" if c in per else "-" for c in summary["conditions"]]
        floor = floors.get(surface)
        lines.append(f"| {surface} | " + " | ".join(cells) + f" | {'-' if floor is None else f'{floor:.2f}'} |")
    off = {k: v for k, v in floors.items() if v is not None and v > FLOOR_TOLERANCE_DEG}
    if off:
        lines += [
            "",
            "**The true normal is outside the searched space on "
            + ", ".join(f"{k} ({v:.2f} deg)" for k, v in off.items())
            + "**: a search of one axis keeps the other axis' tilt, so no run there can come closer than the floor,"
            " and a 1 or 3 deg target below it is never reached. Search `both` axes (the default) to remove it.",
        ]
    lines += ["", "## Checks", ""]
    m = summary["must_show"]
    if "expert_fewer_evaluations_to_1deg" in m:
        e = m["expert_fewer_evaluations_to_1deg"]
        lines.append(
            f"- Expert prior needs fewer evaluations to 1 deg than no prior: {e['expert_mean']:.2f} vs {e['none_mean']:.2f} "
            f"(mean over runs): **{'holds' if e['holds'] else 'does not hold'}**."
        )
    if "misleading_final_error_within_margin" in m:
        e = m["misleading_final_error_within_margin"]
        lines.append(
            f"- Misleading prior's final error no worse than no prior's by more than {e['margin_deg']:g} deg: "
            f"{e['misleading_mean_deg']:.2f} vs {e['none_mean_deg']:.2f} deg (difference {e['difference_deg']:+.2f}): "
            f"**{'holds' if e['holds'] else 'does not hold'}**."
        )
    lines += ["", "![convergence](convergence.png)", ""]
    return "\n".join(lines)


def curve_arrays(summary: dict[str, Any], condition: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(evaluations, mean_deg, sd_deg)`` of a condition's curve, NaN where undefined."""
    e = summary["conditions"][condition]["error_by_evaluation"]
    to = lambda v: np.array([np.nan if x is None else x for x in v], dtype=float)  # noqa: E731
    return np.array(e["evaluations"]), to(e["mean_deg"]), to(e["sd_deg"])
