"""The mean and SD every study reports (studies/sample_stats.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studies.sample_stats import mean_sd, mean_sd_text, sd_or_zero


def test_the_sd_is_the_sample_sd_and_undefined_for_one_run():
    values = [1.0, 2.0, 4.0, 7.0]
    mean, sd = mean_sd(values)
    assert mean == pytest.approx(3.5)
    assert sd == pytest.approx(np.std(values, ddof=1)) and sd != pytest.approx(np.std(values))  # not the population SD
    assert mean_sd([1.0, 3.0]) == (2.0, pytest.approx(math.sqrt(2.0)))
    assert mean_sd([4.0]) == (4.0, None)  # one run: no spread to report, not 0
    assert mean_sd([]) == (None, None)
    assert mean_sd(np.array([1.23456, 2.34567]), digits=3) == (1.79, 0.786)  # |difference| / sqrt(2) = 0.78567


def test_a_value_that_is_not_a_finite_number_is_refused():
    # A failed run counted as a result would move the mean silently.
    with pytest.raises(ValueError, match="finite numbers; got nan"):
        mean_sd([1.0, float("nan")])
    with pytest.raises(ValueError, match="got inf"):
        mean_sd([float("inf")])


def test_the_text_says_one_run_instead_of_a_zero_sd():
    assert mean_sd_text(2.5, 0.25) == "2.50 ± 0.25"
    assert mean_sd_text(2.5, 0.0) == "2.50 ± 0.00"  # runs that agreed exactly still read so
    assert mean_sd_text(*mean_sd([2.5])) == "2.50 (1 run)"
    assert mean_sd_text(None, None) == "n/a" and mean_sd_text(None, None, missing="—") == "—"
    assert mean_sd_text(1.23456, 0.5, 3, sep="±") == "1.235±0.500"
    assert sd_or_zero(None) == 0.0 and sd_or_zero(0.3) == 0.3


def test_a_table_that_gives_the_run_count_can_say_no_sd_its_own_way():
    assert mean_sd_text(4.81, None, sep="±", no_sd="±—") == "4.81±—"
