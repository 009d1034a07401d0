"""imaging/pose.py: the settled probe pose from geometry and from a simulator reading."""

from __future__ import annotations

import numpy as np
import pytest

from imaging.errors import ImagingConfigError
from imaging.pose import ProbePose
from sim.probes import LINEAR
from sim.scenes import PlanarPhantom, TiltedPhantom
from sim.simulator import ProbeSimulator


def _deepest_m(scene, pose) -> float:
    """Deepest face sample below the planar surface (along its normal), metres."""
    pts = pose.to_world(LINEAR.face_samples())
    n = scene.true_normal()
    return float(np.max(-(pts - scene.contact_point_m) @ n))


@pytest.mark.parametrize("angles", [(0.0, 0.0), (10.0, 0.0), (0.0, -7.0), (5.0, 5.0)])
def test_the_deepest_face_point_sits_at_the_indentation(angles):
    scene = PlanarPhantom()
    pose = ProbePose.at_angles(scene, LINEAR, *angles, indentation_m=1.2e-3)
    assert _deepest_m(scene, pose) == pytest.approx(1.2e-3, abs=1e-9)
    # The tip stays on the line through the contact point along the probe axis.
    off = pose.tip_m - scene.contact_point_m
    assert np.linalg.norm(np.cross(off, pose.axis)) < 1e-12


def test_from_reading_uses_the_readings_angles_and_penetration():
    scene = TiltedPhantom(tilt_deg=(6.0, 0.0))
    with ProbeSimulator(scene, LINEAR, seed=0) as sim:
        reading = sim.measure(2.0, 0.0)
    pose = ProbePose.from_reading(scene, LINEAR, reading)
    assert pose.angles_deg == (2.0, 0.0)
    assert _deepest_m(scene, pose) == pytest.approx(reading.penetration_m, abs=1e-9)
    assert 0.2e-3 < reading.penetration_m < 3e-3


def test_bad_angles_or_indentation_are_refused():
    scene = PlanarPhantom()
    # At 180 deg the probe faced out of the phantom and imaged "perfectly" (quality 1.0); True was
    # taken as 1 deg and "5" as a TypeError.
    for angles in [(float("nan"), 0.0), (180.0, 0.0), (0.0, -45.0001), (True, 0.0), ("5", 0.0), (None, 0.0)]:
        with pytest.raises(ImagingConfigError, match=r"probe angles must be real numbers within \[-45, 45\] deg; got"):
            ProbePose.at_angles(scene, LINEAR, *angles)
    ProbePose.at_angles(scene, LINEAR, np.float32(45.0), np.array([-45.0]))  # numpy numbers are numbers
    with pytest.raises(ImagingConfigError, match=r"within \[-20, 20\] mm"):
        ProbePose.at_angles(scene, LINEAR, 0.0, 0.0, indentation_m=0.05)
    with pytest.raises(ImagingConfigError, match=r"within \[-20, 20\] mm .* got inf mm"):
        ProbePose.at_angles(scene, LINEAR, 0.0, 0.0, indentation_m=float("inf"))


def test_the_deepest_indentation_is_imaged_in_contact_and_a_longer_travel_is_refused():
    # The contact rays started 20 mm behind the face: at 20 mm the face's own rays started on the
    # skin, met the phantom's floor and read "no contact".
    from imaging.contact import acoustic_contact
    from imaging.pose import MAX_TRAVEL_M
    from imaging.transducer import transducer_for

    scene = PlanarPhantom()
    pose = ProbePose.at_angles(scene, LINEAR, 0.0, 0.0, indentation_m=0.02)
    contact = acoustic_contact(scene, transducer_for(LINEAR), pose)
    assert contact.fraction_in_contact == 1.0
    assert float(np.min(contact.gaps_m)) == pytest.approx(-0.02, abs=1e-9)
    # 20 mm at 45 deg incidence is 28.3 mm along the axis (allowed); a tilted plane adds to it.
    ProbePose.at_angles(scene, LINEAR, 45.0, 0.0, indentation_m=0.02)
    with pytest.raises(ImagingConfigError, match=rf"moves the face 3\d\.\d mm along its axis; at most {MAX_TRAVEL_M * 1e3:g} mm"):
        ProbePose.at_angles(TiltedPhantom(tilt_deg=(10.0, 0.0)), LINEAR, -40.0, 0.0, indentation_m=0.02)


def test_a_face_held_at_the_gel_threshold_couples():
    from imaging.contact import DEFAULT_GAP_THRESHOLD_M, acoustic_contact
    from imaging.transducer import transducer_for

    scene = PlanarPhantom()
    pose = ProbePose.at_angles(scene, LINEAR, 0.0, 0.0, indentation_m=-DEFAULT_GAP_THRESHOLD_M)
    assert acoustic_contact(scene, transducer_for(LINEAR), pose).fraction_in_contact == 1.0  # "at most 0.5 mm"
    lifted = ProbePose.at_angles(scene, LINEAR, 0.0, 0.0, indentation_m=-DEFAULT_GAP_THRESHOLD_M - 1e-6)
    assert acoustic_contact(scene, transducer_for(LINEAR), lifted).fraction_in_contact == 0.0


def test_a_reading_without_contact_or_with_a_penetration_out_of_range_is_refused():
    from dataclasses import replace

    from imaging.errors import NoContactError

    scene = PlanarPhantom()
    with ProbeSimulator(scene, LINEAR, seed=0) as sim:
        reading = sim.measure(0.0, 0.0)
    with pytest.raises(NoContactError, match=r"the reading at angles \(0.0, 0.0\) deg has no contact"):
        ProbePose.from_reading(scene, LINEAR, replace(reading, contact=False))
    for depth in (float("inf"), float("nan"), 0.021):
        with pytest.raises(ImagingConfigError, match="the reading's penetration must be a number within"):
            ProbePose.from_reading(scene, LINEAR, replace(reading, penetration_m=depth))
    assert _deepest_m(scene, ProbePose.from_reading(scene, LINEAR, replace(reading, penetration_m=-1e-9))) == pytest.approx(0.0, abs=1e-9)


def test_a_pose_built_by_hand_is_checked():
    good = ProbePose.at_angles(PlanarPhantom(), LINEAR, 0.0, 0.0)
    assert isinstance(ProbePose(good.rotation.tolist(), list(good.tip_m)).tip_m, np.ndarray)  # lists are taken
    with pytest.raises(ImagingConfigError, match="tip_m must be 3 finite numbers"):
        ProbePose(good.rotation, [0.0, float("nan"), 0.0])
    with pytest.raises(ImagingConfigError, match="must be a proper rotation"):
        ProbePose(2.0 * good.rotation, good.tip_m)  # scaled: imaged as "no contact" in silence
    with pytest.raises(ImagingConfigError, match="must be a proper rotation"):
        ProbePose(good.rotation @ np.diag([1.0, 1.0, -1.0]), good.tip_m)  # mirrored
    with pytest.raises(ImagingConfigError, match="finite 3 x 3 matrix, got shape \\(2, 2\\)"):
        ProbePose(np.eye(2), good.tip_m)
