"""One run's scoring (studies/normalization.py): the error floor of the searched space."""

from __future__ import annotations

import math

import pytest

from rusopt_mobo import SearchSpace
from sim.scenes import TiltedPhantom
from studies.normalization import angular_error_deg, error_floor_deg


def test_a_normal_inside_the_searched_space_has_no_floor():
    assert error_floor_deg(TiltedPhantom(tilt_deg=(7.0, 0.0)), SearchSpace(rotation="in-plane", limits_deg=(-15.0, 15.0)))[0] == 0.0
    assert error_floor_deg(TiltedPhantom(tilt_deg=(7.0, -9.0)), SearchSpace(rotation="both", limits_deg=(-15.0, 15.0)))[0] == 0.0


@pytest.mark.parametrize(("tilt", "rotation"), [((5.0, 0.5), "in-plane"), ((8.0, -0.25), "in-plane"), ((1.0, 6.0), "out-plane")])
def test_a_1d_search_keeps_the_unsearched_tilt(tilt, rotation):
    scene = TiltedPhantom(tilt_deg=tilt)
    floor, pose = error_floor_deg(scene, SearchSpace(rotation=rotation, limits_deg=(-15.0, 15.0)))
    # Probe axis R_x(out) R_y(in) e_z: an in-plane line misses it by asin(sin(out) cos(in)); an
    # out-plane line (R_x(t) e_z) misses it by asin(sin(in)).
    i, o = (math.radians(a) for a in tilt)
    expected = math.degrees(math.asin(abs(math.sin(o) * math.cos(i)))) if rotation == "in-plane" else abs(tilt[0])
    assert floor == pytest.approx(expected, abs=1e-5)
    assert angular_error_deg(scene, pose["in_plane"], pose["out_plane"]) == pytest.approx(floor, abs=1e-9)


def test_a_normal_beyond_the_limits_is_as_far_as_the_nearest_limit():
    scene = TiltedPhantom(tilt_deg=(20.0, 0.0))
    floor, pose = error_floor_deg(scene, SearchSpace(rotation="in-plane", limits_deg=(-15.0, 15.0)))
    assert floor == pytest.approx(5.0, abs=1e-5) and pose["in_plane"] == pytest.approx(15.0, abs=1e-4)
    # In 2-D the corner is the nearest pose, and no sampled pose in the box is closer.
    scene = TiltedPhantom(tilt_deg=(20.0, 25.0))
    space = SearchSpace(rotation="both", limits_deg=(-15.0, 15.0))
    floor, pose = error_floor_deg(scene, space)
    grid = [angular_error_deg(scene, a, b) for a in range(-15, 16) for b in range(-15, 16)]
    assert 0.0 < floor <= min(grid) + 1e-9


@pytest.mark.parametrize(("limits", "expected"), [((5.0, 15.0), 5.0), ((-15.0, -5.0), 5.0)])
def test_limits_that_leave_out_the_normal(limits, expected):
    scene = TiltedPhantom(tilt_deg=(0.0, 0.0))
    assert error_floor_deg(scene, SearchSpace(rotation="in-plane", limits_deg=limits))[0] == pytest.approx(expected, abs=1e-5)
    assert error_floor_deg(scene, SearchSpace(rotation="both", limits_deg=limits))[0] == pytest.approx(math.degrees(math.acos(math.cos(math.radians(5.0)) ** 2)), abs=1e-5)
