"""ISB decompositions of arbitrary orientations recompose to the same orientation."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from armtrack.core import anatomy as A
from armtrack.core.quat import angle_between, normalize

quats = arrays(np.float64, (20, 4), elements=st.floats(-1, 1, allow_nan=False)).filter(
    lambda q: np.all(np.linalg.norm(q, axis=1) > 0.1)
)


@given(quats)
@settings(max_examples=60)
def test_shoulder_decomposition_recomposes(q):
    q = normalize(q)
    plane, elev, rot = A.shoulder_angles_from_quat(q)
    assert np.all((elev >= 0) & (elev <= np.pi))
    # exact except within the gimbal-lock band, where the documented merge moves it by <= ~2 x the band
    err = angle_between(A.quat_ref_from_humerus(plane, elev, rot), q)
    np.testing.assert_allclose(err[elev >= A.SHOULDER_LOCK_RAD], 0.0, atol=1e-7)
    np.testing.assert_allclose(err, 0.0, atol=2 * A.SHOULDER_LOCK_RAD)


@given(quats)
@settings(max_examples=60)
def test_elbow_decomposition_recomposes(q):
    q = normalize(q)
    flex, carry, pron = A.elbow_angles_from_quat(q)
    assert np.all(np.abs(carry) <= np.pi / 2 + 1e-12)
    np.testing.assert_allclose(
        angle_between(A.quat_humerus_from_forearm(flex, pron, carry), q), 0.0, atol=1e-6
    )


def test_hanging_arm_is_reported_as_axial_rotation():
    q = A.quat_ref_from_humerus(0.7, 0.0, 0.4)
    plane, elev, rot = A.shoulder_angles_from_quat(q)
    assert plane == 0.0 and abs(elev) < 1e-6 and abs(rot - 1.1) < 1e-9
