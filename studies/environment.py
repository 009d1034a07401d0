r"""The computing environment a study's numbers come from.

Same seed gives the same run within one environment, not across them: the BO loop's fits are
floating-point sums whose last bits follow the vector instructions torch dispatches to (AVX2 or
AVX-512, by what the CPU has), the simulator's and the geometry's follow their libraries'
versions and builds, and an objective as flat as eq. 6 near its optimum turns a last-bit
difference into another pose.
Measured in session 36 on an AVX2 machine: ``python -m studies.priors --surfaces sphere rough``
under ``ATEN_CPU_CAPABILITY=default`` (torch's scalar kernels) against without it gave 23 of its
60 runs another final error (by up to 0.84 deg), with nothing else changed. Every study's
``summary.json`` therefore records :func:`environment`, and a results store records with each
run the environment of the worker process that computed it (each Ray node's own on a cluster), so
that runs reused from another machine, or computed on nodes unlike the driver's, are counted and
named (:func:`store_environment_note`). ``ATEN_CPU_CAPABILITY`` (``default``, ``avx2``,
``avx512``) makes torch dispatch as another CPU would; torch does not check it against the CPU,
so only a level this CPU has is safe (a higher one can stop the process on an illegal instruction).
"""

from __future__ import annotations

import importlib.metadata
import platform
from typing import Any, Sequence

import torch

#: Distributions whose versions can change a run's numbers: the BO stack, the simulator, the
#: geometry and imaging libraries and the benchmark's peers (absent ones are recorded as ``None``).
PACKAGES = (
    "torch",
    "botorch",
    "gpytorch",
    "linear_operator",
    "pybullet",
    "numpy",
    "scipy",
    "trimesh",
    "rtree",
    "opencv-python-headless",
    "pyamg",
    "anny",
    "scikit-optimize",
    "optuna",
)


def _cpu_model(cpuinfo: str = "/proc/cpuinfo") -> str:
    # /proc/cpuinfo names the model on Linux x86 (with its family and model numbers, since a name
    # like "AMD EPYC" covers several generations) and by implementer and part numbers on ARM;
    # platform.processor() is often empty there.
    fields: dict[str, str] = {}
    try:
        with open(cpuinfo, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if not line.strip():
                    if fields:
                        break  # the first processor's block is enough
                    continue
                name, _, value = line.partition(":")
                fields.setdefault(name.strip().lower(), value.strip())
    except OSError:
        pass
    if "model name" in fields:
        numbers = ", ".join(f"{k} {fields[k]}" for k in ("cpu family", "model") if k in fields)
        return f"{fields['model name']} ({numbers})" if numbers else fields["model name"]
    arm = ", ".join(f"{k} {fields[k]}" for k in ("cpu implementer", "cpu architecture", "cpu variant", "cpu part") if k in fields)
    if arm:
        return f"{platform.machine()} ({arm})"
    return platform.processor() or platform.machine()


def _version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def environment() -> dict[str, Any]:
    r"""What a run's numbers depend on besides its configuration and seed.

    Returns:
        ``python`` (version), ``machine`` (architecture), ``cpu`` (model name), ``cpu_capability``
        (the vector instruction set torch dispatches to, e.g. ``"AVX2"``, ``"AVX512"``) and
        ``packages`` (name -> installed version or ``None``, for :data:`PACKAGES`).
    """
    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpu": _cpu_model(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "packages": {name: _version(name) for name in PACKAGES},
    }


def environment_differences(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    r"""The entries in which two :func:`environment` records differ, as ``"name: a -> b"`` strings.

    Args:
        a: the earlier record.
        b: the later one.

    Returns:
        One string per differing entry (a package by its name), in :func:`environment`'s order;
        empty when the two are the same.
    """
    out = []
    for key in ("python", "machine", "cpu", "cpu_capability"):
        if a.get(key) != b.get(key):
            out.append(f"{key}: {a.get(key)} -> {b.get(key)}")
    pa, pb = a.get("packages") or {}, b.get("packages") or {}
    for name in sorted(set(pa) | set(pb), key=lambda n: (PACKAGES.index(n) if n in PACKAGES else len(PACKAGES), n)):
        if pa.get(name) != pb.get(name):
            out.append(f"{name}: {pa.get(name)} -> {pb.get(name)}")
    return out


def store_environment_note(
    others: Sequence[tuple[dict[str, Any], int]], now: dict[str, Any] | None = None, *, reused: bool = True
) -> str | None:
    r"""A one-line note when a study's runs come from another environment than this process's.

    Args:
        others: ``(environment record, runs)`` pairs of those runs, most runs first
            (:meth:`studies.store.ResultStore.other_environments`).
        now: the current environment (default: :func:`environment`).
        reused: the runs were reused from the store (``True``) or computed just now by workers
            unlike this process (a Ray cluster's other nodes).

    Returns:
        The note (the number of such runs and how the most common other environment differs
        from this one), or ``None`` when there are none.
    """
    now = environment() if now is None else now
    others = [(record, n) for record, n in others if n > 0 and environment_differences(record, now)]
    if not others:
        return None
    diffs = environment_differences(others[0][0], now)
    shown = "; ".join(diffs[:4]) + (f"; {len(diffs) - 4} more" if len(diffs) > 4 else "")
    where = "another environment" if len(others) == 1 else f"{len(others)} other environments, the most common"
    n = sum(n for _, n in others)
    if reused:
        return (
            f"note: {n} reused run(s) were computed in {where} ({shown}); "
            "a fresh run of the same configuration and seed can differ from them"
        )
    return (
        f"note: {n} run(s) were computed by workers in {where} ({shown}); "
        "the same configuration and seed run here can give other numbers"
    )


def _merged(pairs: Sequence[tuple[dict[str, Any], int]]) -> list[dict[str, Any]]:
    merged: list[list] = []  # one entry per environment (pareto's two calls of run_study share them)
    for record, n in pairs:
        entry = next((e for e in merged if e[0] == record), None)
        if entry is None:
            merged.append([record, n])
        else:
            entry[1] += n
    return [{"environment": record, "runs": n} for record, n in sorted(merged, key=lambda e: -e[1])]


def environment_summary(
    others: Sequence[tuple[dict[str, Any], int]] = (), computed_elsewhere: Sequence[tuple[dict[str, Any], int]] = ()
) -> dict[str, Any]:
    r"""The entries every study's ``summary.json`` carries about where its numbers come from.

    Args:
        others: the reused runs' other environments
            (:attr:`studies.runner.StudyStats.other_environments`).
        computed_elsewhere: the environments, other than this process's, of the workers that
            computed this call's runs (:attr:`studies.runner.StudyStats.computed_elsewhere`).

    Returns:
        ``{"environment": environment()}``, plus ``"reused_from_other_environments"`` and
        ``"computed_in_other_environments"`` (each a list of ``{"environment": record, "runs":
        n}``, most runs first) when ``others`` or ``computed_elsewhere`` has any.
    """
    out: dict[str, Any] = {"environment": environment()}
    for key, pairs in (("reused_from_other_environments", others), ("computed_in_other_environments", computed_elsewhere)):
        if merged := _merged(pairs):
            out[key] = merged
    return out
