"""Summary and report of ``studies.pareto``: hypervolume traces, fronts and the comparison.

:func:`build_summary` turns the stored sweep and runs into ``summary.json``'s content;
:func:`render_report` writes ``report.md`` from it. Hypervolumes are BoTorch's
(:func:`rusopt_mobo.hypervolume`, box partitioning) against the study's reference point.
"""

from __future__ import annotations

import statistics
from typing import Any, Sequence

import torch

from rusopt_mobo import hypervolume, log_hypervolume_difference, pareto_mask
from studies.pareto_protocol import OBJECTIVES, Settings
from studies.sample_stats import mean_sd


def _objective_rows(evaluations: Sequence[dict[str, Any]]) -> tuple[list[dict[str, Any]], torch.Tensor]:
    rows = [e for e in evaluations if e["values"] is not None and e["feasible"]]
    Y = torch.tensor([[e["values"][k] for k in OBJECTIVES] for e in rows], dtype=torch.double)
    return rows, Y.reshape(-1, len(OBJECTIVES))


def front_of(evaluations: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The non-dominated feasible evaluations, ascending in the first objective."""
    rows, Y = _objective_rows(evaluations)
    if not rows:
        return []
    mask = pareto_mask(Y).tolist()
    front = [r for r, keep in zip(rows, mask) if keep]
    front.sort(key=lambda r: r["values"][OBJECTIVES[0]])
    return [{"angles_deg": r["angles_deg"], **{k: r["values"][k] for k in OBJECTIVES}} for r in front]


def _mean_sd(values: Sequence[float]) -> dict[str, float | None]:
    mean, sd = mean_sd(values)
    return {"mean": mean, "sd": sd, "n": len(values)}


def hypervolume_text(final: dict[str, Any], sep: str = " ± ") -> str:
    """A method's final hypervolume, ``mean ± SD`` to 4 and 2 significant digits (no SD for one seed)."""
    return f"{final['mean']:.4g}" + ("" if final["sd"] is None else f"{sep}{final['sd']:.2g}")


def build_summary(
    settings: Settings,
    ref_point: Sequence[float],
    sweep: dict[str, Any],
    runs: dict[str, list[dict[str, Any]]],
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The content of ``summary.json``.

    Args:
        settings: the study's settings.
        ref_point: the reference point (``force``, ``image``).
        sweep: the reference sweep's stored result.
        runs: method name -> the stored results of its seeds, in seed order.
        extra: merged into the summary (run counts, executor ...).

    Returns:
        ``{"settings", "reference_point", "max_hypervolume", "reference_front", "trade_off",
        "methods": {name: {"hypervolume", "hypervolume_sd" (None for one seed), "hypervolume_per_seed",
        "log_hypervolume_difference" (of the mean hypervolume),
        "final_hypervolume": {"mean", "sd", "n", "per_seed"}, "pareto_front",
        "failed_evaluations", "infeasible_evaluations"}}, "comparisons"}``.
    """
    ref = torch.tensor(list(ref_point), dtype=torch.double)
    pooled = list(sweep["evaluations"]) + [e for rs in runs.values() for r in rs for e in r["evaluations"]]
    _, Y_all = _objective_rows(pooled)
    max_hv = hypervolume(Y_all, ref)
    ref_front = front_of(sweep["evaluations"])
    summary: dict[str, Any] = {
        "study": "pareto",
        "settings": settings.as_dict(),
        "reference_point": {k: float(v) for k, v in zip(OBJECTIVES, ref.tolist())},
        "max_hypervolume": max_hv,
        "reference_front": ref_front,
        "reference_sweep": [
            {"angles_deg": e["angles_deg"], **{k: e["values"][k] for k in OBJECTIVES}}
            for e in sweep["evaluations"] if e["values"] is not None
        ],
        "trade_off": _trade_off(ref_front),
        "methods": {},
    }
    for method, results in runs.items():
        if not results:
            continue
        traces = [r["hypervolume"] for r in results]
        n = min(len(t) for t in traces)
        mean = [statistics.fmean(t[i] for t in traces) for i in range(n)]
        # One seed has no spread: no SD curve (studies.sample_stats), not a curve of zeros.
        sd = [mean_sd([t[i] for t in traces])[1] for i in range(n)] if len(traces) > 1 else None
        finals = [t[-1] for t in traces]
        evaluations = [e for r in results for e in r["evaluations"]]
        summary["methods"][method] = {
            "hypervolume": mean,
            "hypervolume_sd": sd,
            "hypervolume_per_seed": [list(t[:n]) for t in traces],
            "log_hypervolume_difference": log_hypervolume_difference(mean, max_hv),
            "final_hypervolume": {**_mean_sd(finals), "per_seed": finals},
            "pareto_front": front_of(evaluations),
            "failed_evaluations": sum(e["failed"] is not None for e in evaluations),
            "infeasible_evaluations": sum(e["values"] is not None and not e["feasible"] for e in evaluations),
            "wall_s_per_run": statistics.fmean(r["wall_s"] for r in results),
        }
    summary["comparisons"] = _comparisons(summary["methods"])
    if extra:
        summary.update(extra)
    return summary


def _trade_off(front: list[dict[str, Any]]) -> dict[str, Any]:
    """Where each objective is best on the reference front, and how much the other loses there."""
    if len(front) < 2:
        return {"real": False, "front_points": len(front)}
    best_force = max(front, key=lambda r: r["force"])
    best_image = max(front, key=lambda r: r["image"])
    return {
        "real": True,
        "front_points": len(front),
        "best_force_at_deg": best_force["angles_deg"],
        "best_image_at_deg": best_image["angles_deg"],
        "force_range": [best_image["force"], best_force["force"]],
        "image_range": [best_force["image"], best_image["image"]],
    }


def _comparisons(methods: dict[str, Any]) -> dict[str, Any]:
    out = {}
    base = methods.get("sobol")
    for name, m in methods.items():
        if name == "sobol" or base is None:
            continue
        a, b = m["final_hypervolume"]["per_seed"], base["final_hypervolume"]["per_seed"]
        k = min(len(a), len(b))
        out[f"{name}_vs_sobol"] = {
            "difference_mean": m["final_hypervolume"]["mean"] - base["final_hypervolume"]["mean"],
            "beats": m["final_hypervolume"]["mean"] > base["final_hypervolume"]["mean"],
            "seeds_won": sum(x > y for x, y in zip(a[:k], b[:k])),
            "seeds": k,
        }
    return out


def render_report(summary: dict[str, Any], protocol_doc: str, command: str, figures: Sequence[str]) -> str:
    """``report.md``: what was run, the table of final hypervolumes, the figures."""
    s = summary["settings"]
    ref = summary["reference_point"]
    lines = [
        "# Pareto study: force-based normality vs image quality",
        "",
        f"Command: `{command}`",
        "",
        f"Scene: {s['surface']} phantom, {s['probe']} probe, {s['rotation']} in "
        f"[{s['limits_deg'][0]:g}, {s['limits_deg'][1]:g}] deg; budget {s['budget']} evaluations, "
        f"{s['seeds']} seeds (from {s['base_seed']}), q = {s['q']}"
        + (f", constraints {', '.join(s['constraints'])}" if s["constraints"] else "")
        + ".",
        "",
        f"Reference point: force {ref['force']:.4g}, image {ref['image']:.4g}; best hypervolume "
        f"(pooled front) {summary['max_hypervolume']:.4g}.",
        "",
        "| method | final hypervolume (mean ± SD) | seeds | log10 HV difference (final) | failed / infeasible evaluations |",
        "|---|---|---|---|---|",
    ]
    for name, m in summary["methods"].items():
        f = m["final_hypervolume"]
        lines.append(
            f"| {name} | {hypervolume_text(f)} | {f['n']} | {m['log_hypervolume_difference'][-1]:.2f} | "
            f"{m['failed_evaluations']} / {m['infeasible_evaluations']} |"
        )
    failed = summary.get("failed_runs", [])
    if failed:
        lines += ["", f"**{len(failed)} run(s) failed** and are left out of the table and the figures:", ""]
        lines += [
            f"- {f['method']}, seed {f['seed']}: {f['error']}"
            + (f" ({f['readings_kept']} readings before the failure are kept in results.sqlite)" if f.get("readings_kept") else "")
            for f in failed
        ]
    lines.append("")
    for key, c in summary["comparisons"].items():
        lines.append(f"- {key}: mean difference {c['difference_mean']:+.4g}, higher on {c['seeds_won']} of {c['seeds']} seeds.")
    t = summary["trade_off"]
    if t.get("real"):
        lines += [
            "",
            f"Trade-off on the reference front ({t['front_points']} points): force is best at "
            f"{_angles(t['best_force_at_deg'])}, image quality at {_angles(t['best_image_at_deg'])}; "
            f"along the front force runs {t['force_range'][0]:.4g} .. {t['force_range'][1]:.4g} and "
            f"image quality {t['image_range'][0]:.4g} .. {t['image_range'][1]:.4g}.",
        ]
    lines += ["", *[f"![{f}]({f})" for f in figures], "", "## Protocol", "", protocol_doc.strip(), ""]
    return "\n".join(lines)


def _angles(a: dict[str, float]) -> str:
    return f"in-plane {a['in_plane']:+.1f} / out-plane {a['out_plane']:+.1f} deg"
