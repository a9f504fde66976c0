"""Quaternion conventions: Hamilton, scalar first, active, q_to_from_from composition."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from armtrack.core import quat as Q

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
vec3 = arrays(np.float64, 3, elements=finite)
quat4 = arrays(np.float64, 4, elements=st.floats(-1, 1, allow_nan=False)).filter(
    lambda q: np.linalg.norm(q) > 0.1
)


def assert_quat_equal(q1, q2, atol=1e-9):
    """q and -q are the same rotation."""
    q1, q2 = np.asarray(q1), np.asarray(q2)
    assert min(np.abs(q1 - q2).max(), np.abs(q1 + q2).max()) < atol, (q1, q2)


@given(quat4, vec3)
def test_qrotate_matches_scipy_and_matrix(q, v):
    q = Q.normalize(q)
    expected = Rotation.from_quat(Q.quat_xyzw_from_wxyz(q)).apply(v)
    np.testing.assert_allclose(Q.qrotate(q, v), expected, atol=1e-9)
    np.testing.assert_allclose(Q.matrix_from_quat(q) @ v, expected, atol=1e-9)


@given(quat4, quat4, vec3)
def test_qmult_composes_rotations(q1, q2, v):
    q1, q2 = Q.normalize(q1), Q.normalize(q2)
    np.testing.assert_allclose(Q.qrotate(Q.qmult(q1, q2), v), Q.qrotate(q1, Q.qrotate(q2, v)), atol=1e-9)


@given(quat4, quat4)
def test_neighbouring_frames_cancel(q_world_from_upper, q_world_from_forearm):
    q_wu, q_wf = Q.normalize(q_world_from_upper), Q.normalize(q_world_from_forearm)
    q_upper_from_forearm = Q.qmult(Q.qconj(q_wu), q_wf)
    assert_quat_equal(Q.qmult(q_wu, q_upper_from_forearm), q_wf)


@given(quat4)
def test_layout_roundtrip(q):
    np.testing.assert_array_equal(Q.quat_wxyz_from_xyzw(Q.quat_xyzw_from_wxyz(q)), q)


@given(
    st.floats(-np.pi + 1e-6, np.pi - 1e-6),
    st.floats(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3),
    st.floats(-np.pi + 1e-6, np.pi - 1e-6),
)
def test_roll_pitch_yaw_roundtrip_and_ranges(roll, pitch, yaw):
    q = Q.quat_from_roll_pitch_yaw(roll, pitch, yaw)
    r, p, y = Q.roll_pitch_yaw_from_quat(q)
    np.testing.assert_allclose([r, p, y], [roll, pitch, yaw], atol=1e-7)
    expected = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()
    assert_quat_equal(q, Q.quat_wxyz_from_xyzw(expected))


@given(quat4)
@settings(max_examples=200)
def test_euler_output_ranges(q):
    r, p, y = Q.roll_pitch_yaw_from_quat(q)
    assert -np.pi <= r <= np.pi and -np.pi / 2 <= p <= np.pi / 2 and -np.pi <= y <= np.pi
    assert_quat_equal(
        Q.canonical(Q.quat_from_roll_pitch_yaw(r, p, y)), Q.canonical(Q.normalize(q)), atol=1e-6
    )


@given(vec3)
def test_rotvec_and_angle(rv):
    q = Q.quat_from_rotvec(rv)
    angle = np.linalg.norm(rv)
    expected = Rotation.from_rotvec(rv)
    assert_quat_equal(q, Q.quat_wxyz_from_xyzw(expected.as_quat()), atol=1e-9)
    wrapped = np.mod(angle + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(Q.rotation_angle(q), abs(wrapped), atol=1e-7)


@given(quat4)
def test_rotvec_from_quat_is_scipys_and_inverts_quat_from_rotvec(q):
    q = Q.normalize(q)
    rv = Q.rotvec_from_quat(q)
    assert np.linalg.norm(rv) <= np.pi + 1e-12
    assert_quat_equal(Q.canonical(Q.quat_from_rotvec(rv)), Q.canonical(q), atol=1e-9)
    if abs(q[0]) > 1e-6:  # at exactly a half turn +pi and -pi about the axis are the same rotation
        np.testing.assert_allclose(rv, Q.rotation_from_quat(q).as_rotvec(), atol=1e-7)
        np.testing.assert_allclose(Q.rotvec_from_quat(-q), rv, atol=1e-12)  # sign-safe


def test_rotvec_from_quat_near_identity_is_exact():
    rv = np.array([1e-14, -2e-14, 3e-15])
    np.testing.assert_allclose(Q.rotvec_from_quat(Q.quat_from_rotvec(rv)), rv, rtol=1e-9, atol=0)


@given(quat4, st.floats(-3, 3))
def test_inclination_heading_split(q, heading):
    q = Q.normalize(q)
    incl, head = Q.inclination_heading_error(Q.qmult(Q.heading_quat(heading), q), q)
    assert incl < 1e-6
    np.testing.assert_allclose(head, abs(heading), atol=1e-7)


def test_zero_quaternion_is_an_error():
    import pytest

    with pytest.raises(ValueError, match="zero quaternion"):
        Q.normalize([0, 0, 0, 0])


@given(quat4)
def test_frame_axis_is_a_column_of_the_matrix(q):
    q = Q.normalize(q)
    for i in range(3):
        np.testing.assert_allclose(Q.frame_axis(q, i), Q.matrix_from_quat(q)[:, i], atol=1e-12)
        np.testing.assert_allclose(Q.frame_axis(q, i), Q.qrotate(q, np.eye(3)[i]), atol=1e-12)


@given(quat4, arrays(np.float64, (5, 4), elements=st.floats(-1, 1, allow_nan=False)))
def test_qmult_constant_times_series_equals_elementwise(q, series):
    expected_left = np.array([Q.qmult(q, p) for p in series])
    expected_right = np.array([Q.qmult(p, q) for p in series])
    np.testing.assert_allclose(Q.qmult(q, series), expected_left, atol=1e-12)
    np.testing.assert_allclose(Q.qmult(series, q), expected_right, atol=1e-12)


@given(arrays(np.float64, (6, 4), elements=st.floats(-1, 1, allow_nan=False)), st.floats(-7, 7))
def test_turn_heading_is_a_world_z_rotation_on_the_left(q, angle):
    np.testing.assert_allclose(Q.turn_heading(q, angle), Q.qmult(Q.heading_quat(angle), q), atol=1e-12)


def test_check_series_names_the_array_and_the_sample():
    import pytest

    from armtrack.core.arrays import check_series

    assert check_series("gyr", np.zeros((5, 3)), 5).shape == (5, 3)
    with pytest.raises(ValueError, match=r"gyr must have shape \(4, 3\), got \(5, 3\)"):
        check_series("gyr", np.zeros((5, 3)), 4)
    bad = np.zeros((5, 4))
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="q has non-finite values at sample 3"):
        check_series("q", bad, width=4)


def test_unit_components_and_unit_frame_axis_are_normalize_bit_for_bit():
    rng = np.random.default_rng(7)
    q = rng.normal(size=(5000, 4)) * rng.lognormal(sigma=2.0, size=(5000, 1))
    qn = Q.normalize(q)
    for got, col in zip(Q.unit_components(q), qn.T, strict=True):
        assert np.array_equal(got, col)
    for i in range(3):
        assert np.array_equal(Q.unit_frame_axis(q, i), Q.frame_axis(qn, i))
        assert np.array_equal(Q.unit_frame_axis(q[0], i), Q.frame_axis(qn[0], i))


def test_qconj_mult_is_qmult_of_the_conjugate_bit_for_bit():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(4000, 4))
    b = rng.normal(size=(4000, 4))
    a[:4] = [[0.0, -0.0, 0.0, 1.0], [-0.0, -0.0, -0.0, -0.0], [np.inf, 1.0, 0.0, 0.0], [np.nan, 0, 0, 0]]
    b[:4] = [[-0.0, 0.0, -0.0, 1.0], [0.0, -0.0, 0.0, -0.0], [1.0, 1.0, 0.0, 0.0], [1.0, 0, 0, 0]]
    with np.errstate(invalid="ignore"):
        for x, y in ((a, b), (a[0], b[0]), (a[5], b), (a, b[5])):
            ref, got = Q.qmult(Q.qconj(x), y), Q.qconj_mult(x, y)
            assert np.array_equal(ref, got, equal_nan=True)
            fin = np.isfinite(ref)
            assert np.array_equal(np.signbit(ref[fin]), np.signbit(got[fin]))  # zeros too
