"""Body phenotypes: the six anny parameters, the named bodies H0, H1, H2 and their parsing.

anny (NAVER Labs, Apache-2.0 code, CC0 MakeHuman assets) shapes a body from six phenotype values,
each in ``[0, 1]`` and interpolated between MakeHuman's blend-shape anchors:

* ``gender``: 0 male, 1 female.
* ``age``: anchors newborn (-1/3), baby (0), child (1/3), young adult (2/3), old (1); adults are
  ``2/3 <= age <= 1``.
* ``muscle``: 0 minimal, 0.5 average, 1 maximal muscle tone.
* ``weight``: 0 minimal, 0.5 average, 1 maximal body fat.
* ``height``: 0 short, 1 tall.
* ``proportions``: 0 idealised, 1 uncommon (irregular) proportions.

The named bodies stand in for the paper's three SMPL-X subjects (H0, H1, H2; the paper's H2, its
"H3" in the text, had the most irregular surface). Their anthropometry (anny's own measurements,
``python -m sim.bodies --describe``) is in the README's Bodies section:

====  ====================================  ======  ======  =====  ======  ======  ===========
body  description                           gender  age     muscle weight  height  proportions
====  ====================================  ======  ======  =====  ======  ======  ===========
H0    slim young woman                      1.0     0.70    0.30   0.15    0.50    0.50
H1    average adult man                     0.0     0.75    0.50   0.50    0.35    0.50
H2    older man, high BMI, uncommon build   0.0     0.90    0.20   1.00    0.40    1.00
====  ====================================  ======  ======  =====  ======  ======  ===========
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, replace
from typing import Mapping

from sim.errors import BodyError

#: anny's phenotype parameters, in the order they are stored and hashed.
PHENOTYPE_KEYS: tuple[str, ...] = ("gender", "age", "muscle", "weight", "height", "proportions")


@dataclass(frozen=True)
class Phenotype:
    """One anny phenotype; every value in ``[0, 1]`` (see the module docstring for meanings).

    Raises:
        BodyError: a value that is not a finite number in ``[0, 1]``.
    """

    gender: float = 0.5
    age: float = 0.75
    muscle: float = 0.5
    weight: float = 0.5
    height: float = 0.5
    proportions: float = 0.5

    def __post_init__(self) -> None:
        for key in PHENOTYPE_KEYS:
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):  # numpy's too
                raise BodyError(f"phenotype {key}={value!r} is not a finite number; allowed: a number in [0, 1]")
            if not 0.0 <= float(value) <= 1.0:
                raise BodyError(f"phenotype {key}={value!r} is out of range; allowed: [0, 1]")
            object.__setattr__(self, key, float(value))

    def as_dict(self) -> dict[str, float]:
        """``{key: value}`` in :data:`PHENOTYPE_KEYS` order."""
        return asdict(self)

    def with_overrides(self, overrides: Mapping[str, float] | None) -> Phenotype:
        """A copy with some values replaced.

        Raises:
            BodyError: an unknown key or a bad value.
        """
        if not overrides:
            return self
        if not isinstance(overrides, Mapping):
            raise BodyError(f"a phenotype is a mapping of {', '.join(PHENOTYPE_KEYS)} to numbers in [0, 1], got {type(overrides).__name__}")
        unknown = sorted(set(overrides) - set(PHENOTYPE_KEYS))
        if unknown:
            raise BodyError(f"unknown phenotype key {unknown[0]!r}; allowed: {', '.join(PHENOTYPE_KEYS)}")
        return replace(self, **{k: overrides[k] for k in overrides})


#: The named bodies (see the module docstring).
NAMED_BODIES: dict[str, Phenotype] = {
    "H0": Phenotype(gender=1.0, age=0.70, muscle=0.30, weight=0.15, height=0.50, proportions=0.50),
    "H1": Phenotype(gender=0.0, age=0.75, muscle=0.50, weight=0.50, height=0.35, proportions=0.50),
    "H2": Phenotype(gender=0.0, age=0.90, muscle=0.20, weight=1.00, height=0.40, proportions=1.00),
}

#: One-line descriptions of the named bodies.
BODY_DESCRIPTIONS: dict[str, str] = {
    "H0": "slim young woman",
    "H1": "average adult man",
    "H2": "older man, high BMI, uncommon proportions",
}


def named_phenotype(name: str) -> Phenotype:
    """The phenotype of a named body.

    Raises:
        BodyError: an unknown name.
    """
    try:
        return NAMED_BODIES[name]
    except KeyError:
        raise BodyError(f"unknown body {name!r}; allowed: {', '.join(NAMED_BODIES)}") from None


def parse_phenotype_items(items: list[str] | None) -> dict[str, float]:
    """``["weight=0.8", "age=0.7"]`` (the ``--phenotype`` flag) to ``{"weight": 0.8, "age": 0.7}``.

    Raises:
        BodyError: an item without ``=``, an unknown key, a value that is not a number, a key
            given twice.
    """
    out: dict[str, float] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep:
            raise BodyError(f"--phenotype {item!r} is not KEY=VALUE; keys: {', '.join(PHENOTYPE_KEYS)}")
        if key not in PHENOTYPE_KEYS:
            raise BodyError(f"unknown phenotype key {key!r}; allowed: {', '.join(PHENOTYPE_KEYS)}")
        if key in out:
            raise BodyError(f"phenotype key {key!r} given twice")
        try:
            value = float(text)
        except ValueError:
            raise BodyError(f"phenotype {key}={text!r} is not a number; allowed: a number in [0, 1]") from None
        out[key] = value
    Phenotype().with_overrides(out)  # validates the values
    return out
