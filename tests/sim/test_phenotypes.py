"""Phenotypes (sim/phenotypes.py): values, named bodies, the --phenotype parser."""

from __future__ import annotations

import math

import pytest

from sim.errors import BodyError
from sim.phenotypes import NAMED_BODIES, PHENOTYPE_KEYS, Phenotype, named_phenotype, parse_phenotype_items


@pytest.mark.parametrize("bad", [-0.01, 1.01, math.nan, math.inf, "0.5", True])
def test_a_value_outside_zero_one_or_not_a_number_is_refused(bad):
    with pytest.raises(BodyError, match="weight"):
        Phenotype(weight=bad)


def test_named_bodies_differ_in_weight_and_build():
    h0, h1, h2 = (NAMED_BODIES[k] for k in ("H0", "H1", "H2"))
    assert h0.weight < h1.weight < h2.weight
    assert h2.proportions > h1.proportions
    assert len({h0, h1, h2}) == 3


def test_overrides_replace_only_the_given_keys():
    base = named_phenotype("H1")
    p = base.with_overrides({"weight": 0.9})
    assert p.weight == 0.9
    assert all(getattr(p, k) == getattr(base, k) for k in PHENOTYPE_KEYS if k != "weight")


def test_unknown_body_names_the_allowed_ones():
    with pytest.raises(BodyError, match="unknown body 'H9'; allowed: H0, H1, H2"):
        named_phenotype("H9")


def test_parse_phenotype_items():
    assert parse_phenotype_items(["weight=0.8", "age=0.7"]) == {"weight": 0.8, "age": 0.7}
    assert parse_phenotype_items(None) == {}


@pytest.mark.parametrize(
    "items, message",
    [
        (["weight"], "is not KEY=VALUE"),
        (["belly=0.3"], "unknown phenotype key 'belly'"),
        (["weight=heavy"], "is not a number"),
        (["weight=0.2", "weight=0.3"], "given twice"),
        (["weight=2"], r"out of range; allowed: \[0, 1\]"),
    ],
)
def test_bad_phenotype_items_get_one_line_errors(items, message):
    with pytest.raises(BodyError, match=message) as info:
        parse_phenotype_items(items)
    assert "\n" not in str(info.value)


def test_numpy_values_are_numbers_and_a_list_is_not_a_phenotype():
    import numpy as np
    import pytest

    from sim.errors import BodyError
    from sim.phenotypes import Phenotype

    assert Phenotype(weight=np.float32(0.5)).weight == 0.5  # was "not a finite number"
    assert type(Phenotype(weight=np.float32(0.5)).weight) is float  # one cache key for 0.5
    with pytest.raises(BodyError, match="a phenotype is a mapping of gender, .* got list"):
        Phenotype().with_overrides([("weight", 0.5)])  # was a bare TypeError
