"""The paper's tables beside ours: per-cell statistics, overall figures, trends, CSV and report.

Every function here reads finished runs (from :class:`studies.store.ResultStore`) and the
protocol's plan; none runs anything. Cells the study did not run (``--quick``, or a table left
out) keep the paper's values and say ``"not run"``.
"""

from __future__ import annotations

import csv
from typing import Any, Iterable

import numpy as np
from scipy.stats import spearmanr

from studies.paper_protocol import TABLE_NAMES, TABLES, CellRuns, Settings, samples_to_converge
from studies.sample_stats import mean_sd, mean_sd_text
from studies.store import ResultStore, StoredRun, run_key

BELOW_DEG = 3.0


def cell_runs(plan: list[CellRuns], store: ResultStore) -> list[tuple[CellRuns, list[StoredRun]]]:
    """Each planned cell with its stored runs (those of its configurations that are stored)."""
    out = []
    for cr in plan:
        rows = [store.get(run_key(c)) for c in cr.configs]
        out.append((cr, [r for r in rows if r is not None]))
    return out


def _stats(values: list[float]) -> dict[str, float | None]:
    mean, sd = mean_sd(values, digits=4)
    return {"mean": mean, "sd": sd}


def cell_summary(cr: CellRuns, rows: list[StoredRun], settings: Settings) -> dict[str, Any]:
    """One cell: its configuration, our statistics over its finished runs, the paper's values."""
    c = cr.cell
    ok = [r for r in rows if r.status == "ok"]
    errors = [r.result["angular_error_deg"] for r in ok]
    samples = [samples_to_converge(r.result["recommendations"], settings.converged_tol_deg) for r in ok]
    samples = [s for s in samples if s is not None]
    if not cr.configs:
        status = "not run (--quick or table not selected)"
    elif len(rows) < len(cr.configs):
        status = f"incomplete: {len(rows)} of {len(cr.configs)} runs finished"
    else:
        status = "ran"
    ours: dict[str, Any] = {
        **_stats(errors),
        "runs": len(ok),
        "failed": len(rows) - len(ok),
        "share_below_3deg": round(float(np.mean(np.asarray(errors) < BELOW_DEG)), 4) if errors else None,
        "samples_to_converge": _stats([float(s) for s in samples])["mean"],
    }
    failed = [r.error for r in rows if r.status == "failed"]
    if failed:
        ours["errors"] = failed
    paper: dict[str, Any] = {"mean": c.paper_mean, "sd": c.paper_sd, "runs": c.runs}
    if c.paper_samples is not None:
        paper["sampled_points"] = c.paper_samples
    return {
        "probe": c.probe,
        "surface": c.surface,
        "rotation": c.rotation,
        "limits_deg": list(c.limits),
        "lambda": c.lam,
        "status": status,
        "ours": ours,
        "paper": paper,
    }


def _pool(cells: Iterable[tuple[CellRuns, list[StoredRun]]]) -> list[float]:
    return [r.result["angular_error_deg"] for _, rows in cells for r in rows if r.status == "ok"]


def table_summary(name: str, cells: list[tuple[CellRuns, list[StoredRun]]], settings: Settings, paper: dict[str, Any]) -> dict[str, Any]:
    """One table: its cells and its overall figures beside the paper's."""
    errors = _pool(cells)
    overall = {
        "ours": {**_stats(errors), "runs": len(errors), "share_below_3deg": round(float(np.mean(np.asarray(errors) < BELOW_DEG)), 4) if errors else None},
        "paper": paper,
    }
    return {"title": TABLE_NAMES[name], "cells": [cell_summary(cr, rows, settings) for cr, rows in cells], "overall": overall}


def _paper_overall(tables: dict[str, Any]) -> dict[str, dict[str, Any]]:
    t1, t2 = tables["table1_linear_probe_phantoms"], tables["table2_convex_probe_phantoms"]
    hb = tables["human_meshes_sim"]
    return {
        "table1": {"mean": t1["overall"][0], "sd": t1["overall"][1], "share_below_3deg": t1["share_below_3deg"]},
        "table2": {"mean": t2["overall"][0], "sd": t2["overall"][1], "share_below_3deg": t2["share_below_3deg"]},
        "table3": {"mean": None, "sd": None, "share_below_3deg": None},
        "bodies": {"mean": hb["overall"][0], "sd": hb["overall"][1], "share_below_3deg": "> 0.75"},
    }


def _percent(share: float | str) -> str:
    """A share as a percentage; the paper's bodies give only "> 0.75"."""
    if isinstance(share, str):
        op, _, value = share.partition(" ")
        return f"{op} {100 * float(value):g} %"
    return f"{100 * share:.1f} %"


def _rho(x: list[float], y: list[float]) -> float | None:
    """Spearman's rho, or ``None`` where it is undefined (a constant series; scipy gives NaN,
    which is not JSON)."""
    if len(set(x)) < 2 or len(set(y)) < 2:
        return None
    return round(float(spearmanr(x, y).statistic), 3)


def _means(cells: list[dict[str, Any]], who: str, key=lambda c: c) -> list[tuple[Any, float]]:
    return [(key(c), c[who]["mean"]) for c in cells if c[who]["mean"] is not None]


def trends(tables: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """The paper's four trends, each checked on the paper's values and on ours.

    * error grows with the search limits (Table I): Spearman's rho of cell mean error against the
      width of the limits, over every surface and rotation; holds when rho > 0.
    * lambda = 0 is worst (Table III): the mean error at lambda = 0 is the highest of the four
      lambdas (averaged over surfaces and rotations).
    * larger lambda needs more samples (Table III): Spearman's rho of samples to converge against
      lambda > 0.
    * convex <= linear: the convex probe's mean error at [-15, 15] (Table II) is at most the
      linear probe's at the same limits (Table I).

    ``holds`` is ``None`` where our runs are too few to tell (``--quick`` may leave some out).
    """
    out = []
    t1 = tables["table1"]["cells"]

    def width_rho(who: str) -> float | None:
        pairs = _means(t1, who, key=lambda c: c["limits_deg"][1] - c["limits_deg"][0])
        if len({w for w, _ in pairs}) < 2:
            return None
        return _rho([w for w, _ in pairs], [m for _, m in pairs])

    ours_rho, paper_rho = width_rho("ours"), width_rho("paper")
    out.append({
        "trend": "error grows with the search limits (Table I)",
        "measure": "Spearman rho of cell mean error vs limit width",
        "paper": paper_rho,
        "ours": ours_rho,
        "holds": None if ours_rho is None else bool(ours_rho > 0),
    })

    t3 = tables["table3"]["cells"]

    def by_lambda(who: str, field: str = "mean") -> dict[float, float]:
        acc: dict[float, list[float]] = {}
        for c in t3:
            v = c[who].get(field) if who == "ours" else (c["paper"]["mean"] if field == "mean" else c["paper"].get("sampled_points"))
            if v is not None and (who == "paper" or c["ours"]["runs"]):
                acc.setdefault(c["lambda"], []).append(float(v))
        return {lam: float(np.mean(v)) for lam, v in sorted(acc.items())}

    ours_l, paper_l = by_lambda("ours"), by_lambda("paper")

    def zero_worst(d: dict[float, float]) -> bool | None:
        if 0.0 not in d or len(d) < 2:
            return None
        # Strictly largest: a tie (every lambda giving the same error) is not the trend.
        return bool(all(d[0.0] > v for k, v in d.items() if k != 0.0))

    out.append({
        "trend": "lambda = 0 gives the largest error (Table III)",
        "measure": "mean error per lambda over surfaces and rotations",
        "paper": {f"{k:g}": round(v, 3) for k, v in paper_l.items()},
        "ours": {f"{k:g}": round(v, 3) for k, v in ours_l.items()},
        "holds": zero_worst(ours_l),
    })
    ours_s, paper_s = by_lambda("ours", "samples_to_converge"), by_lambda("paper", "sampled_points")

    def rho(d: dict[float, float]) -> float | None:
        return _rho(list(d), list(d.values())) if len(d) >= 2 else None

    ours_sr = rho(ours_s)
    out.append({
        "trend": "larger lambda needs more samples (Table III)",
        "measure": "Spearman rho of mean samples to converge vs lambda",
        "paper": {"rho": rho(paper_s), "samples": {f"{k:g}": round(v, 2) for k, v in paper_s.items()}},
        "ours": {"rho": ours_sr, "samples": {f"{k:g}": round(v, 2) for k, v in ours_s.items()}},
        "holds": None if ours_sr is None else bool(ours_sr > 0),
    })

    def at15(cells: list[dict[str, Any]], who: str) -> float | None:
        vals = [c[who]["mean"] for c in cells if c["limits_deg"] == [-15.0, 15.0] and c[who]["mean"] is not None]
        return round(float(np.mean(vals)), 3) if vals else None

    conv, lin = at15(tables["table2"]["cells"], "ours"), at15(t1, "ours")
    pconv, plin = at15(tables["table2"]["cells"], "paper"), at15(t1, "paper")
    out.append({
        "trend": "the convex probe's error is at most the linear probe's ([-15, 15])",
        "measure": "mean error at [-15, 15]: convex (Table II) vs linear (Table I)",
        "paper": {"convex": pconv, "linear": plin},
        "ours": {"convex": conv, "linear": lin},
        "holds": None if conv is None or lin is None else bool(conv <= lin),
    })
    return out


def build_summary(
    plan: list[CellRuns],
    store: ResultStore,
    settings: Settings,
    paper_tables: dict[str, Any],
    *,
    quick: bool,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The study's ``summary.json``: every table and cell, overall figures and the trends."""
    grouped = cell_runs(plan, store)
    paper_overall = _paper_overall(paper_tables)
    tables = {
        name: table_summary(name, [g for g in grouped if g[0].cell.table == name], settings, paper_overall[name])
        for name in TABLES
    }
    phantom = [g for g in grouped if g[0].cell.table in ("table1", "table2")]
    errors = _pool(phantom)
    summary = {
        "study": "reproduce_paper",
        "quick": quick,
        "paper_source": paper_tables.get("paper"),
        "paper_values_from": paper_tables.get("copied_from"),
        "settings": settings.as_dict(),
        "tables": tables,
        "overall": {
            "phantoms_tables_1_2": {
                "ours": {**_stats(errors), "runs": len(errors), "share_below_3deg": round(float(np.mean(np.asarray(errors) < BELOW_DEG)), 4) if errors else None},
                "paper": {"mean": 2.4, "sd": 0.7, "note": "the paper's abstract: all phantom runs"},
            },
            "bodies": tables["bodies"]["overall"],
            "human_sonographers": {"mean": paper_tables["reference_human_sonographers"][0], "sd": paper_tables["reference_human_sonographers"][1]},
        },
        "trends": trends(tables),
    }
    if extra:
        summary.update(extra)
    return summary


CSV_FIELDS = (
    "key", "tables", "probe", "surface", "tilt_in_plane_deg", "tilt_out_plane_deg", "rough_seed", "body", "region",
    "rotation", "limit_lo_deg", "limit_hi_deg", "lambda", "epsilon", "xi", "budget", "seed", "status",
    "angular_error_deg", "evaluations", "failed_evaluations", "samples_to_converge", "best_in_plane_deg",
    "best_out_plane_deg", "attempts", "error", "readings_before_failure", "wall_s",
)


def write_runs_csv(path: str, plan: list[CellRuns], store: ResultStore, settings: Settings) -> int:
    """One row per stored run of the plan (a run two tables share is one row naming both)."""
    tables_of: dict[str, list[str]] = {}
    configs: dict[str, dict[str, Any]] = {}
    for cr in plan:
        for c in cr.configs:
            k = run_key(c)
            configs[k] = c
            if cr.cell.table not in tables_of.setdefault(k, []):
                tables_of[k].append(cr.cell.table)
    n = 0
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        w.writeheader()
        for k, c in configs.items():
            row = store.get(k)
            if row is None:
                continue
            s, m, res = c["surface"], c["method"], row.result or {}
            tilt = s.get("tilt_deg", [None, None])
            w.writerow({
                "key": k[:16],
                "tables": ";".join(tables_of[k]),
                "probe": c["probe"],
                "surface": s["kind"] if s["kind"] != "body" else "body",
                "tilt_in_plane_deg": tilt[0],
                "tilt_out_plane_deg": tilt[1],
                "rough_seed": s.get("seed"),
                "body": s.get("body"),
                "region": s.get("region"),
                "rotation": c["rotation"],
                "limit_lo_deg": c["limits_deg"][0],
                "limit_hi_deg": c["limits_deg"][1],
                "lambda": m["lambda"],
                "epsilon": m["epsilon"],
                "xi": m["xi"],
                "budget": c["budget"],
                "seed": c["seed"],
                "status": row.status,
                "angular_error_deg": res.get("angular_error_deg"),
                "evaluations": res.get("evaluations"),
                "failed_evaluations": res.get("failed_evaluations"),
                "samples_to_converge": samples_to_converge(res.get("recommendations", []), settings.converged_tol_deg) if res else None,
                "best_in_plane_deg": (res.get("best_angles_deg") or {}).get("in_plane"),
                "best_out_plane_deg": (res.get("best_angles_deg") or {}).get("out_plane"),
                "attempts": row.attempts,
                "error": row.error,
                "readings_before_failure": row.readings_before_failure,
                "wall_s": row.wall_s,
            })
            n += 1
    return n


def _trend_value(value: Any) -> str:
    """A trend's measured value as report text: ``rho: 1.00; samples 0: 56.67, 0.3: 105.33``."""
    if value is None:
        return "—"
    if isinstance(value, bool) or not isinstance(value, (int, float, dict)):
        return str(value)
    if isinstance(value, (int, float)):
        return f"{value:.2f}"
    parts = []
    for key, v in value.items():
        if isinstance(v, dict):
            parts.append(f"{key} " + (", ".join(f"{k}: {_trend_value(x)}" for k, x in v.items()) or "—"))
        else:
            parts.append(f"{key}: {_trend_value(v)}")
    return "; ".join(parts) if any(isinstance(v, dict) for v in value.values()) else ", ".join(parts)


def _fmt(stat: dict[str, Any]) -> str:
    # The run count follows each cell: one run reads "4.81±— (1)".
    return mean_sd_text(stat.get("mean"), stat.get("sd"), sep="±", missing="—", no_sd="±—")


def render_report(summary: dict[str, Any], protocol_doc: str, figures: list[str]) -> str:
    """``report.md``: the protocol's choices, every table side by side, the trends, the figures."""
    lines = ["# The RUSOpt paper's tables, reproduced in simulation", ""]
    if summary["quick"]:
        lines += ["**--quick run**: a subset of the cells, one run each; cells marked *not run* show the paper's value only.", ""]
    lines += ["Each cell: **ours** mean±SD (runs) | paper mean±SD. Angular error in degrees.", ""]
    for name, table in summary["tables"].items():
        lines += [f"## {table['title']}", ""]
        if name == "table3":
            lines += ["| surface | rotation | lambda | ours | paper | ours: samples to converge | paper: sampled points | status |", "|---|---|---|---|---|---|---|---|"]
            for c in table["cells"]:
                o = c["ours"]
                lines.append(
                    f"| {c['surface']} | {c['rotation']} | {c['lambda']:g} | {_fmt(o)} ({o['runs']}) | {_fmt(c['paper'])} | "
                    f"{'—' if o['samples_to_converge'] is None else round(o['samples_to_converge'], 1)} | {c['paper'].get('sampled_points')} | {c['status']} |"
                )
        else:
            lines += ["| probe | surface | rotation | limits | ours | paper | below 3° (ours) | status |", "|---|---|---|---|---|---|---|---|"]
            for c in table["cells"]:
                o = c["ours"]
                lo, hi = c["limits_deg"]
                share = "—" if o["share_below_3deg"] is None else f"{100 * o['share_below_3deg']:.0f} %"
                lines.append(
                    f"| {c['probe']} | {c['surface']} | {c['rotation']} | [{lo:g}, {hi:g}] | {_fmt(o)} ({o['runs']}) | {_fmt(c['paper'])} | {share} | {c['status']} |"
                )
        ov = table["overall"]
        share = ov["ours"]["share_below_3deg"]
        lines += [
            "",
            f"Overall: ours {_fmt(ov['ours'])} over {ov['ours']['runs']} runs"
            + ("" if share is None else f", {100 * share:.1f} % below 3°")
            + (f"; paper {ov['paper']['mean']}±{ov['paper']['sd']}" if ov["paper"]["mean"] is not None else "")
            + (f", {_percent(ov['paper']['share_below_3deg'])} below 3°" if ov["paper"].get("share_below_3deg") is not None else "")
            + ".",
            "",
        ]
    lines += ["## The paper's trends", "", "| trend | measure | paper | ours | holds for us |", "|---|---|---|---|---|"]
    for t in summary["trends"]:
        holds = {True: "yes", False: "**no**", None: "not enough runs"}[t["holds"]]
        lines.append(f"| {t['trend']} | {t['measure']} | {_trend_value(t['paper'])} | {_trend_value(t['ours'])} | {holds} |")
    lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    lines += ["", "## Protocol: the choices the paper leaves open", "", protocol_doc.strip(), ""]
    if "wall_s" in summary:
        lines += [f"Wall time of this invocation: {summary['wall_s']:.1f} s ({summary.get('runs', {})}).", ""]
    return "\n".join(lines)
