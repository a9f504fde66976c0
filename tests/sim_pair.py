"""A simulated arm as the online heading filters see it (test helper): causal 6D orientations from
accelerometer and gyroscope alone, both sensors' rates and specific forces, and the truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armtrack.core.quat import qconj, qmult
from armtrack.core.recording import Recording
from armtrack.pipeline.process import _orientations
from armtrack.sources.simulator import simulate


@dataclass
class SimPair:
    rec: Recording
    #: ``(q_world_from_upper, q_world_from_forearm, gyr_upper, gyr_forearm, acc_upper, acc_forearm)``
    args: tuple[np.ndarray, ...]
    #: true ``q_upper_sensor_from_forearm_sensor`` per sample
    q_true_rel: np.ndarray
    #: the forearm heading correction (rad) that makes the estimated relative orientation true
    delta_true: np.ndarray


def sim_pair(motion: str, seconds: float, seed: int) -> SimPair:
    rec, truth = simulate(motion, seconds, seed=seed)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    quats, _ = _orientations(rec, "default", True, "vqf")
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    q_u, q_f = quats["upper"], quats["forearm"]
    rel = qmult(qconj(truth.q_world_from_upper_sensor), truth.q_world_from_forearm_sensor)
    d = qmult(qmult(q_u, rel), qconj(q_f))
    args = (q_u, q_f, su.gyr_rad_s, sf.gyr_rad_s, su.acc_m_s2, sf.acc_m_s2)
    return SimPair(rec, args, rel, 2 * np.arctan2(d[:, 3], d[:, 0]))
