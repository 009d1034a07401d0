"""Tests of studies/scan_objective.py: one scan gives the force score, the image score and more."""

import torch

from studies.pareto_protocol import Settings, scene_config
from studies.scan_objective import open_scan_objective


def test_scan_at_the_normal_and_tilted_out_of_plane():
    with open_scan_objective(scene_config(Settings()), seed=0) as scan:
        at_normal, info = scan(torch.tensor([0.0], dtype=torch.double))
        tilted, _ = scan(torch.tensor([9.0], dtype=torch.double))
    assert set(at_normal) == {"force", "image", "axial_force_n", "contact_fraction"}
    assert at_normal["force"] > tilted["force"]  # the force objective peaks at the normal
    assert tilted["image"] > at_normal["image"]  # the image clears the bone shadow out of plane
    assert abs(at_normal["axial_force_n"] - 5.0) < 0.2  # pressed to f_d
    assert at_normal["contact_fraction"] == 1.0
    assert len(info["force_n"]) == 3 and "target_confidence" in info["image"]["scores"]


def test_a_point_outside_the_limits_or_not_finite_is_refused():
    import pytest

    from rusopt_mobo import InvalidSearchSpaceError

    with open_scan_objective(scene_config(Settings()), seed=0) as scan:
        for x in (40.0, float("nan"), float("inf")):  # 40 was measured; NaN raised LinAlgError
            with pytest.raises(InvalidSearchSpaceError, match=r"outside the search space's limits \[-15, 15\] deg"):
                scan(torch.tensor([x], dtype=torch.double))
