"""Accuracy of the normalisers on the paper's phantoms and on curved meshes (slow: tens of BO runs).

The protocols (scenes, seeds, budgets) are :mod:`studies.accuracy`'s, which
``python benchmarks/accuracy_cells.py`` prints as tables. Target: the paper's level, mean
<= 3.5 deg per cell.
"""

from __future__ import annotations

import numpy as np
import pytest

from studies.accuracy import (
    SEEDS,
    SHAPES,
    TARGET_DEG,
    cell_errors,
    curved_mesh,
    curved_mesh_errors,
    curved_mesh_scene,
    phantom_2d_errors,
    phantom_2d_scene,
    protocol_scene,
)


@pytest.mark.slow
@pytest.mark.parametrize("probe", ["linear", "convex"])
@pytest.mark.parametrize("rotation", ["in-plane", "out-plane"])
@pytest.mark.parametrize(
    "surface",
    [
        "planar",
        "tilted",
        pytest.param(
            "rough",
            marks=pytest.mark.xfail(
                strict=True,
                reason="eq. 6 literally: in a 1-D search the maximiser moves by f_perp/lambda rad, and the rough "
                "phantom's collision facet under the face (0.35-0.70 deg off the mean plane, the ground truth) leaves an "
                "unsearched force f_perp of up to 0.04 N: 0.03 N is 5.7 deg at lambda = 0.3 (README, 'The replica on the "
                "paper's protocol')",
            ),
        ),
    ],
)
def test_replica_reaches_the_papers_level(surface, rotation, probe):
    errors = cell_errors("paper", surface, rotation, probe)
    assert np.mean(errors) <= TARGET_DEG, errors


@pytest.mark.slow
@pytest.mark.parametrize("probe", ["linear", "convex"])
@pytest.mark.parametrize("surface", ["tilted", "rough"])
def test_default_method_in_2d_on_phantoms(surface, probe):
    errors = phantom_2d_errors(surface, probe)
    assert np.mean(errors) <= TARGET_DEG, errors


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["sphere", "cylinder"])
def test_default_method_in_2d_on_curved_meshes(shape):
    """A flat probe on a convex mesh: the force stays nearly axial while the face is misaligned,
    so this checks the centre-of-pressure term."""
    errors = curved_mesh_errors(shape)
    assert np.mean(errors) <= TARGET_DEG, errors


# The protocols themselves, fast: what each scene is, so a change to them shows here first.


def test_tilted_protocol_scene_tilts_the_searched_axis_only_within_ten_degrees():
    for rotation, axis in (("in-plane", 0), ("out-plane", 1)):
        tilts = [protocol_scene("tilted", rotation, s).tilt_deg for s in SEEDS]
        assert all(abs(t[axis]) <= 10.0 and t[1 - axis] == 0.0 for t in tilts), tilts
        assert len({t[axis] for t in tilts}) == len(SEEDS)  # a seeded angle per run
    assert protocol_scene("tilted", "in-plane", 3).tilt_deg == protocol_scene("tilted", "in-plane", 3).tilt_deg
    assert protocol_scene("rough", "in-plane", 2).seed == 2
    with pytest.raises(ValueError, match="unknown surface"):
        protocol_scene("mesh", "in-plane", 0)


def test_phantom_2d_scene_tilts_both_axes():
    tilts = [phantom_2d_scene("tilted", s).tilt_deg for s in SEEDS]
    assert all(max(abs(t[0]), abs(t[1])) <= 10.0 and t[0] != 0.0 and t[1] != 0.0 for t in tilts), tilts


@pytest.mark.parametrize("shape", SHAPES)
def test_curved_mesh_points_lie_on_the_surface_with_the_normal_three_to_nine_degrees_off(shape):
    mesh, radius = curved_mesh(shape)
    assert mesh.bounds[1][2] == pytest.approx(0.0, abs=1e-9)
    for s in SEEDS:
        scene = curved_mesh_scene(shape, s, mesh)
        point = np.asarray(scene.point_m)
        centre = np.array([0.0, point[1] if shape == "cylinder" else 0.0, -radius])
        assert np.linalg.norm(point - centre) == pytest.approx(radius, rel=1e-9)
        off_vertical = np.degrees(np.arccos(np.clip(scene.true_normal()[2], -1.0, 1.0)))
        assert 2.5 <= off_vertical <= 9.5, (s, off_vertical)  # 3-9 deg, to a facet's width
