"""The benchmark's summary, report and CSV, from the stored runs.

``summary.json`` (:func:`build_summary`): ``methods`` -> name -> the headline numbers over the main
section (every phantom, probe and search, default noise and friction) at ``headline_budget``
readings, with ``by_budget`` for every budget; ``by_search`` the same split into 1-D and 2-D;
``by_scenario`` the mean error per scenario and budget; ``robustness``; ``table1``; ``overhead``
and ``overhead_ratio_vs_botorch_default`` (how many times faster than BoTorch's default loop
``best``'s loop is at 50 points, 1-D); ``must_show`` (each target, measured, holds or not);
``peer_wins`` (where a peer's mean error is at or below ``best``'s at a budget >= 10);
``ablation`` (``best`` and its variants with one idea taken out, per search, on the main
section's scenarios; ``None`` if the section did not run); ``ablation_bodies`` (the same for
:data:`studies.methods.BODY_ABLATIONS` on the bodies section's scenarios; ``None`` without them);
``bodies`` (every peer per search on
the anny bodies; empty if the section did not run), ``bodies_peer_wins`` (as ``peer_wins``, per
body scenario) and ``bodies_collision_normal_error_deg``
(per search and body, the angle between the collision patch's normal at the contact and the
ground truth: what a force reading can sense there). The targets are checked on the main section.

Per budget: ``mean_error_deg``, ``sd_error_deg``, ``share_below_3deg``, ``evaluations`` (mean
readings taken), ``ms_per_iteration`` (the method's own compute per reading: fits, acquisition,
bookkeeping, without the reading) and ``ms_per_evaluation`` (simulator time per reading).
``evaluations_to_1deg`` / ``evaluations_to_3deg``: the mean readings at the smallest budget whose
mean error is at most 1 / 3 degrees (``None`` if no budget reaches it).
"""

from __future__ import annotations

import csv
from collections import defaultdict
from typing import Any, Iterable

import numpy as np

from studies.methods import ABLATIONS
from studies.sample_stats import mean_sd, mean_sd_text
from studies.store import ResultStore, StoredRun, run_key

MIN_COMPARED_BUDGET = 10


def stored_runs(configs: Iterable[dict[str, Any]], store: ResultStore) -> list[StoredRun]:
    """The stored, successful runs of ``configs``."""
    rows = [store.get(run_key(c)) for c in configs]
    return [r for r in rows if r is not None and r.status == "ok"]


def _search(rotation: str) -> str:
    return "2-D" if rotation == "both" else "1-D"


def _budget_stats(entries: list[dict[str, Any]]) -> dict[str, Any]:
    e = np.array([x["angular_error_deg"] for x in entries], dtype=float)
    n = float(sum(x["evaluations"] for x in entries))
    mean, sd = mean_sd(e, digits=4)
    return {
        "mean_error_deg": mean,
        "sd_error_deg": sd,
        "share_below_3deg": round(float((e < 3.0).mean()), 4),
        "evaluations": round(n / len(entries), 2),
        "ms_per_iteration": round(sum(x["compute_ms"] for x in entries) / n, 2),
        "ms_per_evaluation": round(sum(x["evaluation_ms"] for x in entries) / n, 2),
        "runs": len(entries),
    }


def method_stats(rows: list[StoredRun], headline: int) -> dict[str, Any]:
    """Headline numbers and ``by_budget`` of one method's runs."""
    per_budget: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        for b, entry in r.result["by_budget"].items():
            per_budget[int(b)].append(entry)
    by_budget = {str(b): _budget_stats(per_budget[b]) for b in sorted(per_budget)}

    def evaluations_to(threshold: float) -> float | None:
        return next((s["evaluations"] for s in by_budget.values() if s["mean_error_deg"] <= threshold), None)

    head = by_budget.get(str(headline)) or {}
    return {
        "mean_error_deg": head.get("mean_error_deg"),
        "sd_error_deg": head.get("sd_error_deg"),
        "share_below_3deg": head.get("share_below_3deg"),
        "evaluations_to_1deg": evaluations_to(1.0),
        "evaluations_to_3deg": evaluations_to(3.0),
        "ms_per_iteration": head.get("ms_per_iteration"),
        "ms_per_evaluation": head.get("ms_per_evaluation"),
        "runs": len(rows),
        "by_budget": by_budget,
    }


def _group(rows: list[StoredRun], key) -> dict[Any, list[StoredRun]]:
    out: dict[Any, list[StoredRun]] = defaultdict(list)
    for r in rows:
        out[key(r.config)].append(r)
    return out


def _on_body(config: dict[str, Any]) -> bool:
    return config.get("surface", {}).get("kind") == "body"


def _ablation_stats(best: list[StoredRun], variants: list[StoredRun], h: int) -> dict[str, dict[str, Any]] | None:
    """``{search: {variant or "best": stats}}`` of ``best``'s runs and its variants' on the same scenarios."""
    if not variants:
        return None
    return {
        s: {m: method_stats(rm, h) for m, rm in _group(rs, lambda c: c["peer"]).items()}
        for s, rs in sorted(_group(best + variants, lambda c: _search(c["rotation"])).items())
    }


def _at_or_below_best(curves: dict[str, dict[str, float]]) -> list[tuple[str, int, float, float]]:
    """``(peer, budget, peer error, best error)`` wherever a peer's mean error is at or below
    ``best``'s at a budget >= ``MIN_COMPARED_BUDGET``; ``curves``: method -> budget -> error."""
    ours = curves.get("best", {})
    return [
        (name, int(b), err, ours[b])
        for name, curve in curves.items()
        if name != "best"
        for b, err in curve.items()
        if int(b) >= MIN_COMPARED_BUDGET and b in ours and err <= ours[b]
    ]


def _error_curves(methods: dict[str, dict[str, Any]]) -> dict[str, dict[str, float]]:
    """method -> budget -> mean error, from :func:`method_stats` entries."""
    return {name: {b: st["mean_error_deg"] for b, st in m["by_budget"].items()} for name, m in methods.items()}


def _by_scenario(rows: list[StoredRun], h: int) -> dict[str, dict[str, dict[str, float]]]:
    """``{surface/probe/rotation: {method: {budget: mean error}}}``."""
    return {
        scen: {m: {b: s["mean_error_deg"] for b, s in method_stats(rm, h)["by_budget"].items()} for m, rm in _group(rs, lambda c: c["peer"]).items()}
        for scen, rs in sorted(_group(rows, lambda c: f"{c['surface_name']}/{c['probe']}/{c['rotation']}").items())
    }


def _peer_wins(by_scenario: dict[str, dict[str, dict[str, float]]]) -> list[dict[str, Any]]:
    return [
        {"scenario": scenario, "peer": peer, "budget": b, "peer_error_deg": err, "best_error_deg": ours}
        for scenario, methods in by_scenario.items()
        for peer, b, err, ours in _at_or_below_best(methods)
    ]


def table1_summary(rows: list[StoredRun]) -> dict[str, Any] | None:
    """``best`` on the Table I protocol: pooled error, share below 3 deg, readings, per cell."""
    if not rows:
        return None
    e = np.array([r.result["angular_error_deg"] for r in rows])
    cells: dict[str, list[float]] = defaultdict(list)
    for r in rows:
        c = r.config["paper_config"]
        lo, hi = c["limits_deg"]
        cells[f"{c['surface']['kind']}/{c['rotation']}/[{lo:g},{hi:g}]"].append(r.result["angular_error_deg"])
    mean, sd = mean_sd(e, digits=4)
    return {
        "mean_error_deg": mean,
        "sd_error_deg": sd,
        "share_below_3deg": round(float((e < 3.0).mean()), 4),
        "max_error_deg": round(float(e.max()), 4),
        "max_evaluations": max(int(r.result["evaluations"]) for r in rows),
        "runs": len(rows),
        "cells": {k: {"mean_error_deg": round(float(np.mean(v)), 4), "runs": len(v)} for k, v in sorted(cells.items())},
    }


def _check(claim: str, holds: bool | None, measured: str) -> dict[str, Any]:
    return {"claim": claim, "holds": holds, "measured": measured}


def _losses(by_search: dict[str, dict[str, dict[str, Any]]]) -> list[str]:
    """``"peer search at budget (peer vs best)"`` wherever a peer's pooled curve is at or below best's."""
    return [
        f"{name} {search} at {b} ({err} vs {ours})"
        for search, methods in by_search.items()
        for name, b, err, ours in _at_or_below_best(_error_curves(methods))
    ]


def must_show(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """Each target of issue 8, with the measured value and whether it holds (``None``: not run)."""
    out = []
    t1 = summary.get("table1")
    if t1:
        ok = t1["mean_error_deg"] <= 0.8 and t1["max_evaluations"] <= 15 and t1["share_below_3deg"] == 1.0
        out.append(_check("Table I protocol: mean <= 0.8 deg, <= 15 readings per run, 100 % below 3 deg", ok,
                          f"mean {t1['mean_error_deg']} deg over {t1['runs']} runs, max {t1['max_evaluations']} readings, {100 * t1['share_below_3deg']:.1f} % below 3 deg (max {t1['max_error_deg']} deg)"))
    else:
        out.append(_check("Table I protocol: mean <= 0.8 deg, <= 15 readings per run, 100 % below 3 deg", None, "not run"))
    two = summary["by_search"].get("2-D", {}).get("best", {}).get("by_budget", {})
    b2 = max((int(b) for b in two if int(b) <= 30), default=None)
    if b2 is not None:
        m = two[str(b2)]["mean_error_deg"]
        out.append(_check("joint 2-D on the phantoms: mean <= 1.2 deg with <= 30 readings", m <= 1.2, f"mean {m} deg at {b2} readings"))
    else:
        out.append(_check("joint 2-D on the phantoms: mean <= 1.2 deg with <= 30 readings", None, "not run"))
    losses = _losses(summary["by_search"])
    # Compared only if some search ran best and a peer at a budget the target covers (>= 10).
    compared = any(
        len(m) > 1 and any(int(b) >= 10 for r in m.values() for b in r.get("by_budget", {}))
        for m in summary["by_search"].values()
    )
    out.append(_check("best has the lowest mean error at every budget >= 10 (1-D and 2-D pooled over scenarios)", (not losses) if compared else None,
                      "; ".join(losses) if losses else ("no peer at or below best" if compared else "not run (no budget >= 10 with best and a peer)")))
    if summary.get("bodies"):
        body_losses = _losses(summary["bodies"])
        out.append(_check("on the bodies too: best has the lowest mean error at every budget >= 10 (1-D and 2-D pooled over bodies)",
                          not body_losses, "; ".join(body_losses) if body_losses else "no peer at or below best"))
    ov = summary.get("overhead_at_50_points")
    if ov:
        out.append(_check("BO overhead <= 30 ms per iteration at 50 points and >= 5x faster than BoTorch's default loop", ov["ours_ms"] <= 30 and ov["speedup"] >= 5,
                          f"{ov['ours_ms']} ms vs {ov['botorch_default_ms']} ms ({ov['speedup']}x), 1-D"))
    else:
        out.append(_check("BO overhead <= 30 ms per iteration at 50 points and >= 5x faster than BoTorch's default loop", None, "not measured"))
    for condition, methods in summary.get("robustness", {}).items():
        if "best" in methods and "paper" in methods:
            h = str(summary["headline_budget"])
            bb = methods["best"]["by_budget"].get(h, {}).get("mean_error_deg")
            pb = methods["paper"]["by_budget"].get(h, {}).get("mean_error_deg")
            out.append(_check(f"robustness {condition}: best beats paper", None if bb is None or pb is None else bb < pb, f"best {bb} vs paper {pb} deg at {h} readings"))
    return out


def build_summary(configs: list[dict[str, Any]], store: ResultStore, settings: Any, overhead: list[dict[str, Any]] | None, extra: dict[str, Any]) -> dict[str, Any]:
    """``summary.json`` (module docstring)."""
    rows = stored_runs(configs, store)
    main = [r for r in rows if r.config.get("section") == "main"]
    robust = [r for r in rows if r.config.get("section") == "robustness"]
    t1 = [r for r in rows if r.config.get("section") == "table1"]
    h = settings.headline_budget
    summary: dict[str, Any] = {
        "study": "benchmark",
        "headline_budget": h,
        "headline_note": f"top-level method numbers are at {h} readings over the main section (all phantoms, probes, 1-D and 2-D searches, default noise and friction); by_budget has the rest",
        "settings": settings.as_dict(),
        **extra,
    }
    summary["methods"] = {m: method_stats(rs, h) for m, rs in _group(main, lambda c: c["peer"]).items()}
    summary["by_search"] = {
        s: {m: method_stats(rm, h) for m, rm in _group(rs, lambda c: c["peer"]).items()}
        for s, rs in sorted(_group(main, lambda c: _search(c["rotation"])).items())
    }
    by_scenario = _by_scenario(main, h)
    summary["by_scenario"] = by_scenario
    summary["peer_wins"] = _peer_wins(by_scenario)
    summary["robustness"] = {
        cond: {m: method_stats(rm, h) for m, rm in _group(rs, lambda c: c["peer"]).items()}
        for cond, rs in sorted(_group(robust, lambda c: c["condition"]).items())
    }
    summary["table1"] = table1_summary(t1)
    bodies = sorted(_group([r for r in rows if r.config.get("section") == "bodies"], lambda c: _search(c["rotation"])).items())
    summary["bodies"] = {s: {m: method_stats(rm, h) for m, rm in _group(rs, lambda c: c["peer"]).items()} for s, rs in bodies}
    summary["bodies_peer_wins"] = _peer_wins(_by_scenario([r for _, rs in bodies for r in rs], h))
    # Every peer sees the same scene in a run, so best's rows give each scene's contact geometry;
    # a 1-D search aligns the frame about its unsearched axis, so each rotation is its own scene.
    summary["bodies_collision_normal_error_deg"] = {
        s: {
            (r.config["surface_name"] if s == "2-D" else f"{r.config['surface_name']} {r.config['rotation']}"): r.result["collision_normal_error_deg"]
            for r in rs
            if r.config["peer"] == "best" and r.result.get("collision_normal_error_deg") is not None
        }
        for s, rs in bodies
    }
    ablation = [r for r in rows if r.config.get("section") == "ablation" and not _on_body(r.config)]
    best_main = [r for r in main if r.config["peer"] == "best"]
    summary["ablation"] = _ablation_stats(best_main, ablation, h)
    body_ablation = [r for r in rows if r.config.get("section") == "ablation" and _on_body(r.config)]
    best_bodies = [r for r in rows if r.config.get("section") == "bodies" and r.config["peer"] == "best"]
    summary["ablation_bodies"] = _ablation_stats(best_bodies, body_ablation, h)
    summary["overhead"] = overhead
    at50 = next((o for o in overhead or [] if o["dim"] == 1 and o["points"] == 50), None)
    summary["overhead_at_50_points"] = at50
    summary["overhead_ratio_vs_botorch_default"] = None if at50 is None else at50["speedup"]
    summary["must_show"] = must_show(summary)
    return summary


def write_runs_csv(path: str, configs: list[dict[str, Any]], store: ResultStore) -> int:
    """One row per peer run and budget (and per Table I run); returns the number of rows."""
    n = 0
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["section", "condition", "peer", "surface", "probe", "rotation", "seed", "budget", "evaluations", "angular_error_deg", "compute_ms", "evaluation_ms"])
        for r in stored_runs(configs, store):
            c = r.config
            if c["section"] == "table1":
                p = c["paper_config"]
                w.writerow(["table1", "default", "best", p["surface"]["kind"], p["probe"], p["rotation"], p["seed"], p["budget"], r.result["evaluations"], r.result["angular_error_deg"], "", ""])
                n += 1
                continue
            for b, e in r.result["by_budget"].items():
                w.writerow([c["section"], c["condition"], c["peer"], c["surface_name"], c["probe"], c["rotation"], c["seed"], b, e["evaluations"], e["angular_error_deg"], e["compute_ms"], e["evaluation_ms"]])
                n += 1
    return n


def _wins_table(lines: list[str], heading: str, wins: list[dict[str, Any]]) -> dict[str, int]:
    """Append ``heading`` and a table of ``wins`` (:func:`_peer_wins`) to ``lines``; the wins per peer."""
    lines += ["", heading, "", "| scenario | peer | budget | peer (deg) | best (deg) |", "|---|---|---|---|---|"]
    lines += [f"| {w['scenario']} | {w['peer']} | {w['budget']} | {w['peer_error_deg']} | {w['best_error_deg']} |" for w in wins]
    counts: dict[str, int] = defaultdict(int)
    for w in wins:
        counts[w["peer"]] += 1
    return counts


def _cell(v: Any) -> str:
    return "—" if v is None else f"{v:g}" if isinstance(v, float) else str(v)


WHY_PEERS_WIN_ON_BODIES = (
    "each body scenario-budget is a mean of a few runs (3 seeds), and the truth is the ray-cast normal of one "
    "triangle, while the probe senses the skin a rigid face rests on (the collision hull, whose facet on the nominal "
    "axis leans off that triangle by the 'What the probe can feel' line below, and on curved skin the face rolls to "
    "where the skin is parallel to it): best ends where the force and the moment say, and so do the force-based "
    "peers, while a peer that returns a GP's best reading, a grid point or a random pose can land nearer the "
    "triangle's normal by where its readings fell; on the aligned out-plane scenes the truth lies at 0 deg on the "
    "searched axis, a point of the odd grids (5 and 15 points), and force-model's sweep, symmetric about the centre "
    "of the limits, averages friction's two leans exactly, as on the flat phantom (README, Benchmark: the numbers of "
    "each session's run)"
)


WHY_PEERS_WIN: dict[str, str] = {
    "force-model": (
        "on the flat phantom its sweep is symmetric about the normal (the centre of the limits), so "
        "the lateral force's two friction lines (the lean of atan(mu) either way) average out exactly "
        "in its fit, where best's friction circle is a few hundredths of a degree off; on the rough "
        "phantom the force gives the normal of the bumps the face rests on, not the mean plane's, and "
        "a sweep over the whole limits averages more of them than best's readings, which its "
        "acquisition puts near the normal; each scenario-budget is a mean of few runs"
    ),
    "force-direction": (
        "one reading at the centre of the limits, the pose along the measured force: exact where the "
        "normal is at the centre and friction has nothing to lean on (the flat phantom)"
    ),
    "grid": (
        "its grid contains 0 deg, the true normal of the flat phantom and of the rough phantom's mean "
        "plane by construction: an artefact of the protocol, not of the method"
    ),
    "optuna-gp": (
        "it optimises best's own objective with another optimiser and returns its best reading, so "
        "it wins where a reading happens to land nearer the normal than best's estimate; each "
        "scenario-budget is a mean of few runs"
    ),
}
r"""Why a peer can be at or below ``best`` in a scenario, by peer (``report.md``)."""


def render_report(summary: dict[str, Any], protocol_doc: str, peers_doc: str, figures: list[str]) -> str:
    """``report.md``: the headline table, error vs budget, robustness, Table I, overhead, targets."""
    h = summary["headline_budget"]
    lines = [f"# studies.benchmark{' (--quick)' if summary.get('quick') else ''}", "", f"Command: `{summary.get('command', '')}`", "", summary["headline_note"] + ".", ""]
    lines += [f"## Methods at {h} readings", "", "| method | mean error (deg) | SD | share < 3 deg | readings to 1 deg | to 3 deg | ms/iteration | ms/evaluation | runs |", "|---|---|---|---|---|---|---|---|---|"]
    for name, m in sorted(summary["methods"].items(), key=lambda kv: (kv[1]["mean_error_deg"] is None, kv[1]["mean_error_deg"])):
        lines.append(f"| {name} | {_cell(m['mean_error_deg'])} | {_cell(m['sd_error_deg'])} | {_cell(m['share_below_3deg'])} | {_cell(m['evaluations_to_1deg'])} | {_cell(m['evaluations_to_3deg'])} | {_cell(m['ms_per_iteration'])} | {_cell(m['ms_per_evaluation'])} | {m['runs']} |")
    for search, methods in summary["by_search"].items():
        budgets = sorted({int(b) for m in methods.values() for b in m["by_budget"]})
        lines += ["", f"## Mean error (deg) vs budget, {search} searches", "", "| method | " + " | ".join(map(str, budgets)) + " |", "|---|" + "---|" * len(budgets)]
        for name, m in sorted(methods.items()):
            lines.append(f"| {name} | " + " | ".join(_cell(m["by_budget"].get(str(b), {}).get("mean_error_deg")) for b in budgets) + " |")
    if summary["peer_wins"]:
        counts = _wins_table(lines, "## Where a peer is at or below best (per scenario, budget >= 10)", summary["peer_wins"])
        lines += ["", "Why:", ""]
        lines += [
            f"- `{peer}` ({n} scenario-budgets): {WHY_PEERS_WIN.get(peer, 'not analysed')}."
            for peer, n in sorted(counts.items(), key=lambda kv: -kv[1])
        ]
    if summary["robustness"]:
        lines += ["", "## Robustness (linear probe, phantoms, in-plane and 2-D)", "", "| condition | method | " + " | ".join(str(b) for b in summary["settings"]["budgets"]) + " |", "|---|---|" + "---|" * len(summary["settings"]["budgets"])]
        for cond, methods in summary["robustness"].items():
            for name, m in sorted(methods.items()):
                lines.append(f"| {cond} | {name} | " + " | ".join(_cell(m["by_budget"].get(str(b), {}).get("mean_error_deg")) for b in summary["settings"]["budgets"]) + " |")
    if summary.get("bodies"):
        lines += ["", "## Bodies (anny H0-H2, suprapubic, linear probe; mean error, deg)", ""]
        for search, methods in summary["bodies"].items():
            budgets = sorted({int(b) for m in methods.values() for b in m["by_budget"]})
            lines += ["", f"### {search} searches", "", "| method | " + " | ".join(map(str, budgets)) + " | runs |", "|---|" + "---|" * (len(budgets) + 1)]
            for name, m in sorted(methods.items(), key=lambda kv: kv[0] != "best"):
                lines.append(f"| {name} | " + " | ".join(_cell(m["by_budget"].get(str(b), {}).get("mean_error_deg")) for b in budgets) + f" | {m['runs']} |")
            below: dict[str, list[int]] = defaultdict(list)
            for name, b, _, _ in sorted(_at_or_below_best(_error_curves(methods)), key=lambda w: (w[0], w[1])):
                below[name].append(b)
            if below:
                lines += ["", "At or below best here: " + "; ".join(f"`{name}` at {', '.join(map(str, bs))}" for name, bs in below.items())
                          + " readings (per body, where and why: below)."]
            felt = summary.get("bodies_collision_normal_error_deg", {}).get(search)
            if felt:
                lines += ["", "What the probe can feel: the collision hull's facet on the nominal axis leans "
                          + ", ".join(f"{k.removeprefix('body-')} {v:.2f}" for k, v in sorted(felt.items()))
                          + " deg from the ray-cast ground truth (`Scene.collision_normal`): a force reading senses the skin "
                          "a rigid face rests on, not the mesh triangle the ground truth is taken from."]
    if summary.get("bodies_peer_wins"):
        counts = _wins_table(lines, "### Where a peer is at or below best on one body (per scenario, budget >= 10)", summary["bodies_peer_wins"])
        lines += ["", "In " + ", ".join(f"`{p}` {n}" for p, n in sorted(counts.items(), key=lambda kv: -kv[1]))
                  + f" scenario-budgets. Why: {WHY_PEERS_WIN_ON_BODIES}."]
    for key, where in (("ablation", "main-section scenarios"), ("ablation_bodies", "the bodies section's scenarios")):
        if not summary.get(key):
            continue
        lines += ["", f"## Ablation: best with one idea taken out (mean error, deg, {where})", ""]
        if key == "ablation":
            lines += [f"- `{name}`: {what}." for name, what in ABLATIONS.items()]
        for search, methods in summary[key].items():
            budgets = sorted({int(b) for m in methods.values() for b in m["by_budget"]})
            lines += ["", f"{search} searches:", "", "| variant | " + " | ".join(map(str, budgets)) + " |", "|---|" + "---|" * len(budgets)]
            for name, m in sorted(methods.items(), key=lambda kv: kv[0] != "best"):
                lines.append(f"| {name} | " + " | ".join(_cell(m["by_budget"].get(str(b), {}).get("mean_error_deg")) for b in budgets) + " |")
    t1 = summary.get("table1")
    if t1:
        lines += ["", f"## best on the Table I protocol ({summary['settings']['table1_budget']} readings per run)", "",
                  f"Mean {mean_sd_text(t1['mean_error_deg'], t1['sd_error_deg'], 4)} deg over {t1['runs']} runs; {100 * t1['share_below_3deg']:.1f} % below 3 deg; worst {t1['max_error_deg']} deg; at most {t1['max_evaluations']} readings.", "",
                  "| cell | mean error (deg) | runs |", "|---|---|---|"]
        lines += [f"| {k} | {v['mean_error_deg']} | {v['runs']} |" for k, v in t1["cells"].items()]
    if summary.get("overhead"):
        lines += ["", "## BO overhead per iteration (no force reading)", "", "| search | points | best's loop (ms) | BoTorch default (ms) | speedup |", "|---|---|---|---|---|"]
        lines += [f"| {o['dim']}-D | {o['points']} | {o['ours_ms']} | {o['botorch_default_ms']} | {o['speedup']}x |" for o in summary["overhead"]]
        lines += ["", f"`overhead_ratio_vs_botorch_default` = {summary['overhead_ratio_vs_botorch_default']} (BoTorch default ms / ours ms, 1-D, 50 points)."]
    lines += ["", "## Targets (issue 8)", "", "| target | holds | measured |", "|---|---|---|"]
    lines += [f"| {c['claim']} | {({True: 'yes', False: 'NO', None: 'not run'})[c['holds']]} | {c['measured']} |" for c in summary["must_show"]]
    lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    lines += ["", "## Protocol", "", protocol_doc.strip(), "", "## Peers", "", peers_doc.strip(), ""]
    return "\n".join(lines)
