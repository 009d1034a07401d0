"""Tests of examples/knowledge_gradient_plugin.py: the one-shot example plug-in, run as documented."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from botorch.acquisition import qKnowledgeGradient

from rusopt_mobo import (
    PluginError,
    SearchSpace,
    build_acquisition,
    fit_model,
    load_plugin,
    paper_gp,
    run_bo,
    unregister_acquisition,
)

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "knowledge_gradient_plugin.py"


@pytest.fixture
def qkg():
    module = load_plugin(str(EXAMPLE))
    yield "qkg"
    unregister_acquisition("qkg")
    sys.modules.pop(module.__name__, None)


@pytest.mark.slow  # a subprocess BO run with one-shot qKG: 16 s (session 20, a slow spell)
def test_example_runs_through_studies_normalize():
    # The command of the example's docstring, on a tilted phantom so that 0 deg is not the answer.
    proc = subprocess.run(
        [sys.executable, "-m", "studies.normalize", "--plugin", "examples/knowledge_gradient_plugin.py",
         "--acquisition", "qkg", "--surface", "tilted", "--tilt-deg", "6", "0",
         "--rotation", "in-plane", "--budget", "8", "--json"],
        cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)), capture_output=True, text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    record = json.loads(proc.stdout)
    assert record["method_config"]["acquisition"] == "qkg"
    assert record["evaluations"] == 8 and record["failed_evaluations"] == 0
    assert record["angular_error_deg"] < 1.5  # 6 deg off vertical; a sanity bound


def test_example_options_reach_botorch(qkg):
    space = SearchSpace("both", (-15.0, 15.0))
    result = run_bo(lambda x: float(-(x**2).sum() / 50), space, budget=6, acquisition=qkg, seed=1)
    acqf = build_acquisition(qkg, result.model, result.train_X, result.train_Y, space.bounds_deg,
                             num_fantasies=np.int64(4))  # a numpy integer, as from a config array
    assert isinstance(acqf, qKnowledgeGradient) and acqf.num_fantasies == 4
    assert type(acqf.num_fantasies) is int


@pytest.mark.parametrize("bad", [1, 0, 2.5, True, "8"])
def test_a_fantasy_count_botorch_cannot_start_from_is_refused_when_built(qkg, bad):
    # With 1 fantasy BoTorch's one-shot starts have no fantasy point to draw: the maximisation,
    # after the run's first readings, failed ("cannot sample n_sample <= 0 samples").
    space = SearchSpace("in-plane", (-15.0, 15.0))
    X = torch.tensor([[-5.0], [0.0], [5.0]], dtype=torch.double)
    model = fit_model(paper_gp(X, -(X**2) / 50, space.bounds_deg))
    with pytest.raises(PluginError, match=rf"qkg: num_fantasies must be an integer >= 2, got {re.escape(repr(bad))}"):
        build_acquisition(qkg, model, X, -(X**2) / 50, space.bounds_deg, num_fantasies=bad)
