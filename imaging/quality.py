"""Image quality at a probe pose: render, confidence map, score, in one callable.

This is the image objective's API (what ``studies`` and the MOBO loop call)::

    from imaging import ImageQuality
    quality = ImageQuality(scene, probe, score="target_confidence", seed=0)
    q = quality.at_angles(0.0, 8.0)            # fast path: geometry only, no force simulation
    q = quality.at_reading(reading)            # at a simulator's settled Reading (its pose)
    q = quality(pose)                          # at any imaging.pose.ProbePose
    report = quality.evaluate(pose)            # everything: all scores, flags, image, map, timings

A value is a float, larger is better, never NaN; an image with no line in contact gives 0 and the
flag ``no_contact``. ``ImageQuality`` builds the scene's anatomy, ray engines and speckle field
once; each evaluation then costs one render and one confidence solve
(``benchmarks/imaging_speed.py``). The default confidence map solves on the image downsampled by 2
(:data:`DEFAULT_DOWNSAMPLE`), for speed inside a BO loop.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from imaging.anatomy import Anatomy
from imaging.bmode import BModeImage, BModeRenderer, BModeSettings
from imaging.confidence import ConfidenceMap
from imaging.errors import ImagingConfigError
from imaging.pose import DEFAULT_INDENTATION_M, ProbePose
from imaging.scores import DEFAULT_SCORE, available_scores, evaluate_score, get_score
from imaging.transducer import Transducer, transducer_for
from sim.probes import ProbeGeometry
from sim.scenes import Scene

#: Downsampling of the confidence solve in :class:`ImageQuality` (1: full resolution).
DEFAULT_DOWNSAMPLE = 2


@dataclass
class QualityReport:
    """Everything one evaluation computed.

    Attributes:
        quality: the selected score's value.
        score: the selected score's name.
        scores: every registered score's value, by name.
        flags: sorted reasons a value is degenerate (``no_contact``, ``no_target``,
            ``target_not_in_view`` ...), over all scores.
        image: the rendered B-mode image (scan-line space).
        confidence: ``n_samples x n_lines`` confidence map.
        ms_image: wall time of the render, milliseconds.
        ms_confidence: wall time of the confidence map, milliseconds.
    """

    quality: float
    score: str
    scores: dict[str, float]
    flags: list[str]
    image: BModeImage = field(repr=False)
    confidence: np.ndarray = field(repr=False)
    ms_image: float = 0.0
    ms_confidence: float = 0.0

    def as_dict(self) -> dict:
        """The JSON contract of ``python -m imaging.render --json`` (without the arrays)."""
        contact = self.image.contact
        return {
            "quality": round(float(self.quality), 6),
            "score": self.score,
            "scores": {k: round(float(v), 6) for k, v in self.scores.items()},
            "flags": self.flags,
            "ms_image": round(self.ms_image, 3),
            "ms_confidence": round(self.ms_confidence, 3),
            "shape": list(self.image.shape),
            "lines_in_contact": int(np.count_nonzero(contact.in_contact)),
            "angles_deg": {"in_plane": self.image.pose.angles_deg[0], "out_plane": self.image.pose.angles_deg[1]},
        }


class ImageQuality:
    """A named image-quality score of the synthetic image at a probe pose.

    Args:
        scene: a :class:`sim.scenes.Scene`.
        probe: a :class:`sim.probes.ProbeGeometry`.
        score: the score returned by calls (:func:`imaging.scores.available_scores`).
        seed: seeds the speckle field and the electronic noise.
        transducer: scan-line settings (default: :func:`imaging.transducer.transducer_for`,
            128 lines x 256 samples).
        settings: B-mode formation parameters.
        confidence: the confidence-map operator (default: Karamalis' parameters, downsampled by
            :data:`DEFAULT_DOWNSAMPLE`).
        anatomy: the anatomy (default: the scene's registered one).

    Raises:
        ScoreError: unknown ``score``.
        ImagingConfigError: a scene, probe, transducer, settings, confidence map or anatomy of
            the wrong type, or a seed that is not an integer in [0, 2**63).
    """

    def __init__(
        self,
        scene,
        probe,
        score: str = DEFAULT_SCORE,
        seed: int = 0,
        transducer: Transducer | None = None,
        settings: BModeSettings | None = None,
        confidence: ConfidenceMap | None = None,
        anatomy: Anatomy | None = None,
    ) -> None:
        get_score(score)  # fail early on an unknown name
        if not isinstance(scene, Scene):
            raise ImagingConfigError(f"scene must be a sim.scenes.Scene, got {type(scene).__name__}")
        if not isinstance(probe, ProbeGeometry):
            raise ImagingConfigError(f"probe must be a sim.probes.ProbeGeometry (sim.probes.get_probe), got {type(probe).__name__}")
        for name, value, kind in (("transducer", transducer, Transducer), ("settings", settings, BModeSettings), ("confidence", confidence, ConfidenceMap), ("anatomy", anatomy, Anatomy)):
            if value is not None and not isinstance(value, kind):
                raise ImagingConfigError(f"{name} must be an imaging {kind.__name__} or None, got {type(value).__name__} {value!r:.40}")
        self.scene = scene
        self.probe = probe
        self.score = score
        self.transducer = transducer or transducer_for(probe)
        self.renderer = BModeRenderer(scene, self.transducer, anatomy=anatomy, settings=settings, seed=seed)
        self.confidence_map = confidence or ConfidenceMap(downsample=DEFAULT_DOWNSAMPLE)
        self._has_target = self.renderer.anatomy.has_target

    def reset(self, seed: int | None = None) -> None:
        """Re-seed the electronic noise (default: the constructor's seed; the speckle field is
        fixed at construction)."""
        self.renderer.reset(seed)

    def evaluate(self, pose: ProbePose) -> QualityReport:
        """Render at ``pose``, compute the confidence map and every score."""
        image = self.renderer.render(pose)
        image.info["has_target"] = self._has_target
        flags: set[str] = set()
        in_contact = image.contact.in_contact
        if not in_contact.any():
            t0 = time.perf_counter()
            conf = np.zeros(image.shape)
            ms_c = (time.perf_counter() - t0) * 1e3
            scores = {name: 0.0 for name in available_scores()}
            flags.add("no_contact")
        else:
            res = self.confidence_map(image.image, image.contact.coupled_fraction)
            conf, ms_c = res.confidence, res.ms
            scores = {}
            for name in available_scores():
                value, f = evaluate_score(name, image, conf)
                scores[name] = value
                flags |= f
        return QualityReport(
            quality=scores[self.score],
            score=self.score,
            scores=scores,
            flags=sorted(flags),
            image=image,
            confidence=conf,
            ms_image=image.ms,
            ms_confidence=ms_c,
        )

    def __call__(self, pose: ProbePose) -> float:
        """The selected score at ``pose``."""
        return self.evaluate(pose).quality

    def pose_at(self, in_plane_deg: float, out_plane_deg: float, indentation_m: float = DEFAULT_INDENTATION_M) -> ProbePose:
        """The pose at the angles, pressed ``indentation_m`` into the surface (no force simulation)."""
        return ProbePose.at_angles(self.scene, self.probe, in_plane_deg, out_plane_deg, indentation_m)

    def at_angles(self, in_plane_deg: float, out_plane_deg: float, indentation_m: float = DEFAULT_INDENTATION_M) -> float:
        """Fast path: the score at the angles, from geometry alone (see :meth:`ProbePose.at_angles`).

        Raises:
            NoContactError: no ray from the face along the axis meets the surface.
        """
        return self(self.pose_at(in_plane_deg, out_plane_deg, indentation_m))

    def at_reading(self, reading) -> float:
        """The score at the settled pose of a simulator :class:`~sim.sensing.Reading`.

        Raises:
            NoContactError: the reading has no contact.
            ImagingConfigError: its penetration is beyond 20 mm or not a number.
        """
        return self(ProbePose.from_reading(self.scene, self.probe, reading))
