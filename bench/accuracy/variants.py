"""Held-out-style variants of the pair recordings: does the comparison hold on data not tuned on?

    python -m bench.accuracy.variants [--no-ring] [--only diodem|openaxes] [--kinds KIND ...]

armtrack is judged on recordings it has never seen. The recordings here were used for development, so
their figures may flatter it. This script scores the same methods, in one go, on variants of those
recordings that no parameter was chosen on (diagnosis only, nothing in armtrack reads it):

* **late start**: the recording from ``t0`` = 15 s and 30 s on (the filters start cold there: other
  first motions, other initial heading offsets; the online start-up is a new problem each time);
* **swapped roles**: the forearm IMU read as the upper one and back (the relative orientation is
  conjugated; a method that assumes which side is which shows it here);
* **time reversed**: the recording played backwards (gyroscopes negated, the truth reversed with it):
  the same joint and mounting doing the reverse motion, which no filter was ever started on;
* **remounted**: each IMU's frame turned by a fixed random rotation (drawn from the recording's name),
  its samples and truth with it: the same motion measured by sensors strapped on otherwise, so that a
  result resting on the recordings' axis-aligned mounts (an axis fit started on a coordinate axis, a
  6D filter's initial heading taken from the sensor's x) shows. On DIODEM (the relative metric, whose
  truth is in the segment frames) the two rotations are independent; OpenAXES's metric compares
  rotation angles of the relative orientation, which are invariant only under one rotation applied to
  both sides (its truth is not in the IMU frames), so there both IMUs are turned alike;
* **gyro bias**: a Myo-class gyroscope bias added to each IMU's own (DIODEM's and OpenAXES's IMUs
  are better than a Myo's): per IMU a constant uniform in +-1 deg/s per axis plus a random walk of
  0.01 deg/s per sqrt(s), the simulator's sensor model; the online filters' start-up (VQF's bias
  estimate converging) and the heading filters' drift model show here;
* **forearm 20 ms late**: the forearm IMU's stream 20 ms behind the upper arm's on the shared clock,
  as two IMUs on two radio links can be after their clocks are put on one host clock (the live path's
  clock estimate absorbs each link's unobservable minimum latency, and leaves their difference): the
  tolerance of every method to a desynchronised pair;
* **50 Hz** (the Myo's rate): DIODEM resampled to 50 Hz instead of the bench's 100 Hz (truth aligned
  with the same convention), OpenAXES from 125 Hz, so a constant counted in samples instead of
  seconds shows;
* **as a Myo**: all of a Myo's measurement at once, as the simulator's sensor model has it: 50 Hz,
  each IMU's gyroscope bias (as *gyro bias*), white noise (0.06 deg/s gyroscope, 4 mg accelerometer,
  per axis) and the Myo's int16 quantisation (1/16 deg/s, 1/2048 g) on top of the recording's own
  sensors: the conditions a Myo user's recordings have together, which the single-condition
  variants test apart;
* **a 30 s rest**: both segments held still for 30 s from the least moving instant of the
  recording's middle third (the recordings here never rest: DIODEM moves at >= 65 deg/s throughout),
  each IMU reading gravity at the inclination offline VQF gives it there plus a Myo's white noise,
  the truth held: a user pausing mid-session, which the heading filters' rest handling and drift
  model must carry (the relative heading must neither drift nor jump across the pause);
* **gyro scale**: each IMU's gyroscope with its own scale factor and cross-axis error, as the
  Myo's MPU-9150 datasheet allows them uncalibrated (sensitivity +-3 % per axis, cross-axis +-2 %):
  every rotation measured a few percent off, so each sensor's heading drifts with the motion itself
  (the drift models assume a slowly varying rate);
* **mirrored**: the recording reflected in the plane normal to the sensors' y (each IMU reads
  ``M acc`` and ``-M gyr`` with ``M = diag(1, -1, 1)``; the truth ``M R M``): the mirror image of the
  motion, measured by the mirror images of the sensors, as a left arm mirrors a right one. The
  metrics are unchanged by it, so any difference is an assumption of handedness in a method;
* **3 % of samples lost**: rows of the pair dropped in bursts (a mean of 40 ms each, as BLE
  notifications are lost), the timestamps kept, so the recording has gaps as a file recorded from two
  Myos over a congested radio has; every method gets the timestamps (armtrack scales a gap's
  gyroscope sample by the periods it spans; RING and qmt's functions take a fixed period).

For each variant: the best anchor (VQF, VQF + 1D corr., RING when installed), armtrack offline and
online (the hinge path, ``dof=1``, as in ``bench.accuracy``), and whether the issue's targets hold
(offline <= 0.8 x, online <= 1 x the best anchor). Same metric as the main table (after 5 s of the
variant). ``armtrack_process_default`` (the default ``armtrack process`` path: the 2-DoF elbow model,
the hinge where the data say hinge) and ``armtrack_online_default`` (``process --online``'s: the
online 2-DoF elbow filter, no hinge fallback) are printed beside them, outside the verdicts.
"""

from __future__ import annotations

import argparse
import sys
import zlib
from dataclasses import replace

import numpy as np
from bench.accuracy import anchors, data
from bench.accuracy.run import score_pair
from scipy.spatial.transform import Rotation

from armtrack.core.quat import qmult, quat_from_rotation, slerp_series
from armtrack.core.recording import GRAVITY_M_S2
from armtrack.sources.simulator.sensor_model import ACC_LSB_PER_G, GYR_LSB_PER_DEG_S, SensorModel

T0_S = (15.0, 30.0)
METHODS = (
    "vqf",
    "vqf_1d_corr",
    "ring",
    "armtrack_offline",
    "armtrack_online",
    "armtrack_process_default",
    "armtrack_online_default",
)
ANCHORS = ("vqf", "vqf_1d_corr", "ring")
MIN_LEFT_S = 20.0
# The simulator's Myo gyroscope model (sensor_model.SensorModel): +-1 deg/s per axis, 0.01 deg/s/sqrt(s)
GYR_BIAS_INIT_DEG_S = 1.0
GYR_BIAS_RW_DEG_S_SQRT_S = 0.01
# Two Myos on two BLE links: host stamps of the two streams differ by up to a connection interval or two
DESYNC_LAG_S = 0.02


def late_start(tr: data.PairTrial, t0: float) -> data.PairTrial:
    """``tr`` from ``t0`` on, its clock restarted at 0."""
    m = tr.t >= t0
    return replace(
        tr,
        name=f"{tr.name} from {t0:.0f} s",
        t=tr.t[m] - tr.t[m][0],
        upper=data.Imu(tr.upper.acc[m], tr.upper.gyr[m]),
        forearm=data.Imu(tr.forearm.acc[m], tr.forearm.gyr[m]),
        q_true_upper=tr.q_true_upper[m],
        q_true_forearm=tr.q_true_forearm[m],
        valid=tr.valid[m],
    )


def swapped(tr: data.PairTrial) -> data.PairTrial:
    """``tr`` with its two IMUs (and truths) exchanged."""
    return replace(
        tr,
        name=f"{tr.name} swapped",
        upper=tr.forearm,
        forearm=tr.upper,
        q_true_upper=tr.q_true_forearm,
        q_true_forearm=tr.q_true_upper,
    )


def time_reversed(tr: data.PairTrial) -> data.PairTrial:
    """``tr`` played backwards: a physically valid recording of the reverse motion.

    Sample order reversed, gyroscopes negated, accelerometers as they are (specific force is even in
    time), truths reversed. Where the truth is read half a step after the instantaneous alignment
    (DIODEM's interval convention, :func:`data.load_diodem`), the same reading in reversed time is half
    a step *earlier* in the original clock: the truth of the sample before, so the pairs shift by one.
    """
    shift = 1 if tr.meta.get("interval_convention") == "true" else 0
    n = len(tr.t)
    imu_idx = np.arange(n - 1, shift - 1, -1)  # IMU rows n-1 .. shift
    truth_idx = imu_idx - shift
    t = tr.t[: len(imu_idx)]
    return replace(
        tr,
        name=f"{tr.name} reversed",
        t=t - t[0],
        upper=data.Imu(tr.upper.acc[imu_idx], -tr.upper.gyr[imu_idx]),
        forearm=data.Imu(tr.forearm.acc[imu_idx], -tr.forearm.gyr[imu_idx]),
        q_true_upper=tr.q_true_upper[truth_idx],
        q_true_forearm=tr.q_true_forearm[truth_idx],
        valid=tr.valid[truth_idx],
    )


def remounted(tr: data.PairTrial, seed: int | None = None) -> data.PairTrial:
    """``tr`` measured by IMUs turned on their segments by fixed random rotations (module docstring).

    A sensor frame turned by ``R`` (``v_new = R^T v``) reads ``R^T acc``, ``R^T gyr``, and its
    orientation is ``q_world_from_sensor R``; its truth is turned the same way, so a perfect estimate
    still scores 0. ``seed`` defaults to one drawn from the recording's name (reproducible). Where the
    metric is ``"joint_angle"`` both IMUs get the same rotation (module docstring).
    """
    if seed is None:
        seed = zlib.crc32(tr.name.encode())
    rng = np.random.default_rng(seed)
    rot_u = Rotation.random(random_state=rng)
    rot_f = Rotation.random(random_state=rng) if tr.metric == "relative" else rot_u

    def turned(imu: data.Imu, rot: Rotation) -> data.Imu:
        m = rot.as_matrix()
        return data.Imu(imu.acc @ m, imu.gyr @ m)  # rows: (m^T v)^T = v^T m

    return replace(
        tr,
        name=f"{tr.name} remounted",
        upper=turned(tr.upper, rot_u),
        forearm=turned(tr.forearm, rot_f),
        q_true_upper=qmult(tr.q_true_upper, quat_from_rotation(rot_u)),
        q_true_forearm=qmult(tr.q_true_forearm, quat_from_rotation(rot_f)),
    )


def gyro_biased(
    tr: data.PairTrial,
    seed: int | None = None,
    bias_init_deg_s: float = GYR_BIAS_INIT_DEG_S,
    bias_rw_deg_s_sqrt_s: float = GYR_BIAS_RW_DEG_S_SQRT_S,
) -> data.PairTrial:
    """``tr`` measured by gyroscopes with a Myo-class bias (module docstring): each IMU's own.

    Per IMU, a constant drawn uniformly in +-``bias_init_deg_s`` per axis plus a random walk of
    ``bias_rw_deg_s_sqrt_s`` deg/s per sqrt(s): the simulator's sensor model
    (:class:`armtrack.sources.simulator.sensor_model.SensorModel` defaults). The truth is
    unchanged (the motion is the same). ``seed`` defaults to one drawn from the recording's name.
    """
    if seed is None:
        seed = zlib.crc32(f"bias {tr.name}".encode())
    rng = np.random.default_rng(seed)
    dt = np.diff(tr.t, prepend=tr.t[0])

    def biased(imu: data.Imu) -> data.Imu:
        b0 = rng.uniform(-1.0, 1.0, 3) * bias_init_deg_s
        walk = np.cumsum(
            rng.standard_normal((len(tr.t), 3)) * (bias_rw_deg_s_sqrt_s * np.sqrt(dt))[:, None], axis=0
        )
        return data.Imu(imu.acc, imu.gyr + np.deg2rad(b0 + walk))

    return replace(tr, name=f"{tr.name} gyro bias", upper=biased(tr.upper), forearm=biased(tr.forearm))


def desynchronised(tr: data.PairTrial, lag_s: float = DESYNC_LAG_S) -> data.PairTrial:
    """``tr`` with the forearm IMU's samples ``lag_s`` late on the shared clock (module docstring).

    The forearm IMU's row stamped ``t`` holds what it measured at ``t - lag_s`` (linear
    interpolation; the first ``lag_s`` hold the first sample). The truth stays on the true clock:
    the error a desynchronised pair causes is the method's to bear, as it would be with two Myos.
    """
    t_src = np.maximum(tr.t - lag_s, tr.t[0])
    fa = data.Imu(*(data._interp_rows(tr.t, x, t_src) for x in (tr.forearm.acc, tr.forearm.gyr)))
    return replace(tr, name=f"{tr.name} forearm {lag_s * 1e3:.0f} ms late", forearm=fa)


def at_50_hz(tr: data.PairTrial) -> data.PairTrial:
    """``tr`` resampled to 50 Hz: IMU samples linearly, the truth by slerp, at the same instants
    (OpenAXES: its truth is synchronised sample by sample, so no convention shift is involved)."""
    t = np.arange(tr.t[0], tr.t[-1], 0.02)
    ok = tr.valid
    return replace(
        tr,
        name=f"{tr.name} at 50 Hz",
        t=t - t[0],
        upper=data.Imu(*(data._interp_rows(tr.t, x, t) for x in (tr.upper.acc, tr.upper.gyr))),
        forearm=data.Imu(*(data._interp_rows(tr.t, x, t) for x in (tr.forearm.acc, tr.forearm.gyr))),
        q_true_upper=slerp_series(tr.t[ok], tr.q_true_upper[ok], t),
        q_true_forearm=slerp_series(tr.t[ok], tr.q_true_forearm[ok], t),
        # a resampled truth is valid where both its neighbours were
        valid=np.interp(t, tr.t, tr.valid.astype(float)) > 1.0 - 1e-9,
    )


def myo_noise(tr: data.PairTrial, seed: int | None = None) -> data.PairTrial:
    """``tr`` with a Myo's white noise and int16 quantisation on each IMU (module docstring).

    Noise as :class:`armtrack.sources.simulator.sensor_model.SensorModel`'s defaults (gyroscope
    ``gyr_noise_deg_s``, accelerometer ``acc_noise_g`` per axis), then each value rounded to the Myo's
    least significant bit (1/16 deg/s, 1/2048 g). The truth is unchanged; ``seed`` defaults to one
    drawn from the recording's name.
    """
    if seed is None:
        seed = zlib.crc32(f"noise {tr.name}".encode())
    rng = np.random.default_rng(seed)
    model = SensorModel()
    gyr_lsb_rad_s = np.deg2rad(1.0 / GYR_LSB_PER_DEG_S)
    acc_lsb_m_s2 = GRAVITY_M_S2 / ACC_LSB_PER_G

    def noisy(imu: data.Imu) -> data.Imu:
        n = len(imu.gyr)
        gyr = imu.gyr + rng.standard_normal((n, 3)) * np.deg2rad(model.gyr_noise_deg_s)
        acc = imu.acc + rng.standard_normal((n, 3)) * model.acc_noise_g * GRAVITY_M_S2
        return data.Imu(
            np.round(acc / acc_lsb_m_s2) * acc_lsb_m_s2, np.round(gyr / gyr_lsb_rad_s) * gyr_lsb_rad_s
        )

    return replace(tr, upper=noisy(tr.upper), forearm=noisy(tr.forearm))


def as_a_myo(tr50: data.PairTrial) -> data.PairTrial:
    """A 50 Hz trial measured as by two Myos (module docstring): :func:`gyro_biased`, then
    :func:`myo_noise`. ``tr50`` must already be at 50 Hz (:func:`at_50_hz`, or DIODEM loaded at 50 Hz)."""
    step = float(np.median(np.diff(tr50.t)))
    if abs(step - 0.02) > 1e-6:
        raise ValueError(f"{tr50.name}: as_a_myo needs a 50 Hz trial, got a {step * 1e3:.1f} ms step")
    base = tr50.name.removesuffix(" at 50 Hz")
    biased = gyro_biased(replace(tr50, name=base))
    return replace(myo_noise(biased), name=f"{base} as a Myo (50 Hz, bias, noise)")


REST_S = 30.0


def with_rest(tr: data.PairTrial, rest_s: float = REST_S, seed: int | None = None) -> data.PairTrial:
    """``tr`` with both segments still for ``rest_s`` seconds in the middle (module docstring).

    The rest starts at the centre of the 0.5 s window of least summed gyroscope rate in the middle
    third. Each IMU reads ``R^T (0, 0, |a|)``, its inclination from offline VQF at that sample and
    ``|a|`` the median accelerometer norm of that IMU over the recording (these IMUs' scale), plus
    the simulator's Myo white noise (gyroscope 0.06 deg/s, accelerometer 4 mg per axis); the
    truth and its validity hold their values of that sample. The motion resumes where it stopped.
    ``seed`` defaults to one drawn from the recording's name.
    """
    if seed is None:
        seed = zlib.crc32(f"rest {tr.name}".encode())
    rng = np.random.default_rng(seed)
    n, step = len(tr.t), tr.dt
    w = max(2, round(0.5 / step))
    rate = np.linalg.norm(tr.upper.gyr, axis=1) + np.linalg.norm(tr.forearm.gyr, axis=1)
    smooth = np.convolve(rate, np.ones(w) / w, "valid")
    lo, hi = n // 3, 2 * n // 3
    k = lo + int(np.argmin(smooth[lo:hi])) + w // 2
    m = round(rest_s / step)
    model = SensorModel()
    q_u, q_f = anchors.offline_pair(tr)

    def rested(imu: data.Imu, q: np.ndarray) -> data.Imu:
        up = Rotation.from_quat(np.roll(q[k], -1)).inv().apply([0.0, 0.0, 1.0])
        g = float(np.median(np.linalg.norm(imu.acc, axis=1)))
        acc = up * g + rng.standard_normal((m, 3)) * model.acc_noise_g * GRAVITY_M_S2
        gyr = rng.standard_normal((m, 3)) * np.deg2rad(model.gyr_noise_deg_s)
        return data.Imu(
            np.concatenate([imu.acc[:k], acc, imu.acc[k:]]), np.concatenate([imu.gyr[:k], gyr, imu.gyr[k:]])
        )

    def held(x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[:k], np.repeat(x[k : k + 1], m, axis=0), x[k:]])

    return replace(
        tr,
        name=f"{tr.name} with a {rest_s:.0f} s rest",
        t=np.concatenate([tr.t[:k], tr.t[k] + step * np.arange(m), tr.t[k:] + step * m]),
        upper=rested(tr.upper, q_u),
        forearm=rested(tr.forearm, q_f),
        q_true_upper=held(tr.q_true_upper),
        q_true_forearm=held(tr.q_true_forearm),
        valid=held(tr.valid),
        meta={**tr.meta, "rest_from_s": f"{tr.t[k]:.2f}"},
    )


GYR_SCALE_ERROR = 0.03
GYR_CROSS_AXIS = 0.02


def gyro_scaled(tr: data.PairTrial, seed: int | None = None) -> data.PairTrial:
    """``tr`` with each IMU's gyroscope read through ``I + E``: diagonal uniform in
    +-:data:`GYR_SCALE_ERROR`, off-diagonal in +-:data:`GYR_CROSS_AXIS` (module docstring). The truth
    and the accelerometers are unchanged. ``seed`` defaults to one drawn from the recording's name."""
    if seed is None:
        seed = zlib.crc32(f"scale {tr.name}".encode())
    rng = np.random.default_rng(seed)

    def scaled(imu: data.Imu) -> data.Imu:
        e = rng.uniform(-GYR_CROSS_AXIS, GYR_CROSS_AXIS, (3, 3))
        np.fill_diagonal(e, rng.uniform(-GYR_SCALE_ERROR, GYR_SCALE_ERROR, 3))
        return data.Imu(imu.acc, imu.gyr @ (np.eye(3) + e).T)

    return replace(tr, name=f"{tr.name} gyro scale error", upper=scaled(tr.upper), forearm=scaled(tr.forearm))


def mirrored(tr: data.PairTrial) -> data.PairTrial:
    """``tr`` reflected in the sensors' x-z plane (module docstring): a right-handed recording of the
    mirror-image motion. Accelerations are vectors (``M a``), angular rates axial vectors (``-M w``,
    ``det M = -1``); a rotation ``R`` becomes ``M R M``, quaternion ``(w, -x, y, -z)``."""
    m = np.array([1.0, -1.0, 1.0])
    flip = np.array([1.0, -1.0, 1.0, -1.0])

    def imu(x: data.Imu) -> data.Imu:
        return data.Imu(x.acc * m, -x.gyr * m)

    return replace(
        tr,
        name=f"{tr.name} mirrored",
        upper=imu(tr.upper),
        forearm=imu(tr.forearm),
        q_true_upper=tr.q_true_upper * flip,
        q_true_forearm=tr.q_true_forearm * flip,
    )


LOSS_FRACTION = 0.03
LOSS_BURST_S = 0.04


def burst_losses(n: int, fraction: float, mean_len: float, rng: np.random.Generator) -> np.ndarray:
    """Which of ``n`` samples arrive (bool ``(n,)``) when ``fraction`` of them are lost in bursts of
    geometric length, ``mean_len`` samples on average (at least one); the first and last arrive."""
    mean_len = max(1.0, mean_len)
    keep = np.ones(n, dtype=bool)
    starts = np.flatnonzero(rng.random(n) < fraction / (mean_len * (1.0 - fraction)))
    for a, length in zip(starts, rng.geometric(1.0 / mean_len, len(starts)), strict=True):
        keep[a : a + length] = False
    keep[0] = keep[-1] = True
    return keep


def with_lost_samples(
    tr: data.PairTrial,
    fraction: float = LOSS_FRACTION,
    burst_s: float = LOSS_BURST_S,
    seed: int | None = None,
) -> data.PairTrial:
    """``tr`` with ``fraction`` of its rows dropped in bursts (module docstring), timestamps kept.

    Bursts (:func:`burst_losses`) start independently at each sample; their lengths are geometric
    with a mean of ``burst_s`` (at least one sample). The first and last rows are kept. ``seed``
    defaults to one drawn from the recording's name.
    """
    if seed is None:
        seed = zlib.crc32(f"loss {tr.name}".encode())
    keep = burst_losses(len(tr.t), fraction, burst_s / tr.dt, np.random.default_rng(seed))
    return replace(
        tr,
        name=f"{tr.name} with {100 * fraction:.0f} % of samples lost",
        meta={**tr.meta, "lost_fraction": f"{1 - keep.mean():.4f}"},
        t=tr.t[keep],
        upper=data.Imu(tr.upper.acc[keep], tr.upper.gyr[keep]),
        forearm=data.Imu(tr.forearm.acc[keep], tr.forearm.gyr[keep]),
        q_true_upper=tr.q_true_upper[keep],
        q_true_forearm=tr.q_true_forearm[keep],
        valid=tr.valid[keep],
    )


#: The kinds of variant, in the order each recording's rows are printed.
KINDS = (
    "swapped",
    "reversed",
    "remounted",
    "bias",
    "scale",
    "late",
    "50hz",
    "myo",
    "rest",
    "mirror",
    "loss",
    "from",
)


def variants(trials: list[data.PairTrial], kinds: tuple[str, ...] = KINDS) -> list[data.PairTrial]:
    """Every variant of each trial whose kind is in ``kinds`` (:data:`KINDS`; module docstring).

    ``50hz`` and ``myo`` here are OpenAXES resampled; DIODEM's 50 Hz rows are loaded at that rate by
    :func:`main`.
    """
    unknown = set(kinds) - set(KINDS)
    if unknown:
        raise ValueError(f"unknown variant kinds {sorted(unknown)}; expected some of {KINDS}")
    out = []
    for tr in trials:
        made = {
            "swapped": [swapped],
            "reversed": [time_reversed],
            "remounted": [remounted],
            "bias": [gyro_biased],
            "scale": [gyro_scaled],
            "late": [desynchronised],
            "50hz": [at_50_hz] if tr.meta.get("dataset") == "openaxes" else [],
            "myo": [lambda x: as_a_myo(at_50_hz(x))] if tr.meta.get("dataset") == "openaxes" else [],
            "rest": [with_rest],
            "mirror": [mirrored],
            "loss": [with_lost_samples],
            "from": [(lambda x, t0=t0: late_start(x, t0)) for t0 in T0_S if tr.t[-1] - t0 >= MIN_LEFT_S],
        }
        for kind in KINDS:
            if kind in kinds:
                out += [f(tr) for f in made[kind]]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-ring", action="store_true", help="do not run RING even when installed")
    ap.add_argument("--only", choices=("diodem", "openaxes"))
    ap.add_argument(
        "--kinds",
        nargs="+",
        choices=KINDS,
        default=list(KINDS),
        help="variants to run (default all): swapped roles, played backwards, IMUs turned on their"
        " segments, gyro bias, gyro scale error, forearm stream late, 50 Hz, as a Myo (50 Hz, bias,"
        " noise), a 30 s rest mid-recording, mirrored (a left arm), 3 %% of samples lost, started"
        " 15 / 30 s late",
    )
    args = ap.parse_args(argv)
    if not data.available():
        print(f"data directory {data.DATA_ROOT} not found", file=sys.stderr)
        return 2
    methods = tuple(m for m in METHODS if m != "ring" or (not args.no_ring and anchors.ring_available()))
    base: list[data.PairTrial] = []
    extra: list[data.PairTrial] = []
    if args.only in (None, "diodem"):
        base += data.load_diodem(rigid=True) + data.load_diodem(rigid=False)
        for rigid in (True, False):
            at50 = data.load_diodem(rigid, rate_hz=50.0) if {"50hz", "myo"} & set(args.kinds) else []
            if "50hz" in args.kinds:
                extra += [replace(tr, name=f"{tr.name} at 50 Hz") for tr in at50]
            if "myo" in args.kinds:
                extra += [as_a_myo(tr) for tr in at50]
    if args.only in (None, "openaxes"):
        base += data.load_openaxes()
    cols = " | ".join(methods)
    print(f"| variant | {cols} | best anchor | offline / limit | online / limit |")
    print("|---|" + "---|" * (len(methods) + 3))
    met_off = met_on = n = 0
    for tr in variants(base, tuple(args.kinds)) + extra:
        row = {}
        for m in methods:
            try:
                row[m] = score_pair(tr, m)
            except Exception as exc:  # a failing method is reported, not fatal
                print(f"# {tr.name} / {m} failed: {exc!r}", file=sys.stderr)
                row[m] = float("nan")
        best = float(np.nanmin([row[m] for m in ANCHORS if m in row]))
        off, on = row["armtrack_offline"], row["armtrack_online"]
        ok_off, ok_on = off <= 0.8 * best, on <= best
        met_off += ok_off
        met_on += ok_on
        n += 1
        vals = " | ".join(f"{row[m]:.2f}" for m in methods)
        v_off, v_on = ("met" if ok else "MISSED" for ok in (ok_off, ok_on))
        print(
            f"| {tr.name} | {vals} | {best:.2f} | {off:.2f} / {0.8 * best:.2f} {v_off}"
            f" | {on:.2f} / {best:.2f} {v_on} |",
            flush=True,
        )
    print(f"\noffline target met on {met_off} of {n} variants, online on {met_on} of {n}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
