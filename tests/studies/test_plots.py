"""studies.plots: a 1-D run's figure, with the friction-circle panel when the run returns its centre; the maps' numbers."""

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


def test_the_maps_take_the_marginals_of_the_joint_posterior(monkeypatch) -> None:
    # The plots evaluate one point per batch (a 121 x 121 joint covariance took 3.8 GB); the
    # numbers must be the joint posterior's mean and diagonal, chunk boundaries included.
    from studies import plots

    space = SearchSpace("both", (-10.0, 10.0))
    result = run_bo(lambda x: -float(x.pow(2).sum()), space, budget=6, n_init=4, seed=0)
    grid = torch.cartesian_prod(torch.linspace(-10, 10, 9, dtype=torch.double), torch.linspace(-10, 10, 9, dtype=torch.double))
    monkeypatch.setattr(plots, "_POSTERIOR_CHUNK", 10)  # 81 points: 9 chunks, the last partial
    mean, sd = plots._marginal_posterior(result.model, grid)
    with torch.no_grad():
        joint = result.model.posterior(grid)
    assert mean.shape == sd.shape == (81,)
    torch.testing.assert_close(torch.from_numpy(mean), joint.mean.reshape(-1))
    torch.testing.assert_close(torch.from_numpy(sd), joint.variance.clamp_min(0).sqrt().reshape(-1))
    assert float(sd.max() - sd.min()) > 0.1  # the map is not flat: the comparison has teeth


def test_a_one_shot_acquisition_gets_its_maximiser_marked_not_a_curve(tmp_path) -> None:
    # A knowledge gradient cannot be evaluated on single candidates (it takes its fantasy points
    # too); the plot marks where it would read next instead of drawing the lower panel.
    from botorch.acquisition import qKnowledgeGradient

    from rusopt_mobo import register_acquisition, unregister_acquisition

    register_acquisition("plot_kg", lambda model, X, Y, bounds: qKnowledgeGradient(model, num_fantasies=4))
    try:
        space = SearchSpace("in-plane", (-10.0, 10.0))
        result = run_bo(lambda x: -float(x[0] - 2.0) ** 2, space, budget=5, n_init=3, recommend="posterior", seed=0)
        heights = {}
        for name in ("logei", "plot_kg"):
            path = tmp_path / f"{name}.png"
            plot_bo_run(result, 2.0, name, str(path), acquisition=(name, {}))
            heights[name] = mpimg.imread(path).shape[0]
        # The knowledge gradient's unseeded sampler draws its seed when built: the mark must not
        # move with the caller's generator.
        images = []
        for seed in (1, 2):
            torch.manual_seed(seed)
            path = tmp_path / f"kg_after_seed_{seed}.png"
            plot_bo_run(result, 2.0, "plot_kg", str(path), acquisition=("plot_kg", {}))
            images.append(mpimg.imread(path))
    finally:
        unregister_acquisition("plot_kg")
    assert heights["plot_kg"] < 0.8 * heights["logei"]  # one panel, not two
    assert (images[0] == images[1]).all()
