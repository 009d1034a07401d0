"""The image half of the Pareto study's scan: :class:`imaging.quality.ImageQuality` at a reading.

The image is taken at the settled pose of the force reading
(:meth:`imaging.pose.ProbePose.from_reading`), scored with the imaging package's default image
objective (``target_confidence``: the confidence of the signal reaching the bladder, see
:mod:`imaging.scores`), and the share of scan lines in acoustic contact is reported beside it
(the ``contact_fraction`` outcome, for constraints).

The confidence map is solved with scipy's direct sparse solve on the image downsampled by 2
(:data:`CONFIDENCE`). It gives the imaging package's default scores (pyamg-preconditioned CG at
the same downsampling) within 2e-3 (``tests/studies/test_scan_image.py``) and, inside this
study's worker processes on the shared 2-core machine, took about 0.05 s per image and map
against about 0.9 s for the default (``ImageQuality.at_angles`` timed over 9 out-of-plane tilts;
the imaging benchmark, ``benchmarks/imaging_speed.py``, times both solvers in steady state).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from imaging.confidence import ConfidenceMap
from imaging.pose import ProbePose
from imaging.quality import ImageQuality
from imaging.scores import DEFAULT_SCORE
from sim.probes import ProbeGeometry
from sim.sensing import Reading
from studies.scan_objective import ImageScorer

IMAGE_SCORE = DEFAULT_SCORE
r"""The study's image objective: the imaging package's default score."""

CONFIDENCE = {"solver": "spsolve", "downsample": 2}
r"""The confidence-map solver of the study (Karamalis' alpha, beta, gamma defaults)."""


def image_scorer(scene, probe: ProbeGeometry, seed: int, score: str = IMAGE_SCORE) -> ImageScorer:
    """``scorer(reading, in_plane_deg, out_plane_deg) -> (quality, contact_fraction, info)``.

    Args:
        scene: the scene the simulator presses on (its anatomy gives the image).
        probe: the probe.
        seed: seeds the speckle field and the image noise.
        score: a registered image-quality score (:func:`imaging.scores.available_scores`).
    """
    quality = ImageQuality(scene, probe, score=score, seed=seed, confidence=ConfidenceMap(**CONFIDENCE))

    def score_reading(reading: Reading, in_plane_deg: float, out_plane_deg: float) -> tuple[float, float, dict[str, Any]]:
        report = quality.evaluate(ProbePose.from_reading(scene, probe, reading))
        info = {"scores": {k: float(v) for k, v in report.scores.items()}, "flags": list(report.flags),
                "ms_image": report.ms_image, "ms_confidence": report.ms_confidence}
        return float(report.quality), float(report.scores["contact_fraction"]), info

    return score_reading


def bmode_at(config: dict[str, Any], angles_deg: dict[str, float], seed: int) -> np.ndarray:
    """The 8-bit B-mode image (``n_samples x n_lines``) at the angles, for thumbnails.

    Geometry-only pose (:meth:`ImageQuality.pose_at`, the default indentation), so no force
    simulation is needed to draw a figure.
    """
    from sim.probes import get_probe
    from studies.paper_run import config_key as _key, scene_for

    probe = get_probe(_key(config, "probe"))
    scene = scene_for(_key(config, "surface"), friction=0.0)
    quality = ImageQuality(scene, probe, seed=seed, confidence=ConfidenceMap(**CONFIDENCE))
    pose = quality.pose_at(_key(angles_deg, "in_plane"), _key(angles_deg, "out_plane"))
    return quality.evaluate(pose).image.to_uint8()
