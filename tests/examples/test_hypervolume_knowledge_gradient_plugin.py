"""Tests of examples/hypervolume_knowledge_gradient_plugin.py: a multi-objective one-shot plug-in."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from botorch.models import ModelListGP

from rusopt_mobo import SearchSpace, fit_model, load_plugin, multi_output_gp, run_mobo, unregister_acquisition

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "hypervolume_knowledge_gradient_plugin.py"
BOUNDS = torch.tensor([[-15.0], [15.0]], dtype=torch.double)


@pytest.fixture
def example():
    module = load_plugin(str(EXAMPLE))
    yield module
    unregister_acquisition("qhvkg")
    sys.modules.pop(module.__name__, None)


def two_peaks(x_deg):
    a = x_deg / 15.0
    return torch.stack([-(a - 0.3).pow(2).sum(), -(a + 0.3).pow(2).sum()])


def test_model_list_has_the_same_posterior_and_leaves_the_model_alone(example):
    X = torch.linspace(-14, 14, 7, dtype=torch.double).unsqueeze(-1)
    Y = torch.stack([two_peaks(x) for x in X])
    model = fit_model(multi_output_gp(X, Y, BOUNDS))
    listed = example.as_model_list(model)
    assert isinstance(listed, ModelListGP) and not listed.training and not model.training
    Xt = torch.linspace(-15, 15, 11, dtype=torch.double).unsqueeze(-1)
    assert torch.allclose(listed.posterior(Xt).mean, model.posterior(Xt).mean, atol=1e-8)
    assert torch.allclose(listed.posterior(Xt).variance, model.posterior(Xt).variance, atol=1e-8)


@pytest.mark.slow  # one-shot qHVKG over a 2-objective run: 21 s (session 20, a slow spell)
def test_run_mobo_with_the_example_repeats_and_reads_new_points(example):
    torch.set_num_threads(1)
    space = SearchSpace("out-plane", (-15.0, 15.0))

    def run():
        return run_mobo(two_peaks, space, outcomes=["f1", "f2"], budget=7, acquisition="qhvkg",
                        ref_point=[-2.0, -2.0], seed=0)

    result = run()
    xs = result.train_X[:, 0]
    assert xs.shape == (7,) and bool(((xs >= -15.0) & (xs <= 15.0)).all())
    gaps = (xs.unsqueeze(0) - xs.unsqueeze(1)).abs() + torch.eye(7, dtype=xs.dtype) * 99
    assert float(gaps.min()) > 0.1  # each candidate is a new pose, not a fantasy point again
    assert torch.equal(run().train_X, result.train_X)  # same seed, same readings


@pytest.mark.slow  # the study's --quick path with two methods, about 30 s
def test_example_runs_through_studies_pareto(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "studies.pareto", "--out", str(tmp_path / "out"), "--quick",
         "--methods", "sobol", "--plugin", "examples/hypervolume_knowledge_gradient_plugin.py",
         "--acquisition", "qhvkg", "--executor", "serial", "--json"],
        cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)), capture_output=True, text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout)
    assert summary["failed_runs"] == []
    trace = summary["methods"]["qhvkg"]["hypervolume"]
    assert len(trace) == 12 and trace[-1] > trace[3]  # the BO iterations added to the Sobol front
