"""Acoustic contact of each transducer element with the skin.

An element sends and receives through the skin only where the face touches it (through a thin
film of gel). For every element, points across its face (:meth:`Transducer.element_points`)
cast rays along the probe axis onto the scene's surface (trimesh, Embree when installed); the
*gap* is the distance from the point to the surface along the axis, negative where the face is
pressed into the tissue. The face couples where the gap is at most
:data:`DEFAULT_GAP_THRESHOLD_M`; an element's *coupled fraction* is the share of its width that
couples (the gap interpolated linearly between its points, so the fraction moves continuously
with the pose), and its line carries signal in proportion to it. A line whose element has no coupled point
is *lost*: it gives no signal. Tilting a flat probe on a flat surface therefore loses the lines at
the lifted edge (in-plane tilt, along the array), while an out-plane tilt lifts one side of every
element and only thins their coupling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from imaging.errors import ImagingConfigError
from imaging.pose import RAY_BACK_M, ProbePose
from imaging.transducer import Transducer

#: Largest face-to-skin gap that still couples, metres: a film of gel.
DEFAULT_GAP_THRESHOLD_M = 0.5e-3
#: Slack on the threshold, metres: a face held exactly 0.5 mm off the skin measures a gap of
#: 0.5000000000000004 mm through the ray cast, and must couple as documented ("at most").
_GAP_SLACK_M = 1.0e-9


@dataclass(frozen=True)
class AcousticContact:
    """Per-element coupling at one pose.

    Attributes:
        gaps_m: ``(n_lines, elevation_samples)`` face-to-skin gaps along the probe axis, metres
            (negative: pressed in; ``inf``: the ray misses the surface).
        threshold_m: the coupling threshold used.
    """

    gaps_m: np.ndarray
    threshold_m: float

    @property
    def coupled_fraction(self) -> np.ndarray:
        """``(n_lines,)`` share of each element's width that couples, ``0..1``.

        Between two neighbouring face points the gap is taken as linear, so a segment whose ends
        straddle the threshold couples over the part below it.
        """
        g = np.where(np.isfinite(self.gaps_m), self.gaps_m, 1e3)
        threshold = self.threshold_m + _GAP_SLACK_M
        if g.shape[1] == 1:
            return (g[:, 0] <= threshold).astype(float)
        a, b = g[:, :-1], g[:, 1:]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        span = np.where(hi > lo, hi - lo, 1.0)
        part = np.clip((threshold - lo) / span, 0.0, 1.0)
        part = np.where(hi > lo, part, (lo <= threshold).astype(float))
        return part.mean(axis=1)

    @property
    def in_contact(self) -> np.ndarray:
        """``(n_lines,)`` bool: the element has at least one coupled point."""
        return self.coupled_fraction > 0

    @property
    def fraction_in_contact(self) -> float:
        """Share of the lines in contact, ``0..1``."""
        return float(np.mean(self.in_contact))


def acoustic_contact(scene, transducer: Transducer, pose: ProbePose, threshold_m: float = DEFAULT_GAP_THRESHOLD_M) -> AcousticContact:
    """The :class:`AcousticContact` of every element of ``transducer`` at ``pose``.

    Args:
        scene: a :class:`sim.scenes.Scene` (its cached ray engine on the surface mesh).
        transducer: the array.
        pose: the probe pose (world).
        threshold_m: largest gap that couples, metres, ``>= 0``.

    Raises:
        ImagingConfigError: a negative or non-finite threshold.
    """
    if not (math.isfinite(threshold_m) and threshold_m >= 0):
        raise ImagingConfigError(f"contact gap threshold must be a finite number >= 0 m, got {threshold_m}")
    pts = transducer.element_points()
    shape = pts.shape[:2]
    world = pose.to_world(pts.reshape(-1, 3))
    axis = pose.axis
    origins = world - RAY_BACK_M * axis
    locations, index_ray, _ = scene.ray_engine.intersects_location(origins, np.tile(axis, (len(origins), 1)), multiple_hits=False)
    gaps = np.full(len(origins), np.inf)
    if len(locations):
        gaps[index_ray] = np.einsum("ij,j->i", locations - origins[index_ray], axis) - RAY_BACK_M
    return AcousticContact(gaps_m=gaps.reshape(shape), threshold_m=float(threshold_m))
