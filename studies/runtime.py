"""Process-wide runtime settings for the studies' command-line tools and workers."""

from __future__ import annotations

import importlib.util

import torch


def configure_torch(threads: int = 1) -> None:
    """One intra-op thread: the GPs here are tiny (tens of points), and torch's thread pool costs
    more than it saves on them (fits ran 10-15x slower with the default pool on a busy 2-core
    machine); parallelism comes from running studies' runs in separate processes instead."""
    torch.set_num_threads(threads)


def bodies_unavailable() -> str | None:
    """Why the anny body scenes cannot be built here (the ``bodies`` extra), or ``None`` if they can."""
    if importlib.util.find_spec("sim.bodies") is None:
        return "sim.bodies is not part of this installation"
    if importlib.util.find_spec("anny") is None:
        return "anny is not installed"
    return None
