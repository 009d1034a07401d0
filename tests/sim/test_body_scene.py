"""Body scenes (sim/body_scene.py): contact statics on a body patch, nominal frames, errors.

The statics check of the default collision geometry (the hull under the probe's footprint; the
fixed patch where a test names ``collision="patch"``): with friction and
noise off, the force the probe reads points along the skin's normal where it touches (within 1
deg), and mirrored out-plane tilts on the body's midline read mirrored lateral forces. (The concave whole-body trimesh fails the mirror test by 0.035 in the ratio at 10
deg on H1; the README's Bodies section has the comparison, ``benchmarks/body_collision.py``.)
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from sim.body_scene import BodyScene
from sim.errors import BodyError, SceneError
from sim.frames import angle_between_deg, angles_for_axis, probe_rotation
from sim.probes import get_probe
from sim.sensing import NOISELESS
from sim.simulator import PROBE_LINK, ProbeSimulator
from sim.tissue import TissueContact

pytest.importorskip("anny")
FRICTIONLESS = TissueContact(friction=0.0)


def _local_normal(scene: BodyScene, sim: ProbeSimulator) -> np.ndarray:
    """Outward skin normal (ray cast on the real mesh) under the centre of the probe's contacts."""
    from sim.ground_truth import ray_cast_surface

    pts = sim.client.getContactPoints(bodyA=sim.rig_id, linkIndexA=PROBE_LINK)
    centre = np.mean([p[6] for p in pts], axis=0)  # positionOnB: on the skin's collision patch
    return ray_cast_surface(scene.surface_mesh, centre, np.array([0.0, 0.0, -1.0]), intersector=scene.ray_engine)[1]


@pytest.mark.parametrize("name", ["H0", "H2"])
def test_mirrored_out_plane_tilts_on_the_midline_read_mirrored_forces(bodies, name):
    scene = BodyScene(tissue=FRICTIONLESS, body=bodies[name], region="suprapubic", align="out-plane")
    f, off_normal = {}, {}
    with ProbeSimulator(scene, get_probe("linear"), noise=NOISELESS) as sim:
        for a in (-8.0, 0.0, 8.0):
            r = sim.measure(0.0, a)
            f[a] = r.true_force_n
            force_world = probe_rotation(0.0, a, scene.nominal) @ r.true_force_n
            off_normal[a] = angle_between_deg(force_world, -_local_normal(scene, sim))
    # Frictionless: the force is the skin's normal force where the probe touches it (on one edge
    # when tilted; spread over the face upright, across the midline's +/- 1.6 deg crease)...
    assert off_normal[-8.0] < 0.5 and off_normal[8.0] < 0.5 and off_normal[0.0] < 2.0
    # ... it leans with the tilt, and mirrored tilts on the midline read mirrored lateral forces.
    assert f[8.0][1] / f[8.0][2] > math.tan(math.radians(4.0))
    assert f[8.0][1] == pytest.approx(-f[-8.0][1], abs=0.03)
    assert f[8.0][0] == pytest.approx(f[-8.0][0], abs=0.02)
    assert abs(f[0.0][1]) < 0.1


@pytest.mark.parametrize("rotation", ["in-plane", "out-plane"])
def test_an_aligned_nominal_frame_puts_the_normal_on_the_searched_line(bodies, rotation):
    scene = BodyScene(body=bodies["H2"], region="ribs", align=rotation)
    vertical = BodyScene(body=bodies["H2"], region="ribs")
    a_in, a_out = angles_for_axis(-scene.true_normal(), scene.nominal)
    unsearched = a_out if rotation == "in-plane" else a_in
    assert abs(unsearched) < 1e-9
    # The searched angle is not handed over: it stays what the vertical frame sees.
    v_in, v_out = angles_for_axis(-vertical.true_normal(), vertical.nominal)
    assert abs(a_in if rotation == "in-plane" else a_out) == pytest.approx(abs(v_in if rotation == "in-plane" else v_out), abs=1.0)
    assert np.allclose(scene.contact_point_m, vertical.contact_point_m)


@pytest.mark.slow  # 8-25 s: CI's -m slow run keeps it (the default run stays under 10 min)
def test_ground_truth_options(bodies):
    ray = BodyScene(body=bodies["H1"], ground_truth="ray")
    foot = BodyScene(body=bodies["H1"], ground_truth="footprint")
    d = ray.describe()
    assert d["ray_vs_footprint_deg"] == pytest.approx(angle_between_deg(ray.true_normal(), foot.true_normal()), abs=1e-3)
    assert d["body"] == "H1" and d["region"] == "suprapubic" and d["collision"] == "footprint"  # the default


def test_a_given_point_on_the_skin_and_off_it(bodies):
    body = bodies["H0"]
    on = BodyScene(body=body, region="ribs").contact_point_m
    scene = BodyScene(body=body, point_m=tuple(on + [0.0, 0.0, 0.002]))
    assert np.allclose(scene.contact_point_m, on, atol=1e-6)
    # Inside the body's bounds, 30 mm above the skin: the distance to the skin.
    with pytest.raises(BodyError, match=r"is 29.5 mm off the body's skin"):
        BodyScene(body=body, point_m=tuple(on + [0.0, 0.0, 0.03]))
    with pytest.raises(BodyError, match=r"lies outside the body's bounds by 0\.\d+ m; allowed: within 5 mm"):
        BodyScene(body=body, point_m=(0.0, 0.0, 0.8))
    # Far outside: the point as given, no overflow (it read [inf, 0.0, 0.0] and inf mm).
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(BodyError, match=r"\[1e\+308, 0, 0\] m lies outside the body's bounds"):
            BodyScene(body=body, point_m=(1e308, 0.0, 0.0))


@pytest.mark.parametrize("kw, message", [({"collision": "cloth"}, "unknown body collision"), ({"ground_truth": "x"}, "unknown ground truth"), ({"region": "knee"}, "unknown region")])
def test_bad_options_are_body_errors(bodies, kw, message):
    with pytest.raises(BodyError, match=message):
        BodyScene(body=bodies["H0"], **kw)


# H1's case takes 6 s: CI's -m slow run keeps it, the default run keeps H0's (session 36: the
# default run took 10 min 7 s in .ci/run on a slow day).
@pytest.mark.parametrize("name", ["H0", pytest.param("H1", marks=pytest.mark.slow)])
def test_collision_normal_is_what_a_frictionless_reading_feels_on_the_skin(bodies, name):
    # At the suprapubic point of H0 and H1 the probe, pressed upright without friction or noise,
    # is pushed back along the collision patch's facet, which leans off the ray-cast ground truth
    # (0.62 deg on H0; 0.35 deg on H1, whose point is on the midline seam, where the truth is the
    # bisector of the seam's two triangles): far more than the 0.05 deg the push is held to.
    scene = BodyScene(tissue=FRICTIONLESS, body=bodies[name], region="suprapubic", collision="patch")
    with ProbeSimulator(scene, get_probe("linear"), noise=NOISELESS) as sim:
        reading = sim.measure(0.0, 0.0)
    push = -probe_rotation(0.0, 0.0, scene.nominal) @ reading.true_force_n
    assert angle_between_deg(push, scene.collision_normal()) < 0.05
    assert angle_between_deg(scene.collision_normal(), scene.true_normal()) > 0.3
    # V-HACD's pieces are PyBullet's own: no normal is claimed for them.
    with pytest.raises(SceneError, match="not available for collision='vhacd'"):
        BodyScene(body=bodies[name], region="suprapubic", collision="vhacd").collision_normal()


def test_a_narrower_patch_bridges_less_of_the_ribs(bodies):
    # H0's ribs: the 45 mm hull bridges the concave skin between them (its facet leans about
    # 15 deg off the skin's normal); a 25 mm one follows the skin within 5 deg, and the convex
    # probe's frictionless force, upright, with it: within 4 deg of the skin's normal under the
    # contacts at every pose benchmarks/patch_radius.py holds (README, Bodies).
    off_skin = {}
    for radius in (0.045, 0.025):
        scene = BodyScene(tissue=FRICTIONLESS, body=bodies["H0"], region="ribs", patch_radius_m=radius, collision="patch")
        with ProbeSimulator(scene, get_probe("convex"), noise=NOISELESS) as sim:
            reading = sim.measure(0.0, 0.0)
            skin = _local_normal(scene, sim)
        push = -probe_rotation(0.0, 0.0, scene.nominal) @ reading.true_force_n
        off_skin[radius] = angle_between_deg(push, skin)
        lean = angle_between_deg(scene.collision_normal(), scene.true_normal())
        assert (lean > 10.0) if radius == 0.045 else (lean < 5.0), (radius, lean)
        assert scene.describe()["patch_radius_mm"] == radius * 1e3
    assert off_skin[0.025] < 4.0 and off_skin[0.025] < off_skin[0.045] / 3, off_skin
    assert "patch_radius_mm" not in BodyScene(body=bodies["H0"], region="ribs", collision="trimesh").describe()


def test_aligned_keeps_the_scene_but_its_nominal_frame(bodies):
    scene = BodyScene(body=bodies["H2"], region="ribs", patch_radius_m=0.03, ground_truth="footprint")
    turned = scene.aligned("in-plane")
    assert (turned.patch_radius_m, turned.ground_truth, turned.region, turned.collision) == (0.03, "footprint", "ribs", "footprint")
    assert np.array_equal(turned.contact_point_m, scene.contact_point_m)
    assert not np.allclose(turned.nominal, scene.nominal)  # H2's ribs lean in-plane off the vertical


@pytest.mark.parametrize("name", ["H0", "H2"])
def test_the_footprint_hull_follows_the_ribs(bodies, name):
    # The lower ribs are concave skin: the fixed 45 mm patch bridges them (its facet leans 14.7 deg
    # off the skin's normal on H0, 8.7 on H2) and the convex probe, upright and frictionless, is
    # pushed along the bridge. The hull under the footprint (sim/footprint.py) holds only the skin
    # the probe can reach: the facet leans less than 4 deg, and the push follows the skin under
    # the convex probe's contacts within 1 deg.
    off_skin, lean = {}, {}
    for collision in ("patch", "footprint"):
        scene = BodyScene(tissue=FRICTIONLESS, body=bodies[name], region="ribs", collision=collision)
        probe = get_probe("convex")
        with ProbeSimulator(scene, probe, noise=NOISELESS) as sim:
            reading = sim.measure(0.0, 0.0)
            skin = _local_normal(scene, sim)
        push = -probe_rotation(0.0, 0.0, scene.nominal) @ reading.true_force_n
        off_skin[collision] = angle_between_deg(push, skin)
        lean[collision] = angle_between_deg(scene.collision_normal(get_probe("linear")), scene.true_normal())
    assert lean["patch"] > 8.0 and lean["footprint"] < 4.0, lean
    assert off_skin["patch"] > 8.0 and off_skin["footprint"] < 1.0, off_skin
