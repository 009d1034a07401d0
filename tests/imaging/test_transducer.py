"""imaging/transducer.py: scan-line geometry of the linear array and the convex fan."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from imaging.errors import ImagingConfigError
from imaging.transducer import Transducer, transducer_for
from sim.probes import CONVEX, LINEAR


def test_linear_lines_are_parallel_and_span_the_face():
    t = transducer_for(LINEAR)
    origins, dirs = t.lines()
    assert origins.shape == (128, 3) and np.allclose(dirs, [0, 0, 1])
    pitch = LINEAR.face_length_m / 128
    assert origins[0, 0] == pytest.approx(-0.02 + pitch / 2) and origins[-1, 0] == pytest.approx(0.02 - pitch / 2)
    assert t.sample_depths_m[-1] < t.depth_m and t.sample_depths_m[0] > 0


def test_convex_fan_radiates_from_the_tip_arc():
    t = transducer_for(CONVEX)
    origins, dirs = t.lines()
    assert np.allclose(np.linalg.norm(dirs, axis=1), 1.0)
    centre = np.array([0.0, 0.0, -CONVEX.tip_radius_m])
    # Every element lies on the arc and its line points away from the arc's centre.
    assert np.allclose(np.linalg.norm(origins - centre, axis=1), CONVEX.tip_radius_m)
    assert np.allclose(np.cross(origins - centre, dirs), 0.0, atol=1e-12)
    span = math.degrees(np.ptp(t.line_angles_rad))
    assert span == pytest.approx(100.0 * 127 / 128)


def test_slice_weights_are_a_normalised_symmetric_profile():
    w = transducer_for(LINEAR).slice_weights
    assert w.sum() == pytest.approx(1.0) and np.allclose(w, w[::-1]) and np.argmax(w) == len(w) // 2


@pytest.mark.parametrize("kw, match", [(dict(n_lines=0), "scan lines"), (dict(n_samples=1), "samples per line"), (dict(depth_m=0.001), "depth"), (dict(frequency_mhz=100.0), "frequency")])
def test_bad_settings_are_refused(kw, match):
    with pytest.raises(ImagingConfigError, match=match):
        Transducer(probe=LINEAR, **kw)


def test_counts_are_integers_and_lengths_real_numbers():
    # 2.5 elevation samples, True lines and a string depth passed and failed at the render.
    from imaging.scan_conversion import ScanConverter

    base = transducer_for(LINEAR)
    for field, value, said in [("elevation_samples", 2.5, "elevation_samples must be an integer in [1, 64]"), ("slice_planes", 2.5, "slice_planes must be an integer"),
                               ("n_lines", True, "scan lines must be an integer"), ("depth_m", "0.06", "depth_m must be a real number"),
                               ("elevation_samples", 10**6, "elevation_samples must be an integer in [1, 64]"), ("probe", None, "needs a sim.probes.ProbeGeometry, got NoneType")]:
        with pytest.raises(ImagingConfigError, match=re.escape(said)):
            Transducer(**{**base.__dict__, field: value})
    for height in (float("nan"), 7, 2.5, 10**6):
        with pytest.raises(ImagingConfigError, match=r"scan-converted height must be an integer in \[8, 8192\] px"):
            ScanConverter(base, height_px=height)
