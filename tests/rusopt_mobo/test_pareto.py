"""Tests of rusopt_mobo/pareto.py: Pareto masks and fronts, hypervolume, reference points."""

import math

import pytest
import torch

from rusopt_mobo import (
    InvalidArgumentError,
    hypervolume,
    hypervolume_trace,
    infer_ref_point,
    log_hypervolume_difference,
    pareto_front,
    pareto_mask,
)
from rusopt_mobo.pareto import as_ref_point

Y = torch.tensor(
    [[1.0, 4.0], [2.0, 3.0], [1.5, 2.0], [3.0, 1.0], [2.0, 3.0], [0.5, 0.5]], dtype=torch.double
)


def test_pareto_mask_keeps_the_non_dominated_once():
    # [1.5, 2] is dominated by [2, 3]; [0.5, 0.5] by everything; the duplicate [2, 3] counts once.
    assert pareto_mask(Y).tolist() == [True, True, False, True, False, False]
    assert pareto_mask(torch.empty(0, 2, dtype=torch.double)).shape == (0,)


def test_pareto_front_is_sorted_by_the_first_objective():
    X = torch.arange(6, dtype=torch.double).unsqueeze(-1)
    X_p, Y_p = pareto_front(X, Y)
    assert Y_p.tolist() == [[1.0, 4.0], [2.0, 3.0], [3.0, 1.0]]
    assert X_p.squeeze(-1).tolist() == [0.0, 1.0, 3.0]


def test_hypervolume_of_a_staircase_by_hand():
    ref = torch.zeros(2, dtype=torch.double)
    # Union of boxes [0,1]x[0,4], [0,2]x[0,3], [0,3]x[0,1]: 4 + 1*3 ... by strips: 1*4 + 1*3 + 1*1.
    assert hypervolume(Y, ref) == pytest.approx(8.0)
    # Points that do not dominate the reference point add nothing.
    assert hypervolume(Y, torch.tensor([2.5, 2.5], dtype=torch.double)) == pytest.approx(0.0)
    assert hypervolume(torch.empty(0, 2, dtype=torch.double), ref) == 0.0


def test_hypervolume_trace_counts_feasible_points_only():
    ref = torch.zeros(2, dtype=torch.double)
    feasible = torch.tensor([True, False, True, True, True, True])
    trace = hypervolume_trace(Y, feasible, ref)
    assert len(trace) == 6
    assert trace[0] == pytest.approx(4.0)
    assert trace[1] == pytest.approx(4.0)  # [2, 3] is infeasible here
    assert trace[2] == pytest.approx(4.0 + 0.5 * 2.0)
    assert trace[-1] == pytest.approx(8.0)
    assert all(a <= b + 1e-12 for a, b in zip(trace, trace[1:]))


def test_infer_ref_point_is_nadir_minus_a_tenth_of_the_range():
    ref = infer_ref_point(Y)
    # Front: [1, 4], [2, 3], [3, 1]: nadir (1, 1), range (2, 3).
    assert ref.tolist() == pytest.approx([1.0 - 0.2, 1.0 - 0.3])
    single = infer_ref_point(torch.tensor([[2.0, -30.0]], dtype=torch.double))
    assert single.tolist() == pytest.approx([2.0 - 0.2, -30.0 - 3.0])
    assert hypervolume(torch.tensor([[2.0, -30.0]], dtype=torch.double), single) > 0
    # A flat objective steps by its range over every row, in its own units (it was floored at 1).
    dominated = torch.tensor([[2e-3, -30.0], [1e-3, -40.0]], dtype=torch.double)
    assert infer_ref_point(dominated).tolist() == pytest.approx([2e-3 - 1e-4, -30.0 - 1.0])
    assert infer_ref_point(torch.tensor([[1e-3, 0.0]], dtype=torch.double)).tolist() == pytest.approx([0.9e-3, -0.1])
    # BoTorch floors a front's range at an absolute 1e-7: here it is taken in the data's units.
    assert torch.allclose(infer_ref_point(1e-9 * Y), 1e-9 * infer_ref_point(Y), rtol=1e-12, atol=0)
    with pytest.raises(InvalidArgumentError, match="from 0 points"):
        infer_ref_point(torch.empty(0, 2, dtype=torch.double))
    with pytest.raises(InvalidArgumentError, match="non-finite"):
        infer_ref_point(torch.tensor([[1.0, math.nan]], dtype=torch.double))


def test_ref_point_is_checked_against_the_objectives():
    assert as_ref_point([1, 2], ("force", "image")).tolist() == [1.0, 2.0]
    with pytest.raises(InvalidArgumentError, match=r"must have 2 values.*\(force, image\); got 3"):
        as_ref_point([1.0, 2.0, 3.0], ("force", "image"))
    with pytest.raises(InvalidArgumentError, match="finite"):
        as_ref_point([1.0, math.inf], ("force", "image"))
    with pytest.raises(InvalidArgumentError, match="2 numbers"):
        as_ref_point("ab", ("force", "image"))


def test_log_hypervolume_difference():
    assert log_hypervolume_difference([0.0, 9.0, 10.0], 10.0, floor=1e-6) == pytest.approx(
        [1.0, 0.0, -6.0]
    )


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda Y: pareto_front(torch.zeros(2, 1), Y), r"X must be n x d with a row per row of Y \(3\); got shape \(2, 1\)"),
        (lambda Y: hypervolume(Y, torch.zeros(3)), r"ref_point must have 2 values, one per objective"),
        (lambda Y: hypervolume(Y, torch.tensor([0.0, float("nan")])), r"ref_point must be finite"),
        (lambda Y: pareto_mask(torch.cat([Y, torch.tensor([[1.0, float("nan")]])])), r"Y must be finite; row\(s\) 3 hold NaN or inf"),
        (lambda Y: pareto_mask(Y.flatten()), r"Y must be n x m .*; got shape \(6,\)"),
        (lambda Y: pareto_mask("front"), r"Y must be an n x m array of real numbers; got str"),
        (lambda Y: pareto_front([["a"], ["b"], ["c"]], Y), r"X must be an n x d array of numbers; got list"),
    ],
    ids=["rows", "ref-length", "ref-nan", "nan-row", "one-dim", "not-numbers", "x-not-numbers"],
)
def test_the_pareto_helpers_refuse_bad_input_in_one_typed_line(call, message):
    # Before: IndexError, RuntimeError, AttributeError, or a NaN row silently "non-dominated".
    Y = torch.tensor([[1.0, 2.0], [2.0, 1.0], [0.0, 0.0]], dtype=torch.double)
    with pytest.raises(InvalidArgumentError, match=message) as info:
        call(Y)
    assert "\n" not in str(info.value)


def test_the_pareto_helpers_take_nested_lists():
    assert pareto_mask([[1, 2], [2, 1], [0, 0]]).tolist() == [True, True, False]
    assert hypervolume([[1.0, 2.0], [2.0, 1.0]], [0.0, 0.0]) == pytest.approx(3.0)


def test_hypervolume_of_one_objective_is_a_length():
    # BoTorch's box decomposition needs two objectives: this was an IndexError.
    assert hypervolume([[1.0], [2.0]], [0.0]) == pytest.approx(2.0)
    assert hypervolume([[1.0], [2.0]], [3.0]) == 0.0


def test_the_helpers_take_nested_lists_and_refuse_what_is_not_a_real_number():
    assert infer_ref_point([[1.0, 2.0], [2.0, 1.0]]).tolist() == pytest.approx([0.9, 0.9])
    assert hypervolume_trace([[1.0, 2.0], [2.0, 1.0]], [True, True], [0.0, 0.0]) == pytest.approx([2.0, 3.0])
    for Y in (torch.tensor([[True, False]]), torch.tensor([[1 + 1j, 2.0]]), [[True, 1.0]]):
        # A bool read as 1.0; a complex value lost its imaginary part with a warning.
        with pytest.raises(InvalidArgumentError, match="array of real numbers"):
            hypervolume(Y, [0.0, 0.0])
    with pytest.raises(InvalidArgumentError, match="feasible must be 2 bools, one per row of Y"):
        hypervolume_trace([[1.0, 2.0], [2.0, 1.0]], [True], [0.0, 0.0])  # an IndexError part way


@pytest.mark.parametrize("scale", [math.nan, -1.0, "0.1", None])
def test_a_reference_point_scale_is_a_finite_number_at_least_zero(scale):
    # NaN gave a NaN point and -1 a point above the front's nadir.
    with pytest.raises(InvalidArgumentError, match="scale must be a finite number >= 0"):
        infer_ref_point([[1.0, 2.0], [2.0, 1.0]], scale=scale)


def test_log_hypervolume_difference_refuses_a_floor_of_zero():
    with pytest.raises(InvalidArgumentError, match="floor must be a finite number > 0"):
        log_hypervolume_difference([1.0, 2.0], 2.0, floor=0)  # a math domain error
    with pytest.raises(InvalidArgumentError, match="hypervolumes must be finite numbers"):
        log_hypervolume_difference([1.0, math.nan], 2.0)
