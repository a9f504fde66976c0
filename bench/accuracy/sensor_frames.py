"""Each IMU's accelerometer frame against its gyroscope frame, seen through the optical truth (diagnosis).

    python -m bench.accuracy.sensor_frames [--only openaxes|diodem]

A 6D filter takes its inclination from the accelerometer and integrates the gyroscope: when the two
sensing frames are not one frame (axis misalignment inside the IMU, accelerometer bias or scale
error), the estimate is neither frame and every method inherits the difference. This script fits,
per IMU and with the truth (``q_world_from_link``):

* ``R_gyro``: the rotation taking the link's angular rate (from the truth quaternions) to the
  gyroscope's (Kabsch on mean-removed rates above 0.2 rad/s);
* ``R_acc``: the rotation taking gravity in the link frame to the accelerometer's reading (Kabsch on
  all valid samples; the robot's accelerations are small against g);

and prints the angle between the two frames, ``| |a| - g |`` at rest, and the relative mounting twist
left once both IMUs are read in their gyroscope frames. It then scores the methods on the same data
with each accelerometer rotated into its gyroscope frame (:func:`acc_in_gyro_frame`, an oracle: it
uses the truth, armtrack never does). Never used by armtrack; figures in docs/accuracy.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np
from bench.accuracy import data, metrics
from scipy.spatial.transform import Rotation

from armtrack.core.quat import qconj, qmult, qrotate, rotation_angle, unwrap_sign

G_M_S2 = 9.81
MIN_RATE_RAD_S = 0.2
METHODS = ("vqf", "vqf_1d_corr", "armtrack_offline", "armtrack_online")


def body_rate_rad_s(t: np.ndarray, q_world_from_link: np.ndarray) -> np.ndarray:
    """Angular rate of the link in its own frame, ``2 conj(q) dq/dt`` (central differences)."""
    q = unwrap_sign(q_world_from_link)
    return 2 * qmult(qconj(q), np.gradient(q, t, axis=0))[:, 1:]


@dataclasses.dataclass(frozen=True)
class SensorFrames:
    """Truth-fitted rotations of one IMU: ``gyro_from_link`` and ``acc_from_link`` (scipy rotations)."""

    gyro_from_link: Rotation
    acc_from_link: Rotation

    @property
    def acc_from_gyro(self) -> Rotation:
        return self.acc_from_link * self.gyro_from_link.inv()


def fit_frames(
    t: np.ndarray, imu: data.Imu, q_world_from_link: np.ndarray, valid: np.ndarray
) -> SensorFrames:
    w_link = body_rate_rad_s(t, q_world_from_link)
    ok = valid & np.isfinite(w_link).all(axis=1)
    fast = ok & (np.linalg.norm(w_link, axis=1) > MIN_RATE_RAD_S)
    g, w = imu.gyr[fast], w_link[fast]
    r_gyro, _ = Rotation.align_vectors(g - g.mean(axis=0), w - w.mean(axis=0))
    up_link = qrotate(qconj(q_world_from_link), np.array([0.0, 0.0, 1.0]))
    r_acc, _ = Rotation.align_vectors(imu.acc[ok], G_M_S2 * up_link[ok])
    return SensorFrames(r_gyro, r_acc)


def acc_in_gyro_frame(tr: data.PairTrial) -> data.PairTrial:
    """The trial with each accelerometer rotated into its gyroscope's frame (oracle: fitted on the truth)."""
    imus = []
    for imu, q in ((tr.upper, tr.q_true_upper), (tr.forearm, tr.q_true_forearm)):
        fr = fit_frames(tr.t, imu, q, tr.valid)
        imus.append(dataclasses.replace(imu, acc=fr.acc_from_gyro.inv().apply(imu.acc)))
    return dataclasses.replace(tr, upper=imus[0], forearm=imus[1], name=tr.name + " (acc in gyro frame)")


def rest_norm_error_m_s2(imu: data.Imu, rest_rate_rad_s: float = np.deg2rad(2.0)) -> float:
    """Median ``| |a| - g |`` over the samples where the gyroscope reads below ``rest_rate_rad_s``."""
    rest = np.linalg.norm(imu.gyr, axis=1) < rest_rate_rad_s
    return float(np.median(np.abs(np.linalg.norm(imu.acc[rest], axis=1) - G_M_S2))) if rest.any() else np.nan


def mounting_twist_bias_deg(tr: data.PairTrial) -> float:
    """Mean signed joint-angle error of the truth itself read in the two *gyroscope* frames (after 5 s)."""
    q_link_from_gyro = [
        fit_frames(tr.t, imu, q, tr.valid).gyro_from_link.inv().as_quat()[[3, 0, 1, 2]]
        for imu, q in ((tr.upper, tr.q_true_upper), (tr.forearm, tr.q_true_forearm))
    ]
    q_u = qmult(tr.q_true_upper, q_link_from_gyro[0])
    q_f = qmult(tr.q_true_forearm, q_link_from_gyro[1])
    a_est = rotation_angle(qmult(qconj(q_u), q_f))
    a_true = rotation_angle(qmult(qconj(tr.q_true_upper), tr.q_true_forearm))
    m = tr.valid & (tr.t >= tr.t[0] + metrics.SKIP_S)
    return float(np.rad2deg(np.mean((a_est - a_true)[m])))


def main(argv: list[str] | None = None) -> int:
    from bench.accuracy import run

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("openaxes", "diodem"), default="openaxes")
    args = ap.parse_args(argv)
    if not data.available():
        print(f"data directory {data.DATA_ROOT} not found", file=sys.stderr)
        return 2
    trials = data.load_openaxes() if args.only == "openaxes" else data.load_diodem(rigid=True)
    print("| trial | IMU | angle acc frame - gyro frame (deg) | rest abs(abs(a) - g) (m/s^2) |")
    print("|---|---|---|---|")
    for tr in trials:
        sides = (("upper", tr.upper, tr.q_true_upper), ("forearm", tr.forearm, tr.q_true_forearm))
        for side, imu, q in sides:
            fr = fit_frames(tr.t, imu, q, tr.valid)
            ang = np.rad2deg(fr.acc_from_gyro.magnitude())
            print(f"| {tr.name} | {side} | {ang:.2f} | {rest_norm_error_m_s2(imu):.3f} |", flush=True)
    if args.only == "openaxes":
        print("\nMean signed joint-angle error of the truth read in the gyroscope frames (deg):")
        for tr in trials:
            print(f"  {tr.name}: {mounting_twist_bias_deg(tr):+.2f}")
    print("\n| trial | " + " | ".join(f"{m} as recorded | {m} acc in gyro frame" for m in METHODS) + " |")
    print("|---" * (1 + 2 * len(METHODS)) + "|")
    for tr in trials:
        tr_fixed = acc_in_gyro_frame(tr)
        cells = [f"{run.score_pair(tr, m):.2f} | {run.score_pair(tr_fixed, m):.2f}" for m in METHODS]
        print(f"| {tr.name} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
