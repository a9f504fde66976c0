"""Process a whole recording: per-sensor orientation -> arm kinematics -> the result table.

This is what ``armtrack process`` runs. Two methods:

* ``"default"``: each sensor's ``q_world_from_sensor`` from 6D VQF (offline variant for files, the
  causal filter with ``online=True``), then the arm layer: heading-drift correction of the forearm
  relative to the upper arm from the elbow's kinematics (2-DoF elbow by default, 1-DoF hinge with
  ``joint="hinge"``), sensor-to-segment calibration (a file, or automatic offline, or the default
  Myo mounting online), ISB joint angles and forward kinematics.
* ``"report"``: the 2017 report's Euler complementary filter per sensor, yaw from the onboard
  quaternion when the recording has one, the elbow angle from its arm vectors (see
  :mod:`armtrack.estimation.report`). Causal by construction.

The result table is a dict of column name -> ``(N,)`` array, one row per input row, columns from
:data:`armtrack.core.frame.RESULT_COLUMNS` (only those that can be computed: a one-sensor recording
gives that sensor's orientation and roll/pitch/yaw only).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from armtrack.core.arrays import map_rows, row_norm
from armtrack.core.quat import quat_from_roll_pitch_yaw, roll_pitch_yaw_from_quat
from armtrack.core.recording import Recording, SensorData
from armtrack.estimation.accelerometer_check import rest_norm_check
from armtrack.estimation.base import samples_lost
from armtrack.estimation.report import ReportEstimator, arm_vector, elbow_angle_from_arm_vectors
from armtrack.estimation.vqf_estimator import MAX_GAP_S, OnboardEstimator, VqfEstimator, offline_orientation
from armtrack.kinematics.anthropometry import DEFAULT_HEIGHT_M
from armtrack.kinematics.calibration import Calibration, auto_calibration
from armtrack.kinematics.elbow2dof.result import Elbow2DofAxes
from armtrack.kinematics.forward import arm_kinematics
from armtrack.kinematics.heading import OnlineHeadingCorrector, correct_heading_offline
from armtrack.kinematics.joint_model import OnlineElbowOrHingeCorrector, correct_heading_elbow_or_hinge
from armtrack.kinematics.stream_lag import (
    MIN_LAG_S,
    causal_lag_schedule,
    estimate_forearm_lag,
    shifted_quats,
    shifted_rows,
)

FloatArray = NDArray[np.float64]
ProgressFn = Callable[[float, str], None]

METHODS = ("default", "report")
JOINTS = ("elbow", "hinge")
ORIENTATIONS = ("vqf", "onboard")


@dataclass
class ProcessResult:
    """The result table plus what the pipeline found worth telling the user."""

    columns: dict[str, FloatArray]
    notes: list[str] = field(default_factory=list)
    meta: dict[str, str] = field(default_factory=dict)
    calibration: Calibration | None = None


def _orientations(
    rec: Recording, method: str, online: bool, orientation: str, rests: dict[str, FloatArray] | None = None
) -> tuple[dict[str, FloatArray], dict[str, FloatArray]]:
    """Per sensor ``q_world_from_sensor (N, 4)`` and, for the report method, Euler angles ``(N, 3)``.
    ``rests``, if given, receives the causal VQF's rest detection per sensor (``online`` only)."""
    dt = rec.dt_s
    quats: dict[str, FloatArray] = {}
    eulers: dict[str, FloatArray] = {}
    for name in rec.sensor_names:
        s = rec.sensors[name]
        if method == "report":
            est = ReportEstimator(dt)
            e = est.process_euler(s.acc_m_s2, s.gyr_rad_s, s.quat_wxyz, rec.t)
            eulers[name] = e
            quats[name] = quat_from_roll_pitch_yaw(e[:, 0], e[:, 1], e[:, 2])
        elif orientation == "onboard":
            quats[name] = OnboardEstimator(dt).process(s.acc_m_s2, s.gyr_rad_s, s.quat_wxyz, rec.t)
        elif online:
            est = VqfEstimator(dt)
            quats[name] = est.process(s.acc_m_s2, s.gyr_rad_s, None, rec.t)
            if rests is not None:
                rests[name] = est.rest_detected
        else:
            quats[name] = offline_orientation(s.acc_m_s2, s.gyr_rad_s, dt, rec.t)
    return quats, eulers


def _put_quat(cols: dict[str, FloatArray], prefix: str, q: FloatArray) -> None:
    for i, c in enumerate("wxyz"):
        cols[f"{prefix}_{c}"] = q[:, i]


def process_recording(
    rec: Recording,
    method: str = "default",
    online: bool = False,
    orientation: str = "vqf",
    progress: ProgressFn | None = None,
    calibration: Calibration | None = None,
    side: str = "right",
    height_m: float | None = None,
    joint: str = "elbow",
    heading_correction: bool = True,
    forearm_lag_s: float | None = None,
) -> ProcessResult:
    """Run the pipeline on a whole recording (see module docstring).

    ``calibration``: sensor-to-segment calibration; without one, offline processing calibrates from
    the recording itself (:func:`armtrack.kinematics.calibration.auto_calibration`) and ``--online``
    uses the default Myo mounting (a causal run cannot look at the whole recording first).
    ``joint``: the kinematic model of the joint between the two sensors for the heading-drift
    correction: ``"elbow"`` (flexion + pronation/supination, 2 DoF: a forearm-worn band) or
    ``"hinge"`` (1 DoF). ``heading_correction=False`` keeps each sensor's own 6D heading.
    ``forearm_lag_s``: how late the forearm's stream is against the upper arm's (s; negative: early;
    :mod:`armtrack.kinematics.stream_lag`); None (default method, two sensors) estimates it from the
    joint centre's acceleration and pairs the streams at it where the data determine it (offline on
    the whole recording, ``online`` causally); 0 pairs them as stamped. The report method pairs them
    as stamped, as the report did.
    """
    if joint not in JOINTS:
        raise ValueError(f"unknown joint model {joint!r}; expected one of {', '.join(JOINTS)}")
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    if orientation not in ORIENTATIONS:
        raise ValueError(
            f"unknown orientation source {orientation!r}; expected one of {', '.join(ORIENTATIONS)}"
        )
    if len(rec) == 0:
        raise ValueError("the recording has no samples")
    report = progress or (lambda f, s: None)
    report(0.0, "orientation")
    notes: list[str] = []
    lag_meta: dict[str, str] = {}
    lag_rows = None
    if method == "default" and "upper" in rec.sensors and "forearm" in rec.sensors:
        lag_rows = _forearm_lag_rows(rec, online, forearm_lag_s, notes, lag_meta)
    if lag_rows is not None and not online:
        rec = _forearm_read_at(rec, lag_rows)  # offline: every stage sees the streams paired at the lag
    rests: dict[str, FloatArray] = {}
    quats, eulers = _orientations(rec, method, online, orientation, rests)
    if lag_rows is not None and online:
        # causal: each sensor's filter runs on its stream as stamped; the arm reads the forearm's
        # orientation, rate and specific force at the lag in use per row
        rec = _forearm_read_at(rec, lag_rows)
        quats["forearm"] = shifted_quats(rec.t, quats["forearm"], lag_rows)
    report(0.5, "arm")
    cols: dict[str, FloatArray] = {"t": rec.t.copy()}
    if (note := moving_start_note(rec.t, rests)) is not None:
        notes.append(note)
    if note := lost_samples_note(rec.t, rec.dt_s, integrated=method == "default" and orientation == "vqf"):
        notes.append(note)
    # each gyroscope's rate norm per sample, once for the accelerometer check and the calibration
    gyr_norm = {name: row_norm(s.gyr_rad_s) for name, s in rec.sensors.items()}
    for name in rec.sensor_names:
        _put_quat(cols, f"{name}_quat", quats[name])
        s = rec.sensors[name]
        check = rest_norm_check(s.acc_m_s2, s.gyr_rad_s, rec.dt_s, sensor=name, gyr_norm=gyr_norm[name])
        if check is not None and check.message:
            notes.append(check.message)
    if "upper" in quats:
        if method == "report":
            roll, pitch, yaw = eulers["upper"].T
        else:
            roll, pitch, yaw = map_rows(roll_pitch_yaw_from_quat, quats["upper"])  # per sample: blockwise
        cols["upper_roll_deg"] = np.degrees(roll)
        cols["upper_pitch_deg"] = np.degrees(pitch)
        cols["upper_yaw_deg"] = np.degrees(yaw)
    calibrated = calibration is not None
    if "upper" in quats and "forearm" in quats:
        q_u, q_f = quats["upper"], quats["forearm"]
        elbow_axes: Elbow2DofAxes | None = None
        model_used = joint
        if method == "default" and heading_correction:
            report(0.6, "heading correction")
            q_f, elbow_axes, model_used = _correct_heading(rec, q_u, q_f, joint, online, notes)
            quats["forearm"] = q_f
            _put_quat(cols, "forearm_quat", q_f)
        if calibration is None and method == "report":
            # the 2017 method has no calibration: the default Myo mounting, as the report wore them
            calibration = Calibration(side=side).with_lengths(height_m=height_m or DEFAULT_HEIGHT_M)
        elif calibration is None:
            calibration = _default_calibration(
                rec,
                q_u,
                q_f,
                online,
                side,
                height_m,
                notes,
                elbow_axes,
                (gyr_norm["upper"], gyr_norm["forearm"]),
            )
        elif height_m is not None:
            calibration = calibration.with_lengths(height_m=height_m)
        arm = arm_kinematics(q_u, q_f, calibration)  # relative orientation, angles and positions
        _put_quat(cols, "rel_quat", arm.q_upper_from_forearm)
        angles = arm.angles.as_deg()
        if method == "report":
            # the report's own elbow angle: arccos of its arm vectors' dot product
            angles["elbow_angle_deg"] = np.degrees(
                elbow_angle_from_arm_vectors(arm_vector(*eulers["upper"].T), arm_vector(*eulers["forearm"].T))
            )
        cols.update(angles)
        for i, c in enumerate("xyz"):
            cols[f"elbow_pos_{c}"] = arm.elbow_pos[:, i]
            cols[f"wrist_pos_{c}"] = arm.wrist_pos[:, i]
    report(1.0, "done")
    ordered = {k: cols[k] for k in _column_order(cols)}
    meta = {"method": method, "online": str(online).lower(), "orientation": orientation, **lag_meta}
    if method == "default" and len(quats) == 2:
        meta["heading_correction"] = model_used if heading_correction else "none"
    if calibration is not None:
        meta["calibration"] = calibration.method
        meta["calibrated"] = str(calibrated).lower()
    return ProcessResult(columns=ordered, notes=notes, meta=meta, calibration=calibration)


def _forearm_lag_rows(
    rec: Recording, online: bool, forearm_lag_s: float | None, notes: list[str], meta: dict[str, str]
) -> FloatArray | None:
    """The forearm stream's lag (s) to read it at, per row, or None to pair the streams as stamped;
    notes and ``meta["forearm_lag_ms"]`` say what was found and used."""
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    n = len(rec)
    if forearm_lag_s is not None:
        if not np.isfinite(forearm_lag_s):
            raise ValueError(f"forearm lag must be a finite number of seconds, got {forearm_lag_s}")
        if forearm_lag_s == 0.0:
            return None
        meta["forearm_lag_ms"] = f"{forearm_lag_s * 1e3:.1f}"
        notes.append(
            f"stream lag: the forearm's samples are read {abs(forearm_lag_s) * 1e3:.1f} ms"
            f" {'later' if forearm_lag_s > 0 else 'earlier'} for the arm, as given"
        )
        return np.full(n, float(forearm_lag_s))
    args = (rec.t, su.acc_m_s2, su.gyr_rad_s, sf.acc_m_s2, sf.gyr_rad_s)
    if not online:
        lag = estimate_forearm_lag(*args)
        if lag.applied or abs(lag.estimate_s) >= MIN_LAG_S:  # found and applied, or found and left
            notes.append(lag.message)
        if not lag.applied:
            return None
        meta["forearm_lag_ms"] = f"{lag.lag_s * 1e3:.1f}"
        return np.full(n, lag.lag_s)
    sched = causal_lag_schedule(*args)
    if not sched.rows:
        return None
    lag_rows = sched.lag_at(n)
    meta["forearm_lag_ms"] = f"{lag_rows[-1] * 1e3:.1f}"
    steps = "; ".join(
        f"{lag * 1e3:.1f} ms from {rec.t[r] - rec.t[0]:.0f} s"
        for r, lag in zip(sched.rows, sched.lags_s, strict=True)
    )
    notes.append(
        "online stream lag: the forearm's samples are read at the lag the joint centre's acceleration"
        f" found so far ({steps} after the first sample; 0 before); each such row waits for the late"
        " stream's sample of its instant"
    )
    return lag_rows


def _forearm_read_at(rec: Recording, lag_rows: FloatArray) -> Recording:
    """``rec`` with the forearm's samples read ``lag_rows`` (s, per row) later (linear; the onboard
    quaternion by slerp; held at the ends). A new recording: ``rec`` is left as it is."""
    sf = rec.sensors["forearm"]
    t = rec.t
    moved = SensorData(
        acc_m_s2=shifted_rows(t, sf.acc_m_s2, lag_rows),
        gyr_rad_s=shifted_rows(t, sf.gyr_rad_s, lag_rows),
        quat_wxyz=None if sf.quat_wxyz is None else shifted_quats(t, sf.quat_wxyz, lag_rows),
        mag_uT=None if sf.mag_uT is None else shifted_rows(t, sf.mag_uT, lag_rows),
    )
    return Recording(t=t, sensors={**rec.sensors, "forearm": moved}, meta=dict(rec.meta))


def paired_at_lag(rec: Recording, forearm_lag_s: float | None = None) -> tuple[Recording, list[str]]:
    """``rec`` with the forearm's stream read at its lag behind the upper arm's, as offline
    :func:`process_recording` pairs them (``forearm_lag_s`` as there: None estimates it from the whole
    recording, 0 pairs as stamped), and the notes saying what was found; ``rec`` itself where no lag
    applies. For the other commands that read both streams together (``armtrack calibrate``)."""
    if not {"upper", "forearm"} <= set(rec.sensors):
        return rec, []
    notes: list[str] = []
    lag_rows = _forearm_lag_rows(rec, False, forearm_lag_s, notes, {})
    return (rec if lag_rows is None else _forearm_read_at(rec, lag_rows)), notes


def heading_consistent_orientations(
    rec: Recording, online: bool = False, joint: str = "elbow"
) -> tuple[FloatArray, FloatArray]:
    """Both sensors' ``q_world_from_sensor`` (6D VQF) in one world: the forearm heading-corrected."""
    quats, _ = _orientations(rec, "default", online, "vqf")
    q_f, _, _ = _correct_heading(rec, quats["upper"], quats["forearm"], joint, online, [])
    return quats["upper"], q_f


def _correct_heading(
    rec: Recording, q_u: FloatArray, q_f: FloatArray, joint: str, online: bool, notes: list[str]
) -> tuple[FloatArray, Elbow2DofAxes | None, str]:
    """The forearm's orientation with its heading drift relative to the upper arm removed, the
    2-DoF elbow axes the offline elbow correction found (None online or for the hinge model), for
    :func:`auto_calibration` (which uses them when they are identified), and the joint model used
    (``joint``, or ``"hinge"`` where the elbow correction fell back to it)."""
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    args = (q_u, q_f, su.gyr_rad_s, sf.gyr_rad_s, su.acc_m_s2, sf.acc_m_s2)
    if online:
        corr: OnlineElbowOrHingeCorrector | OnlineHeadingCorrector
        if joint == "elbow":
            corr = OnlineElbowOrHingeCorrector(rec.dt_s)
        else:
            corr = OnlineHeadingCorrector(rec.dt_s, dof=1)
        q_corr = corr.process(*args, t=rec.t)
        span_s = float(rec.t[-1] - rec.t[0])
        notes.append(
            _online_start_note(
                corr.started_at_s,
                span_s,
                start_heading=joint == "elbow",
                from_joint_centre=corr.started_from_joint_centre,
                early=isinstance(corr, OnlineHeadingCorrector) and corr.early_start is not None,
            )
        )
        notes.extend(axes_moved_note(t_s, deg) for t_s, deg in corr.axes_moves)
        if isinstance(corr, OnlineElbowOrHingeCorrector) and corr.unidentified_s > 0:
            notes.append(
                online_unidentified_note(
                    corr.unidentified_s, sum(corr.model_s.values()), corr.unidentified_message
                )
            )
        if isinstance(corr, OnlineElbowOrHingeCorrector) and corr.held_s > 0:
            notes.append(online_held_note(corr.held_s))
        hinge_filter = corr.hinge if isinstance(corr, OnlineElbowOrHingeCorrector) else corr
        if corr.joint_centre_s > 0:
            notes.append(online_joint_centre_note(corr.joint_centre_s, hinge_filter.hinge_rejections))
        if isinstance(corr, OnlineElbowOrHingeCorrector) and corr.model_s["hinge"] > 0:
            notes.append(online_model_note(corr.model_s, corr.switches))
            if corr.model_s["hinge"] > corr.model_s["elbow"]:
                return q_corr, None, "hinge"
        return q_corr, None, joint
    if joint == "elbow":
        result = correct_heading_elbow_or_hinge(rec.t, *args)
        if result.note:
            notes.append(result.note)
        notes.extend(axes_moved_offline_note(t_s, deg) for t_s, deg in result.axes_moves)
        # the calibration takes the 2-DoF axes where the 2-DoF result is the one used, or where the
        # hinge only refined a 2-DoF result that explained the motion (its axes hold)
        axes = result.elbow_axes if result.model == "elbow" or result.elbow_axes_hold else None
        return result.q_world_from_forearm, axes, result.model
    hinge = correct_heading_offline(rec.t, *args, dof=1)
    if not hinge.axes.excited:
        notes.append(f"hinge axis: {hinge.axes.message}")
    return hinge.q_world_from_forearm, None, joint


def online_model_note(model_s: dict[str, float], switches: list[tuple[float, str]]) -> str:
    """What the user should know when the online correction used the hinge model for part of the time."""
    total = sum(model_s.values())
    pct = 100.0 * model_s["hinge"] / total if total > 0 else 0.0
    share = f"{pct:.0f}%" if pct >= 1.0 else "under 1%"
    to_hinge = [f"{t_s:.0f}" for t_s, m in switches if m == "hinge"]
    return (
        f"online heading correction: the hinge model was used for {share} of the corrected rows (from"
        f" {', '.join(to_hinge)} s after the first sample), where the last minute of motion was a hinge"
        " (no forearm rotation about its own axis) or, before the first comparison, where the 2-DoF fit"
        " did not explain its own motion; the 2-DoF elbow model elsewhere"
    )


def online_unidentified_note(unidentified_s: float, corrected_s: float, message: str) -> str:
    """What the user should know when the online 2-DoF correction ran with axes its motion had not
    identified (``message``: the latest such fit's reason), as the offline correction notes it."""
    why = f": {message}" if message else ""
    return (
        f"online heading correction: for {unidentified_s:.0f} of {corrected_s:.0f} s of corrected rows"
        f" the motion so far had not identified the elbow's axes{why}; there the relative heading rests"
        " on a guess, the heading that bends the elbow least (bands' x along the limb assumed), and can be"
        " several degrees of elbow angle off while the upper arm stays still"
    )


def online_held_note(held_s: float) -> str:
    """What the user should know when the online 2-DoF correction held its heading because a re-fit
    did not explain its own motion (before the first comparison with the hinge model)."""
    return (
        f"online heading correction: for {held_s:.1f} s the heading was held where it was, as a re-fit"
        " of the elbow's axes did not explain the motion it was fitted on; there the forearm's heading"
        " drifts as its 6D orientation does"
    )


def online_joint_centre_note(joint_centre_s: float, rejections: list[tuple[float, float]]) -> str:
    """What the user should know when re-fits of the online hinge filter's axes misfit and the joint
    centre set the heading instead (``rejections``: ``(s since the first sample, deg between the two
    headings)`` per such re-fit)."""
    first_s, gap_deg = rejections[0]
    return (
        f"online heading correction: {len(rejections)} re-fit(s) of the joint's axes did not fit the"
        f" motion (the first {first_s:.0f} s after the first sample, its heading {gap_deg:.0f} deg from"
        f" the joint centre's), so for {joint_centre_s:.0f} s the heading came from the joint centre's"
        " acceleration alone, which any joint with a fixed centre obeys: the joint moved as no hinge"
        " (more freedom than a hinge, or a band that moved)"
    )


def axes_moved_note(time_s: float, angle_deg: float) -> str:
    """What the user should know when the online filter's re-fitted axes jumped (a band moved)."""
    return (
        f"online heading correction: the joint's axes moved by {angle_deg:.0f} deg in the bands' frames"
        f" {time_s:.0f} s after the first sample: a band slid on the limb or was put back (the correction"
        " follows it; a calibration made before then no longer holds: recalibrate)"
    )


def axes_moved_offline_note(time_s: float, angle_deg: float) -> str:
    """What the user should know when the offline correction found the elbow's axes moved (a band slid)."""
    return (
        f"heading correction: the elbow's flexion axis moved by {angle_deg:.0f} deg in the upper band's frame"
        f" {time_s:.0f} s after the first sample: a band slid on the limb or was put back; the parts before"
        " and after were corrected with their own axes (the segment calibration is that of the longest"
        " part with identified axes: the angles of the others are offset by the move; recalibrate, or"
        " split the recording there)"
    )


#: Seconds from the first sample within which causal VQF should have seen each sensor at rest (its
#: ``restMinT``, 1.5 s still) to take the gyroscope bias from it. Without a rest it learns the bias in
#: motion, over tens of seconds (round 18, a Myo-class bias on real recordings that start moving: the
#: upper arm's inclination 4.2 deg off in 5-10 s online, 0.9 offline; with 3 s of rest first, as
#: without the bias).
START_REST_WITHIN_S = 10.0


def moving_start_note(t: FloatArray, rests: dict[str, FloatArray]) -> str | None:
    """A note when a causal run's VQF saw a sensor at rest nowhere in its first
    :data:`START_REST_WITHIN_S` seconds (``rests``: VQF's rest detection per sensor); None otherwise."""
    if len(t) == 0 or t[-1] - t[0] < START_REST_WITHIN_S:
        return None
    early = t - t[0] <= START_REST_WITHIN_S
    moving = [name for name, r in rests.items() if len(r) == len(t) and not np.any(r[early])]
    if not moving:
        return None
    return (
        f"online: {' and '.join(moving)} never still for 1.5 s in the first {START_REST_WITHIN_S:.0f} s, so"
        " the causal filters learn the gyroscope bias in motion (tens of seconds); early inclination can"
        " be a few deg off (hold the arm still for 2-3 s when a session starts)"
    )


def lost_samples_note(t: FloatArray, dt_s: float, integrated: bool = True) -> str | None:
    """A note when ``t`` has gaps (steps over 1.5 periods ``dt_s``, as the live gap counter counts
    them): how many, the sample times they skip, the longest, and how many samples the recording's
    duration holds beyond those recorded at the nominal rate (a late stamp followed by early ones
    is a gap in ``t`` that lost nothing: host-stamped files have them); ``integrated``: the
    orientation filters integrate across gaps (up to :data:`armtrack.estimation.vqf_estimator.MAX_GAP_S`).
    None without gaps."""
    t = np.asarray(t, dtype=float)
    steps = np.diff(t)
    lost = samples_lost(steps, dt_s)
    gap = lost > 0
    if not gap.any():
        return None
    skipped = int(lost.sum())
    missing = round((t[-1] - t[0]) / dt_s) + 1 - len(t)
    i = int(np.argmax(steps))
    note = (
        f"{int(gap.sum())} gaps in t skipping {skipped} sample times at {1 / dt_s:g} Hz, the longest"
        f" {steps[i]:.2f} s after t={t[i]:.2f} s; the duration holds {max(missing, 0)} samples more than"
        f" recorded ({100 * max(missing, 0) / (len(t) + max(missing, 0)):.1f} % lost)"
    )
    if missing < skipped / 2:
        note += ": most gaps are late timestamps, not lost samples"
    if not integrated:
        return note
    note += (
        f"; the orientation filters integrate across each gap as stamped, through the samples"
        f" interpolated between its ends, up to {MAX_GAP_S:g} s"
    )
    long_gaps = int(np.sum(steps > MAX_GAP_S + 0.5 * dt_s))
    if long_gaps:
        note += (
            f" ({long_gaps} longer, e.g. a reconnect, integrated over {MAX_GAP_S:g} s only: what the arm"
            " turned beyond that was not measured)"
        )
    return note


def _online_start_note(
    started_at_s: float | None,
    span_s: float,
    start_heading: bool = False,
    from_joint_centre: bool = False,
    early: bool = False,
) -> str:
    """What the user should know about the causal heading correction's start. ``start_heading``: the
    rows before it carry the elbow model's least-flexion start heading
    (:class:`armtrack.kinematics.elbow_range.LeastFlexionHeading`), else the forearm's own 6D heading.
    ``from_joint_centre``: it started from the joint centre's acceleration, before any axis fit;
    ``early``: from two agreeing early axis fits
    (:meth:`armtrack.kinematics.heading.OnlineHeadingCorrector._early_start`)."""
    before = (
        "only the start heading that bends the elbow least (bands' x along the limb assumed), no correction"
        if start_heading
        else "the forearm's own 6D heading, uncorrected"
    )
    if started_at_s is None:
        return (
            f"online heading correction: never started in {span_s:.1f} s (the motion did not determine"
            f" the joint's axes): the rows carry {before}"
        )
    if early:
        how = (
            "provisionally, with two agreeing fits of the joint's axes to the first seconds of motion"
            " (their heading far from the uncorrected one)"
        )
    elif from_joint_centre:
        how = "from the joint centre's acceleration, before the first fit of the joint's axes"
    else:
        how = "with the first fit of the joint's axes to the motion"
    return (
        f"online heading correction: started {started_at_s:.1f} s after the first sample, {how}; the"
        f" rows before carry {before}"
    )


def _default_calibration(
    rec: Recording,
    q_u: FloatArray,
    q_f: FloatArray,
    online: bool,
    side: str,
    height_m: float | None,
    notes: list[str],
    axes: Elbow2DofAxes | None = None,
    gyr_norms: tuple[FloatArray, FloatArray] | None = None,
) -> Calibration:
    """Auto calibration offline; the default mounting online (causal). Notes say what was done.

    ``axes``: the heading correction's 2-DoF elbow axes (preferred by the calibration when identified);
    ``gyr_norms``: the upper and forearm rates' norms per sample, when at hand.
    """
    height = DEFAULT_HEIGHT_M if height_m is None else height_m
    if online:
        notes.append("online: default Myo mounting assumed (pass --calibration for calibrated angles)")
        return Calibration(side=side).with_lengths(height_m=height)
    cal = auto_calibration(rec, q_u, q_f, side=side, height_m=height, axes=axes, gyr_norms=gyr_norms)
    if not cal.quality.get("flexion_excited", False):
        notes.append("the motion did not excite the elbow's flexion axis: default band twist assumed")
    return cal


def _column_order(cols: dict[str, FloatArray]) -> list[str]:
    from armtrack.core.frame import RESULT_COLUMNS

    known = [c for c in RESULT_COLUMNS if c in cols]
    return known + [c for c in cols if c not in RESULT_COLUMNS]
