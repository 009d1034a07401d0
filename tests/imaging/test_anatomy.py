"""imaging/anatomy.py (the registry) and imaging/bladder_phantom.py (the phantoms' layout)."""

from __future__ import annotations

import numpy as np
import pytest

from imaging.anatomy import Anatomy, anatomy_for, register_anatomy, registered_anatomies, unregister_anatomy
from imaging.bladder_phantom import BLADDER_CENTRE_UVD_M
from imaging.errors import AnatomyError
from imaging.tissues import get_tissue
from sim.scenes import PlanarPhantom, RoughPhantom, TiltedPhantom


def test_the_phantoms_carry_the_bladder_phantom():
    assert {"planar", "tilted", "rough"} <= set(registered_anatomies())
    for scene in (PlanarPhantom(), TiltedPhantom(tilt_deg=(6.0, -4.0)), RoughPhantom()):
        a = anatomy_for(scene)
        assert a.name == "bladder_phantom"
        assert a.has_target
        assert [s.name for s in a.structures] == ["fat", "muscle", "bladder", "pubic_arch"]
        assert [s.tissue.name for s in a.structures] == ["fat", "muscle", "urine", "bone"]


def test_the_tilted_phantom_carries_its_anatomy_with_its_tilt():
    scene = TiltedPhantom(tilt_deg=(8.0, 8.0))
    bladder = anatomy_for(scene).structures[2].mesh
    n = scene.true_normal()
    centre = bladder.vertices.mean(axis=0)
    depth = float((scene.contact_point_m - centre) @ n)
    assert depth == pytest.approx(BLADDER_CENTRE_UVD_M[2], abs=2e-4)
    # Its offset from the contact point lies in the tilted tangent plane, not the world's.
    lateral = (centre - scene.contact_point_m) + depth * n
    assert np.linalg.norm(lateral) == pytest.approx(np.hypot(*BLADDER_CENTRE_UVD_M[:2]), abs=2e-4)


def test_an_unregistered_scene_is_plain_soft_tissue():
    class Nameless:
        name = "no-such-scene"

    a = anatomy_for(Nameless())
    assert a.name == "soft_tissue" and a.structures == () and not a.has_target


def test_registration_refuses_a_duplicate_and_can_be_undone():
    with pytest.raises(AnatomyError, match="'planar' already has an anatomy"):
        register_anatomy("planar")(lambda scene: Anatomy("x", get_tissue("soft_tissue")))
    register_anatomy("test-scene")(lambda scene: Anatomy("x", get_tissue("fat")))
    try:
        class S:
            name = "test-scene"

        assert anatomy_for(S()).background.name == "fat"
    finally:
        unregister_anatomy("test-scene")
    assert "test-scene" not in registered_anatomies()


def test_a_plug_in_anatomy_for_a_built_in_scene_name_is_refused_at_once():
    # Registered before the built-ins had loaded, it was accepted, and every later anatomy_for
    # raised "already has an anatomy" when they did (in a fresh process: the built-ins unloaded).
    import subprocess
    import sys

    code = (
        "from imaging.anatomy import Anatomy, anatomy_for, register_anatomy\n"
        "from imaging.errors import AnatomyError\n"
        "from imaging.tissues import get_tissue\n"
        "from sim.scenes import PlanarPhantom, TiltedPhantom\n"
        "try:\n"
        "    register_anatomy('planar')(lambda s: Anatomy('mine', get_tissue('soft_tissue')))\n"
        "except AnatomyError as exc:\n"
        "    print('refused:', exc)\n"
        "print(anatomy_for(PlanarPhantom()).name, anatomy_for(TiltedPhantom()).name)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "refused: scene name 'planar' already has an anatomy (bladder_phantom_anatomy)" in out.stdout
    assert out.stdout.strip().endswith("bladder_phantom bladder_phantom")
