"""The friction circle: force normals on a circle around the true normal, its fitted centre."""

from __future__ import annotations

import csv
import math
import os

import pytest
import torch

from rusopt_mobo import (
    FORCE_NORMAL_KEY,
    Evaluation,
    InvalidArgumentError,
    SearchSpace,
    fit_friction_circle,
    friction_circle_recommendation,
    run_bo,
)
from rusopt_mobo import PRESSURE_CENTRE_KEY
from rusopt_mobo.friction_circle import force_normals_of, pressure_centres_of


def _on_circle(centre, radius: float, directions_deg, noise: float = 0.0, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    a = torch.tensor(directions_deg, dtype=torch.double).deg2rad()
    p = torch.tensor(centre, dtype=torch.double) + radius * torch.stack([a.cos(), a.sin()], dim=-1)
    return p + noise * torch.randn(p.shape, generator=g, dtype=torch.double)


def test_recovers_the_centre_of_noisy_points_all_round() -> None:
    p = _on_circle([1.5, -2.0], 2.86, torch.linspace(0, 330, 12).tolist(), noise=0.05)
    c = fit_friction_circle(p).centre
    assert torch.allclose(c, torch.tensor([1.5, -2.0], dtype=torch.double), atol=0.1)  # 3 SD of 12 points


def test_two_clusters_either_side_give_their_midpoint() -> None:
    # The linear probe on a flat phantom: the force leans atan(mu) to the side of the tilt.
    p = _on_circle([-3.0, 0.0], 2.86, [0.0] * 5 + [180.0] * 5, noise=0.05, seed=1)
    assert abs(float(fit_friction_circle(p).centre[0]) + 3.0) < 0.05
    # Unbalanced counts move it by a fraction of the radius only (the radius penalty's pull).
    p = _on_circle([-3.0, 0.0], 2.86, [0.0] * 9 + [180.0] * 3, noise=0.0)
    assert abs(float(fit_friction_circle(p).centre[0]) + 3.0) < 0.15


def test_a_cluster_is_its_own_centre_when_the_other_axis_is_pinned() -> None:
    # Every reading leant across the searched axis (+y): the in-plane coordinate is the cluster's.
    p = _on_circle([0.7, 0.0], 2.7, [90.0] * 8, noise=0.1, seed=2)
    c = fit_friction_circle(p, pinned={1: 0.0}).centre
    assert abs(float(c[0]) - 0.7) < 0.1 and float(c[1]) == 0.0
    # Without the penalty a cluster fits circles of any radius: the answer is arbitrary.
    loose = fit_friction_circle(p, pinned={1: 0.0}, radius_penalty=0.0).centre
    assert abs(float(loose[0]) - 0.7) > abs(float(c[0]) - 0.7)


def test_arc_on_one_side_is_pulled_less_than_the_radius() -> None:
    p = _on_circle([2.0, 1.0], 2.86, torch.linspace(-60, 60, 9).tolist(), noise=0.02)
    err = float((fit_friction_circle(p).centre - torch.tensor([2.0, 1.0], dtype=torch.double)).norm())
    assert err < 0.5 * 2.86


def test_curvature_term_recovers_the_normal_of_a_rolling_contact() -> None:
    # A flat face rolling on a sphere of radius 150 mm: it bears R * (theta - c) off the tip, the
    # normal there is the face's own, so each force normal is the pose itself (plus friction).
    g = torch.Generator().manual_seed(3)
    c = torch.tensor([2.0, -4.0], dtype=torch.double)
    poses = c + 4.0 * torch.randn(12, 2, generator=g, dtype=torch.double)
    k_deg_per_mm = 180.0 / torch.pi / 150.0
    offsets = (poses - c) / k_deg_per_mm
    a = torch.rand(12, generator=g, dtype=torch.double) * 2 * torch.pi
    points = poses + 0.3 * torch.stack([a.cos(), a.sin()], dim=-1)
    circle = fit_friction_circle(points, offsets)
    assert float((circle.centre - c).norm()) < 0.3
    assert torch.allclose(circle.curvature, k_deg_per_mm * torch.eye(2, dtype=torch.double), atol=0.05)
    assert circle.corrected(points, offsets).sub(c).norm(dim=-1).sub(0.3).abs().max() < 0.3
    # Taken as flat, the same readings put the centre wherever the poses were.
    assert float((fit_friction_circle(points).centre - c).norm()) > 1.0


def test_flat_centres_of_pressure_are_not_read_as_curvature() -> None:
    # The linear probe on a flat phantom: the face bears on the edge down-tilt (+-20 mm) and the
    # force leans 2.86 deg the same way; the ridge keeps the centre at the midpoint.
    points = _on_circle([-3.0, 0.0], 2.86, [0.0] * 5 + [180.0] * 4, noise=0.05, seed=4)
    offsets = torch.tensor([[-20.0, 0.0]] * 5 + [[20.0, 0.0]] * 4, dtype=torch.double)
    assert abs(float(fit_friction_circle(points, offsets).centre[0]) + 3.0) < 0.15


def test_an_axis_where_the_face_bears_at_one_place_carries_no_curvature() -> None:
    # Recorded: best's 40 readings under a misleading prior on a 150 mm sphere (studies.priors,
    # seed 0), bunched 9 deg off the normal, all bearing at the array's end (SD 0.4 mm; across
    # the face 1.9 mm, also under the 2 mm threshold). There ``K s`` is a constant: fitted
    # anyway, the curvature shifted the centre 7 deg past every reading; held at 0, the centre
    # stays among them.
    path = os.path.join(os.path.dirname(__file__), "data", "sphere_bunched_readings.csv")
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    points = torch.tensor([[float(r["force_normal_in_plane_deg"]), float(r["force_normal_out_plane_deg"])] for r in rows], dtype=torch.double)
    offsets = torch.tensor([[float(r["cop_x_mm"]), float(r["cop_y_mm"])] for r in rows], dtype=torch.double)
    assert float(offsets[:, 0].std()) < 0.5
    mean = points.mean(dim=0)
    held = fit_friction_circle(points, offsets)
    assert torch.all(held.curvature == 0.0)
    assert float((held.centre - mean).norm()) < 1.5
    free = fit_friction_circle(points, offsets, min_offset_spread_mm=0.0)
    assert float((free.centre - mean).norm()) > 5.0


def test_a_spread_axis_keeps_its_curvature_beside_a_bunched_one() -> None:
    g = torch.Generator().manual_seed(5)
    n = 30
    across = 3.0 * torch.randn(n, generator=g, dtype=torch.double)
    offsets = torch.stack([19.0 + 0.3 * torch.randn(n, generator=g, dtype=torch.double), across], dim=-1)
    a = torch.rand(n, generator=g, dtype=torch.double) * 2 * torch.pi
    bearing = torch.stack([torch.full((n,), -4.0, dtype=torch.double), -5.0 + 0.38 * across], dim=-1)
    points = bearing + 2.5 * torch.stack([a.cos(), a.sin()], dim=-1)
    circle = fit_friction_circle(points, offsets)
    assert torch.all(circle.curvature[:, 0] == 0.0)
    assert abs(float(circle.curvature[1, 1]) - 0.38) < 0.1
    assert float((circle.centre - torch.tensor([-4.0, -5.0], dtype=torch.double)).norm()) < 0.5


@pytest.mark.parametrize(
    "points, kwargs, match",
    [
        (torch.zeros(3, 3), {}, "n x 2"),
        (torch.tensor([[0.0, float("nan")]]), {}, "finite"),
        (torch.zeros(2, 2), {"radius_penalty": -1.0}, "radius_penalty"),
        (torch.zeros(2, 2), {"pinned": {2: 0.0}}, "pinned"),
        (torch.zeros(2, 2), {"pinned": {1: float("nan")}}, "pinned values must be finite"),
        (torch.zeros(2, 2), {"offsets_mm": torch.zeros(3, 2)}, "offsets_mm"),
        (torch.zeros(2, 2), {"curvature_penalty": float("inf")}, "curvature_penalty"),
        (torch.zeros(2, 2), {"min_offset_spread_mm": -1.0}, "min_offset_spread_mm"),
    ],
)
def test_bad_input_is_refused(points, kwargs, match) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        fit_friction_circle(points, **kwargs).centre


def _evaluation(i: int, info) -> Evaluation:
    return Evaluation(index=i, x_deg=torch.zeros(1, dtype=torch.double), value=0.0, info=info)


def test_force_normals_need_two_finite_angles_per_successful_reading() -> None:
    ok = _evaluation(0, {FORCE_NORMAL_KEY: [1.0, 2.0]})
    assert force_normals_of([ok]).tolist() == [[1.0, 2.0]]
    with pytest.raises(InvalidArgumentError, match="no 'force_normal_deg'"):
        force_normals_of([ok, _evaluation(1, {})])
    with pytest.raises(InvalidArgumentError, match="need two finite values"):
        force_normals_of([_evaluation(1, {FORCE_NORMAL_KEY: [1.0]})])
    with pytest.raises(InvalidArgumentError, match="no successful evaluation"):
        force_normals_of([])
    # Centres of pressure are optional, but for every reading or none.
    assert pressure_centres_of([ok]) is None
    both = _evaluation(1, {FORCE_NORMAL_KEY: [1.0, 2.0], PRESSURE_CENTRE_KEY: [3.0, 4.0]})
    assert pressure_centres_of([both]).tolist() == [[3.0, 4.0]]
    with pytest.raises(InvalidArgumentError, match="every reading or none"):
        pressure_centres_of([both, ok])


def test_recommendation_pins_the_unsearched_angle_and_clips_to_the_bounds() -> None:
    space = SearchSpace("out-plane", (-5.0, 5.0))
    # Centre (in, out) = (4, 3): the out-plane coordinate is returned, the in-plane one pinned at 0.
    hist = [_evaluation(i, {FORCE_NORMAL_KEY: p.tolist()}) for i, p in enumerate(_on_circle([0.0, 3.0], 2.0, [0, 90, 180, 270]))]
    x = friction_circle_recommendation(hist, space)
    assert x.shape == (1,) and abs(float(x[0]) - 3.0) < 0.2
    far = [_evaluation(i, {FORCE_NORMAL_KEY: [0.0, 9.0 + 0.1 * i]}) for i in range(3)]
    assert float(friction_circle_recommendation(far, space)[0]) == 5.0


class _FrictionalContact:
    """A toy contact: the force normal is the true normal plus atan(mu) towards the tilt."""

    def __init__(self, normal_deg, mu: float, seed: int) -> None:
        self.normal = torch.tensor(normal_deg, dtype=torch.double)
        self.lean = math.degrees(math.atan(mu))
        self.g = torch.Generator().manual_seed(seed)

    def __call__(self, x_deg: torch.Tensor):
        d = x_deg - self.normal
        lean = self.lean * d / d.norm().clamp_min(1e-9)
        value = -float(d.square().sum())  # peaks at the normal
        noise = 0.05 * torch.randn(2, generator=self.g, dtype=torch.double)
        return value, {FORCE_NORMAL_KEY: (self.normal + lean + noise).tolist()}


def test_run_bo_returns_the_circle_s_centre_not_the_lean() -> None:
    space = SearchSpace("both", (-10.0, 10.0))
    objective = _FrictionalContact([3.0, -2.0], 0.05, seed=0)
    result = run_bo(objective, space, budget=10, n_init=5, initial_design="sobol", acquisition="logei", recommend="friction-circle", seed=0)
    err = float((result.x_deg - objective.normal).norm())
    lean_only = min(float((torch.tensor(e.info[FORCE_NORMAL_KEY]) - objective.normal).norm()) for e in result.history)
    assert err < 0.15 < lean_only  # each reading alone is off by about atan(mu) = 2.86 deg


def test_run_bo_fails_at_the_first_reading_without_force_normals() -> None:
    calls = []

    def objective(x):
        calls.append(x)
        return 0.0, {}

    with pytest.raises(InvalidArgumentError, match="force_normal_deg"):
        run_bo(objective, SearchSpace("in-plane", (-5.0, 5.0)), budget=6, recommend="friction-circle", seed=0)
    assert len(calls) == 1


def test_curvature_need_not_be_symmetric() -> None:
    # Out-plane angles turn the axis towards -y: a surface curved along a diagonal maps the
    # centre of pressure to angles through an antisymmetric off-diagonal.
    g = torch.Generator().manual_seed(5)
    c = torch.tensor([-1.0, 3.0], dtype=torch.double)
    K = torch.tensor([[0.1, 0.25], [-0.25, -0.1]], dtype=torch.double)
    offsets = 8.0 * torch.randn(14, 2, generator=g, dtype=torch.double)
    a = torch.rand(14, generator=g, dtype=torch.double) * 2 * torch.pi
    points = c + offsets @ K.T + 1.5 * torch.stack([a.cos(), a.sin()], dim=-1)
    circle = fit_friction_circle(points, offsets)
    assert float((circle.centre - c).norm()) < 0.2
    # The friction circle absorbs part of a curvature this weak (K s ~ r); its sign pattern stays.
    assert float(circle.curvature[0, 1]) > 0.1 and float(circle.curvature[1, 0]) < -0.1


def test_run_bo_checks_the_recommendation_s_options_before_the_first_reading() -> None:
    calls = []

    def objective(x):
        calls.append(x)
        return 0.0, {FORCE_NORMAL_KEY: [0.0, 0.0]}

    space = SearchSpace("both", (-10.0, 10.0))
    for recommend, options, match in (
        ("friction-circle", {"flat_face_axes": ("z",)}, "flat_face_axes"),
        ("friction-circle", {"radius": 1.0}, "takes no option 'radius'; allowed: flat_face_axes"),
        ("posterior", {"flat_face_axes": ("x",)}, "takes no option 'flat_face_axes'; allowed: none"),
    ):
        with pytest.raises(InvalidArgumentError, match=match):
            run_bo(objective, space, budget=3, recommend=recommend, recommend_options=options)
    assert calls == []
    result = run_bo(_FrictionalContact([1.0, -1.0], 0.05, seed=0), space, budget=6, n_init=5, acquisition="logei",
                    recommend="friction-circle-unbracketed", recommend_options={"flat_face_axes": ("y",)}, seed=0)
    assert result.recommendation == "friction-circle-unbracketed" and result.x_deg is not None
