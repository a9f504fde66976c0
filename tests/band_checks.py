"""Checks shared by the simulator's band-motion tests (soft-tissue wobble, slip)."""

from __future__ import annotations

from armtrack.core.quat import angle_between, qmult, quat_from_rotvec


def assert_gyro_integrates_to_the_band(tr) -> None:
    """Strapdown integration of each band's ideal gyroscope from its first orientation ends at its last."""
    dt = float(tr.t[1] - tr.t[0])
    for name, q in (("upper", tr.q_world_from_upper_sensor), ("forearm", tr.q_world_from_forearm_sensor)):
        steps = quat_from_rotvec(tr.gyr_ideal_rad_s[name][1:] * dt)
        qi = q[0]
        for k in range(len(steps)):
            qi = qmult(qi, steps[k])
        assert angle_between(qi, q[-1]) < 1e-8
