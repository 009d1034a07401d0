r"""The computing environment a study's numbers come from.

Same seed gives the same run within one environment, not across them: the BO loop's fits are
floating-point sums whose last bits follow the vector instructions torch dispatches to (AVX2 or
AVX-512, by what the CPU has), the simulator's and the geometry's follow their libraries'
versions and builds, and an objective as flat as eq. 6 near its optimum turns a last-bit difference into another pose.
Measured in session 36 on an AVX2 machine: ``python -m studies.priors --surfaces sphere rough``
under ``ATEN_CPU_CAPABILITY=default`` (torch's scalar kernels) against without it gave 23 of its
60 runs another final error (by up to 0.84 deg), with nothing else changed. Every study's
``summary.json`` therefore records :func:`environment`, and a results store records the one it
was created in, so that a run reused from another machine is named as such
(:func:`store_environment_note`). ``ATEN_CPU_CAPABILITY`` (``default``, ``avx2``, ``avx512``)
makes torch dispatch as another CPU would, at most up to what this one has.
"""

from __future__ import annotations

import importlib.metadata
import platform
from typing import Any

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


def _cpu_model() -> str:
    # /proc/cpuinfo names the model on Linux (with its family and model numbers, since a name like
    # "AMD EPYC" covers several generations); platform.processor() is often empty there.
    fields: dict[str, str] = {}
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if not line.strip():
                    break  # the first processor's block is enough
                name, _, value = line.partition(":")
                fields.setdefault(name.strip().lower(), value.strip())
    except OSError:
        pass
    if "model name" in fields:
        numbers = ", ".join(f"{k} {fields[k]}" for k in ("cpu family", "model") if k in fields)
        return f"{fields['model name']} ({numbers})" if numbers else fields["model name"]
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


def store_environment_note(created_in: dict[str, Any] | None, reused: int, now: dict[str, Any] | None = None) -> str | None:
    r"""A one-line note when a study reuses runs from a store created in another environment.

    Args:
        created_in: the store's :attr:`~studies.store.ResultStore.created_environment` (``None``
            for a store written before stores recorded it: nothing to compare).
        reused: how many runs the study took from the store.
        now: the current environment (default: :func:`environment`).

    Returns:
        The note, or ``None`` when nothing was reused, the store predates the record, or the
        environments are the same.
    """
    if not reused or created_in is None:
        return None
    diffs = environment_differences(created_in, environment() if now is None else now)
    if not diffs:
        return None
    shown = "; ".join(diffs[:4]) + (f"; {len(diffs) - 4} more" if len(diffs) > 4 else "")
    return (
        f"note: {reused} reused run(s) come from a results store created in another environment ({shown}); "
        "a fresh run of the same configuration and seed can differ from them"
    )


def environment_summary(store_environment: dict[str, Any] | None = None) -> dict[str, Any]:
    r"""The entries every study's ``summary.json`` carries about where its numbers come from.

    Args:
        store_environment: the environment of the results store whose runs the study reused,
            when it differs from this one (:attr:`studies.runner.StudyStats.store_environment`).

    Returns:
        ``{"environment": environment()}``, plus ``"store_environment"`` when given. On a Ray
        cluster the record is the driver's: the nodes' own are not collected.
    """
    out: dict[str, Any] = {"environment": environment()}
    if store_environment is not None:
        out["store_environment"] = store_environment
    return out
