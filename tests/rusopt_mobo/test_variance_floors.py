"""Tests of rusopt_mobo/variance_floors.py: a run's choices do not depend on the objective's units."""

import math

import gpytorch
import pytest
import torch
from botorch.acquisition.analytic import AnalyticAcquisitionFunction
from botorch.models import SingleTaskGP

from rusopt_mobo import SearchSpace, run_bo
from rusopt_mobo.variance_floors import (
    GPYTORCH_MIN_VARIANCE,
    outcome_variance_scale,
    scale_invariant_floors,
)

SPACE = SearchSpace("in-plane", (-15, 15))


def two_peaks(x_deg: torch.Tensor) -> float:
    """A local peak at -8 deg (0.6) and the global one at 9 deg (1.0)."""
    x = float(x_deg[0])
    return 0.6 * math.exp(-(((x + 8) / 3) ** 2)) + math.exp(-(((x - 9) / 2) ** 2))


@pytest.mark.parametrize("acquisition", ["logei", "ucb", "ei"])
def test_the_same_run_in_other_units_takes_the_same_readings(acquisition):
    def poses(scale):
        result = run_bo(lambda x: scale * two_peaks(x), SPACE, budget=10, acquisition=acquisition, recommend="posterior", seed=5)
        return torch.stack([e.x_deg for e in result.history]), result.x_deg

    base, best = poses(1.0)
    for scale in (1e-6, 1e-9, 1e3):
        # Before: at 1e-6 GPyTorch's 1e-10 variance floor covered the whole posterior and logei
        # stayed on the local peak at -8 deg.
        other, other_best = poses(scale)
        assert torch.allclose(other, base, atol=1e-6), scale
        assert torch.allclose(other_best, best, atol=1e-6), scale


def test_the_floors_are_scaled_inside_the_block_and_restored_after():
    X = torch.linspace(-15, 15, 6, dtype=torch.double).unsqueeze(-1)
    Y = 1e-6 * torch.sin(X / 4)
    from rusopt_mobo.models import paper_gp

    model = paper_gp(X, Y, SPACE.bounds_deg)
    scale = outcome_variance_scale(model)
    assert scale == pytest.approx(float(Y.std()) ** 2, rel=1e-6)
    method = AnalyticAcquisitionFunction._mean_and_sigma
    with scale_invariant_floors(model):
        assert gpytorch.settings.min_variance.value(torch.double) == pytest.approx(GPYTORCH_MIN_VARIANCE * scale)
        assert AnalyticAcquisitionFunction._mean_and_sigma is not method
    assert gpytorch.settings.min_variance.value(torch.double) == GPYTORCH_MIN_VARIANCE
    assert AnalyticAcquisitionFunction._mean_and_sigma is method
    with pytest.raises(RuntimeError), scale_invariant_floors(model):
        raise RuntimeError("restored on an error too")
    assert AnalyticAcquisitionFunction._mean_and_sigma is method


def test_a_model_without_standardisation_keeps_the_libraries_floors():
    X = torch.rand(4, 1, dtype=torch.double)
    model = SingleTaskGP(X, torch.rand(4, 1, dtype=torch.double) * 1e-6, outcome_transform=None)
    assert outcome_variance_scale(model) == 1.0 and outcome_variance_scale(None) == 1.0
