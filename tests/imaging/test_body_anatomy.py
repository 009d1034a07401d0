"""imaging/body_anatomy.py: structures under an anny body's skin, placed from its landmarks."""

from __future__ import annotations

import pytest

from imaging.body_anatomy import BLADDER_ABOVE_PUBIS_M, PUBIS_ABOVE_HIPS_M, fat_thickness_m


def test_fat_grows_with_bmi_within_bounds():
    assert fat_thickness_m(12.0) == pytest.approx(3e-3)
    assert fat_thickness_m(25.0) == pytest.approx(12e-3)
    assert fat_thickness_m(60.0) == pytest.approx(30e-3)


@pytest.mark.slow
def test_the_suprapubic_window_shows_the_bladder_behind_the_pubic_arch():
    from imaging.anatomy import anatomy_for
    from imaging.quality import ImageQuality
    from sim.bodies import body_scene
    from sim.probes import LINEAR

    scene = body_scene("H0", region="suprapubic")
    a = anatomy_for(scene)
    assert [s.name for s in a.structures] == ["fat", "muscle", "bladder", "pubic_arch"]
    lm = scene.body.landmarks_m
    hips = 0.5 * (lm["upperleg01.L"] + lm["upperleg01.R"])
    bone = a.structures[3].mesh.vertices.mean(axis=0)
    bladder = a.structures[2].mesh.vertices.mean(axis=0)
    # Along the body (world x, towards the head): hips, then the pubic arch, then the bladder
    # (each under the skin above its landmark point, along the contact point's normal: the
    # normal leans 6 deg, so depth shifts x by up to 4 mm).
    assert bone[0] - hips[0] == pytest.approx(PUBIS_ABOVE_HIPS_M, abs=4e-3)
    assert bladder[0] - bone[0] == pytest.approx(BLADDER_ABOVE_PUBIS_M, abs=4e-3)
    assert bladder[2] < bone[2] < scene.contact_point_m[2]  # deeper, under the skin
    rep = ImageQuality(scene, LINEAR, seed=0).evaluate(ImageQuality(scene, LINEAR, seed=0).pose_at(0.0, 0.0))
    assert rep.image.target.any() and rep.quality > 0.0 and "no_target" not in rep.flags
    # Another region: fat and muscle only.
    other = anatomy_for(body_scene("H0", region="rlq"))
    assert [s.name for s in other.structures] == ["fat", "muscle"] and not other.has_target
