"""Per-sample arm solver of the live pipeline: two IMU samples in, one :class:`ArmFrame` out.

:class:`VqfArmSolver` runs one 6D VQF per sensor (Laidig & Seel 2023; ``estimation.vqf_estimator``),
sample by sample, and turns
the two orientations into an arm pose with :mod:`armtrack.core.anatomy` (default Myo mounting
``q_segment_from_sensor = Rz(-90 deg)``, ISB joint angles) and a two-segment forward kinematics
(shoulder at the origin, humerus and forearm of ``upper_length_m`` / ``forearm_length_m``).

Heading. A 6D filter's heading is arbitrary and differs per sensor (and so do the Myos' onboard
quaternions: each band's heading reference is where it was switched on), so each sensor gets a
heading offset ``h`` (rotation about world z) applied on the left: ``q_world_from_sensor = Rz(h) *
q_vqf``. The forearm's heading relative to the upper arm is found and kept from drifting by the
kinematics layer's causal elbow corrector (the 2-DoF elbow, or the hinge where the motion is one:
:class:`armtrack.kinematics.joint_model.OnlineElbowOrHingeCorrector`), run in a worker thread
(:mod:`armtrack.pipeline.live_heading`) so that its occasional axis re-estimation never stalls
capture, and fed each forearm sample with the upper arm at its instant
(:mod:`armtrack.pipeline.live_pairing`). :meth:`calibrate_static` (arm hanging, elbow extended,
palm forward) sets the reference heading (the body's forward direction); without the corrector it
also aligns the forearm's heading.

Conventions: quaternions scalar first ``q_<to>_from_<from>``, world z up, SI inside; the frame's
angles are degrees (it is an edge type).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from armtrack.core.anatomy import (
    Q_WORLD_FROM_REF,
    Y_AXIS,
)
from armtrack.core.frame import ArmFrame
from armtrack.core.quat import (
    heading_quat,
    qconj,
    qmult,
    qrotate,
    quat_from_rotvec,
    roll_pitch_yaw_from_quat,
)
from armtrack.core.recording import Recording, SensorData
from armtrack.estimation.vqf_estimator import VqfEstimator
from armtrack.kinematics.angles import ShoulderContinuity, joint_angles_from_segments, segment_orientations
from armtrack.kinematics.calibration import (
    Calibration,
    auto_calibration,
    calibrate_functional,
)
from armtrack.kinematics.forward import positions_from_segments
from armtrack.pipeline.live_lag import LiveLagWatch
from armtrack.pipeline.live_pairing import ForearmPairing

FloatArray = np.ndarray

SENSOR_X = np.array([1.0, 0.0, 0.0])


class ArmSolver(Protocol):
    """What the live pipeline needs from the estimation + kinematics layers."""

    def update_sensor(self, sample: Any, dt_s: float | None = None, t_s: float | None = None) -> None:
        """Take one sample of one sensor (``sample.sensor`` in {"upper", "forearm"}); ``t_s``: its time
        on the clock both sensors share (default ``sample.t_s``)."""
        ...

    def frame(self, t_s: float, extrapolate_s: dict[str, float] | None = None) -> ArmFrame:
        """The arm pose at ``t_s`` from the latest state of both sensors."""
        ...

    def calibrate_static(self) -> None:
        """Calibrate from the current (still, anatomical) pose."""
        ...

    #: heading of the body's forward direction in the world (rad)
    ref_heading_rad: float

    def latest_gyr(self, sensor: str) -> FloatArray:
        """The latest gyro sample of ``sensor`` (rad/s)."""
        ...

    def ready(self, sensor: str) -> bool:
        """Whether ``sensor`` has had a sample."""
        ...

    def reset_heading(self) -> None:
        """Make the current upper-arm heading the reference heading (body faces 'forward')."""
        ...

    def reset(self) -> None:
        """Forget all state."""
        ...


#: Frame fields that need each sensor: before a sensor's first sample they are NaN, never a guess.
_NEEDS_UPPER = (
    "upper_roll_deg", "upper_pitch_deg", "upper_yaw_deg", "elbow_angle_deg", "elbow_flexion_deg",
    "elbow_pronation_deg", "elbow_carrying_deg", "shoulder_plane_deg", "shoulder_elevation_deg",
    "shoulder_rotation_deg", "upper_quat_wxyz", "rel_quat_wxyz", "elbow_pos_m", "wrist_pos_m",
)  # fmt: skip
_NEEDS_FOREARM = (
    "elbow_angle_deg", "elbow_flexion_deg", "elbow_pronation_deg", "elbow_carrying_deg",
    "forearm_quat_wxyz", "rel_quat_wxyz", "wrist_pos_m",
)  # fmt: skip


def feed_in_order(solver: ArmSolver, samples: Iterable[Any]) -> Iterator[Any]:
    """Give ``samples`` (``ImuSample``-like, in arrival order) to ``solver`` one by one, each with the
    step from its sensor's previous sample (None for the first, or where the time does not
    increase), and yield each once it is in: the loop of a replay or of a run on the simulator."""
    last_t: dict[str, float] = {}
    for s in samples:
        prev = last_t.get(s.sensor)
        solver.update_sensor(s, dt_s=None if prev is None or s.t_s <= prev else s.t_s - prev)
        last_t[s.sensor] = s.t_s
        yield s


def _blank_unknown(frame: ArmFrame, *, upper: bool, forearm: bool) -> ArmFrame:
    """``frame`` with NaN in every field a sensor that has not sent a sample yet would decide."""
    missing = (() if upper else _NEEDS_UPPER) + (() if forearm else _NEEDS_FOREARM)
    for name in set(missing):
        value = getattr(frame, name)
        setattr(frame, name, tuple([math.nan] * len(value)) if isinstance(value, tuple) else math.nan)
    return frame


def heading_between(q_a: FloatArray, q_b: FloatArray) -> float:
    """Rotation about world z (rad) that best takes orientation ``q_b`` onto ``q_a`` (``Rz(h) q_b ≈ q_a``)."""
    d = qmult(q_a, qconj(q_b))  # world-frame difference
    return 2.0 * math.atan2(d[3], d[0])


@dataclass
class _SensorState:
    filt: Any
    q_vqf: FloatArray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    gyr: FloatArray = field(default_factory=lambda: np.zeros(3))
    heading_rad: float = 0.0
    n: int = 0
    rest_seen: bool = False


class VqfArmSolver:
    """VQF per sensor + anatomy (see module docstring). ``dt_s``: nominal sample period (s)."""

    def __init__(
        self,
        dt_s: float,
        *,
        calibration: Calibration | None = None,
        heading_correction: bool = True,
        background_lag: bool = True,
    ) -> None:
        self.dt_s = float(dt_s)
        self.heading_correction = heading_correction
        #: estimate the streams' lag in a worker thread (False: inline, for reproducible replays)
        self.background_lag = background_lag
        self.heading: Any = None
        #: mountings, reference heading, segment lengths, side (kinematics.calibration)
        self.calibration = calibration if calibration is not None else Calibration()
        self._initial_calibration = self.calibration
        self.calibrated = calibration is not None
        self._s: dict[str, _SensorState] = {}
        self.reset()

    def reset(self) -> None:
        """Forget all state (filters, heading offsets, calibration)."""
        self._s = {name: _SensorState(filt=VqfEstimator(self.dt_s)) for name in ("upper", "forearm")}
        self.calibration = self._initial_calibration
        self.calibrated = self.calibration.method != "default"
        self._continuity = ShoulderContinuity()
        self._acc = {name: np.array([0.0, 0.0, 9.81]) for name in self._s}
        if self.heading is not None:
            self.heading.close()
            self.heading = None
        self._pairing = ForearmPairing()
        #: the lag between the two bands' streams (:mod:`armtrack.pipeline.live_lag`), for the pairing
        self.lag = LiveLagWatch(1.0 / self.dt_s, background=self.background_lag)
        if self.heading_correction:
            from armtrack.pipeline.live_heading import BackgroundHeadingCorrector

            self.heading = BackgroundHeadingCorrector(self.dt_s)

    def close(self) -> None:
        """Stop the heading corrector's worker thread (the solver keeps its last state)."""
        if self.heading is not None:
            self.heading.close()

    def update_sensor(self, sample: Any, dt_s: float | None = None, t_s: float | None = None) -> None:
        """One sample of one sensor: acc (m/s^2), gyr (rad/s), optional onboard quat (wxyz).

        ``dt_s``: the step from this sensor's previous sample (None: nominal); ``t_s``: the sample's
        time on the clock both sensors share (default ``sample.t_s``), by which the heading
        corrector gets each forearm sample paired with the upper arm at its instant
        (:class:`armtrack.pipeline.live_pairing.ForearmPairing`).
        """
        st = self._s.get(sample.sensor)
        if st is None:
            raise ValueError(f"unknown sensor {sample.sensor!r}: expected 'upper' or 'forearm'")
        gyr = np.asarray(sample.gyr_rad_s, dtype=float)
        acc = np.asarray(sample.acc_m_s2, dtype=float)
        if gyr.shape != (3,) or acc.shape != (3,):
            raise ValueError(f"{sample.sensor} sample at t={sample.t_s}: acc and gyr must have shape (3,)")
        st.q_vqf = st.filt.update(acc, gyr, dt_s=dt_s)
        st.rest_seen = st.rest_seen or st.filt.at_rest
        st.gyr = gyr
        st.n += 1
        self._acc[sample.sensor] = acc
        if self.heading is not None:
            t = float(sample.t_s if t_s is None else t_s)
            self.lag.add(sample.sensor, t, acc, gyr)
            if sample.sensor == "upper":
                pairs = self._pairing.add_upper(t, self.q_world_from("upper"), gyr, acc)
            else:
                q_f = self.q_world_from("forearm", corrected=False)
                # paired at the instant it was measured: its stamp less the streams' lag
                pairs = self._pairing.add_forearm(t - self.lag.lag_s, q_f, gyr, acc, dt_s)
            for pair in pairs:
                self.heading.submit(*pair)

    def q_world_from(self, sensor: str, extrapolate_s: float = 0.0, corrected: bool = True) -> FloatArray:
        """Heading-aligned ``q_world_from_<sensor>``, optionally propagated by its gyro ``extrapolate_s``.

        With heading correction on, the forearm also gets the corrector's latest offset (unless
        ``corrected`` is false: the corrector's own input).
        """
        st = self._s[sensor]
        h = st.heading_rad
        if corrected and sensor == "forearm" and self.heading is not None:
            h += self.heading.delta_rad
        q = qmult(heading_quat(h), st.q_vqf)
        if extrapolate_s:
            q = qmult(q, quat_from_rotvec(st.gyr * extrapolate_s))  # body-frame rate
        return q

    @property
    def heading_status(self) -> str:
        """One line for the user on the forearm's heading (see :class:`BackgroundHeadingCorrector`)."""
        if self.heading is None:
            return "elbow heading: correction off (each band keeps its own 6D heading)"
        status = str(self.heading.status)
        if self.lag.lag_s:
            status += f"; {self.lag.status}"
        return status

    @property
    def ref_heading_rad(self) -> float:
        """Heading of the body's forward direction in the world (rad), from the calibration."""
        return self.calibration.heading_ref_rad

    @ref_heading_rad.setter
    def ref_heading_rad(self, value: float) -> None:
        self.calibration = replace(self.calibration, heading_ref_rad=float(value))

    def latest_gyr(self, sensor: str) -> FloatArray:
        """The latest gyro sample of ``sensor`` (rad/s, sensor frame; zeros before the first)."""
        return self._s[sensor].gyr

    def ready(self, sensor: str) -> bool:
        """Whether ``sensor`` has had any sample."""
        return self._s[sensor].n > 0

    def bias_from_rest(self, sensor: str) -> bool:
        """Whether ``sensor``'s VQF has seen it at rest (1.5 s still) since the start, and so took its
        gyroscope bias from a rest; until then it learns the bias in motion, over tens of seconds,
        and the inclination can be a few degrees off (docs/accuracy.md, "Round 18")."""
        return self._s[sensor].rest_seen

    def latest_acc(self, sensor: str) -> FloatArray:
        """The latest accelerometer sample of ``sensor`` (m/s^2, sensor frame)."""
        return self._acc[sensor]

    def calibrate_static(self) -> None:
        """Arm hanging, elbow extended, palm forward: both segments equal ``ref``.

        Sets the reference heading from the humerus and, without the heading corrector, turns the
        forearm sensor's heading so that the forearm segment has the humerus's heading.
        """
        cal = self.calibration
        q_hum = qmult(self.q_world_from("upper"), qconj(cal.q_humerus_from_upper_sensor))
        if self.heading is None:  # with heading correction, the elbow constraint sets the forearm's
            q_fore = qmult(self.q_world_from("forearm"), qconj(cal.q_forearm_from_forearm_sensor))
            self._s["forearm"].heading_rad += heading_between(q_hum, q_fore)
        self.calibration = replace(
            cal, heading_ref_rad=heading_between(q_hum, Q_WORLD_FROM_REF), method="static"
        )
        self.calibrated = True

    def calibrate_flexion(self, movement: dict[str, FloatArray]) -> None:
        """Refine the mountings from an elbow flexion-extension movement (the elbow's axis).

        ``movement``: ``gyr_upper``, ``gyr_forearm`` ``(N, 3)`` rad/s, ``acc_upper``, ``acc_forearm``
        m/s^2, ``q_world_from_upper``, ``q_world_from_forearm`` (heading-consistent, as this solver's
        :meth:`q_world_from` gives them); see
        :func:`armtrack.kinematics.calibration.calibrate_functional`. Keeps the reference heading.
        """
        base = self.calibration
        n = len(movement["gyr_upper"])
        rec = Recording(
            t=np.arange(n) * self.dt_s,
            sensors={
                "upper": SensorData(movement["acc_upper"], movement["gyr_upper"]),
                "forearm": SensorData(movement["acc_forearm"], movement["gyr_forearm"]),
            },
            meta={"rate_hz": str(1.0 / self.dt_s)},
        )
        # the 2-DoF elbow axes (flexion and pronation) from the movement; the single-axis fit
        # (principal direction of the relative rate) when they are not identified
        cal = auto_calibration(
            rec, movement["q_world_from_upper"], movement["q_world_from_forearm"], side=base.side
        )
        if not cal.quality.get("flexion_excited", False):
            cal = calibrate_functional(flexion=movement, base=base, side=base.side)
        self.calibration = replace(
            cal,
            heading_ref_rad=base.heading_ref_rad,
            upper_arm_length_m=base.upper_arm_length_m,
            forearm_length_m=base.forearm_length_m,
            method="guided",
        )
        self.calibrated = True

    def reset_heading(self) -> None:
        """The body now faces where the upper arm points (arm raised forward), or, with the arm
        hanging, where the humerus's anterior axis points (heading only; inclination is untouched)."""
        q_hum = qmult(self.q_world_from("upper"), qconj(self.calibration.q_humerus_from_upper_sensor))
        distal = -qrotate(q_hum, Y_AXIS)
        anterior = qrotate(q_hum, np.array([1.0, 0.0, 0.0]))
        # arm at least 30 deg away from hanging: its direction; else the anterior axis
        d = distal if math.hypot(distal[0], distal[1]) > 0.5 else anterior
        self.ref_heading_rad = math.atan2(d[1], d[0])

    def frame(self, t_s: float, extrapolate_s: dict[str, float] | None = None) -> ArmFrame:
        """The arm pose at ``t_s`` (s); ``extrapolate_s`` per sensor as in :meth:`q_world_from`."""
        ex = extrapolate_s or {}
        q_u = self.q_world_from("upper", ex.get("upper", 0.0))
        q_f = self.q_world_from("forearm", ex.get("forearm", 0.0))
        cal = self.calibration
        segments = segment_orientations(q_u, q_f, cal)  # once per frame, for angles and positions
        ja = joint_angles_from_segments(segments, q_u, q_f, continuous=False)
        plane, rot = self._continuity.update(ja.shoulder_plane, ja.shoulder_elevation, ja.shoulder_rotation)
        elbow, wrist = positions_from_segments(segments, cal)
        roll, pitch, yaw = roll_pitch_yaw_from_quat(q_u)
        deg = math.degrees
        frame = ArmFrame(
            t=float(t_s),
            upper_roll_deg=deg(float(roll)),
            upper_pitch_deg=deg(float(pitch)),
            upper_yaw_deg=deg(float(yaw)),
            elbow_angle_deg=deg(float(ja.elbow_angle)),
            elbow_flexion_deg=deg(float(ja.elbow_flexion)),
            elbow_pronation_deg=deg(float(ja.elbow_pronation)),
            elbow_carrying_deg=deg(float(ja.elbow_carrying)),
            shoulder_plane_deg=deg(float(plane)),
            shoulder_elevation_deg=deg(float(ja.shoulder_elevation)),
            shoulder_rotation_deg=deg(float(rot)),
            upper_quat_wxyz=tuple(float(v) for v in q_u),  # type: ignore[arg-type]
            forearm_quat_wxyz=tuple(float(v) for v in q_f),  # type: ignore[arg-type]
            rel_quat_wxyz=tuple(float(v) for v in qmult(qconj(q_u), q_f)),  # type: ignore[arg-type]
            elbow_pos_m=tuple(float(v) for v in np.ravel(elbow)),  # type: ignore[arg-type]
            wrist_pos_m=tuple(float(v) for v in np.ravel(wrist)),  # type: ignore[arg-type]
            calibrated=self.calibrated,
            extra={"ref_heading_rad": self.ref_heading_rad},
        )
        return _blank_unknown(frame, upper=self.ready("upper"), forearm=self.ready("forearm"))
