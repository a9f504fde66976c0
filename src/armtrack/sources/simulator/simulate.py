"""Simulate a recording of the two-band arm, with its ground truth.

:func:`simulate` runs a named motion (:mod:`.motions`) through the arm's kinematics (:mod:`.arm`)
and a Myo-like sensor model per band (:mod:`.sensor_model`) and returns an
:class:`armtrack.core.recording.Recording` (SI units) plus a :class:`Truth` row for row.

Time bases: both bands sample at the same exact instants ``k / rate_hz`` (``Truth.t``); the
recording's ``t`` is what a host assembling wide rows would stamp: the later of the two packets'
(jittered) arrival stamps. A row is kept only when **both** packets arrived (the wide format has one
time base); the count of lost rows is in ``meta['dropped_rows']``. The long, per-sensor stream
without that restriction is the live twin :class:`.live.SimulatedMyoPair`.

Soft tissue (``SensorModel.soft_tissue_deg > 0``, :mod:`.soft_tissue`) and slip
(``SensorModel.slip_deg``, the band sliding round its segment's long axis): each band's orientation is
``q_world_from_segment * q_segment_from_mounting * Rx(slip(t)) * exp(theta(t))``; its ideal gyroscope
(mean rate over each sample interval) and accelerometer (the rigid mounting's world acceleration,
expressed in the moving band's frame) follow from that trajectory, and so does its onboard quaternion.
Truth: the segments (and so the ISB angles) are unchanged; ``q_world_from_*_sensor`` and the ideal
signals are the wobbling band's; ``elbow_angle_rad`` is the angle between the *mean-mounted* bands' x
axes (the elbow's angle as the report defines it from the bands' mounting on the limb: the wobble is a
measurement error of the band, not a change of the elbow); ``wobble_rad`` the rotation vectors of
``Rx(slip) exp(theta)``. The slip turns the band in place about its x: its position on the limb, and so
the lever arm its accelerometer feels, is the mounting's (a 25 deg slide moves it ~2 cm round the limb,
ignored).

Seeding: ``seed`` drives three independent streams (motion, upper band, forearm band), so the same
seed gives the same motion whatever the sensor model.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from armtrack.core.anatomy import X_AXIS
from armtrack.core.quat import (
    qconj,
    qmult,
    qrotate,
    quat_from_axis_angle,
    quat_from_rotvec,
    roll_pitch_yaw_from_quat,
    rotation_from_quat,
)
from armtrack.core.recording import Recording, SensorData
from armtrack.sources.simulator.arm import (
    DIFF_STEP_S,
    ArmGeometry,
    InertialTruth,
    arm_pose,
    body_rate_rad_s,
    inertial_truth,
)
from armtrack.sources.simulator.motions import JointTrajectory, MotionFn, get_motion
from armtrack.sources.simulator.sensor_model import MyoSensorState, RawMyo, SensorModel

FloatArray = NDArray[np.float64]


def _forearm_default() -> SensorModel:
    # Each Myo's onboard heading starts from its own reference (where it was switched on), so the
    # two bands' onboard quaternions do not share a heading: the forearm's is 40 deg off.
    return SensorModel(onboard_yaw_drift_deg_min=-1.5, onboard_heading_offset_deg=40.0)


@dataclass(frozen=True)
class SimConfig:
    """Everything but the motion: rate, arm geometry and mounting, one sensor model per band.

    Defaults: 50 Hz; upper band drifting its onboard heading at +1.0 deg/min, forearm band at
    -1.5 deg/min (so their relative heading drifts too) and starting 40 deg off the upper band's
    (each Myo's onboard heading has its own reference); no dropped packets.
    """

    rate_hz: float = 50.0
    geometry: ArmGeometry = field(default_factory=ArmGeometry)
    upper_sensor: SensorModel = field(default_factory=SensorModel)
    forearm_sensor: SensorModel = field(default_factory=_forearm_default)

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ValueError(f"SimConfig.rate_hz must be positive, got {self.rate_hz}")

    @classmethod
    def ideal(cls, rate_hz: float = 50.0, **geometry: float) -> SimConfig:
        """Perfect sensors (no noise, bias, drift, jitter, drops, quantisation); geometry overrides."""
        return cls(
            rate_hz=rate_hz,
            geometry=ArmGeometry(**geometry),
            upper_sensor=SensorModel.ideal(),
            forearm_sensor=SensorModel.ideal(),
        )

    def with_sensors(self, **changes: float | bool) -> SimConfig:
        """A copy with the same sensor-model changes applied to both bands."""
        return replace(
            self,
            upper_sensor=self.upper_sensor.with_(**changes),
            forearm_sensor=self.forearm_sensor.with_(**changes),
        )

    def with_geometry(self, **changes: float) -> SimConfig:
        """A copy with some :class:`ArmGeometry` fields changed (e.g. mounting twists)."""
        return replace(self, geometry=replace(self.geometry, **changes))

    def with_rate(self, rate_hz: float) -> SimConfig:
        """A copy sampling at ``rate_hz``."""
        return replace(self, rate_hz=rate_hz)


@dataclass
class Truth:
    """Ground truth at the recording's rows (true sample instants ``t``; SI units, rad).

    Quaternions are scalar first, world z up, body facing world +x. ``elbow_angle_rad`` is the
    report's definition: the angle between the two *mean-mounted* bands' x axes in the world
    (``q_world_from_segment * mounting``; equal to the bands' own when they are rigid). Per-sensor
    dicts are keyed ``"upper"`` / ``"forearm"``: the true gyroscope bias, the ideal (noise-free)
    gyroscope and accelerometer signals in each sensor frame, and the band's motion on its segment
    ``wobble_rad`` (rotation vector of ``q_mounting_from_sensor``, rad: the slip ``Rx(slip)`` times
    the soft-tissue wobble; zeros when the band is rigid and stays put), so
    ``q_world_from_upper_sensor = q_world_from_humerus * q_humerus_from_upper_sensor * exp(wobble)``.
    """

    t: FloatArray
    q_world_from_humerus: FloatArray
    q_world_from_forearm: FloatArray
    q_world_from_upper_sensor: FloatArray
    q_world_from_forearm_sensor: FloatArray
    q_humerus_from_upper_sensor: FloatArray
    q_forearm_from_forearm_sensor: FloatArray
    shoulder_plane_rad: FloatArray
    shoulder_elevation_rad: FloatArray
    shoulder_rotation_rad: FloatArray
    elbow_flexion_rad: FloatArray
    elbow_pronation_rad: FloatArray
    elbow_carrying_rad: FloatArray
    elbow_angle_rad: FloatArray
    elbow_pos_m: FloatArray
    wrist_pos_m: FloatArray
    gyr_bias_rad_s: dict[str, FloatArray]
    gyr_ideal_rad_s: dict[str, FloatArray]
    acc_ideal_m_s2: dict[str, FloatArray]
    wobble_rad: dict[str, FloatArray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)


def make_truth(
    t: FloatArray,
    angles: FloatArray,
    inertial: InertialTruth,
    geometry: ArmGeometry,
    bias_rad_s: dict,
    wobble_rad: dict[str, FloatArray] | None = None,
) -> Truth:
    """Assemble a :class:`Truth` from joint angles ``(N, 5)`` and the kinematics at instants ``t``."""
    p = inertial.pose
    x_upper = qrotate(qmult(p.q_world_from_humerus, geometry.q_humerus_from_upper_sensor), X_AXIS)
    x_forearm = qrotate(qmult(p.q_world_from_forearm, geometry.q_forearm_from_forearm_sensor), X_AXIS)
    if wobble_rad is None:
        wobble_rad = {name: np.zeros((len(t), 3)) for name in ("upper", "forearm")}
    cos_elbow = np.clip(np.einsum("ij,ij->i", x_upper, x_forearm), -1.0, 1.0)
    return Truth(
        t=t,
        q_world_from_humerus=p.q_world_from_humerus,
        q_world_from_forearm=p.q_world_from_forearm,
        q_world_from_upper_sensor=p.q_world_from_upper_sensor,
        q_world_from_forearm_sensor=p.q_world_from_forearm_sensor,
        q_humerus_from_upper_sensor=geometry.q_humerus_from_upper_sensor,
        q_forearm_from_forearm_sensor=geometry.q_forearm_from_forearm_sensor,
        shoulder_plane_rad=angles[:, 0].copy(),
        shoulder_elevation_rad=angles[:, 1].copy(),
        shoulder_rotation_rad=angles[:, 2].copy(),
        elbow_flexion_rad=angles[:, 3].copy(),
        elbow_pronation_rad=angles[:, 4].copy(),
        elbow_carrying_rad=np.full(len(t), geometry.carrying_rad),
        elbow_angle_rad=np.arccos(cos_elbow),
        elbow_pos_m=p.elbow_pos_m,
        wrist_pos_m=p.wrist_pos_m,
        gyr_bias_rad_s=bias_rad_s,
        gyr_ideal_rad_s=inertial.gyr_rad_s,
        acc_ideal_m_s2=inertial.acc_m_s2,
        wobble_rad=wobble_rad,
    )


def take_rows(truth: Truth, rows: NDArray) -> Truth:
    """The rows ``rows`` (index or boolean mask) of ``truth``; constant mountings are kept."""
    out = {}
    for name in Truth.__dataclass_fields__:
        value = getattr(truth, name)
        if isinstance(value, dict):
            out[name] = {k: v[rows] for k, v in value.items()}
        elif name in ("q_humerus_from_upper_sensor", "q_forearm_from_forearm_sensor"):
            out[name] = value
        else:
            out[name] = value[rows]
    return Truth(**out)


def seed_streams(seed: int) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
    """Independent generators (motion, upper band, forearm band) of one seed."""
    seqs = np.random.SeedSequence(seed).spawn(3)
    return tuple(np.random.default_rng(s) for s in seqs)  # type: ignore[return-value]


def simulate_trajectory(
    trajectory: JointTrajectory,
    seconds: float,
    config: SimConfig,
    upper: MyoSensorState,
    forearm: MyoSensorState,
    t_start_s: float = 0.0,
) -> tuple[Truth, dict[str, RawMyo]]:
    """Truth and raw band output at every true instant in ``[t_start_s, t_start_s + seconds)``."""
    n0 = round(t_start_s * config.rate_hz)
    n = round(seconds * config.rate_hz)
    t = (n0 + np.arange(n)) / config.rate_hz
    angles = trajectory.evaluate(t)
    inertial = inertial_truth(trajectory.evaluate, t, config.geometry, gyro_interval_s=1.0 / config.rate_hz)
    wobble = None
    if any(st.soft_tissue is not None or st.model.slips for st in (upper, forearm)):
        inertial, wobble = apply_band_motion(
            trajectory.evaluate, t, config, inertial, {"upper": upper, "forearm": forearm}
        )
    raw = {}
    for name, state, q in (
        ("upper", upper, inertial.pose.q_world_from_upper_sensor),
        ("forearm", forearm, inertial.pose.q_world_from_forearm_sensor),
    ):
        raw[name] = state.apply(t, inertial.acc_m_s2[name], inertial.gyr_rad_s[name], q)
    bias = {k: np.deg2rad(r.gyr_bias_deg_s) for k, r in raw.items()}
    return make_truth(t, angles, inertial, config.geometry, bias, wobble), raw


_SENSOR_QUATS = {"upper": "q_world_from_upper_sensor", "forearm": "q_world_from_forearm_sensor"}


def apply_band_motion(
    trajectory_eval: Callable[[FloatArray], FloatArray],
    t: FloatArray,
    config: SimConfig,
    inertial: InertialTruth,
    states: dict[str, MyoSensorState],
) -> tuple[InertialTruth, dict[str, FloatArray]]:
    """The rigid kinematics ``inertial`` at the consecutive instants ``t`` with each band's motion on
    its segment: the slip (``SensorModel.slip_deg``) and the soft-tissue wobble.

    The band's orientation on its segment is ``q_segment_from_mounting * Rx(slip(t)) * exp(wobble(t))``.
    Returns the moving bands' pose and ideal signals (see the module docstring) and the rotation
    vectors ``(N, 3)`` rad per band of ``Rx(slip) exp(wobble)`` (zeros for a rigid band that stays
    put). The wobble is driven by the segment's angular acceleration in the mean-mounted band frame,
    by central differences of the exact trajectory (step :data:`arm.DIFF_STEP_S`); the gyroscope is
    the mean rate over ``(t - dt, t]``, the wobble at ``t - dt`` being the previous instant's
    (carried across chunks).
    """
    h = DIFF_STEP_S
    dt = 1.0 / config.rate_hz
    n = len(t)
    near = arm_pose(trajectory_eval(np.concatenate([t - h, t, t + h])), config.geometry)
    before = arm_pose(trajectory_eval(t - dt), config.geometry)
    pose = replace(inertial.pose)
    gyr, acc = dict(inertial.gyr_rad_s), dict(inertial.acc_m_s2)
    wobble: dict[str, FloatArray] = {}
    for name, state in states.items():
        q_name = _SENSOR_QUATS[name]
        if state.soft_tissue is None and not state.model.slips:
            wobble[name] = np.zeros((n, 3))
            continue
        if state.soft_tissue is not None:
            q_near = getattr(near, q_name)
            q_m, q_0, q_p = q_near[:n], q_near[n : 2 * n], q_near[2 * n :]
            alpha = (body_rate_rad_s(q_0, q_p, h) - body_rate_rad_s(q_m, q_0, h)) / h
            if state.model.slips:  # the wobble acts in the slid band's frame: drive it there
                alpha = qrotate(quat_from_axis_angle(X_AXIS, -state.model.slip_rad(t)), alpha)
            theta_prev_last = state.soft_tissue.last_theta_rad
            theta = state.soft_tissue.wobble(alpha)
            theta_prev = np.vstack([theta_prev_last[None, :], theta[:-1]])
        else:
            theta = theta_prev = np.zeros((n, 3))
        q_band = qmult(quat_from_axis_angle(X_AXIS, state.model.slip_rad(t)), quat_from_rotvec(theta))
        q_band_before = qmult(
            quat_from_axis_angle(X_AXIS, state.model.slip_rad(t - dt)), quat_from_rotvec(theta_prev)
        )
        q_now = qmult(getattr(inertial.pose, q_name), q_band)
        q_before = qmult(getattr(before, q_name), q_band_before)
        setattr(pose, q_name, q_now)
        gyr[name] = body_rate_rad_s(q_before, q_now, dt)
        acc[name] = qrotate(qconj(q_band), inertial.acc_m_s2[name])
        wobble[name] = rotation_from_quat(q_band).as_rotvec()
    return InertialTruth(pose=pose, gyr_rad_s=gyr, acc_m_s2=acc), wobble


def simulate(
    motion: str | MotionFn, seconds: float, seed: int = 0, config: SimConfig | None = None
) -> tuple[Recording, Truth]:
    """A recording of ``motion`` lasting ``seconds`` (SI units) and its ground truth, row for row.

    ``motion`` is a name from :func:`list_motions` or a motion function ``(seconds, rng) ->
    JointTrajectory`` of one's own (its ``__name__`` goes into ``meta``).

    See the module docstring for time bases, dropped rows and seeding. ``meta`` holds ``rate_hz``,
    ``source: simulator``, ``motion``, ``seed``, ``seconds`` and ``dropped_rows``.
    """
    if seconds <= 0:
        raise ValueError(f"seconds must be positive, got {seconds}")
    config = config or SimConfig()
    motion_fn = get_motion(motion) if isinstance(motion, str) else motion
    motion_name = motion if isinstance(motion, str) else getattr(motion, "__name__", "custom")
    rng_motion, rng_upper, rng_forearm = seed_streams(seed)
    trajectory = motion_fn(seconds, rng_motion)
    upper = MyoSensorState(config.upper_sensor, config.rate_hz, rng_upper)
    forearm = MyoSensorState(config.forearm_sensor, config.rate_hz, rng_forearm)
    truth, raw = simulate_trajectory(trajectory, seconds, config, upper, forearm)
    keep = raw["upper"].arrived & raw["forearm"].arrived
    t_row = np.maximum(raw["upper"].t_host_s, raw["forearm"].t_host_s)[keep]
    sensors = {
        name: SensorData(
            acc_m_s2=r.acc_m_s2[keep],
            gyr_rad_s=r.gyr_rad_s[keep],
            quat_wxyz=None if r.quat_wxyz is None else r.quat_wxyz[keep],
        )
        for name, r in raw.items()
    }
    meta = {
        "rate_hz": f"{config.rate_hz:g}",
        "source": "simulator",
        "motion": motion_name,
        "seed": str(seed),
        "seconds": f"{seconds:g}",
        "dropped_rows": str(int(np.count_nonzero(~keep))),
    }
    return Recording(t=t_row, sensors=sensors, meta=meta), take_rows(truth, keep)


def truth_to_table(truth: Truth) -> dict[str, FloatArray]:
    """Columns of the ``--truth`` CSV (degrees at this edge; a superset of ``frame.RESULT_COLUMNS``).

    ``upper_quat_*`` / ``forearm_quat_*`` are the bands' ``q_world_from_sensor`` (as in the result
    table), ``humerus_quat_*`` / ``forearm_segment_quat_*`` the segments', ``rel_quat_*`` the forearm
    band relative to the upper band; ``upper_roll/pitch/yaw_deg`` of the upper band (report's Z-Y-X);
    positions in metres; ``*_gyr_bias_*_deg_s`` the true gyroscope biases.
    """
    table: dict[str, FloatArray] = {"t": truth.t}

    def quat(prefix: str, q: FloatArray) -> None:
        for i, c in enumerate("wxyz"):
            table[f"{prefix}_quat_{c}"] = q[:, i]

    quat("upper", truth.q_world_from_upper_sensor)
    quat("forearm", truth.q_world_from_forearm_sensor)
    quat("rel", qmult(qconj(truth.q_world_from_upper_sensor), truth.q_world_from_forearm_sensor))
    quat("humerus", truth.q_world_from_humerus)
    quat("forearm_segment", truth.q_world_from_forearm)
    table["elbow_angle_deg"] = np.rad2deg(truth.elbow_angle_rad)
    roll, pitch, yaw = roll_pitch_yaw_from_quat(truth.q_world_from_upper_sensor)
    table["upper_roll_deg"] = np.rad2deg(roll)
    table["upper_pitch_deg"] = np.rad2deg(pitch)
    table["upper_yaw_deg"] = np.rad2deg(yaw)
    for name in ("elbow_flexion", "elbow_pronation", "elbow_carrying"):
        table[f"{name}_deg"] = np.rad2deg(getattr(truth, f"{name}_rad"))
    for name in ("shoulder_plane", "shoulder_elevation", "shoulder_rotation"):
        table[f"{name}_deg"] = np.rad2deg(getattr(truth, f"{name}_rad"))
    for name in ("elbow_pos", "wrist_pos"):
        arr = getattr(truth, f"{name}_m")
        for i, c in enumerate("xyz"):
            table[f"{name}_{c}"] = arr[:, i]
    for sensor, bias in truth.gyr_bias_rad_s.items():
        for i, c in enumerate("xyz"):
            table[f"{sensor}_gyr_bias_{c}_deg_s"] = np.rad2deg(bias[:, i])
    return table
