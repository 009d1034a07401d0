"""Named image-quality scores, computed from a B-mode image and its confidence map.

Every score maps ``(image, confidence) -> (value, flags)``: a finite float, larger is better (the
built-ins' are in ``[0, 1]`` but the CNR's, which is not bounded above), and a set of flags saying
why a value is degenerate; a plug-in's result is checked at each evaluation (:func:`evaluate_score`).
Scores are looked up by name (:func:`get_score`) and registered with :func:`register_score`,
which refuses a second registration of a name. Built-ins:

* ``target_confidence`` (**the default image objective**, :data:`DEFAULT_SCORE`): the confidence
  of the signal that reaches the target (the bladder), i.e. the mean over the target's pixels of
  the confidence just above the target's proximal wall on their scan line. It falls where a
  shadow covers the target, where lines lose contact and where the target leaves the image. The
  target is anechoic: inside it the random walk meets no echo, and its confidence there is set by
  which sinks the anechoic region happens to touch (a shadow column reaching the bottom of the
  image drains the whole bladder at once), a step in the pose rather than a measure of it; the
  proximal wall is where the signal's confidence is read. On anatomy without a target it is the
  mean confidence of the whole image (flag ``no_target``); with a target that is not in the image
  it is 0 (flag ``target_not_in_view``).
* ``target_mean_confidence``: the mean confidence over the target's own pixels (the literal
  reading; see above for why it is not the default).
* ``mean_confidence``: the mean confidence of the whole image.
* ``target_cnr``: contrast-to-noise ratio ``|mu_b - mu_t| / sqrt(s_t^2 + s_b^2)`` of the
  log-compressed image between the target and the tissue around it (the rows the target spans,
  lines in contact, gel excluded); 0 without a target in view.
* ``contact_fraction``: the share of scan lines in acoustic contact.

An image with no line in contact scores 0 on every score, with the flag ``no_contact``.
"""

from __future__ import annotations

import math
import numbers
from typing import Callable

import numpy as np

from imaging.bmode import BModeImage
from imaging.errors import ScoreError
from imaging.raycast import GEL

ScoreFn = Callable[[BModeImage, np.ndarray], tuple[float, set[str]]]

#: The default image objective.
DEFAULT_SCORE = "target_confidence"

_SCORES: dict[str, ScoreFn] = {}


def register_score(name: str) -> Callable[[ScoreFn], ScoreFn]:
    """Decorator registering ``fn(image, confidence) -> (value, flags)`` as score ``name``.

    ``value`` must be a finite real number, larger better; ``flags`` a set of strings (checked at
    each evaluation, :func:`evaluate_score`).

    Raises:
        ScoreError: ``name`` is not one word (a non-empty string without whitespace or commas:
            it is a ``--score`` value and a key of the JSON), or is already registered; ``fn``
            is not callable.
    """
    if not isinstance(name, str) or not name or any(c.isspace() or c == "," for c in name):
        raise ScoreError(f"an image-quality score's name must be one word (no whitespace or commas); got {name!r}")

    def decorate(fn: ScoreFn) -> ScoreFn:
        if not callable(fn):
            raise ScoreError(f"image-quality score {name!r} must be a function (image, confidence) -> (value, flags); got {type(fn).__name__}")
        if name in _SCORES:
            raise ScoreError(f"image-quality score {name!r} is already registered")
        _SCORES[name] = fn
        return fn

    return decorate


def unregister_score(name: str) -> None:
    """Remove score ``name`` (plug-ins and tests); built-ins may be removed too."""
    _SCORES.pop(name, None)


def available_scores() -> list[str]:
    """Names of the registered scores."""
    return sorted(_SCORES)


def get_score(name: str) -> ScoreFn:
    """The score called ``name``.

    Raises:
        ScoreError: unknown name (the message lists the registered ones).
    """
    if not isinstance(name, str) or name not in _SCORES:
        raise ScoreError(f"unknown image-quality score {_short(name)}; allowed: {', '.join(available_scores())}")
    return _SCORES[name]


def evaluate_score(name: str, image: BModeImage, confidence: np.ndarray) -> tuple[float, set[str]]:
    """Score ``name`` of ``image`` and its ``confidence`` map, its result checked.

    Raises:
        ScoreError: unknown name, or a result that is not ``(finite real number, set of str)``
            (a plug-in's NaN became the objective's value, and a bare float broke every
            evaluation with a ``TypeError``).
    """
    result = get_score(name)(image, confidence)
    shape = "a score returns (value, flags): a finite real number and a set of strings"
    if not (isinstance(result, tuple) and len(result) == 2):
        raise ScoreError(f"image-quality score {name!r} returned {type(result).__name__} {_short(result)}; {shape}")
    value, flags = result
    if isinstance(value, np.ndarray) and value.size == 1:
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
        raise ScoreError(f"image-quality score {name!r} returned the value {_short(value)}; {shape}")
    if not isinstance(flags, (set, frozenset, list, tuple)) or not all(isinstance(f, str) for f in flags):
        raise ScoreError(f"image-quality score {name!r} returned the flags {_short(flags)}; {shape}")
    return float(value), set(flags)


def _short(value: object) -> str:
    return " ".join(repr(value).split())[:60]


def _finite(v: float) -> float:
    return float(v) if np.isfinite(v) else 0.0


def _proximal_confidence(image: BModeImage, confidence: np.ndarray) -> float:
    """Mean over the target's pixels of the confidence where their scan line enters the target."""
    t = image.target
    n_per_line = t.sum(axis=0)
    lines = np.flatnonzero(n_per_line)
    first = np.argmax(t[:, lines], axis=0)  # first target sample of each line
    above = np.maximum(first - 1, 0)  # the sample just above the proximal wall
    return float(np.sum(confidence[above, lines] * n_per_line[lines]) / np.sum(n_per_line[lines]))


@register_score("target_confidence")
def target_confidence(image: BModeImage, confidence: np.ndarray) -> tuple[float, set[str]]:
    """Confidence of the signal that reaches the target (see the module docstring)."""
    if not image.info.get("has_target", bool(image.target.any())):
        return _finite(confidence.mean()), {"no_target"}
    if not image.target.any():
        return 0.0, {"target_not_in_view"}
    return _finite(_proximal_confidence(image, confidence)), set()


@register_score("target_mean_confidence")
def target_mean_confidence(image: BModeImage, confidence: np.ndarray) -> tuple[float, set[str]]:
    """Mean confidence over the target's own pixels (the random walk inside it)."""
    if not image.info.get("has_target", bool(image.target.any())):
        return _finite(confidence.mean()), {"no_target"}
    if not image.target.any():
        return 0.0, {"target_not_in_view"}
    return _finite(confidence[image.target].mean()), set()


@register_score("mean_confidence")
def mean_confidence(image: BModeImage, confidence: np.ndarray) -> tuple[float, set[str]]:
    """Mean confidence of the whole image."""
    return _finite(confidence.mean()), set()


@register_score("target_cnr")
def target_cnr(image: BModeImage, confidence: np.ndarray) -> tuple[float, set[str]]:
    """Contrast-to-noise ratio of the target against the tissue at its depths."""
    if not image.info.get("has_target", bool(image.target.any())):
        return 0.0, {"no_target"}
    lines = image.contact.in_contact[None, :]
    target = image.target & lines
    if not target.any():
        return 0.0, {"target_not_in_view"}
    rows = target.any(axis=1)[:, None]
    around = rows & lines & ~image.target & (image.medium != GEL)
    if np.count_nonzero(around) < 2:
        return 0.0, {"no_background"}
    t, b = image.image[target], image.image[around]
    return _finite(abs(b.mean() - t.mean()) / np.sqrt(t.var() + b.var() + 1e-12)), set()


@register_score("contact_fraction")
def contact_fraction(image: BModeImage, confidence: np.ndarray) -> tuple[float, set[str]]:
    """Share of the scan lines in acoustic contact."""
    return image.contact.fraction_in_contact, set()
