"""imaging/bmode.py: the ray-cast B-mode proxy shows what its physics says it should."""

from __future__ import annotations

import numpy as np

from imaging.bmode import BModeRenderer, envelope
from imaging.pose import ProbePose
from imaging.transducer import transducer_for
from sim.probes import LINEAR
from sim.scenes import MeshScene, PlanarPhantom

MM = 1e-3


def _render(scene=None, angles=(0.0, 0.0), seed=0, indentation=1e-3):
    scene = scene or PlanarPhantom()
    r = BModeRenderer(scene, transducer_for(LINEAR), seed=seed)
    return r, r.render(ProbePose.at_angles(scene, LINEAR, *angles, indentation_m=indentation))


def _rows(depth_lo_m, depth_hi_m, n=256, depth=0.06):
    z = (np.arange(n) + 0.5) * depth / n
    return (z >= depth_lo_m) & (z < depth_hi_m)


def _at_offset(a: np.ndarray, offset: int) -> np.ndarray:
    # A copy of ``a`` starting ``offset`` floats past a 64-byte boundary: each offset in 0-15
    # is another alignment for a SIMD loop.
    buf = np.empty(a.size + 32, dtype=a.dtype)
    start = (-buf.ctypes.data // a.itemsize) % 16 + offset
    out = buf[start : start + a.size].reshape(a.shape)
    out[:] = a
    return out


def test_the_envelope_does_not_depend_on_where_the_samples_lie_in_memory():
    # The same I/Q samples at 16 alignments give the same bits. cv2.magnitude did not: on 200
    # such short lines it differed between alignments on most of them, and the same render came
    # out one ulp apart from run to run.
    rng = np.random.default_rng(3)
    for _ in range(200):
        iq = rng.normal(size=(64, 2)).astype(np.float32)
        first = envelope(_at_offset(iq, 0))
        for offset in range(1, 16):
            assert np.array_equal(envelope(_at_offset(iq, offset)), first)
        assert np.allclose(first, np.hypot(iq[:, 0].astype(float), iq[:, 1].astype(float)), rtol=3e-7, atol=0)


def test_same_seed_same_image_other_seed_other_speckle():
    _, a = _render(seed=5)
    _, b = _render(seed=5)
    _, c = _render(seed=6)
    assert np.array_equal(a.image, b.image)
    assert np.mean(np.abs(a.image - c.image)) > 0.05
    assert a.image.dtype == np.float32 and a.image.min() >= 0 and a.image.max() <= 1 and a.shape == (256, 128)


def test_the_bone_casts_a_shadow_and_the_bladder_is_anechoic():
    _, im = _render()
    x = (np.arange(128) + 0.5) * 40 * MM / 128 - 20 * MM
    under_bone, beside = x < -8 * MM, x > 2 * MM
    rows = _rows(20 * MM, 23 * MM)  # image depth (the face is 1 mm in): below the bone, above the bladder
    env = im.envelope
    shadow_db = 20 * np.log10(np.mean(env[rows][:, under_bone]) / np.mean(env[rows][:, beside]))
    assert shadow_db < -15.0
    tissue = im.image[_rows(14 * MM, 20 * MM)][:, beside].mean()
    assert im.image[im.target].mean() < tissue - 0.2


def test_lost_lines_carry_no_echo():
    _, im = _render(angles=(10.0, 0.0))
    lost = ~im.contact.in_contact
    assert lost.sum() > 64
    near = _rows(2 * MM, 12 * MM)  # shallow, where the noise is not yet amplified by the TGC
    assert im.image[near][:, lost].mean() < 0.1 < im.image[near][:, im.contact.in_contact].mean()


def test_a_small_motion_changes_the_image_coherently():
    scene = PlanarPhantom()
    r = BModeRenderer(scene, transducer_for(LINEAR), seed=0)
    p0 = ProbePose.at_angles(scene, LINEAR, 0.0, 0.0)
    a = r.render(p0).image
    b = r.render(ProbePose(p0.rotation, p0.tip_m + [2e-5, 0.0, 0.0])).image  # 20 um along the array
    c = r.render(ProbePose(p0.rotation, p0.tip_m + [3e-3, 0.0, 0.0])).image  # 3 mm
    rows = _rows(12 * MM, 22 * MM)  # soft tissue above the bladder, beside the bone
    region = (slice(None), slice(70, 120))
    def corr(u, v):
        u, v = u[rows][region].ravel(), v[rows][region].ravel()
        return float(np.corrcoef(u, v)[0, 1])
    assert corr(a, b) > 0.9
    assert corr(a, c) < 0.3


def test_a_mesh_surface_without_structures_renders_soft_tissue(tmp_path):
    import trimesh

    plate = trimesh.creation.box(extents=(0.2, 0.2, 0.05))
    plate.apply_translation((0.0, 0.0, -0.025))
    path = tmp_path / "plate.stl"
    plate.export(path)
    scene = MeshScene.from_file(str(path), (0.0, 0.0, 0.0))
    r, im = _render(scene)
    assert r.anatomy.name == "soft_tissue" and not im.target.any()
    assert im.contact.in_contact.all()
    assert 0.3 < im.image[_rows(5 * MM, 40 * MM)].mean() < 0.8  # speckle throughout


def test_settings_out_of_range_are_refused_by_name_at_construction():
    import pytest

    from imaging.bmode import BModeSettings
    from imaging.errors import ImagingConfigError, TissueError

    # An infinite reference level rendered a black image that scored 4x the normal one; NaN
    # failed at the first render as "the image holds NaN", naming no setting.
    for name, value in [("reference_db", float("inf")), ("reference_db", float("nan")), ("specular_gain", 1e308), ("noise_rms", 1e308),
                        ("dynamic_range_db", 1e308), ("dynamic_range_db", 0.0), ("specular_lobe_deg", 1e-300), ("gap_threshold_m", float("nan")),
                        ("gap_threshold_m", -1.0), ("diffuse_fraction", 1.5), ("psf_axial_m", "1"), ("noise_rms", True)]:
        with pytest.raises(ImagingConfigError, match=rf"^{name} must be a finite number in [\[(]"):
            BModeSettings(**{name: value})
    with pytest.raises(TissueError):
        BModeSettings(tgc_tissue="x")
    BModeSettings(reference_db=-200.0, dynamic_range_db=200.0, specular_lobe_deg=90.0)  # the bounds are allowed
    # A one-element array is taken as its number, and stored as one.
    assert type(BModeSettings(reference_db=np.array([3.0])).reference_db) is float


def test_seeds_are_integers_in_range_and_reset_without_one_replays_the_first():
    import pytest

    from imaging.errors import ImagingConfigError

    scene = PlanarPhantom()
    for seed in (-1, 1.5, None, True, 2**63):
        with pytest.raises(ImagingConfigError, match="seed must be an integer in \\[0, 2\\*\\*63\\)"):
            BModeRenderer(scene, transducer_for(LINEAR), seed=seed)
    renderer = BModeRenderer(scene, transducer_for(LINEAR), seed=np.int64(3))
    pose = ProbePose.at_angles(scene, LINEAR, 0.0, 0.0)
    first = renderer.render(pose).image
    renderer.render(pose)
    renderer.reset()  # the constructor's seed (None drew fresh entropy: not reproducible)
    assert np.array_equal(renderer.render(pose).image, first)
