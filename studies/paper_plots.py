"""PNG figures of the reproduced paper: error vs limits, the body box plot, convergence curves."""

from __future__ import annotations

import warnings
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from studies.paper_protocol import BODIES, ROTATIONS, SURFACES, CellRuns  # noqa: E402
from studies.sample_stats import sd_or_zero  # noqa: E402
from studies.store import StoredRun  # noqa: E402

_COLOURS = {"out-plane": "C0", "in-plane": "C1"}


def plot_error_vs_limits(summary: dict[str, Any], path: str) -> None:
    """Table I: our mean ± SD per limit, per surface and rotation, with the paper's points."""
    cells = summary["tables"]["table1"]["cells"]
    limits = []
    for c in cells:
        if c["limits_deg"] not in limits:
            limits.append(c["limits_deg"])
    fig, axes = plt.subplots(1, len(SURFACES), figsize=(13.0, 4.0), dpi=120, sharey=True)
    x = np.arange(len(limits))
    for ax, surface in zip(axes, SURFACES):
        for k, rotation in enumerate(ROTATIONS):
            row = {tuple(c["limits_deg"]): c for c in cells if c["surface"] == surface and c["rotation"] == rotation}
            shift = (k - 0.5) * 0.18
            paper = [row[tuple(lim)]["paper"] for lim in limits]
            ax.errorbar(x + shift, [p["mean"] for p in paper], yerr=[p["sd"] for p in paper], fmt="o", mfc="none",
                        color=_COLOURS[rotation], alpha=0.6, capsize=2, label=f"paper, {rotation}")
            ours = [row[tuple(lim)]["ours"] for lim in limits]
            have = [i for i, o in enumerate(ours) if o["mean"] is not None]
            if have:
                ax.errorbar(x[have] + shift, [ours[i]["mean"] for i in have], yerr=[sd_or_zero(ours[i]["sd"]) for i in have], fmt="s-",
                            color=_COLOURS[rotation], capsize=2, label=f"ours, {rotation}")
        ax.axhline(3.0, color="grey", ls=":", lw=1)
        ax.set_xticks(x, [f"[{lo:g},{hi:g}]" for lo, hi in limits], rotation=35, fontsize=8)
        ax.set_title(f"{surface} phantom, linear probe", fontsize=10)
        ax.set_xlabel("search limits (deg)")
    axes[0].set_ylabel("angular error (deg), mean ± SD")
    axes[0].legend(fontsize=7, loc="upper left")
    fig.suptitle("Table I: replica vs paper" + (" (--quick: subset of cells)" if summary["quick"] else ""), fontsize=11)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_bodies_box(grouped: list[tuple[CellRuns, list[StoredRun]]], paper: dict[str, Any], path: str) -> None:
    """The paper's body figure: box plots of the error per body and rotation."""
    fig, ax = plt.subplots(figsize=(7.0, 4.0), dpi=120)
    data, positions, colours, labels = [], [], [], []
    for b, body in enumerate(BODIES):
        for k, rotation in enumerate(ROTATIONS):
            errs = [r.result["angular_error_deg"] for cr, rows in grouped if cr.cell.table == "bodies" and cr.cell.surface == body
                    and cr.cell.rotation == rotation for r in rows if r.status == "ok"]
            data.append(errs if errs else [np.nan])
            positions.append(3 * b + k)
            colours.append(_COLOURS[rotation])
            labels.append(f"{body}\n{rotation}\n(n={len(errs)})")
    bp = ax.boxplot(data, positions=positions, widths=0.7, patch_artist=True, showmeans=True)
    for patch, colour in zip(bp["boxes"], colours):
        patch.set_facecolor(colour)
        patch.set_alpha(0.4)
    mean, sd = paper["overall"]
    ax.axhspan(mean - sd, mean + sd, color="C2", alpha=0.12, label=f"paper: {mean}±{sd} deg (all 60 runs)")
    ax.axhline(mean, color="C2", lw=1)
    ax.axhline(3.0, color="grey", ls=":", lw=1, label="3 deg")
    ax.set_xticks(positions, labels, fontsize=7)
    ax.set_ylabel("angular error (deg)")
    ax.set_title("Human bodies, suprapubic region, linear probe, [-15, 15]", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def error_curve(recommendations: list[dict[str, Any]], budget: int) -> np.ndarray:
    """The recommended pose's error after each number of readings 1..budget (NaN before the first fit)."""
    curve = np.full(budget, np.nan)
    for rec in recommendations:
        n = int(rec["evaluations"])
        if 1 <= n <= budget:
            curve[n - 1:] = rec["angular_error_deg"]
    return curve


def plot_convergence(grouped: list[tuple[CellRuns, list[StoredRun]]], budget: int, path: str) -> None:
    """Table III: the recommended pose's error vs readings, mean over runs, one curve per lambda."""
    fig, ax = plt.subplots(figsize=(7.0, 4.0), dpi=120)
    by_lambda: dict[float, list[np.ndarray]] = {}
    for cr, rows in grouped:
        if cr.cell.table != "table3":
            continue
        for r in rows:
            if r.status == "ok":
                by_lambda.setdefault(cr.cell.lam, []).append(error_curve(r.result["recommendations"], budget))
    n = np.arange(1, budget + 1)
    for k, (lam, curves) in enumerate(sorted(by_lambda.items())):
        c = np.vstack(curves)
        with warnings.catch_warnings():
            # Before a run's first fit its curve is NaN: all-NaN columns are expected there.
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(c, axis=0)
            q25, q75 = np.nanpercentile(c, 25, axis=0), np.nanpercentile(c, 75, axis=0)
        ax.plot(n, mean, color=f"C{k}", label=f"lambda = {lam:g} (mean of {len(curves)} runs)")
        ax.fill_between(n, q25, q75, color=f"C{k}", alpha=0.12)
    ax.axhline(3.0, color="grey", ls=":", lw=1)
    ax.set_xlabel("force readings")
    ax.set_ylabel("error of the recommended pose (deg)")
    ax.set_title("Convergence, Table III protocol (band: interquartile range)", fontsize=10)
    ax.set_yscale("log")
    if ax.get_legend_handles_labels()[0]:  # no curves when the protocol ran no Table III cell
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
