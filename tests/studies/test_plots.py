"""studies.plots: a 1-D run's figure, with the friction-circle panel when the run returns its centre."""

from __future__ import annotations

import matplotlib.image as mpimg
import torch

from rusopt_mobo import FORCE_NORMAL_KEY, SearchSpace, run_bo
from studies.plots import plot_bo_run


def _objective(x_deg: torch.Tensor):
    d = float(x_deg[0]) - 2.0  # normal at 2 deg, friction lean 2.86 deg towards the tilt
    lean = 2.86 if d >= 0 else -2.86
    return -d * d, {FORCE_NORMAL_KEY: [2.0 + lean, 0.1 * d]}


def test_friction_circle_run_gets_the_circle_panel(tmp_path) -> None:
    space = SearchSpace("in-plane", (-10.0, 10.0))
    widths = {}
    for rule in ("friction-circle", "posterior"):
        result = run_bo(_objective, space, budget=6, n_init=3, initial_design="sobol", recommend=rule, seed=0)
        path = tmp_path / f"{rule}.png"
        plot_bo_run(result, 2.0, rule, str(path), acquisition=("logei", {}))
        widths[rule] = mpimg.imread(path).shape[1]
    assert widths["friction-circle"] > 1.5 * widths["posterior"]
