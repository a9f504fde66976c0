"""Each IMU's accelerometer frame against its gyroscope frame, seen through the optical truth (diagnosis).

    python -m bench.accuracy.sensor_frames [--only openaxes|diodem|foam]

A 6D filter takes its inclination from the accelerometer and integrates the gyroscope: when the two
sensing frames are not one frame (axis misalignment inside the IMU, accelerometer bias or scale
error), the estimate is neither frame and every method inherits the difference. This script fits,
per IMU and with the truth (``q_world_from_link``):

* ``R_gyro``: the rotation taking the link's angular rate (from the truth quaternions) to the
  gyroscope's (Kabsch on mean-removed rates above 0.2 rad/s);
* ``R_acc``: the rotation taking gravity in the link frame to the accelerometer's reading (Kabsch on
  all valid samples; the robot's accelerations are small against g);

and prints the angle between the two frames, ``| |a| - g |`` at rest, and what the truth itself
scores when read in the two gyroscope frames: a perfect estimate of the IMUs' relative orientation,
i.e. the floor the IMU-to-segment mounts put under every method (DIODEM's foam mounts: 5-11 deg).
It then scores the methods on the same data
with each accelerometer rotated into its gyroscope frame (:func:`acc_in_gyro_frame`, an oracle: it
uses the truth, armtrack never does). Never used by armtrack; figures in docs/accuracy.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np
from bench.accuracy import anchors, data, metrics
from scipy.spatial.transform import Rotation

from armtrack.core.quat import qconj, qmult, qrotate, rotation_angle, unwrap_sign
from armtrack.kinematics.axis import estimate_hinge_axes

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


def truth_in_gyro_frames(tr: data.PairTrial) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """The truth read in the two gyroscope frames (``q_world_from_link * q_link_from_gyro``): a perfect
    estimate of the IMUs' orientations, with the angle (deg) of each mount rotation."""
    out, mounts = [], []
    for imu, q in ((tr.upper, tr.q_true_upper), (tr.forearm, tr.q_true_forearm)):
        link_from_gyro = fit_frames(tr.t, imu, q, tr.valid).gyro_from_link.inv()
        mounts.append(float(np.rad2deg(link_from_gyro.magnitude())))
        out.append(qmult(q, link_from_gyro.as_quat()[[3, 0, 1, 2]]))
    return out[0], out[1], (mounts[0], mounts[1])


def error_without_constant_mounts_deg(tr: data.PairTrial, q_u: np.ndarray, q_f: np.ndarray) -> float:
    """Mean relative-orientation error (after 5 s) once the best constant rotation on each side is
    removed: ``est ~ A true B`` with ``A``, ``B`` fitted on the truth (alternating chordal means)."""
    m = tr.valid & (tr.t >= tr.t[0] + metrics.SKIP_S)
    r_est = Rotation.from_quat(qmult(qconj(q_u), q_f)[m][:, [1, 2, 3, 0]])
    r_true = Rotation.from_quat(qmult(qconj(tr.q_true_upper), tr.q_true_forearm)[m][:, [1, 2, 3, 0]])
    a = Rotation.identity()
    b = Rotation.identity()
    for _ in range(10):
        b = (r_true.inv() * a.inv() * r_est).mean()
        a = (r_est * b.inv() * r_true.inv()).mean()
    return float(np.rad2deg(np.mean(((a * r_true * b).inv() * r_est).magnitude())))


def mounting_twist_bias_deg(tr: data.PairTrial) -> float:
    """Mean signed joint-angle error of the truth itself read in the two *gyroscope* frames (after 5 s)."""
    q_u, q_f, _ = truth_in_gyro_frames(tr)
    a_est = rotation_angle(qmult(qconj(q_u), q_f))
    a_true = rotation_angle(qmult(qconj(tr.q_true_upper), tr.q_true_forearm))
    m = tr.valid & (tr.t >= tr.t[0] + metrics.SKIP_S)
    return float(np.rad2deg(np.mean((a_est - a_true)[m])))


def main(argv: list[str] | None = None) -> int:
    from bench.accuracy import run

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("openaxes", "diodem", "foam"), default="openaxes")
    args = ap.parse_args(argv)
    if not data.available():
        print(f"data directory {data.DATA_ROOT} not found", file=sys.stderr)
        return 2
    trials = {
        "openaxes": data.load_openaxes,
        "diodem": lambda: data.load_diodem(rigid=True),
        "foam": lambda: data.load_diodem(rigid=False),
    }[args.only]()
    print("| trial | IMU | angle acc frame - gyro frame (deg) | rest abs(abs(a) - g) (m/s^2) |")
    print("|---|---|---|---|")
    for tr in trials:
        sides = (("upper", tr.upper, tr.q_true_upper), ("forearm", tr.forearm, tr.q_true_forearm))
        for side, imu, q in sides:
            fr = fit_frames(tr.t, imu, q, tr.valid)
            ang = np.rad2deg(fr.acc_from_gyro.magnitude())
            print(f"| {tr.name} | {side} | {ang:.2f} | {rest_norm_error_m_s2(imu):.3f} |", flush=True)
    print("\nThe truth read in the gyroscope frames (a perfect estimate of the IMUs' relative orientation):")
    print("| trial | mount rotations (deg) | its score, the benchmark metric (deg) |\n|---|---|---|")
    for tr in trials:
        q_u, q_f, (m_u, m_f) = truth_in_gyro_frames(tr)
        f = metrics.relative_error_deg if tr.metric == "relative" else metrics.joint_angle_error_deg
        score = f(tr.t, q_u, q_f, tr.q_true_upper, tr.q_true_forearm, tr.valid)
        print(f"| {tr.name} | {m_u:.1f} / {m_f:.1f} | {score:.2f} |", flush=True)
    if args.only != "openaxes":
        print("\narmtrack offline, error once a constant rotation on each side is removed (truth-fitted):")
        for tr in trials:
            q_u, q_f = anchors.armtrack_offline(tr)
            print(f"  {tr.name}: {error_without_constant_mounts_deg(tr, q_u, q_f):.2f} deg", flush=True)
    if args.only == "openaxes":
        print(
            "\nThe joint-angle offset every method carries, predicted: the mounting twist (the truth read"
            " in the gyroscope frames) plus the difference of the two accelerometer misalignments about"
            " the hinge axis (armtrack's gyroscope fit), which shifts the joint angle one for one and which"
            " no hinge constraint can see (deg):"
        )
        for tr in trials:
            ax = estimate_hinge_axes(
                tr.upper.gyr, tr.forearm.gyr, tr.q_true_upper, tr.q_true_forearm, dt_s=tr.dt
            )  # the truth's orientations only fix the axes' relative sign
            # orient the axis so that the joint angle turns positively about it (the metric's sign):
            # the truth's relative rotation vector, in the upper link frame, against j_u taken there
            q_rel = qmult(qconj(tr.q_true_upper), tr.q_true_forearm)[tr.valid]
            rotvec = Rotation.from_quat(q_rel[:, [1, 2, 3, 0]]).as_rotvec()
            link_from_gyro = fit_frames(tr.t, tr.upper, tr.q_true_upper, tr.valid).gyro_from_link.inv()
            sign = 1.0 if float(np.mean(rotvec @ link_from_gyro.apply(ax.j_upper))) >= 0 else -1.0
            j_u, j_f = sign * ax.j_upper, sign * ax.j_forearm
            sides = ((tr.upper, tr.q_true_upper, j_u), (tr.forearm, tr.q_true_forearm, j_f))
            about = [
                float(np.rad2deg(fit_frames(tr.t, imu, q, tr.valid).acc_from_gyro.as_rotvec() @ j))
                for imu, q, j in sides
            ]
            twist = mounting_twist_bias_deg(tr)
            print(
                f"  {tr.name}: twist {twist:+.2f} + misalignment {about[0]:+.2f} - {about[1]:+.2f}"
                f" = {twist + about[0] - about[1]:+.2f}"
            )
    print("\n| trial | " + " | ".join(f"{m} as recorded | {m} acc in gyro frame" for m in METHODS) + " |")
    print("|---" * (1 + 2 * len(METHODS)) + "|")
    for tr in trials:
        tr_fixed = acc_in_gyro_frame(tr)
        cells = [f"{run.score_pair(tr, m):.2f} | {run.score_pair(tr_fixed, m):.2f}" for m in METHODS]
        print(f"| {tr.name} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
