"""imaging/quality.py: the image objective at probe poses (the issue's Must-show items)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imaging.quality import ImageQuality
from sim.probes import LINEAR
from sim.scenes import PlanarPhantom, RoughPhantom, TiltedPhantom
from sim.simulator import ProbeSimulator


def test_all_lines_at_the_normal_lines_lost_and_score_down_at_10_deg_in_plane(planar, linear_quality):
    # At the simulator's settled poses (pressed to 5 N into the compliant tissue).
    with ProbeSimulator(planar, LINEAR, seed=0) as sim:
        readings = {a: sim.measure(a, 0.0) for a in (0.0, 10.0, -10.0)}
    reports = {a: linear_quality.evaluate(linear_quality.pose_at(a, 0.0, readings[a].penetration_m)) for a in readings}
    at_normal = reports[0.0]
    assert at_normal.image.contact.in_contact.all()
    assert at_normal.scores["contact_fraction"] == 1.0
    for a in (10.0, -10.0):
        rep = reports[a]
        assert rep.scores["contact_fraction"] < 0.5  # the lifted edge loses lines
        assert rep.quality < 0.5 * at_normal.quality
        assert rep.scores["mean_confidence"] < 0.5 * at_normal.scores["mean_confidence"]
    # at_reading is the same pose as pose_at(angles, penetration)
    assert linear_quality.at_reading(readings[10.0]) == pytest.approx(reports[10.0].quality, abs=0.02)


@pytest.mark.parametrize("scene", [PlanarPhantom(), TiltedPhantom(tilt_deg=(6.0, 0.0)), RoughPhantom()], ids=lambda s: s.name)
def test_in_plane_tilt_of_the_linear_probe_costs_quality_on_every_scene(scene):
    q = ImageQuality(scene, LINEAR, seed=0)
    n_in = scene.tilt_deg[0] if hasattr(scene, "tilt_deg") else 0.0
    n_out = scene.tilt_deg[1] if hasattr(scene, "tilt_deg") else 0.0
    at_normal = q.at_angles(n_in, n_out)
    for d in (-10.0, -5.0, 5.0, 10.0):
        assert q.at_angles(n_in + d, n_out) < at_normal, d


@pytest.mark.slow  # ~100 s: a force sweep and an image sweep (CI runs it with -m slow)
def test_the_image_optimum_is_not_the_force_optimum_on_the_bladder_phantom(planar, linear_quality):
    angles = np.arange(-15.0, 15.01, 1.0)
    image = np.array([linear_quality.at_angles(0.0, a) for a in angles])
    with ProbeSimulator(planar, LINEAR, seed=0) as sim:
        tilt = []
        for a in angles:
            f = sim.measure(0.0, a).force_n
            tilt.append(math.degrees(math.atan2(math.hypot(f[0], f[1]), f[2])))
    force_opt = angles[int(np.argmin(tilt))]
    image_opt = angles[int(np.argmax(image))]
    assert abs(force_opt) <= 3.0  # the normal, within the friction dead band (atan 0.05 = 2.9 deg)
    assert image_opt >= 5.0  # past the pubic arch's shadow
    assert image.max() > 1.5 * image[angles == 0.0][0]
    # Smooth enough for a GP with a noise term: the curve is a trend plus speckle-level wiggle.
    # The residual about a 5-point moving average stays under 15 % of the range, and no 1-deg step
    # exceeds 60 % of it.
    trend = np.convolve(np.pad(image, 2, mode="edge"), np.ones(5) / 5, mode="valid")
    assert np.sqrt(np.mean((image - trend) ** 2)) < 0.15 * np.ptp(image)
    assert np.max(np.abs(np.diff(image))) < 0.6 * np.ptp(image)


def test_same_seed_same_quality(planar):
    a = ImageQuality(planar, LINEAR, seed=3)
    b = ImageQuality(planar, LINEAR, seed=3)
    assert [a.at_angles(0.0, x) for x in (0.0, 7.0)] == [b.at_angles(0.0, x) for x in (0.0, 7.0)]


def test_every_score_is_finite_over_a_wide_sweep(convex_quality):
    for a in np.arange(-30.0, 31.0, 10.0):
        rep = convex_quality.evaluate(convex_quality.pose_at(a, -a / 2))
        assert all(math.isfinite(v) for v in rep.scores.values())
        assert 0.0 <= rep.quality <= 1.0


def test_a_scene_or_probe_of_the_wrong_type_is_refused_at_construction():
    from imaging.errors import ImagingConfigError

    with pytest.raises(ImagingConfigError, match="scene must be a sim.scenes.Scene, got NoneType"):
        ImageQuality(None, LINEAR)
    with pytest.raises(ImagingConfigError, match="probe must be a sim.probes.ProbeGeometry"):
        ImageQuality(PlanarPhantom(), "linear")
    with pytest.raises(ImagingConfigError, match="confidence must be an imaging ConfidenceMap or None, got str 'banded'"):
        ImageQuality(PlanarPhantom(), LINEAR, confidence="banded")
    with pytest.raises(ImagingConfigError, match="anatomy must be an imaging Anatomy or None, got str"):
        ImageQuality(PlanarPhantom(), LINEAR, anatomy="x")
