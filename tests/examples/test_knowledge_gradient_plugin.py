"""Tests of examples/knowledge_gradient_plugin.py: the one-shot example plug-in, run as documented."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from botorch.acquisition import qKnowledgeGradient

from rusopt_mobo import SearchSpace, build_acquisition, load_plugin, run_bo, unregister_acquisition

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "knowledge_gradient_plugin.py"


@pytest.fixture
def qkg():
    module = load_plugin(str(EXAMPLE))
    yield "qkg"
    unregister_acquisition("qkg")
    sys.modules.pop(module.__name__, None)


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
                             num_fantasies=4)
    assert isinstance(acqf, qKnowledgeGradient) and acqf.num_fantasies == 4
