"""Forward kinematics and anthropometric defaults."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.core.anatomy import Q_WORLD_FROM_REF, quat_humerus_from_forearm, quat_ref_from_humerus
from armtrack.core.quat import normalize, qmult
from armtrack.kinematics.anthropometry import segment_lengths
from armtrack.kinematics.calibration import Calibration
from armtrack.kinematics.forward import forward_kinematics

quat = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1)


def test_arm_hanging_points_down():
    elbow, wrist = forward_kinematics(Q_WORLD_FROM_REF, Q_WORLD_FROM_REF, 0.3, 0.25)
    np.testing.assert_allclose(elbow, [0, 0, -0.3], atol=1e-12)
    np.testing.assert_allclose(wrist, [0, 0, -0.55], atol=1e-12)


def test_t_pose_and_flexed_elbow():
    q_wh = qmult(Q_WORLD_FROM_REF, quat_ref_from_humerus(0.0, np.pi / 2, 0.0))  # abducted: arm to the right
    q_wf = qmult(q_wh, quat_humerus_from_forearm(np.pi / 2, 0.0))  # elbow at 90: hand forward
    elbow, wrist = forward_kinematics(q_wh, q_wf, 0.3, 0.25)
    np.testing.assert_allclose(elbow, [0, -0.3, 0], atol=1e-12)  # world y is left: right = -y
    np.testing.assert_allclose(wrist, [0.25, -0.3, 0], atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(quat, quat, st.floats(0.05, 1.0), st.floats(0.05, 1.0))
def test_lengths_preserved(qh, qf, lu, lf):
    qh, qf = normalize(qh), normalize(qf)
    elbow, wrist = forward_kinematics(np.stack([qh, qf]), np.stack([qf, qh]), lu, lf)
    np.testing.assert_allclose(np.linalg.norm(elbow, axis=1), lu, rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(wrist - elbow, axis=1), lf, rtol=1e-9)


def test_bad_lengths_and_shapes():
    with pytest.raises(ValueError, match="positive"):
        forward_kinematics(Q_WORLD_FROM_REF, Q_WORLD_FROM_REF, -0.3, 0.25)
    with pytest.raises(ValueError, match="shape"):
        forward_kinematics(np.zeros(3), Q_WORLD_FROM_REF, 0.3, 0.25)


def test_anthropometric_defaults():
    s = segment_lengths(1.75)
    assert s.upper_arm_m == pytest.approx(0.186 * 1.75)
    assert s.forearm_m == pytest.approx(0.146 * 1.75)
    d = segment_lengths(1.741, "de_leva")
    assert 0.27 < d.upper_arm_m < 0.29 and 0.26 < d.forearm_m < 0.275
    cal = Calibration()
    assert cal.upper_arm_length_m == pytest.approx(s.upper_arm_m)
    c2 = cal.with_lengths(height_m=1.60, forearm_m=0.2)
    assert c2.upper_arm_length_m == pytest.approx(0.186 * 1.6) and c2.forearm_length_m == 0.2
    with pytest.raises(ValueError, match="metres"):
        segment_lengths(175)
    with pytest.raises(ValueError, match="table"):
        segment_lengths(1.7, "nope")


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("n", [1, 2, 300, 2 * 8192 + 1, 3 * 8192 + 500])
def test_arm_kinematics_equals_the_separate_stages_bit_for_bit(side, n):
    from armtrack.core.anatomy import quat_mounting
    from armtrack.core.arrays import map_rows
    from armtrack.core.quat import qconj_mult
    from armtrack.kinematics.angles import joint_angles_from_segments, segment_orientations
    from armtrack.kinematics.forward import arm_kinematics, positions_from_segments

    rng = np.random.default_rng(n)
    qu, qf = normalize(rng.normal(size=(n, 4))), normalize(rng.normal(size=(n, 4)))
    qu[: n // 3] = Q_WORLD_FROM_REF  # a hanging stretch (shoulder gimbal hold)
    cal = Calibration(quat_mounting(0.4), quat_mounting(-1.1), 0.7, side=side).with_lengths(height_m=1.8)
    got = arm_kinematics(qu, qf, cal)
    q_rel = map_rows(qconj_mult, qu, qf)
    segments = segment_orientations(qu, qf, cal)
    ref = joint_angles_from_segments(segments, qu, qf, q_upper_from_forearm=q_rel)
    elbow, wrist = positions_from_segments(segments, cal)
    assert np.array_equal(got.q_upper_from_forearm, q_rel)
    for name, v in vars(ref).items():
        assert np.array_equal(getattr(got.angles, name), v), name
    assert np.array_equal(got.elbow_pos, elbow) and np.array_equal(got.wrist_pos, wrist)
