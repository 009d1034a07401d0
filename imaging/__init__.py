"""Synthetic ultrasound imaging from the probe pose and the scene geometry.

A ray-cast B-mode proxy (:mod:`imaging.bmode`), random-walk confidence maps
(:mod:`imaging.confidence`, Karamalis et al. 2012), named image-quality scores
(:mod:`imaging.scores`) and the callable that composes them (:class:`ImageQuality`)::

    quality = ImageQuality(scene, probe, score="target_confidence", seed=0)
    q = quality.at_angles(in_plane_deg, out_plane_deg)   # or quality.at_reading(reading), quality(pose)

The core depends on ``sim`` for geometry only (scenes, probes, frames, ray engines), never on
``rusopt_mobo``; the ``python -m imaging.render`` front end also drives sim's force simulator to
image at its settled pose.
"""

# First: a Ctrl-C while ``python -m imaging.X`` imports is one line, not a traceback (sim/__init__.py).
import sim  # noqa: F401
from imaging.anatomy import Anatomy, anatomy_for, register_anatomy, registered_anatomies, unregister_anatomy
from imaging.bmode import BModeImage, BModeRenderer, BModeSettings
from imaging.confidence import SOLVERS, ConfidenceMap, confidence_map
from imaging.contact import AcousticContact, acoustic_contact
from imaging.errors import AnatomyError, ImagingConfigError, ImagingError, NoContactError, ScoreError, TissueError
from imaging.pose import ProbePose
from imaging.quality import DEFAULT_DOWNSAMPLE, ImageQuality, QualityReport
from imaging.scan_conversion import ScanConverter
from imaging.scores import DEFAULT_SCORE, available_scores, get_score, register_score, unregister_score
from imaging.transducer import Transducer, transducer_for

__all__ = [
    "AcousticContact",
    "Anatomy",
    "AnatomyError",
    "BModeImage",
    "BModeRenderer",
    "BModeSettings",
    "ConfidenceMap",
    "DEFAULT_DOWNSAMPLE",
    "DEFAULT_SCORE",
    "ImageQuality",
    "ImagingConfigError",
    "ImagingError",
    "NoContactError",
    "ProbePose",
    "QualityReport",
    "SOLVERS",
    "ScanConverter",
    "ScoreError",
    "TissueError",
    "Transducer",
    "acoustic_contact",
    "anatomy_for",
    "available_scores",
    "confidence_map",
    "get_score",
    "register_anatomy",
    "register_score",
    "registered_anatomies",
    "transducer_for",
    "unregister_anatomy",
    "unregister_score",
]

del sim  # imported first for its side effect (above), not as an attribute of imaging
