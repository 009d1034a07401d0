"""Bodies (sim/bodies.py): anny generation, the cache, supine placement on the table."""

from __future__ import annotations

import numpy as np
import pytest

from sim.bodies import CACHE_ENV, TABLE_TOP_Z_M, cache_dir, cache_key, load_body
from sim.errors import BodyError
from sim.phenotypes import named_phenotype

pytest.importorskip("anny")


def test_a_cached_body_equals_a_fresh_generation(bodies):
    cached = bodies["H1"]
    fresh = load_body("H1", use_cache=False)
    assert cached.cache_path is not None and cached.cache_path.is_file()
    np.testing.assert_array_equal(cached.mesh.vertices, fresh.mesh.vertices)
    np.testing.assert_array_equal(cached.mesh.faces, fresh.mesh.faces)
    for bone, p in cached.landmarks_m.items():
        np.testing.assert_array_equal(p, fresh.landmarks_m[bone])
    assert cached.anthropometry == pytest.approx(fresh.anthropometry, rel=1e-12)


def test_the_cache_is_keyed_by_phenotype_and_overridable(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    assert cache_dir() == tmp_path / "bodies"
    body = load_body("H0", {"height": 0.8})
    assert body.name == "custom"
    assert body.cache_path.parent == tmp_path / "bodies"
    again = load_body("H0", {"height": 0.8})
    np.testing.assert_array_equal(body.mesh.vertices, again.mesh.vertices)
    assert len(list((tmp_path / "bodies").glob("*.npz"))) == 1
    assert cache_key(named_phenotype("H0")) != cache_key(named_phenotype("H0").with_overrides({"height": 0.8}))
    assert body.anthropometry["height_m"] > load_body("H0").anthropometry["height_m"] + 0.03


def test_named_bodies_differ_clearly(bodies):
    bmi = [bodies[k].anthropometry["bmi"] for k in ("H0", "H1", "H2")]
    waist = [bodies[k].anthropometry["waist_circumference_m"] for k in ("H0", "H1", "H2")]
    assert bmi[0] < 19.0 < bmi[1] < 25.0 < 30.0 < bmi[2]
    assert waist[0] < waist[1] < waist[2]


@pytest.mark.parametrize("name", ["H0", "H1", "H2"])
def test_bodies_lie_supine_on_the_table(bodies, name):
    body = bodies[name]
    v = body.mesh.vertices
    assert body.mesh.is_watertight
    assert v[:, 2].min() == pytest.approx(TABLE_TOP_Z_M, abs=1e-12)
    lm = body.landmarks_m
    hips = 0.5 * (lm["upperleg01.L"] + lm["upperleg01.R"])
    assert hips[0] == pytest.approx(0.0, abs=1e-12)
    assert lm["neck01"][0] > 0.4 > -0.4 > v[:, 0].min()  # head towards +x, feet towards -x
    assert lm["upperleg01.L"][1] < 0.0 < lm["upperleg01.R"][1]  # the patient's left at -y
    # The belly faces up: above the navel's joint the skin is higher than the back is thick.
    navel = lm["spine03"]
    assert navel[2] > 0.05 and navel[1] == pytest.approx(0.0, abs=2e-3)


def test_unknown_key_and_bad_value_are_body_errors():
    with pytest.raises(BodyError, match="unknown phenotype key"):
        load_body("H0", {"belly": 0.4})
    with pytest.raises(BodyError, match="out of range"):
        load_body("H0", {"weight": -1})


def test_a_cache_folder_that_cannot_be_made_is_refused_before_generating(tmp_path, monkeypatch):
    import sim.bodies

    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv(CACHE_ENV, str(blocker))

    def generate(*args):
        raise AssertionError("generated a body that could not have been cached")

    monkeypatch.setattr(sim.bodies, "generate_anny_arrays", generate)
    with pytest.raises(BodyError, match=f"cannot be made.*set {CACHE_ENV} to a writable folder"):
        load_body("H0", {"height": 0.31})


def test_a_body_that_cannot_be_written_is_still_returned(tmp_path, monkeypatch):
    import sim.bodies
    from sim.bodies import BodyCacheWarning

    monkeypatch.setenv(CACHE_ENV, str(tmp_path))

    def full_disk(*args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(sim.bodies, "_write", full_disk)
    with pytest.warns(BodyCacheWarning, match="No space left"):
        body = load_body("H0", use_cache=True)
    assert body.cache_path is None and not list(tmp_path.rglob("*.npz"))
    np.testing.assert_array_equal(body.mesh.vertices, load_body("H0", use_cache=False).mesh.vertices)

