"""The centre-of-pressure bracket: which side of each reading the normal lies on, from where the face bears."""

from __future__ import annotations

import csv
import math
import os

import pytest
import torch

from rusopt_mobo import FORCE_NORMAL_KEY, PRESSURE_CENTRE_KEY, PRESSURE_CENTRE_SD_KEY, Evaluation, InvalidArgumentError, SearchSpace, friction_circle_recommendation
from rusopt_mobo.pressure_bracket import BEARING_SIGN, MAX_SIGN_WEIGHT, MIN_EDGE_REACH_MM, PressureBracket, brackets_of_readings, pressure_bracket, pressure_brackets


def _flat_face_offsets(angles, normal: float, sign: float, half_mm: float = 19.0) -> list[float]:
    """A flat face on a plane: it bears at the end its tilt turns into the skin."""
    return [sign * half_mm * math.copysign(1.0, a - normal) for a in angles]


@pytest.mark.parametrize("name", ["in_plane", "out_plane"])
def test_clean_readings_bracket_the_normal_between_the_nearest_opposite_ones(name) -> None:
    angles = [-12.0, -7.0, -2.5, 1.0, 4.0, 9.0]
    b = pressure_bracket(angles, _flat_face_offsets(angles, -1.2, BEARING_SIGN[name]), BEARING_SIGN[name])
    assert (b.low, b.high, b.disagreements, b.readings) == (-2.5, 1.0, 0, 6)
    # Read with the wrong bearing sign, half the readings contradict any threshold, fewest at both
    # ends: the bracket spans them and constrains nothing.
    flipped = pressure_bracket(angles, _flat_face_offsets(angles, -1.2, BEARING_SIGN[name]), -BEARING_SIGN[name])
    assert (flipped.low, flipped.high, flipped.disagreements) == (-math.inf, math.inf, 3)


def test_one_contradicting_reading_is_outvoted() -> None:
    angles = [-9.0, -6.0, -3.0, -1.0, 2.0, 5.0, 8.0]
    offsets = _flat_face_offsets(angles, 0.5, 1.0)
    offsets[1] = -offsets[1]  # a reading far below the normal that says it is above it
    b = pressure_bracket(angles, offsets, 1.0)
    assert (b.low, b.high, b.disagreements) == (-1.0, 2.0, 1)


def test_contradictions_count_the_readings_a_threshold_disagrees_with() -> None:
    angles = [-9.0, -6.0, -3.0, -1.0, 2.0, 5.0, 8.0]
    offsets = _flat_face_offsets(angles, 0.5, 1.0)
    offsets[1] = -offsets[1]
    b = pressure_bracket(angles, offsets, 1.0)
    for t in (-10.0, -7.5, -4.0, 0.0, 3.0, 9.0):
        # Below the threshold and saying "below" (offset > 0 with bearing sign +1), or above it
        # and saying "above".
        expected = sum((a < t and s > 0) or (a > t and s < 0) for a, s in zip(angles, offsets))
        assert b.contradictions(t) == expected
    assert b.contradictions(0.5) == b.disagreements == 1
    assert b.contradictions(-6.0) == 2  # the reading at the threshold counts neither way


def test_with_clean_signs_a_supported_clip_is_the_clip() -> None:
    angles = [-12.0, -7.0, -2.5, 1.0, 4.0, 9.0]
    b = pressure_bracket(angles, _flat_face_offsets(angles, -1.2, 1.0), 1.0)
    assert b.disagreements == 0
    for a in (-14.0, -5.0, -2.0, 0.0, 3.0, 12.0):
        assert b.supported_clip(a) == b.clip(a)


def test_each_sign_weighs_the_log_odds_that_the_noise_left_it() -> None:
    angles = [-6.0, -3.0, 2.0, 5.0]
    b = pressure_bracket(angles, [-2.0, -0.5, 1.0, 8.0], 1.0, offset_sds_mm=[1.0, 1.0, 1.0, 0.0])
    # p = Phi(-|s| / sd): 2 SDs out 0.0228, half an SD 0.3085, one SD 0.1587; an SD of 0 cannot flip.
    expected = [math.log((1 - p) / p) for p in (0.022750, 0.308538, 0.158655)] + [MAX_SIGN_WEIGHT]
    assert b.weights == pytest.approx(expected, rel=1e-4)
    assert pressure_bracket(angles, [-2.0, -0.5, 1.0, 8.0], 1.0).weights == (MAX_SIGN_WEIGHT,) * 4


def test_a_move_the_noise_could_explain_is_not_made() -> None:
    angles = [-9.0, -6.0, -3.0, -1.0, 2.0, 5.0, 8.0]
    offsets = _flat_face_offsets(angles, 0.5, 1.0)
    offsets[1] = -offsets[1]  # one sign flipped: the bracket (-1, 2) has 1 disagreement
    # From -7 the move rests on -3 and -1 against the flipped -6: one sign net. Far outside the
    # noise (SD 1 mm at 19 mm) that is enough; at an SD of 19 mm (p = 0.16 each) it is not.
    clean = pressure_bracket(angles, offsets, 1.0, offset_sds_mm=[1.0] * 7)
    noisy = pressure_bracket(angles, offsets, 1.0, offset_sds_mm=[19.0] * 7)
    assert (clean.low, clean.high) == (noisy.low, noisy.high) == (-1.0, 2.0)
    assert clean.supported_clip(-7.0) == -1.0
    assert noisy.weight_against(-7.0) - noisy.weight_against(-1.0 + 1e-9) == pytest.approx(math.log(0.841345 / 0.158655), rel=1e-4)
    assert noisy.supported_clip(-7.0) == -7.0
    # Two signs net (from -10, by -9 as well) make the bracket 5.3^2 = 28 times likelier: moved.
    assert noisy.supported_clip(-10.0) == -1.0
    assert noisy.supported_clip(0.0) == clean.supported_clip(0.0) == 0.0  # inside: unchanged


def test_signs_near_chance_do_not_move_the_centre_to_the_bound() -> None:
    # Out-plane angles and y offsets (mm) of a recorded run at 20 times the default sensor noise
    # (rough phantom, surface seed 27, run seed 488899; linear probe, limits [-5, 15]; normal at 0),
    # whose offsets' SD is 4.47 mm: a third of the readings at -5 deg say "past the normal". The
    # fewest contradictions (5) fall in [14.59, 15], one fewer than at the friction circle's centre
    # (0.48 deg); clipping there returned 14.59 deg.
    angles = [-5.0] * 8 + [-3.61, -3.44, -2.98, -1.16, 4.74, 5.82, 14.59] + [15.0] * 5
    offsets = [1.28, -1.7, -1.68, 2.18, 3.93, -7.52, -7.39, -13.66, -0.48, -16.12, 0.46, -6.42, 3.33, -4.26, -2.49, 0.47, 6.66, 10.65, 5.27, 6.81]
    b = pressure_bracket(angles, offsets, BEARING_SIGN["out_plane"], offset_sds_mm=[4.47] * len(angles))
    assert (b.low, b.high, b.disagreements) == (14.59, 15.0, 5)
    assert b.contradictions(0.48) == 6
    assert b.clip(0.48) == 14.59
    assert b.supported_clip(0.48) == 0.48
    # Read as noise-free, one sign is all the move needs.
    assert pressure_bracket(angles, offsets, BEARING_SIGN["out_plane"]).supported_clip(0.48) == 14.59


def test_readings_all_on_one_side_bound_it_from_that_side_only() -> None:
    angles = [3.0, 5.0, 8.0]
    b = pressure_bracket(angles, _flat_face_offsets(angles, -4.0, 1.0), 1.0)
    assert b.low == -math.inf and b.high == 3.0
    assert b.clip(1.0) == 1.0 and b.clip(6.0) == 3.0


def test_readings_at_one_angle_open_no_gap_between_them() -> None:
    # Two readings at the same pose that bear on opposite ends (noise at the normal): a threshold
    # cannot sit between them, so the bracket is the gaps either side, not the zero-width one.
    angles = [-4.0, 0.0, 0.0, 4.0]
    b = pressure_bracket(angles, [-19.0, -19.0, 19.0, 19.0], 1.0)
    assert (b.low, b.high, b.disagreements) == (-4.0, 4.0, 1)


def test_zero_offsets_say_nothing() -> None:
    b = pressure_bracket([1.0, 2.0], [0.0, 0.0], 1.0)
    assert b == PressureBracket(-math.inf, math.inf, 0, 0)


@pytest.mark.parametrize(
    "angles, offsets, sign, match",
    [
        ([0.0, 1.0], [1.0], 1.0, "must match"),
        ([0.0, float("nan")], [1.0, 1.0], 1.0, "finite"),
        ([0.0], [float("inf")], 1.0, "finite"),
        ([0.0], [1.0], 0.0, "bearing_sign"),
    ],
)
def test_bad_input_is_refused(angles, offsets, sign, match) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        pressure_bracket(angles, offsets, sign)


def _reading(i: int, x, normal, cop, failed: str | None = None) -> Evaluation:
    info = {} if failed else {FORCE_NORMAL_KEY: list(normal), PRESSURE_CENTRE_KEY: list(cop)}
    return Evaluation(index=i, x_deg=torch.tensor(x, dtype=torch.double), value=None if failed else 0.0, info=info, failed=failed)


def test_an_axis_whose_face_never_bears_on_an_edge_gives_no_bracket() -> None:
    # A convex tip rolls along its array: offsets of a millimetre or two, whose sign is noise.
    xs = [[-6.0, -6.0], [-2.0, 3.0], [2.0, -3.0], [6.0, 6.0]]
    cops = [[1.5, 4.8], [0.4, -4.9], [-0.5, 4.7], [-1.2, -4.9]]
    hist = [_reading(i, x, x, c) for i, (x, c) in enumerate(zip(xs, cops))] + [_reading(4, [0.0, 0.0], None, None, failed="lost contact")]
    got = pressure_brackets(hist, ("in_plane", "out_plane"), PRESSURE_CENTRE_KEY)
    assert set(got) == {"out_plane"} and got["out_plane"].readings == 4
    assert max(abs(c[0]) for c in cops) < MIN_EDGE_REACH_MM
    with pytest.raises(InvalidArgumentError, match="unknown angle"):
        pressure_brackets(hist, ("tilt",), PRESSURE_CENTRE_KEY)
    assert pressure_brackets(hist, ("in_plane",), "no-such-key") == {}


def test_only_the_face_axes_the_caller_calls_flat_bracket() -> None:
    # A convex tip at a 2-D box's corner reaches past 4 mm along its curved array too.
    xs = [[-15.0, -15.0], [-2.0, 3.0], [2.0, -3.0], [15.0, 15.0]]
    cops = [[4.5, -5.0], [0.4, 4.9], [-0.5, -4.7], [-1.2, 4.9]]
    # Force normals around (5, 5): the circle's centre lies outside both brackets ([-2, 2], [-3, 3]).
    normals = [[7.0, 5.0], [5.0, 7.0], [3.0, 5.0], [5.0, 3.0]]
    hist = [_reading(i, x, p, c) for i, (x, p, c) in enumerate(zip(xs, normals, cops))]
    names = ("in_plane", "out_plane")
    assert set(pressure_brackets(hist, names, PRESSURE_CENTRE_KEY)) == {"in_plane", "out_plane"}
    assert set(pressure_brackets(hist, names, PRESSURE_CENTRE_KEY, flat_face_axes=("y",))) == {"out_plane"}
    assert pressure_brackets(hist, names, PRESSURE_CENTRE_KEY, flat_face_axes=()) == {}
    space = SearchSpace("both", (-15.0, 15.0))
    free = friction_circle_recommendation(hist, space, bracket=False)
    assert torch.equal(friction_circle_recommendation(hist, space, flat_face_axes=()), free)
    assert float((free - torch.tensor([5.0, 5.0], dtype=torch.double)).norm()) < 0.2  # the curvature term moves it a little
    assert friction_circle_recommendation(hist, space).tolist() == [2.0, 3.0]  # clipped into both
    assert friction_circle_recommendation(hist, space, flat_face_axes=("y",)).tolist() == [float(free[0]), 3.0]
    for bad in ("xy", ("z",), 5):
        with pytest.raises(InvalidArgumentError, match="flat_face_axes"):
            pressure_brackets(hist, names, PRESSURE_CENTRE_KEY, flat_face_axes=bad)
        with pytest.raises(InvalidArgumentError, match="flat_face_axes"):
            friction_circle_recommendation(hist, space, flat_face_axes=bad)


def test_bad_readings_and_settings_are_refused() -> None:
    good = _reading(0, [1.0, 2.0], [1.0, 2.0], [19.0, 4.0])
    names = ("in_plane", "out_plane")
    with pytest.raises(InvalidArgumentError, match="unknown angle 'tilt'"):
        pressure_brackets([], ("tilt",), PRESSURE_CENTRE_KEY)  # even with nothing to bracket
    with pytest.raises(InvalidArgumentError, match="min_edge_reach_mm"):
        pressure_brackets([good], names, PRESSURE_CENTRE_KEY, min_edge_reach_mm=-1.0)
    short = Evaluation(index=1, x_deg=torch.tensor([1.0, 2.0], dtype=torch.double), value=0.0, info={PRESSURE_CENTRE_KEY: [19.0]})
    with pytest.raises(InvalidArgumentError, match="evaluation 1 has 2 angles and centre_of_pressure_mm \\[19.0\\]"):
        pressure_brackets([good, short], names, PRESSURE_CENTRE_KEY)
    with pytest.raises(InvalidArgumentError, match="need 1 angles"):
        pressure_brackets([good], ("in_plane",), PRESSURE_CENTRE_KEY)


def _recorded_body_run() -> tuple[list[Evaluation], tuple[float, float]]:
    # best's 50 readings of a benchmark body run (anny H0, suprapubic, linear probe, 2-D, seed 0;
    # commit 7449698), and the ray-cast normal of that scene (in-plane, out-plane, degrees).
    path = os.path.join(os.path.dirname(__file__), "data", "body_h0_2d_readings.csv")
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    hist = [
        _reading(
            i,
            [float(r["in_plane_deg"]), float(r["out_plane_deg"])],
            [float(r["force_normal_in_plane_deg"]), float(r["force_normal_out_plane_deg"])],
            [float(r["cop_x_mm"]), float(r["cop_y_mm"])],
        )
        for i, r in enumerate(rows)
    ]
    return hist, (5.8056, -0.0420)


def test_on_a_recorded_body_run_the_bracket_pulls_the_circle_s_centre_to_the_normal() -> None:
    # On the body the face bears at an end of the array in most readings; the circle's curvature
    # term trades off against friction's lean and its centre lands 1.9 deg past the normal along
    # the array, outside the bracket the centres of pressure give.
    hist, truth = _recorded_body_run()
    space = SearchSpace("both", (-15.0, 15.0))
    free = friction_circle_recommendation(hist, space, bracket=False)
    held = friction_circle_recommendation(hist, space)
    t = torch.tensor(truth, dtype=torch.double)
    assert float((free - t).norm()) > 1.8
    assert float((held - t).norm()) < 1.1
    b = pressure_brackets(hist, space.names, PRESSURE_CENTRE_KEY)["in_plane"]
    assert b.low <= float(held[0]) <= b.high < float(free[0])


def test_inside_the_bracket_the_centre_is_returned_as_fitted() -> None:
    # A flat surface: readings slide atan(mu) towards their tilt and bear at the end it turns in.
    normal = torch.tensor([2.0, -1.0], dtype=torch.double)
    hist = []
    for i, x in enumerate([[-8.0, 4.0], [9.0, -6.0], [1.0, 2.0], [4.0, -3.0], [-3.0, -5.0], [6.0, 5.0]]):
        d = torch.tensor(x, dtype=torch.double) - normal
        lean = 2.86 * d / d.norm()
        cop = [BEARING_SIGN["in_plane"] * 19.0 * math.copysign(1.0, float(d[0])), BEARING_SIGN["out_plane"] * 4.8 * math.copysign(1.0, float(d[1]))]
        hist.append(_reading(i, x, (normal + lean).tolist(), cop))
    space = SearchSpace("both", (-15.0, 15.0))
    held, free = friction_circle_recommendation(hist, space), friction_circle_recommendation(hist, space, bracket=False)
    assert torch.equal(held, free)
    assert float((held - normal).norm()) < 0.5


def test_the_recommendation_weighs_the_signs_by_the_sds_in_the_info() -> None:
    # The recorded body run clips the circle's centre. With SDs far larger than every offset no
    # sign carries a move and the centre is returned as fitted; with SDs of 0, as without them.
    hist, _ = _recorded_body_run()
    space = SearchSpace("both", (-15.0, 15.0))
    held, free = friction_circle_recommendation(hist, space), friction_circle_recommendation(hist, space, bracket=False)
    assert not torch.equal(held, free)

    def with_sd(sd: float) -> list[Evaluation]:
        return [Evaluation(index=e.index, x_deg=e.x_deg, value=e.value, info={**e.info, PRESSURE_CENTRE_SD_KEY: [sd, sd]}, failed=e.failed) for e in hist]

    assert torch.equal(friction_circle_recommendation(with_sd(1000.0), space), free)
    assert torch.equal(friction_circle_recommendation(with_sd(0.0), space), held)
    names = space.names
    weighed = pressure_brackets(with_sd(1000.0), names, PRESSURE_CENTRE_KEY, sds_key=PRESSURE_CENTRE_SD_KEY)
    assert weighed == pressure_brackets(hist, names, PRESSURE_CENTRE_KEY)  # the same brackets, weighed
    assert all(max(b.weights) < 0.1 for b in weighed.values())


@pytest.mark.parametrize("sds", [[1.0, 1.0], [1.0, -1.0, 1.0], [1.0, float("nan"), 1.0]])
def test_bad_sds_are_refused(sds) -> None:
    with pytest.raises(InvalidArgumentError, match="offset_sds_mm"):
        pressure_bracket([0.0, 1.0, 2.0], [1.0, 1.0, -1.0], 1.0, offset_sds_mm=sds)
    hist, _ = _recorded_body_run()
    bad = [Evaluation(index=e.index, x_deg=e.x_deg, value=e.value, info={**e.info, PRESSURE_CENTRE_SD_KEY: [0.1, -0.1]}, failed=e.failed) for e in hist]
    with pytest.raises(InvalidArgumentError, match=PRESSURE_CENTRE_SD_KEY):
        friction_circle_recommendation(bad, SearchSpace("both", (-15.0, 15.0)))


def test_the_array_form_gives_the_history_form_s_brackets_and_refuses_bad_shapes() -> None:
    hist, _ = _recorded_body_run()
    names = ("in_plane", "out_plane")
    x = torch.stack([e.x_deg for e in hist])
    s = torch.tensor([e.info[PRESSURE_CENTRE_KEY] for e in hist], dtype=torch.double)
    assert brackets_of_readings(x, s, names) == pressure_brackets(hist, names, PRESSURE_CENTRE_KEY)
    for bad_x, bad_s in ((x[:, :1], s), (x, s[:, :1]), (x, s[:-1])):
        with pytest.raises(InvalidArgumentError, match="angles and n x 2 offsets"):
            brackets_of_readings(bad_x, bad_s, names)
