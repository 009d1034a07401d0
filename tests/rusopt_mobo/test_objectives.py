"""Tests of rusopt_mobo/objectives.py: eq. 6 literally, the lateral ratio and the registry."""

import math

import pytest
import torch

from rusopt_mobo import (
    FORCE_OBJECTIVES,
    EvaluationFailed,
    PAPER_MAX_PARAM,
    InvalidArgumentError,
    force_tilt_deg,
    get_force_objective,
    lateral_ratio_objective,
    paper_force_objective,
)

FD_N = 10.0  # desired axial force under force control, newtons


def tan_forces(in_plane_deg, out_plane_deg=0.0, fd_n=FD_N):
    """Friction-free statics under force control along the probe axis: f = fd*(tan a, tan b, 1)."""
    a = torch.deg2rad(torch.as_tensor(in_plane_deg, dtype=torch.double))
    b = torch.deg2rad(torch.as_tensor(out_plane_deg, dtype=torch.double))
    a, b = torch.broadcast_tensors(a, b)
    return fd_n * torch.stack([torch.tan(a), torch.tan(b), torch.ones_like(a)], dim=-1)


def test_paper_objective_eq6_by_hand():
    f = torch.tensor([1.0, 2.0, 10.0], dtype=torch.double)
    norm = math.sqrt(1 + 4 + 100)
    assert float(paper_force_objective(f)) == pytest.approx(10.0 / (1 * 2 + 0.3 * norm + 1.0))
    assert float(paper_force_objective(f, lam=0.0, eps=0.5)) == pytest.approx(10.0 / 2.5)
    assert float(paper_force_objective(f, lam=10.0)) == pytest.approx(10 / (2 + 10 * norm + 1))


def test_paper_objective_uses_the_signed_product_literally():
    # fx*fy < 0 shrinks the denominator: the literal formula, not |fx*fy|.
    f = torch.tensor([-1.0, 2.0, 10.0], dtype=torch.double)
    norm = math.sqrt(105)
    assert float(paper_force_objective(f)) == pytest.approx(10 / (-2 + 0.3 * norm + 1))


def test_paper_objective_is_batched():
    f = torch.rand(4, 5, 3, dtype=torch.double) + 0.1
    out = paper_force_objective(f)
    assert out.shape == (4, 5)
    assert torch.allclose(out[2, 3], paper_force_objective(f[2, 3]))


def test_paper_objective_1d_falls_with_tilt_for_positive_lambda():
    theta = torch.linspace(0, 20, 41, dtype=torch.double)
    for lam in (0.3, 0.5, 10.0):
        value = paper_force_objective(tan_forces(theta), lam=lam)
        assert bool((value.diff() < 0).all()), lam  # strictly decreasing in |theta|
        mirrored = paper_force_objective(tan_forces(-theta), lam=lam)
        assert torch.allclose(value, mirrored)  # fy = 0, so fx*fy = 0 either side
    # The out-plane axis alone behaves the same way (fx = 0).
    out_plane = paper_force_objective(tan_forces(0.0 * theta, theta))
    assert bool((out_plane.diff() < 0).all())


def test_paper_objective_1d_is_flat_without_lambda():
    # With lam = 0 and fx*fy = 0, F = fz / eps = fd: no signal at all (Table III's lam = 0 row).
    theta = torch.linspace(-20, 20, 41, dtype=torch.double)
    value = paper_force_objective(tan_forces(theta), lam=0.0)
    assert torch.allclose(value, torch.full_like(value, FD_N))


def test_paper_objective_2d_is_ill_posed():
    # In 2-D a misalignment with fx*fy < 0 scores higher than the normal itself.
    at_normal = paper_force_objective(tan_forces(0.0, 0.0))
    off_normal = paper_force_objective(tan_forces(-5.0, 5.0))
    assert float(off_normal) > float(at_normal)


def test_paper_objective_no_contact_is_zero_not_an_error():
    assert float(paper_force_objective(torch.zeros(3, dtype=torch.double))) == 0.0


def test_lateral_ratio_is_minus_tan_squared_and_maximal_at_alignment():
    theta = torch.linspace(-20, 20, 81, dtype=torch.double)
    value = lateral_ratio_objective(tan_forces(theta))
    assert torch.allclose(value, -torch.tan(torch.deg2rad(theta)) ** 2)
    assert float(value.max()) == 0.0
    assert float(theta[value.argmax()]) == 0.0
    assert torch.allclose(value, value.flip(0))  # sign-symmetric


def test_lateral_ratio_in_2d_is_sign_symmetric_and_peaks_at_the_normal():
    grid = torch.linspace(-10, 10, 21, dtype=torch.double)
    a, b = torch.meshgrid(grid, grid, indexing="ij")
    value = lateral_ratio_objective(tan_forces(a, b))
    assert value.shape == (21, 21)
    assert float(value[10, 10]) == 0.0
    assert bool((value.flatten().argmax() == 10 * 21 + 10).item())
    for flipped in (value.flip(0), value.flip(1), value.flip(0).flip(1)):
        assert torch.allclose(value, flipped)
    # Unlike eq. 6, the quadrant does not matter.
    assert float(value[5, 15]) == pytest.approx(float(value[5, 5]))


def test_lateral_ratio_raises_without_contact():
    with pytest.raises(EvaluationFailed, match="no contact"):
        lateral_ratio_objective(torch.tensor([0.1, 0.0, 0.0], dtype=torch.double))
    with pytest.raises(EvaluationFailed, match="no contact"):
        lateral_ratio_objective(torch.tensor([0.1, 0.0, 0.4]), min_axial_n=0.5)
    with pytest.raises(EvaluationFailed, match="no contact"):
        lateral_ratio_objective(torch.tensor([0.0, 0.0, -2.0]))  # pulling, not pressing


def test_lateral_ratio_raises_on_non_finite_forces():
    with pytest.raises(EvaluationFailed, match="not finite"):
        lateral_ratio_objective(torch.tensor([math.nan, 0.0, 10.0]))


def test_force_tilt_deg():
    for angle in (-30.0, -4.0, 0.0, 2.5, 17.0):
        assert float(force_tilt_deg(tan_forces(angle))) == pytest.approx(abs(angle))
    assert float(force_tilt_deg(torch.tensor([0.0, 3.0, 0.0]))) == pytest.approx(90.0)
    assert float(force_tilt_deg(torch.tensor([0.0, 0.0, -1.0]))) == pytest.approx(180.0)
    # Combined tilt: tan^2 of the tilt is the sum of the two tan^2.
    f = tan_forces(10.0, 10.0)
    expected = math.degrees(math.atan(math.sqrt(2) * math.tan(math.radians(10.0))))
    assert float(force_tilt_deg(f)) == pytest.approx(expected)


def test_force_shape_is_checked():
    for fn in (paper_force_objective, lateral_ratio_objective, force_tilt_deg):
        with pytest.raises(InvalidArgumentError, match=r"\.\.\. x 3"):
            fn(torch.ones(2, 2))
        with pytest.raises(InvalidArgumentError, match="must be a tensor or array of numbers; got str"):
            fn("1, 2, 3")


def test_arrays_and_lists_read_as_tensors():
    """A robot driver hands numpy arrays or lists; they give the tensor's values."""
    f = tan_forces(torch.tensor([0.0, 5.0]))
    for fn in (paper_force_objective, lateral_ratio_objective, force_tilt_deg):
        expected = fn(f)
        assert torch.allclose(fn(f.numpy()), expected)
        assert torch.allclose(fn(f.tolist()), expected)


def test_the_paper_objective_fails_a_non_finite_reading_as_the_others_do():
    with pytest.raises(EvaluationFailed, match="not finite"):
        paper_force_objective(torch.tensor([math.nan, 0.0, 10.0]))


def test_registry_and_get_force_objective():
    assert set(FORCE_OBJECTIVES) == {"paper", "lateral-ratio"}
    f = tan_forces(torch.tensor([0.0, 5.0]))
    assert torch.equal(get_force_objective("paper")(f), paper_force_objective(f))
    assert torch.equal(
        get_force_objective("paper", lam=0.5, eps=2.0)(f), paper_force_objective(f, 0.5, 2.0)
    )
    assert torch.equal(get_force_objective("lateral-ratio")(f), lateral_ratio_objective(f))


def test_get_force_objective_refuses_unknown_names_and_parameters():
    with pytest.raises(InvalidArgumentError, match="'eq6'; allowed: paper, lateral-ratio"):
        get_force_objective("eq6")
    with pytest.raises(InvalidArgumentError, match="no parameter.*lamb.*allowed: lam, eps"):
        get_force_objective("paper", lamb=0.3)
    with pytest.raises(InvalidArgumentError, match="finite number"):
        get_force_objective("paper", lam=math.nan)
    with pytest.raises(InvalidArgumentError, match="finite number"):
        get_force_objective("paper", lam=True)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (dict(lam=1e308), r"lam=1e\+308 .* must be in \[0, 1e\+06\]"),  # the denominator overflowed: every value 0
        (dict(lam=-0.5), r"lam=-0.5 .* must be in \[0, 1e\+06\]"),  # can zero the denominator
        (dict(eps=1e308), r"eps=1e\+308 .* must be in \(0, 1e\+06\]"),  # values of 5e-308
        (dict(eps=0.0), r"eps=0.0 .* must be in \(0, 1e\+06\]"),
    ],
)
def test_eq6_parameters_are_refused_outside_their_ranges(params, message):
    with pytest.raises(InvalidArgumentError, match=message):
        get_force_objective("paper", **params)


def test_eq6_at_the_largest_lambda_still_peaks_at_the_normal():
    # lam ||f|| then dominates the denominator: F ~ cos(theta) / lam, still largest at theta = 0.
    objective = get_force_objective("paper", lam=PAPER_MAX_PARAM, eps=PAPER_MAX_PARAM)
    theta = torch.linspace(-0.3, 0.3, 7, dtype=torch.double)
    forces = torch.stack([5.0 * torch.tan(theta), torch.full_like(theta, 0.04), torch.full_like(theta, 5.0)], dim=-1)
    values = objective(forces)
    assert bool(torch.isfinite(values).all()) and int(values.argmax()) == 3 and float(values.min()) > 0


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (dict(floor_deg=0.0), r"floor_deg=0.0 .* must be in \(0, 90\)"),  # a perfect wrench read inf
        (dict(lever_x_m=0.0), r"lever_x_m=0.0 .* must be in \(0, inf\)"),  # divided by zero
        (dict(lever_y_m=-0.005), r"lever_y_m=-0.005 .* must be in \(0, inf\)"),
        (dict(cop_weight_deg=90.0), r"cop_weight_deg=90.0 .* must be in \[0, 90\)"),
        (dict(min_axial_n=0.0), r"min_axial_n=0.0 .* must be in \(0, inf\)"),
    ],
)
def test_centre_of_pressure_parameters_are_refused_outside_their_ranges(params, message):
    from rusopt_mobo import get_force_objective, get_residuals

    with pytest.raises(InvalidArgumentError, match=message):
        get_force_objective("centre-of-pressure", **params)
    with pytest.raises(InvalidArgumentError, match=message):
        get_residuals("centre-of-pressure", **params)


def test_an_objective_name_that_is_not_a_string_is_an_unknown_name():
    from rusopt_mobo import get_force_objective, takes_wrench

    for call in (lambda: get_force_objective(["paper"]), lambda: takes_wrench(["paper"])):
        with pytest.raises(InvalidArgumentError, match=r"unknown force objective \['paper'\]"):
            call()


def test_an_integer_tensor_reading_is_a_reading():
    from rusopt_mobo import force_tilt_deg, paper_force_objective

    # Were a RuntimeError (vector_norm) and a NotImplementedError (atan2) on integer tensors.
    assert float(paper_force_objective(torch.tensor([0, 0, 5]))) == pytest.approx(5.0 / (0.3 * 5.0 + 1.0))
    assert float(force_tilt_deg(torch.tensor([0, 3, 4]))) == pytest.approx(math.degrees(math.atan2(3, 4)))
