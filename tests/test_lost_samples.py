"""Packets lost on the radio: a recording with gaps gives the elbow angles of the complete one.

Two Myos over BLE lose notifications, a few percent in bursts on a busy radio; a recorded file then
has gaps in ``t``. The orientation filters integrate across each gap
(:mod:`armtrack.estimation.vqf_estimator`), so the angles at the samples that arrived stay as good
as without the loss. Simulated: the same recording processed whole and with 3 % of its rows dropped
in bursts.
"""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.core.recording import Recording, SensorData
from armtrack.pipeline.process import process_recording
from armtrack.sources.simulator import simulate


def _drop_bursts(n: int, fraction: float, mean_len: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    keep = np.ones(n, dtype=bool)
    starts = np.flatnonzero(rng.random(n) < fraction / (mean_len * (1 - fraction)))
    for a, length in zip(starts, rng.geometric(1 / mean_len, len(starts)), strict=True):
        keep[a : a + length] = False
    keep[0] = keep[-1] = True
    return keep


def _rows(rec: Recording, keep: np.ndarray) -> Recording:
    sensors = {
        name: SensorData(
            s.acc_m_s2[keep], s.gyr_rad_s[keep], None if s.quat_wxyz is None else s.quat_wxyz[keep]
        )
        for name, s in rec.sensors.items()
    }
    return Recording(t=rec.t[keep], sensors=sensors, meta=dict(rec.meta))


@pytest.mark.parametrize("online", [False, True])
def test_three_percent_of_samples_lost_in_bursts_cost_the_elbow_angle_little(online: bool) -> None:
    rec, truth = simulate("random", 60.0, seed=3)  # fast motion in every direction: gaps cost most
    keep = _drop_bursts(len(rec.t), 0.03, 3.0, seed=1)  # bursts of 60 ms on average at 50 Hz
    assert 0.02 < 1 - keep.mean() < 0.04 and np.diff(rec.t[keep]).max() > 0.1
    whole = process_recording(rec, online=online).columns["elbow_angle_deg"]
    lossy = process_recording(_rows(rec, keep), online=online).columns["elbow_angle_deg"]
    true = np.degrees(truth.elbow_angle_rad)
    after = rec.t >= 5.0
    mae_whole = float(np.mean(np.abs(whole - true)[after]))
    mae_lossy = float(np.mean(np.abs(lossy - true[keep])[after[keep]]))
    # measured: +0.31 offline, +0.45 online (one gyroscope sample scaled by the gap's periods, the
    # rule before: +1.06 and +1.88)
    assert mae_lossy < mae_whole + 0.6, (mae_whole, mae_lossy)
