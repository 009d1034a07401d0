"""PNG figures of the benchmark: angular error vs budget per method, BO overhead vs points."""

from __future__ import annotations

from typing import Any, Iterable

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import ticker  # noqa: E402


def _plain_log_axis(ax: Any) -> None:
    """Log y axis labelled 0.2, 0.3, 0.5, 1, 2 ... instead of matplotlib's ``6 x 10^0``."""
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(ticker.LogLocator(base=10.0, subs=(1.0, 2.0, 3.0, 5.0)))
    ax.yaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(ticker.NullFormatter())


_STYLE = {"best": {"color": "k", "lw": 2.4, "marker": "o"}, "paper": {"color": "C3", "marker": "s"}}
# The other methods' colours: matplotlib's cycle without the paper's red.
_PALETTE = tuple(f"C{i}" for i in range(10) if i != 3)


def method_colours(names: Iterable[str]) -> dict[str, str]:
    """A colour per method that does not depend on which methods a run has.

    The colours follow the registry order of the benchmark's peers and then of best's ablation
    variants, so a ``--peers`` subset keeps every method's colour. Names outside both come after,
    sorted. ``best`` and ``paper`` have their own style (:data:`_STYLE`) and are not in the map.
    """
    from studies.methods import ABLATIONS
    from studies.peers import PEERS

    known = [n for n in (*PEERS, *ABLATIONS) if n not in _STYLE]
    others = sorted(set(names) - set(known) - set(_STYLE))
    return {name: _PALETTE[i % len(_PALETTE)] for i, name in enumerate([*known, *others])}


def error_panels(summary: dict[str, Any]) -> list[tuple[str, str, dict[str, Any]]]:
    """The ``(section, search, methods)`` panels of :func:`plot_error_vs_budget`, in drawing order.

    The main section's searches, then the bodies section's (``summary["bodies"]``): only the
    sections the run has (``--sections bodies`` alone has no main section).
    """
    panels = [("main section", search, methods) for search, methods in summary.get("by_search", {}).items() if methods]
    panels += [("bodies H0-H2", search, methods) for search, methods in (summary.get("bodies") or {}).items() if methods]
    return panels


def plot_error_vs_budget(summary: dict[str, Any], path: str) -> bool:
    """Mean angular error vs readings per method, one panel per section and search, log scale.

    One row per section with runs (main, bodies), one column per search (1-D, 2-D).

    Returns:
        Whether a figure was written: ``False`` (no file) when the run has neither section.
    """
    panels = error_panels(summary)
    if not panels:
        return False
    rows: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    for section, search, methods in panels:
        rows.setdefault(section, []).append((search, methods))
    cols = max(len(r) for r in rows.values())
    height_in = 0.6 + 4.0 * len(rows)  # 0.6 in for the title and the legend below the panels
    fig, axes = plt.subplots(len(rows), cols, figsize=(6.2 * cols, height_in), dpi=120, squeeze=False)
    colour = method_colours(name for _, _, methods in panels for name in methods)
    for ax_row, (section, searches) in zip(axes, rows.items()):
        for ax in ax_row[len(searches):]:
            ax.set_visible(False)
        for ax, (search, methods) in zip(ax_row, searches):
            for name, m in sorted(methods.items(), key=lambda kv: kv[0] != "best"):
                bs = sorted(int(b) for b in m["by_budget"])
                mean = np.array([m["by_budget"][str(b)]["mean_error_deg"] for b in bs])
                style = _STYLE.get(name, {"color": colour.get(name), "marker": ".", "lw": 1.2})
                ax.plot(bs, np.maximum(mean, 1e-2), label=name, **style)
            ax.axhline(3.0, color="grey", ls=":", lw=1)
            ax.axhline(1.0, color="grey", ls="--", lw=0.8)
            _plain_log_axis(ax)
            ax.set_xlabel("force readings (budget)")
            ax.set_ylabel("mean angular error (deg)")
            runs = max((m["runs"] for m in methods.values()), default=0)
            ax.set_title(f"{search} searches, {section}, limits ±15 deg ({runs} runs a method)", fontsize=10)
            ax.grid(alpha=0.3, which="both")
    # One legend below the panels, where it covers no curve (every method, from every panel).
    legend: dict[str, Any] = {}
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    fig.legend(list(legend.values()), list(legend), loc="lower center", ncol=min(len(legend), 9) or 1, fontsize=8, frameon=False)
    fig.suptitle("studies.benchmark: error of the returned pose vs budget" + (" (--quick)" if summary.get("quick") else ""), fontsize=11)
    fig.tight_layout(rect=(0.0, 0.35 / height_in, 1.0, 1.0))
    fig.savefig(path)
    plt.close(fig)
    return True


def plot_overhead(rows: list[dict[str, Any]], path: str) -> None:
    """BO overhead per iteration (ms, no reading) vs training points: best's loop vs BoTorch's default."""
    fig, ax = plt.subplots(figsize=(6.2, 4.4), dpi=120)
    for dim, ls in ((1, "-"), (2, "--")):
        rs = sorted((r for r in rows if r["dim"] == dim), key=lambda r: r["points"])
        if not rs:
            continue
        n = [r["points"] for r in rs]
        ax.plot(n, [r["ours_ms"] for r in rs], "ko" + ls, label=f"best's loop, {dim}-D")
        ax.plot(n, [r["botorch_default_ms"] for r in rs], "s" + ls, color="C0", label=f"BoTorch default loop, {dim}-D")
    ax.axhline(30.0, color="grey", ls=":", lw=1, label="target 30 ms")
    _plain_log_axis(ax)
    ax.set_xlabel("training points")
    ax.set_ylabel("overhead per iteration (ms), median")
    ax.set_title("fit + acquisition per iteration, same data, same run", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
