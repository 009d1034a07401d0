"""Probe frames (sim/frames.py)."""

import numpy as np
import pytest

from sim.frames import angle_between_deg, angles_for_axis, at_angles, probe_axis, probe_rotation


def test_nominal_probe_points_down():
    np.testing.assert_allclose(probe_axis(0.0, 0.0), [0.0, 0.0, -1.0])


def test_rotations_are_proper():
    r = probe_rotation(12.0, -7.0)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_in_plane_turns_about_probe_y_and_out_plane_about_probe_x():
    r0 = probe_rotation(0.0, 0.0)
    r_in = probe_rotation(10.0, 0.0)
    r_out = probe_rotation(0.0, 10.0)
    np.testing.assert_allclose(r_in[:, 1], r0[:, 1])  # y is the in-plane axis
    np.testing.assert_allclose(r_out[:, 0], r0[:, 0])  # x is the out-plane axis
    assert angle_between_deg(r_in[:, 2], r0[:, 2]) == pytest.approx(10.0)


@pytest.mark.parametrize("angles", [(3.0, 4.0), (-20.0, 11.0), (0.0, -30.0)])
def test_angles_round_trip(angles):
    np.testing.assert_allclose(angles_for_axis(probe_axis(*angles)), angles, atol=1e-9)


def test_a_pose_in_a_message_has_four_decimals_and_no_negative_zero():
    assert at_angles(3.4155346502460553, -0.0) == "at angles (3.4155, 0.0) deg"
    assert at_angles(-0.5, 1e-9) == "at angles (-0.5, 0.0) deg"
    assert at_angles(-12.00004, 15) == "at angles (-12.0, 15.0) deg"


def test_probe_angles_are_real_numbers_within_45_degrees():
    import numpy as np
    import pytest

    from sim.errors import ConfigError
    from sim.frames import MAX_ANGLE_DEG, check_angles

    assert check_angles(np.float32(45.0), np.array([-45.0])) == (45.0, -45.0)
    assert MAX_ANGLE_DEG == 45.0
    for angles in [(float("nan"), 0.0), (0.0, float("inf")), (180.0, 0.0), (True, 0.0), ("5", 0.0), (None, 1.0), (np.zeros(2), 0.0)]:
        with pytest.raises(ConfigError, match=r"^probe angles must be real numbers within \[-45, 45\] deg; got \("):
            check_angles(*angles)


def test_the_simulator_refuses_bad_angles_in_one_line():
    # NaN reached SciPy's rotation as "SVD did not converge" and inf "math domain error".
    import pytest

    from sim.errors import ConfigError
    from sim.probes import LINEAR
    from sim.scenes import PlanarPhantom
    from sim.simulator import ProbeSimulator

    with ProbeSimulator(PlanarPhantom(), LINEAR, seed=0) as sim:
        for angles in [(float("nan"), 0.0), (0.0, float("inf")), (50.0, 0.0)]:
            with pytest.raises(ConfigError, match="probe angles must be real numbers within"):
                sim.measure(*angles)
        assert sim.measure(0.0, 0.0).contact  # still usable after a refusal


def test_the_shared_nominal_frame_cannot_be_changed_in_place():
    from sim.frames import R_NOMINAL

    with pytest.raises(ValueError, match="read-only"):
        R_NOMINAL[0, 0] = -1.0
    assert np.array_equal(probe_rotation(0.0, 0.0), R_NOMINAL)
