"""imaging/scores.py: the registry and the degenerate cases (never NaN)."""

from __future__ import annotations

import math
import re

import pytest

from imaging.errors import ScoreError
from imaging.scores import DEFAULT_SCORE, available_scores, get_score, register_score, unregister_score


def test_the_issue_scores_are_registered_and_the_default_is_one_of_them():
    assert {"mean_confidence", "target_confidence", "target_cnr", "contact_fraction"} <= set(available_scores())
    assert DEFAULT_SCORE == "target_confidence"


def test_unknown_names_and_duplicates_are_refused():
    with pytest.raises(ScoreError, match="unknown image-quality score 'sharpness'; allowed: contact_fraction"):
        get_score("sharpness")
    with pytest.raises(ScoreError, match="already registered"):
        register_score("mean_confidence")(lambda image, conf: (0.0, set()))


def test_a_plugged_in_score_is_computed_with_the_others(linear_quality):
    register_score("top_row_confidence")(lambda image, conf: (float(conf[1].mean()), set()))
    try:
        rep = linear_quality.evaluate(linear_quality.pose_at(0.0, 0.0))
        assert 0.5 < rep.scores["top_row_confidence"] <= 1.0
    finally:
        unregister_score("top_row_confidence")


@pytest.mark.parametrize(
    "result, said",
    [
        ((float("nan"), set()), "returned the value nan"),
        ((float("inf"), set()), "returned the value inf"),
        ((True, set()), "returned the value True"),
        (("0.5", set()), "returned the value '0.5'"),
        ((0.5, {1}), "returned the flags {1}"),
        (0.5, "returned float 0.5"),  # a bare float broke every later evaluation with a TypeError
    ],
)
def test_a_plug_in_score_s_result_is_checked_at_each_evaluation(linear_quality, result, said):
    register_score("lab_score")(lambda image, conf: result)
    try:
        with pytest.raises(ScoreError, match=rf"image-quality score 'lab_score' {re.escape(said)}; a score returns \(value, flags\)"):
            linear_quality.evaluate(linear_quality.pose_at(0.0, 0.0))
    finally:
        unregister_score("lab_score")
    assert linear_quality.evaluate(linear_quality.pose_at(0.0, 0.0)).quality > 0  # the others, once it is gone


def test_a_score_s_name_is_one_word_and_its_function_callable():
    for name in (123, "", "two words", "a,b", None):
        with pytest.raises(ScoreError, match="name must be one word"):
            register_score(name)
    with pytest.raises(ScoreError, match="must be a function"):
        register_score("lab_not_callable")(0.5)
    assert "lab_not_callable" not in available_scores()
    with pytest.raises(ScoreError, match=r"unknown image-quality score \['x'\]"):
        get_score(["x"])  # unhashable: was a TypeError


def test_no_contact_gives_zero_with_a_flag_never_nan(linear_quality):
    rep = linear_quality.evaluate(linear_quality.pose_at(0.0, 0.0, indentation_m=-3e-3))
    assert rep.flags == ["no_contact"]
    assert rep.quality == 0.0 and all(v == 0.0 for v in rep.scores.values())
    assert not rep.confidence.any()


def test_a_target_out_of_view_gives_zero_with_a_flag(planar):
    from imaging.quality import ImageQuality
    from imaging.transducer import transducer_for
    from sim.probes import LINEAR

    shallow = ImageQuality(planar, LINEAR, seed=0, transducer=transducer_for(LINEAR, depth_m=0.015))  # above the bladder
    rep = shallow.evaluate(shallow.pose_at(0.0, 0.0))
    assert rep.quality == 0.0 and "target_not_in_view" in rep.flags
    assert all(math.isfinite(v) for v in rep.scores.values())
