"""Tests of studies/scan_image.py: the Pareto study's image score at a pose."""

import numpy as np
import pytest

from imaging.confidence import ConfidenceMap
from imaging.quality import ImageQuality
from sim.probes import get_probe
from sim.scenes import PlanarPhantom
from studies.pareto_protocol import Settings, scene_config
from studies.scan_image import CONFIDENCE, bmode_at


@pytest.fixture(scope="module")
def study_quality():
    """The image score as the study computes it (spsolve on the image downsampled by 2)."""
    return ImageQuality(PlanarPhantom(), get_probe("linear"), seed=0, confidence=ConfidenceMap(**CONFIDENCE))


@pytest.mark.slow
def test_study_solver_gives_the_imaging_default_scores(study_quality):
    # The imaging package's default confidence solver (pyamg-preconditioned CG): same scores.
    default = ImageQuality(study_quality.scene, study_quality.probe, seed=0)
    for out_plane in (0.0, 9.0):
        assert study_quality.at_angles(0.0, out_plane) == pytest.approx(default.at_angles(0.0, out_plane), abs=2e-3)


def test_image_score_trades_off_against_the_normal(study_quality):
    # The pubic arch's shadow at the normal: the score is higher at +9 deg out of plane than at 0.
    assert study_quality.at_angles(0.0, 9.0) > study_quality.at_angles(0.0, 0.0) + 0.05


def test_bmode_thumbnail_is_an_8_bit_image():
    img = bmode_at(scene_config(Settings()), {"in_plane": 0.0, "out_plane": 5.0}, seed=0)
    assert img.dtype == np.uint8 and img.ndim == 2
    assert 10 < float(img.mean()) < 245


def test_a_surface_with_parameters_is_imaged_and_one_without_them_is_named():
    # bmode_at and open_scan_objective built every surface as {"kind": name}: "tilted" raised
    # KeyError: 'tilt_deg', "rough" KeyError: 'seed'.
    from studies.errors import StudyConfigError

    angles = {"in_plane": 0.0, "out_plane": 0.0}
    tilted = bmode_at({"probe": "linear", "surface": {"kind": "tilted", "tilt_deg": [10.0, 0.0]}}, angles, seed=0)
    planar = bmode_at({"probe": "linear", "surface": "planar"}, angles, seed=0)
    assert tilted.shape == planar.shape and not np.array_equal(tilted, planar)
    for surface, said in [("tilted", "surface 'tilted' needs 'tilt_deg' in its entry"), ("rough", "surface 'rough' needs 'seed'"),
                          ({"kind": "body"}, "surface 'body' needs 'body', 'region'"), ("moon", "unknown surface kind 'moon'")]:
        with pytest.raises(StudyConfigError, match=said):
            bmode_at({"probe": "linear", "surface": surface}, angles, seed=0)
    with pytest.raises(StudyConfigError, match=r"the configuration needs 'probe'; it has \['surface'\]"):
        bmode_at({"surface": "planar"}, angles, seed=0)
    with pytest.raises(StudyConfigError, match="the configuration needs 'out_plane'"):
        bmode_at({"probe": "linear", "surface": "planar"}, {"in_plane": 0.0}, seed=0)
