"""Tests of rusopt_mobo/search_space.py."""

import math

import pytest
import torch

from rusopt_mobo import MAX_LIMIT_DEG, ROTATIONS, InvalidSearchSpaceError, SearchSpace


@pytest.mark.parametrize(
    "rotation, dim, names",
    [
        ("in-plane", 1, ("in_plane",)),
        ("out-plane", 1, ("out_plane",)),
        ("both", 2, ("in_plane", "out_plane")),
    ],
)
def test_dim_names_bounds(rotation, dim, names):
    space = SearchSpace(rotation, (-15, 10))
    assert space.dim == dim
    assert space.names == names
    bounds = space.bounds_deg
    assert bounds.dtype == torch.double
    assert bounds.shape == (2, dim)
    assert torch.equal(bounds[0], torch.full((dim,), -15.0, dtype=torch.double))
    assert torch.equal(bounds[1], torch.full((dim,), 10.0, dtype=torch.double))


def test_constants():
    assert ROTATIONS == ("in-plane", "out-plane", "both")
    assert MAX_LIMIT_DEG == 45.0


def test_limits_normalised_to_floats_and_frozen():
    space = SearchSpace("both", [-45, 45])
    assert space.limits_deg == (-45.0, 45.0)
    assert all(type(v) is float for v in space.limits_deg)
    assert space == SearchSpace("both", (-45.0, 45.0))
    with pytest.raises(AttributeError):
        space.rotation = "in-plane"


@pytest.mark.parametrize(
    "rotation, limits, fragment",
    [
        ("sideways", (-10, 10), "'sideways'"),
        ("in-plane", (10, -10), "lo < hi"),
        ("in-plane", (5, 5), "lo < hi"),
        ("in-plane", (-50, 10), "-50.0"),
        ("out-plane", (-10, 45.5), "45.5"),
        ("in-plane", (math.nan, 10), "finite"),
        ("in-plane", (-10, math.inf), "finite"),
        ("in-plane", (1, 2, 3), "two numbers"),
        ("in-plane", ("a", "b"), "two numbers"),
        ("in-plane", None, "two numbers"),
        # Strings and bools that float() would take: "12" read as the limits (1, 2).
        ("both", "12", "two numbers"),
        ("in-plane", ("-10", "10"), "two numbers"),
        ("in-plane", (False, True), "two numbers"),
    ],
)
def test_invalid_spaces_raise_one_line_typed_errors(rotation, limits, fragment):
    with pytest.raises(InvalidSearchSpaceError) as info:
        SearchSpace(rotation, limits)
    message = str(info.value)
    assert fragment in message
    assert "\n" not in message
    assert isinstance(info.value, ValueError)


def test_unknown_rotation_message_lists_allowed():
    with pytest.raises(InvalidSearchSpaceError, match="allowed: in-plane, out-plane, both"):
        SearchSpace("roll", (-10, 10))


def test_full_range_is_allowed():
    assert SearchSpace("in-plane", (-45, 45)).limits_deg == (-45.0, 45.0)


def test_angles_deg_fills_the_axis_not_searched_with_zero():
    x = torch.tensor([3.5], dtype=torch.double)
    assert SearchSpace("in-plane", (-10, 10)).angles_deg(x) == {"in_plane": 3.5, "out_plane": 0.0}
    assert SearchSpace("out-plane", (-10, 10)).angles_deg(x) == {"in_plane": 0.0, "out_plane": 3.5}
    both = SearchSpace("both", (-10, 10)).angles_deg(torch.tensor([1.0, -2.0]))
    assert both == {"in_plane": 1.0, "out_plane": -2.0}


def test_angles_deg_rejects_wrong_shape():
    with pytest.raises(InvalidSearchSpaceError, match=r"shape \(2,\)"):
        SearchSpace("both", (-10, 10)).angles_deg(torch.tensor([1.0]))


def test_sample_uniform_is_deterministic_in_bounds_and_leaves_global_rng_alone():
    space = SearchSpace("both", (-20, 5))
    state = torch.get_rng_state()
    a = space.sample_uniform(200, seed=7)
    assert torch.equal(torch.get_rng_state(), state)
    b = space.sample_uniform(200, seed=7)
    c = space.sample_uniform(200, seed=8)
    assert a.shape == (200, 2) and a.dtype == torch.double
    assert torch.equal(a, b)
    assert not torch.equal(a, c)
    assert bool((a >= -20).all()) and bool((a <= 5).all())
    # Uniform, not clustered: each half of the range gets a fair share.
    assert 70 < int((a[:, 0] < -7.5).sum()) < 130


def test_sample_uniform_zero_points():
    assert SearchSpace("in-plane", (-1, 1)).sample_uniform(0, seed=0).shape == (0, 1)


def test_sobol_design_is_seeded_inside_the_box_and_spread() -> None:
    space = SearchSpace("both", (-15.0, 15.0))
    a = space.sample_sobol(8, seed=3)
    assert a.shape == (8, 2) and a.dtype == torch.double
    assert torch.equal(a, space.sample_sobol(8, seed=3))
    assert not torch.equal(a, space.sample_sobol(8, seed=4))
    assert bool(((a >= -15.0) & (a <= 15.0)).all())
    # Space-filling: each half of each axis holds half of the 8 points (a Sobol' net property).
    for axis in range(2):
        assert int((a[:, axis] < 0).sum()) == 4
    assert space.sample_sobol(0, seed=0).shape == (0, 2)


def test_limits_may_be_any_iterable_of_two_numbers():
    # Read once: the string check must not use up an iterator (it raised before it was mended).
    assert SearchSpace("in-plane", iter((-15, 15))).limits_deg == (-15.0, 15.0)
    assert SearchSpace("in-plane", [-15, 15.5]).limits_deg == (-15.0, 15.5)


def test_angles_deg_refuses_points_outside_the_limits_or_not_finite():
    # An objective called at 40 deg in a [-15, 15] space measured there in silence.
    space = SearchSpace("both", (-15, 15))
    for x in ([40.0, 0.0], [0.0, -15.001], [float("nan"), 0.0], [0.0, float("inf")]):
        with pytest.raises(InvalidSearchSpaceError, match=r"is outside the search space's limits \[-15, 15\] deg"):
            space.angles_deg(torch.tensor(x))
    # At the limits, and past them by round-off, the point is taken.
    assert space.angles_deg(torch.tensor([15.0 + 1e-9, -15.0], dtype=torch.double)) == {"in_plane": 15.0 + 1e-9, "out_plane": -15.0}


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda s: s.sample_sobol(-1, 0), "n must be an integer >= 0; got -1"),  # RuntimeError
        (lambda s: s.sample_uniform(-1, 0), "n must be an integer >= 0; got -1"),
        (lambda s: s.sample_uniform(2, 2**64), r"seed must be an integer in \[-2\*\*63, 2\*\*64\)"),  # ValueError
        (lambda s: s.sample_sobol(2.5, 0), "n must be an integer >= 0; got 2.5"),
    ],
)
def test_sample_sizes_and_seeds_are_checked(call, message):
    from rusopt_mobo import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match=message):
        call(SearchSpace("both", (-15, 15)))
