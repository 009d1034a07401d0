"""imaging/confidence.py: the random-walk confidence map on images with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imaging.confidence import SOLVERS, ConfidenceMap
from imaging.errors import ImagingConfigError


def _brute_force_system(img, alpha=2.0, beta=90.0, gamma=0.05, eps=1e-6):
    """The Dirichlet system of Karamalis et al. built edge by edge (dense; small images only)."""
    n_s, n_l = img.shape
    c = img * np.exp(-alpha * np.linspace(0, 1, n_s))[:, None]
    edges = []
    for i in range(n_s):
        for j in range(n_l):
            for di, dj, g in ((1, 0, 0.0), (0, 1, gamma), (1, 1, math.sqrt(2) * gamma), (1, -1, math.sqrt(2) * gamma)):
                ii, jj = i + di, j + dj
                if 0 <= ii < n_s and 0 <= jj < n_l:
                    edges.append((i * n_l + j, ii * n_l + jj, abs(c[i, j] - c[ii, jj]), g))
    scale = max(e[2] for e in edges)
    W = np.zeros((n_s * n_l,) * 2)
    for a, b, d, g in edges:
        W[a, b] = W[b, a] = math.exp(-beta * (d / scale + g)) + eps
    L = np.diag(W.sum(axis=1)) - W
    unknown = np.arange(n_l, (n_s - 1) * n_l)
    top = np.arange(n_l)
    return L[np.ix_(unknown, unknown)], -L[np.ix_(unknown, top)] @ np.ones(n_l)


def test_the_banded_system_is_the_papers_laplacian():
    img = np.random.default_rng(0).random((7, 5))
    A, b = ConfidenceMap(smooth_px=0).system(img)
    A_ref, b_ref = _brute_force_system(img)
    assert np.allclose(A.toarray(), A_ref, atol=1e-14) and np.allclose(b, b_ref, atol=1e-14)


def test_every_solver_gives_the_same_map():
    img = np.random.default_rng(1).random((40, 24)).astype(np.float32)
    maps = {s: ConfidenceMap(solver=s, tol=1e-10).__call__(img).confidence for s in SOLVERS}
    for s in SOLVERS:
        assert np.allclose(maps[s], maps["spsolve"], atol=1e-6), s


def test_uniform_image_confidence_falls_monotonically_with_depth():
    res = ConfidenceMap()(np.full((64, 32), 0.5, dtype=np.float32))
    c = res.confidence
    assert np.all(np.diff(c, axis=0) < 0)  # strictly, in every column
    assert c[0].min() == 1.0 and c[-1].max() == 0.0
    assert res.residual < 1e-8


def test_confidence_collapses_below_a_bright_reflector_row():
    img = np.full((64, 32), 0.3, dtype=np.float32)
    img[20:22] = 1.0  # a strong specular reflector across the image
    c = ConfidenceMap(smooth_px=0)(img).confidence
    above, below = c[15].mean(), c[26].mean()
    assert below < 0.1 * above
    # ... and only below a partial reflector, not beside it.
    img2 = np.full((64, 32), 0.3, dtype=np.float32)
    img2[20:22, :12] = 1.0
    c2 = ConfidenceMap(smooth_px=0)(img2).confidence
    assert c2[30, :8].mean() < 0.2 * c2[30, 24:].mean()


def test_lines_that_send_nothing_have_low_confidence():
    # A speckled image: on a perfectly uniform one the max-normalised depth weighting makes every
    # vertical edge as "different" as the largest, and walks spread sideways.
    img = (0.5 + 0.1 * np.random.default_rng(3).standard_normal((64, 32))).astype(np.float32)
    src = np.ones(32)
    src[:10] = 0.0
    c = ConfidenceMap()(img, src).confidence
    assert c[0, :10].max() == 0.0 and c[5, :5].mean() < 0.2 * c[5, 20:].mean()
    assert not ConfidenceMap()(img, np.zeros(32)).confidence.any()
    half = ConfidenceMap()(img, np.full(32, 0.5)).confidence
    assert np.allclose(half, 0.5 * ConfidenceMap()(img).confidence)  # linear in the source values


def test_downsampling_keeps_the_shape_and_the_answer_close():
    img = np.random.default_rng(2).random((128, 64)).astype(np.float32)
    full = ConfidenceMap()(img).confidence
    half = ConfidenceMap(downsample=2)(img).confidence
    assert half.shape == full.shape
    assert np.mean(np.abs(half - full)) < 0.05


@pytest.mark.parametrize("kw, match", [(dict(solver="lu"), "unknown confidence-map solver 'lu'; allowed: banded"), (dict(beta=0.0), "beta"), (dict(downsample=0), "downsample"), (dict(alpha=float("nan")), "alpha")])
def test_bad_parameters_are_refused(kw, match):
    with pytest.raises(ImagingConfigError, match=match):
        ConfidenceMap(**kw)


def test_bad_images_are_refused():
    with pytest.raises(ImagingConfigError, match="NaN"):
        ConfidenceMap()(np.full((8, 8), np.nan))
    with pytest.raises(ImagingConfigError, match="at least 3 rows"):
        ConfidenceMap(downsample=4)(np.zeros((8, 8)))


def test_too_few_lines_are_refused_not_a_scipy_traceback():
    # Two columns left scipy's banded constructor with duplicate offsets (session 11).
    with pytest.raises(ImagingConfigError, match="3 lines after downsampling by 1, got 16 x 2"):
        ConfidenceMap()(np.ones((16, 2)))
    assert ConfidenceMap()(np.ones((16, 3))).confidence.shape == (16, 3)


def test_parameters_beyond_their_range_and_a_bad_initial_map_are_refused():
    img = np.random.default_rng(0).random((32, 16))
    # epsilon 1e308 gave a map of NaN; smooth_px 1e6 did not finish (OpenCV's ~6-sigma kernel).
    with pytest.raises(ImagingConfigError, match="epsilon must be at most 1, got 1e\\+308"):
        ConfidenceMap(epsilon=1e308)
    with pytest.raises(ImagingConfigError, match="smooth_px must be at most 100, got 1e\\+06"):
        ConfidenceMap(smooth_px=1e6)
    assert np.isfinite(ConfidenceMap(epsilon=1.0, smooth_px=100.0)(img).confidence).all()  # the bounds themselves work
    cm = ConfidenceMap(solver="cg")
    with pytest.raises(ImagingConfigError, match=r"x0 must be a finite initial map of the image's shape \(32, 16\), got shape \(3,\)"):
        cm(img, x0=np.zeros(3))
    with pytest.raises(ImagingConfigError, match="with NaN or infinity"):
        cm(img, x0=np.full((32, 16), np.nan))  # returned a map holding NaN
    good = cm(img, x0=cm(img).confidence).confidence
    assert np.allclose(good, cm(img).confidence, atol=1e-4)
    with pytest.raises(ImagingConfigError, match=r"2-D image \(samples x lines\), got shape \(0, 16\)"):
        cm(np.zeros((0, 16)))  # was a cv2.error
