"""Sensor-to-segment calibration: where each Myo sits on its segment, and where the body faces.

A :class:`Calibration` holds, for each band, the constant rotation ``q_<segment>_from_<sensor>``
from the band's sensor frame to the ISB segment frame (Y along the segment pointing proximally, X
anterior, Z lateral; see ``docs/conventions.md``), the reference heading (the body's forward
direction in the world frame: ``q_world_from_ref = heading_quat(heading_ref_rad) * Q_WORLD_FROM_REF``),
segment lengths and which arm. Segment frames follow from the sensor orientations as::

    q_world_from_humerus = q_world_from_upper * conj(q_humerus_from_upper_sensor)

Ways to obtain one (all tolerant to any twist of the band about the arm, either way round, and any
position along the segment — position does not matter for orientation):

* :func:`calibrate_static` ``pose="hanging"``: arm hanging, elbow straight (palm forward or facing the
  thigh — it does not matter): gravity gives each segment's long axis ``Y`` in its sensor frame.
* :func:`calibrate_static` ``pose="tpose"``: arm abducted 90 deg in the frontal plane, elbow straight,
  palm down, no humeral rotation: gravity (up) gives the humerus ``Z`` and the forearm ``-X`` (palm
  down = 90 deg pronation from the anatomical palm-forward pose). With ``q_world_from_upper`` the
  arm's horizontal direction also gives the reference heading.
* :func:`calibrate_two_poses`: hanging + T-pose, the full frames from static poses only.
* :func:`calibrate_functional`: elbow flexion-extension gives the flexion axis (humerus ``Z``) in both
  sensor frames; forearm pronation-supination gives the forearm ``Y`` in the forearm sensor frame.
  Combine with a static pose (``base``) or with the default mounting.
* :func:`auto_calibration`: from the recording itself (the default of ``armtrack process``).

Left arm: every computation runs on a *mirrored* arm. The mirror negates the world ``y`` and the
sensor ``y`` axis (:func:`mirror_quat`, :func:`mirror_vectors`), which turns a left arm into a right
arm; the mountings of a left-arm calibration relate the mirrored sensor to the right-arm ISB frames,
and ``heading_ref_rad`` stays the real heading (the mirrored body faces ``-heading_ref_rad``). A band
worn on the left arm with x distal and z out of the lateral side thus has the default mounting.

Saved as a small versioned JSON (:func:`save_calibration`, :func:`load_calibration`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from armtrack.core.anatomy import Q_SEGMENT_FROM_SENSOR_DEFAULT, Q_WORLD_FROM_REF, X_AXIS, Y_AXIS, Z_AXIS
from armtrack.core.arrays import row_norm
from armtrack.core.quat import (
    canonical,
    heading_quat,
    normalize,
    qconj,
    qmult,
    qrotate,
    quat_from_rotation,
)
from armtrack.core.recording import GRAVITY_M_S2, Recording
from armtrack.kinematics.anthropometry import DEFAULT_HEIGHT_M, segment_lengths
from armtrack.kinematics.elbow2dof import Elbow2DofAxes

FloatArray = NDArray[np.float64]

CALIBRATION_VERSION = 1
SIDES = ("right", "left")

#: A sample counts as quasi-static when |acc| is within this of g (m/s^2) ...
STATIC_ACC_TOL_M_S2 = 0.1 * GRAVITY_M_S2
#: ... and |gyr| is below this (rad/s, ~17 deg/s).
STATIC_GYR_MAX_RAD_S = 0.3
#: For the flexion sign test, gravity is trusted on samples with |acc| near g and |gyr| below this
#: (rad/s): at 1.5 rad/s the centripetal acceleration 10 cm off the axis is 0.2 m/s^2 (~1 deg).
SIGN_GYR_MAX_RAD_S = 1.5
#: The arm counts as hanging when the humerus is within this angle of vertical (rad).
HANGING_MAX_RAD = math.radians(20.0)
#: Elbow motion counts as excited when the RMS of | |w_forearm| - |w_upper| | exceeds this (rad/s).
FLEXION_EXCITATION_MIN_RAD_S = 0.15
#: Minimum hinge-fit quality ``1 - rms(residual) / rms(|w|)`` for auto calibration to use the axis.
MIN_HINGE_QUALITY = 0.9
#: Physiological elbow flexion range used to fix the axis signs (rad): -10 .. 160 deg.
FLEXION_RANGE_RAD = (math.radians(-10.0), math.radians(160.0))
#: Auto calibration looks at most at this many samples (the cost does not grow with N) ...
AUTO_MAX_SAMPLES = 6000
#: The sign tests use a uniform subsample of at most this many samples.
SIGN_MAX_SAMPLES = 2000
#: ... picked from this many equal parts of the recording (the most excited ones in each).
AUTO_BLOCKS = 600
#: A sample moves when |w_upper| + |w_forearm| exceeds this (rad/s, ~6 deg/s: above gyro noise).
AUTO_MOVING_RAD_S = 0.1
#: At least this many moving samples for the axis fit.
MIN_FIT_SAMPLES = 100
#: Scale (rad/s) of the 2-DoF residual (gyro noise, soft tissue) for the Cauchy weights.
AXIS_RESIDUAL_SCALE_RAD_S = 0.1
#: Prior std (rad) of the axes' tilt from the band priors (flexion axis perpendicular to the upper
#: band's x, pronation axis along the forearm band's x): 10 deg, as the bands sit along the arm.
AXIS_PRIOR_STD_RAD = math.radians(10.0)
AXIS_FIT_ROUNDS = 4
#: The flexion axis counts as identified when the mean information in its free direction exceeds
#: this (rad/s): the RMS relative rate that a wrong twist would leave unexplained.
MIN_FLEXION_INFORMATION_RAD_S = 0.05
#: Minimum 2-DoF fit quality ``1 - rms(residual) / rms(relative rate)``.
MIN_ELBOW_FIT_QUALITY = 0.6
#: Candidates whose fraction of flexion samples outside the range is within this of the best tie.
SIGN_TIE_FRACTION = 0.02
#: The chosen flexion-axis sign must beat the opposite one by this fraction of samples.
MIN_SIGN_MARGIN = 0.05
#: Largest plausible carrying angle (rad); a larger one means wrong axes.
MAX_CARRYING_RAD = math.radians(25.0)


@dataclass
class Calibration:
    """Sensor-to-segment mountings, reference heading, segment lengths and side (SI units).

    ``q_humerus_from_upper_sensor`` / ``q_forearm_from_forearm_sensor``: scalar-first ``(4,)``.
    ``heading_ref_rad``: heading (about world z) of the body's forward direction. Lengths in m.
    ``side``: ``"right"`` (default) or ``"left"`` (mirrored, see module docstring). ``method`` names how
    it was obtained; ``quality`` holds JSON-able diagnostics (numbers, strings, booleans).
    """

    q_humerus_from_upper_sensor: FloatArray = field(
        default_factory=lambda: Q_SEGMENT_FROM_SENSOR_DEFAULT.copy()
    )
    q_forearm_from_forearm_sensor: FloatArray = field(
        default_factory=lambda: Q_SEGMENT_FROM_SENSOR_DEFAULT.copy()
    )
    heading_ref_rad: float = 0.0
    upper_arm_length_m: float = field(default_factory=lambda: segment_lengths(DEFAULT_HEIGHT_M).upper_arm_m)
    forearm_length_m: float = field(default_factory=lambda: segment_lengths(DEFAULT_HEIGHT_M).forearm_m)
    side: str = "right"
    method: str = "default"
    quality: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("q_humerus_from_upper_sensor", "q_forearm_from_forearm_sensor"):
            q = np.asarray(getattr(self, name), dtype=float)
            if q.shape != (4,) or not np.all(np.isfinite(q)):
                raise ValueError(f"{name} must be a finite quaternion [w, x, y, z], got {q!r}")
            setattr(self, name, canonical(normalize(q)))
        if self.side not in SIDES:
            raise ValueError(f"side must be one of {SIDES}, got {self.side!r}")
        for name in ("upper_arm_length_m", "forearm_length_m"):
            v = float(getattr(self, name))
            if not (np.isfinite(v) and 0.0 < v < 1.5):
                raise ValueError(f"{name} must be a length in metres in (0, 1.5), got {v!r}")
            setattr(self, name, v)
        self.heading_ref_rad = float(self.heading_ref_rad)

    def q_world_from_ref(self) -> FloatArray:
        """The gravity-aligned reference frame in the (mirrored, for a left arm) world."""
        h = self.heading_ref_rad if self.side == "right" else -self.heading_ref_rad
        return qmult(heading_quat(h), Q_WORLD_FROM_REF)

    def with_lengths(
        self, height_m: float | None = None, upper_m: float | None = None, forearm_m: float | None = None
    ) -> Calibration:
        """A copy with segment lengths from a body height (Winter's table) and/or given directly (m)."""
        lengths = segment_lengths(height_m) if height_m is not None else None
        return _replace(
            self,
            upper_arm_length_m=upper_m
            if upper_m is not None
            else (lengths.upper_arm_m if lengths else self.upper_arm_length_m),
            forearm_length_m=forearm_m
            if forearm_m is not None
            else (lengths.forearm_m if lengths else self.forearm_length_m),
        )


def _replace(cal: Calibration, **changes: Any) -> Calibration:
    d = {
        "q_humerus_from_upper_sensor": cal.q_humerus_from_upper_sensor,
        "q_forearm_from_forearm_sensor": cal.q_forearm_from_forearm_sensor,
        "heading_ref_rad": cal.heading_ref_rad,
        "upper_arm_length_m": cal.upper_arm_length_m,
        "forearm_length_m": cal.forearm_length_m,
        "side": cal.side,
        "method": cal.method,
        "quality": dict(cal.quality),
    }
    d.update(changes)
    return Calibration(**d)


# --------------------------------------------------------------------------------------------- mirror
def mirror_quat(q: ArrayLike) -> FloatArray:
    """Mirror ``q_world_from_sensor`` of a left-arm band into the equivalent right-arm band.

    Conjugation by ``M = diag(1, -1, 1)`` on both sides (world y and sensor y negated):
    ``[w, x, y, z] -> [w, -x, y, -z]``. Its own inverse.
    """
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, 1.0, -1.0])


def mirror_vectors(v: ArrayLike, *, axial: bool = False) -> FloatArray:
    """Mirror sensor-frame vectors with the same ``M``: polar (acc) ``(x, -y, z)``; ``axial`` (gyro)
    ``(-x, y, -z)`` (an angular velocity is a pseudo-vector: ``-M w``)."""
    v = np.asarray(v, dtype=float)
    return v * (np.array([-1.0, 1.0, -1.0]) if axial else np.array([1.0, -1.0, 1.0]))


def _side_q(q: ArrayLike | None, side: str) -> FloatArray | None:
    if q is None:
        return None
    return mirror_quat(q) if side == "left" else np.asarray(q, dtype=float)


def _side_v(v: ArrayLike | None, side: str, *, axial: bool = False) -> FloatArray | None:
    if v is None:
        return None
    return mirror_vectors(v, axial=axial) if side == "left" else np.asarray(v, dtype=float)


def _check_side(side: str) -> None:
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")


# ------------------------------------------------------------------------------------ frame helpers
def _unit(v: ArrayLike, what: str) -> FloatArray:
    v = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < 1e-9:
        raise ValueError(f"{what}: cannot take a direction of a zero or non-finite vector {v!r}")
    return v / n


def _mean_direction(v: ArrayLike, what: str) -> FloatArray:
    v = np.asarray(v, dtype=float)
    if v.ndim == 1:
        v = v[None, :]
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"{what}: expected a vector (3,) or samples (N, 3), got shape {v.shape}")
    return _unit(np.nanmean(v, axis=0), what)


def quat_segment_from_axes(
    y_s: ArrayLike, z_s: ArrayLike | None = None, x_s: ArrayLike | None = None
) -> FloatArray:
    """``q_segment_from_sensor`` from the segment's ``Y`` (exact) and ``Z`` or ``X`` (orthogonalised),
    each given in sensor coordinates. Exactly one of ``z_s`` / ``x_s`` must be given."""
    y = _unit(y_s, "segment Y axis")
    if (z_s is None) == (x_s is None):
        raise ValueError("give exactly one of z_s, x_s besides y_s")
    if z_s is not None:
        z = _unit(np.asarray(z_s, float) - np.dot(z_s, y) * y, "segment Z axis (parallel to Y?)")
        x = np.cross(y, z)
    else:
        x = _unit(np.asarray(x_s, float) - np.dot(x_s, y) * y, "segment X axis (parallel to Y?)")
        z = np.cross(x, y)
    r_segment_from_sensor = np.stack([x, y, z])  # rows: segment axes in sensor coordinates
    return quat_from_rotation(Rotation.from_matrix(r_segment_from_sensor))


def align_axis(q_segment_from_sensor: ArrayLike, axis_segment: ArrayLike, v_sensor: ArrayLike) -> FloatArray:
    """Turn a mounting by the smallest rotation so that the sensor vector ``v_sensor`` maps onto the
    segment axis ``axis_segment`` (the rest of the prior mounting is kept as far as possible)."""
    u = qrotate(q_segment_from_sensor, _unit(v_sensor, "sensor vector"))
    a = _unit(axis_segment, "segment axis")
    c = np.cross(u, a)
    s, d = float(np.linalg.norm(c)), float(np.dot(u, a))
    if s < 1e-12:
        if d > 0:
            return canonical(np.asarray(q_segment_from_sensor, float))
        perp = np.cross(u, X_AXIS if abs(u[0]) < 0.9 else Y_AXIS)
        r = Rotation.from_rotvec(np.pi * perp / np.linalg.norm(perp))
    else:
        r = Rotation.from_rotvec(c / s * math.atan2(s, d))
    return canonical(qmult(quat_from_rotation(r), q_segment_from_sensor))


def axis_in_sensor(q_segment_from_sensor: ArrayLike, axis_segment: ArrayLike) -> FloatArray:
    """A segment axis expressed in sensor coordinates."""
    return qrotate(qconj(q_segment_from_sensor), np.asarray(axis_segment, float))


def mounting_twist(q_segment_from_sensor: ArrayLike) -> float:
    """Twist (rad) of a mounting about the segment Y axis relative to the default Myo mounting."""
    d = qmult(q_segment_from_sensor, qconj(Q_SEGMENT_FROM_SENSOR_DEFAULT))
    z = qrotate(d, Z_AXIS)  # where the default's Z went, in segment coordinates
    return math.atan2(float(z[0]), float(z[2]))


# ------------------------------------------------------------------------------------- static poses
def calibrate_static(
    pose: str,
    acc_upper: ArrayLike,
    acc_forearm: ArrayLike,
    q_world_from_upper: ArrayLike | None = None,
    q_world_from_forearm: ArrayLike | None = None,
    *,
    base: Calibration | None = None,
    side: str = "right",
) -> Calibration:
    """Refine ``base`` (default: default mounting) from one static pose; fixes one axis per segment.

    ``acc_*``: accelerometer in the sensor frame, m/s^2, ``(3,)`` or ``(N, 3)`` samples of the still
    pose (averaged). At rest the accelerometer measures "up" (specific force against gravity).

    * ``"hanging"``: arm hanging, elbow extended: up = humerus ``Y`` = forearm ``Y``.
    * ``"tpose"``: arm abducted 90 deg in the frontal plane, elbow extended, palm down, no humeral
      rotation: up = humerus ``Z`` = forearm ``-X``. With ``q_world_from_upper`` (world, heading
      consistent with later data) the reference heading is set so the arm points to the body's side.

    Each axis is set by the smallest rotation of the base mounting; the rest comes from ``base``.
    ``q_world_from_forearm`` is accepted for symmetry and unused.
    """
    _check_side(side)
    base = base if base is not None else Calibration(side=side)
    if base.side != side:
        raise ValueError(f"base calibration is for the {base.side} arm, but side={side!r}")
    up_u = _mean_direction(_side_v(acc_upper, side), f"{pose} pose, upper accelerometer")
    up_f = _mean_direction(_side_v(acc_forearm, side), f"{pose} pose, forearm accelerometer")
    heading = base.heading_ref_rad
    quality = dict(base.quality)
    if pose == "hanging":
        q_hu = align_axis(base.q_humerus_from_upper_sensor, Y_AXIS, up_u)
        q_fu = align_axis(base.q_forearm_from_forearm_sensor, Y_AXIS, up_f)
        quality["hanging_long_axis_upper_sensor"] = up_u.tolist()
        quality["hanging_long_axis_forearm_sensor"] = up_f.tolist()
    elif pose == "tpose":
        q_hu = align_axis(base.q_humerus_from_upper_sensor, Z_AXIS, up_u)
        q_fu = align_axis(base.q_forearm_from_forearm_sensor, -X_AXIS, up_f)
        if q_world_from_upper is not None:
            heading = _heading_from_tpose(q_world_from_upper, q_hu, side)
            quality["heading_source"] = "tpose"
    else:
        raise ValueError(f"unknown static pose {pose!r}; expected 'hanging' or 'tpose'")
    method = f"{base.method}+{pose}" if base.method not in ("default", "") else pose
    return _replace(
        base,
        q_humerus_from_upper_sensor=q_hu,
        q_forearm_from_forearm_sensor=q_fu,
        heading_ref_rad=heading,
        method=method,
        quality=quality,
    )


def _heading_from_tpose(q_world_from_upper: ArrayLike, q_humerus_from_upper: FloatArray, side: str) -> float:
    """Real-world reference heading from the humerus direction in a T-pose (arm points to the side)."""
    q = np.asarray(q_world_from_upper, float)
    if q.ndim == 2:  # a still pose: the mean of hemisphere-aligned samples
        q = (q * np.sign(q @ q[0])[:, None]).mean(axis=0)
    q = _side_q(normalize(q), side)
    distal_world = qrotate(qmult(q, qconj(q_humerus_from_upper)), -Y_AXIS)
    # right arm: distal = body's right = Rz(h) (0, -1, 0)  ->  h = atan2(dy, dx) + 90 deg
    h = math.atan2(float(distal_world[1]), float(distal_world[0])) + math.pi / 2
    h = math.remainder(h, 2 * math.pi)
    return h if side == "right" else -h


def calibrate_two_poses(
    hanging: tuple[ArrayLike, ArrayLike],
    tpose: tuple[ArrayLike, ArrayLike],
    q_world_from_upper_tpose: ArrayLike | None = None,
    *,
    side: str = "right",
    base: Calibration | None = None,
) -> Calibration:
    """Full mountings from two static poses: ``hanging = (acc_upper, acc_forearm)`` gives ``Y``,
    ``tpose = (acc_upper, acc_forearm)`` gives humerus ``Z`` / forearm ``-X`` (orthogonalised to ``Y``).
    See :func:`calibrate_static` for the poses; the heading comes from the T-pose when
    ``q_world_from_upper_tpose`` is given."""
    _check_side(side)
    base = base if base is not None else Calibration(side=side)
    y_u = _mean_direction(_side_v(hanging[0], side), "hanging pose, upper accelerometer")
    y_f = _mean_direction(_side_v(hanging[1], side), "hanging pose, forearm accelerometer")
    up_u = _mean_direction(_side_v(tpose[0], side), "T-pose, upper accelerometer")
    up_f = _mean_direction(_side_v(tpose[1], side), "T-pose, forearm accelerometer")
    q_hu = quat_segment_from_axes(y_u, z_s=up_u)
    q_fu = quat_segment_from_axes(y_f, x_s=-up_f)
    quality = {
        "orthogonality_upper_deg": math.degrees(math.asin(min(1.0, abs(float(np.dot(y_u, up_u)))))),
        "orthogonality_forearm_deg": math.degrees(math.asin(min(1.0, abs(float(np.dot(y_f, up_f)))))),
    }
    heading = base.heading_ref_rad
    if q_world_from_upper_tpose is not None:
        heading = _heading_from_tpose(q_world_from_upper_tpose, q_hu, side)
        quality["heading_source"] = "tpose"
    return _replace(
        base,
        q_humerus_from_upper_sensor=q_hu,
        q_forearm_from_forearm_sensor=q_fu,
        heading_ref_rad=heading,
        method="hanging+tpose",
        quality=quality,
    )


# -------------------------------------------------------------------------------- functional motion
def _principal_direction(w: FloatArray) -> tuple[FloatArray, float]:
    """Unit principal direction of angular velocities ``(N, 3)`` and the fraction of energy along it."""
    w = w[np.all(np.isfinite(w), axis=1)]
    if len(w) < 3:
        raise ValueError("need at least 3 finite angular-velocity samples for an axis")
    c = w.T @ w
    vals, vecs = np.linalg.eigh(c)
    total = float(vals.sum())
    if total <= 0:
        raise ValueError("no rotation in the movement: cannot estimate an axis")
    return vecs[:, -1], float(vals[-1] / total)


def _relative_angular_velocity(
    gyr_u: FloatArray, gyr_f: FloatArray, q_wu: FloatArray, q_wf: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Forearm-relative-to-upper angular velocity in the forearm and in the upper sensor frames."""
    q_fu = qmult(qconj(q_wf), q_wu)  # q_forearm_from_upper
    w_rel_f = gyr_f - qrotate(q_fu, gyr_u)
    w_rel_u = qrotate(qconj(q_fu), w_rel_f)
    return w_rel_f, w_rel_u


def _sph(a: FloatArray) -> FloatArray:
    return np.array([math.cos(a[0]) * math.cos(a[1]), math.cos(a[0]) * math.sin(a[1]), math.sin(a[0])])


def _hemisphere_directions(n: int) -> FloatArray:
    """``n`` nearly uniform unit vectors on the upper hemisphere ``z >= 0`` (Fibonacci lattice), ``(n, 3)``.

    Enough for sign-blind axis searches: ``j`` and ``-j`` are the same candidate."""
    k = np.arange(n) + 0.5
    z = k / n
    r = np.sqrt(1.0 - z * z)
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


#: Directions per sensor in the coarse global search of :func:`hinge_axes_from_gyro` (~11 deg apart).
HINGE_GRID_DIRECTIONS = 300
#: Best distinct grid cells refined by least squares (besides the prior start).
HINGE_GRID_STARTS = 4
#: Grid cells closer than this (rad) to an already chosen start count as the same basin.
HINGE_GRID_SEPARATION_RAD = math.radians(20.0)


def hinge_axes_from_gyro(
    gyr_upper: ArrayLike, gyr_forearm: ArrayLike, j_upper0: ArrayLike, j_forearm0: ArrayLike
) -> tuple[FloatArray, FloatArray, float]:
    """Hinge axis in both sensor frames from gyroscopes alone (Seel, Raisch, Schauer, Sensors 2014).

    Least squares on ``|w_u x j_u| - |w_f x j_f| = 0`` (the angular velocity perpendicular to a hinge
    axis is the same for both segments). The cost is not convex: started from a prior that is far from
    the truth (a band twisted by ~1 rad), a local search stops in a wrong minimum whose residual still
    looks small. So a coarse global search comes first: the cost of every pair of
    :data:`HINGE_GRID_DIRECTIONS` hemisphere directions (the cost is blind to the signs of ``j``) is
    one matrix product; the :data:`HINGE_GRID_STARTS` best distinct pairs and the prior axes
    ``(j_upper0, j_forearm0)`` are refined by Levenberg-Marquardt and the lowest cost wins. Returns
    ``(j_u, j_f, rms)`` with ``rms`` the residual in rad/s. Signs are not determined (see
    :func:`resolve_flexion_signs`).
    """
    wu = np.asarray(gyr_upper, float)
    wf = np.asarray(gyr_forearm, float)
    ok = np.all(np.isfinite(wu), axis=1) & np.all(np.isfinite(wf), axis=1)
    wu, wf = wu[ok], wf[ok]
    move = (np.linalg.norm(wu, axis=1) + np.linalg.norm(wf, axis=1)) > 0.1
    wu, wf = wu[move], wf[move]
    if len(wu) < 20:
        raise ValueError("too little rotation to estimate the elbow axis (need >= 20 moving samples)")
    step = max(1, len(wu) // 3000)
    wu, wf = wu[::step], wf[::step]

    def res(p: FloatArray) -> FloatArray:
        ju, jf = _sph(p[:2]), _sph(p[2:])
        return np.linalg.norm(np.cross(wu, ju), axis=1) - np.linalg.norm(np.cross(wf, jf), axis=1)

    def ang(j: ArrayLike) -> list[float]:
        j = _unit(j, "prior axis")
        return [math.asin(float(np.clip(j[2], -1, 1))), math.atan2(float(j[1]), float(j[0]))]

    # coarse global search: cost[a, b] = sum_i (|w_u,i x d_a| - |w_f,i x d_b|)^2
    d = _hemisphere_directions(HINGE_GRID_DIRECTIONS)
    su = np.sqrt(np.maximum(np.sum(wu * wu, axis=1)[:, None] - (wu @ d.T) ** 2, 0.0))  # (N, G)
    sf = np.sqrt(np.maximum(np.sum(wf * wf, axis=1)[:, None] - (wf @ d.T) ** 2, 0.0))
    cost = np.sum(su * su, axis=0)[:, None] + np.sum(sf * sf, axis=0)[None, :] - 2.0 * (su.T @ sf)
    starts = [np.array(ang(j_upper0) + ang(j_forearm0))]
    chosen: list[tuple[int, int]] = []
    cos_sep = math.cos(HINGE_GRID_SEPARATION_RAD)
    for flat in np.argsort(cost, axis=None):
        a, b = np.unravel_index(flat, cost.shape)
        if any(abs(d[a] @ d[a2]) > cos_sep and abs(d[b] @ d[b2]) > cos_sep for a2, b2 in chosen):
            continue
        chosen.append((int(a), int(b)))
        starts.append(np.array(ang(d[a]) + ang(d[b])))
        if len(chosen) >= HINGE_GRID_STARTS:
            break
    best = None
    for p0 in starts:
        sol = least_squares(res, p0, method="lm")
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    rms = float(np.sqrt(2 * best.cost / len(wu)))
    return _sph(best.x[:2]), _sph(best.x[2:]), rms


def _flexion_from_gravity(
    acc_u: FloatArray, acc_f: FloatArray, q_hu: FloatArray, q_ff: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Elbow flexion (rad) from gravity alone, assuming a hinge about Z, and the Z-component mismatch."""
    up_h = qrotate(q_hu, acc_u / np.linalg.norm(acc_u, axis=1, keepdims=True))
    up_fa = qrotate(q_ff, acc_f / np.linalg.norm(acc_f, axis=1, keepdims=True))
    # up_h = Rz(flexion) up_fa: flexion = angle(up_h) - angle(up_fa) in the XY plane
    theta = np.arctan2(up_h[:, 1], up_h[:, 0]) - np.arctan2(up_fa[:, 1], up_fa[:, 0])
    theta = np.remainder(theta + np.pi, 2 * np.pi) - np.pi
    return theta, np.abs(up_h[:, 2] - up_fa[:, 2])


def _static_mask(acc: FloatArray, gyr: FloatArray, gyr_max: float = STATIC_GYR_MAX_RAD_S) -> FloatArray:
    return (np.abs(row_norm(acc) - GRAVITY_M_S2) < STATIC_ACC_TOL_M_S2) & (row_norm(gyr) < gyr_max)


def resolve_flexion_signs(
    j_u: FloatArray,
    j_f: FloatArray,
    y_u: FloatArray,
    y_f: FloatArray,
    acc_u: FloatArray | None,
    acc_f: FloatArray | None,
    gyr_u: FloatArray | None,
    gyr_f: FloatArray | None,
    prior_z_u: FloatArray,
    prior_z_f: FloatArray,
    *,
    relative_sign_known: bool = False,
) -> tuple[FloatArray, FloatArray, str]:
    """Choose the signs of the hinge axes so that flexion is positive (hand moves anteriorly).

    Candidates (sign of ``j_u``, sign of ``j_f``; only joint flips when ``relative_sign_known``) are
    scored on quasi-static samples by the fraction of gravity-derived flexion angles inside the
    physiological range :data:`FLEXION_RANGE_RAD` minus the mismatch of the gravity component along
    the axis. Ties (e.g. the upper arm hanging still, where the humerus' anterior side is not
    observable) go to the candidate closest to the prior axes. Returns ``(j_u, j_f, how)``.
    """
    combos = [(1, 1), (-1, -1)] if relative_sign_known else [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    prior = [float(np.dot(su * j_u, prior_z_u) + np.dot(sf * j_f, prior_z_f)) for su, sf in combos]
    scores = np.zeros(len(combos))
    how = "prior"
    if acc_u is not None and acc_f is not None and gyr_u is not None and gyr_f is not None:
        m = _static_mask(acc_u, gyr_u, SIGN_GYR_MAX_RAD_S) & _static_mask(acc_f, gyr_f, SIGN_GYR_MAX_RAD_S)
        if m.sum() >= 10:
            for k, (su, sf) in enumerate(combos):
                q_hu = quat_segment_from_axes(y_u, z_s=su * j_u)
                q_ff = quat_segment_from_axes(y_f, z_s=sf * j_f)
                theta, dz = _flexion_from_gravity(acc_u[m], acc_f[m], q_hu, q_ff)
                inside = (theta > FLEXION_RANGE_RAD[0]) & (theta < FLEXION_RANGE_RAD[1])
                scores[k] = float(inside.mean()) - float(dz.mean())
            how = "gravity"
    order = sorted(range(len(combos)), key=lambda k: (round(scores[k], 2), prior[k]), reverse=True)
    if how == "gravity" and round(scores[order[0]], 2) == round(scores[order[1]], 2):
        how = "gravity+prior"
    su, sf = combos[order[0]]
    return su * j_u, sf * j_f, how


def calibrate_functional(
    *,
    flexion: dict[str, ArrayLike] | None = None,
    pronation: dict[str, ArrayLike] | None = None,
    base: Calibration | None = None,
    side: str = "right",
    flexion_pronation_rad: float = 0.0,
) -> Calibration:
    """Refine ``base`` from functional movements (elbow flexion-extension, forearm pronation-supination).

    Each movement is a dict of arrays (sensor frames, SI): ``gyr_upper``, ``gyr_forearm`` ``(N, 3)``
    rad/s, optionally ``acc_upper``, ``acc_forearm`` (m/s^2, for the sign test) and
    ``q_world_from_upper``, ``q_world_from_forearm`` ``(N, 4)``. With orientations the axis is the
    principal direction of the *relative* angular velocity (least squares; the orientations must
    share one heading, e.g. 9D / onboard quaternions or heading-corrected); without, the gyro-only
    hinge fit :func:`hinge_axes_from_gyro`.

    * flexion: humerus ``Z`` = flexion axis in the upper sensor frame; forearm: ``Z`` is set so that
      the flexion axis is ``Ry(-flexion_pronation_rad) Z`` (the forearm's pronation during the
      movement, 0 = palm up / supinated). Long axes ``Y`` come from ``base`` (a hanging pose or the
      default mounting) and the pronation axis if given; ``Z`` is orthogonalised to ``Y``.
    * pronation: forearm ``Y`` = principal direction of the forearm's (relative) angular velocity,
      signed to agree with ``base``'s forearm long axis.
    """
    _check_side(side)
    base = base if base is not None else Calibration(side=side)
    q_hu, q_ff = base.q_humerus_from_upper_sensor, base.q_forearm_from_forearm_sensor
    y_u, y_f = axis_in_sensor(q_hu, Y_AXIS), axis_in_sensor(q_ff, Y_AXIS)
    quality = dict(base.quality)
    parts = [] if base.method == "default" else [base.method]
    if pronation is not None:
        mv = _movement(pronation, side)
        if mv["q_wu"] is not None and mv["q_wf"] is not None:
            w, _ = _relative_angular_velocity(mv["gyr_u"], mv["gyr_f"], mv["q_wu"], mv["q_wf"])
        else:
            w = mv["gyr_f"]
        axis, frac = _principal_direction(w)
        y_f = axis if np.dot(axis, y_f) >= 0 else -axis
        quality["pronation_axis_energy_fraction"] = frac
        q_ff = align_axis(q_ff, Y_AXIS, y_f)
        parts.append("pronation")
    if flexion is not None:
        mv = _movement(flexion, side)
        prior_zu, prior_zf = axis_in_sensor(q_hu, Z_AXIS), axis_in_sensor(q_ff, Z_AXIS)
        rel_known = False
        if mv["q_wu"] is not None and mv["q_wf"] is not None:
            w_f, w_u = _relative_angular_velocity(mv["gyr_u"], mv["gyr_f"], mv["q_wu"], mv["q_wf"])
            j_f, frac_f = _principal_direction(w_f)
            j_u, frac_u = _principal_direction(w_u)
            # same physical axis: w_rel_u = R_uf w_rel_f, so the projections share their sign
            if np.sum((w_u @ j_u) * (w_f @ j_f)) < 0:
                j_f = -j_f
            rel_known = True
            quality["flexion_axis_energy_fraction"] = min(frac_f, frac_u)
        else:
            j_u, j_f, rms = hinge_axes_from_gyro(mv["gyr_u"], mv["gyr_f"], prior_zu, prior_zf)
            quality["flexion_axis_rms_rad_s"] = rms
            scale = float(np.sqrt(np.nanmean(np.sum(mv["gyr_u"] ** 2 + mv["gyr_f"] ** 2, axis=1) / 2)))
            quality["flexion_hinge_quality"] = max(0.0, 1.0 - rms / scale) if scale > 0 else 0.0
        j_u, j_f, how = resolve_flexion_signs(
            j_u,
            j_f,
            y_u,
            y_f,
            mv["acc_u"],
            mv["acc_f"],
            mv["gyr_u"],
            mv["gyr_f"],
            prior_zu,
            prior_zf,
            relative_sign_known=rel_known,
        )
        quality["flexion_sign_from"] = how
        q_hu = quat_segment_from_axes(y_u, z_s=j_u)
        # flexion axis in forearm coordinates is Ry(-p) Z: build the frame that makes it so
        q_tmp = quat_segment_from_axes(y_f, z_s=j_f)  # frame whose Z is the axis: pronated by p
        q_ff = qmult(_ry(-flexion_pronation_rad), q_tmp)
        parts.append("flexion")
    return _replace(
        base,
        q_humerus_from_upper_sensor=q_hu,
        q_forearm_from_forearm_sensor=q_ff,
        method="+".join(parts) if parts else base.method,
        quality=quality,
    )


def _ry(a: float) -> FloatArray:
    return np.array([math.cos(a / 2), 0.0, math.sin(a / 2), 0.0])


def _movement(mv: dict[str, ArrayLike], side: str) -> dict[str, FloatArray | None]:
    for key in ("gyr_upper", "gyr_forearm"):
        if key not in mv:
            raise ValueError(f"functional movement data must contain {key!r} (rad/s, (N, 3))")
    out: dict[str, FloatArray | None] = {
        "gyr_u": _side_v(mv["gyr_upper"], side, axial=True),
        "gyr_f": _side_v(mv["gyr_forearm"], side, axial=True),
        "acc_u": _side_v(mv.get("acc_upper"), side),
        "acc_f": _side_v(mv.get("acc_forearm"), side),
        "q_wu": _side_q(mv.get("q_world_from_upper"), side),
        "q_wf": _side_q(mv.get("q_world_from_forearm"), side),
    }
    n = len(out["gyr_u"])  # type: ignore[arg-type]
    for k, v in out.items():
        if v is not None and (v.ndim != 2 or len(v) != n):
            raise ValueError(f"functional movement array {k!r} must have {n} rows, got shape {v.shape}")
    return out


# --------------------------------------------------------------------------------------- automatic
def _uniform_subsample(n: int, max_samples: int = AUTO_MAX_SAMPLES) -> NDArray[np.int_]:
    """At most ``max_samples`` indices spread evenly over ``n`` samples (all when ``n`` is smaller)."""
    if n <= max_samples:
        return np.arange(n)
    return np.linspace(0, n - 1, max_samples).round().astype(int)


def _excitation_subsample(
    rate_rad_s: FloatArray, max_samples: int = AUTO_MAX_SAMPLES, blocks: int = AUTO_BLOCKS
) -> NDArray[np.int_]:
    """Indices of the most excited samples, spread over the recording.

    The recording is cut into ``blocks`` equal parts; from each the ``max_samples // blocks`` samples
    with the highest ``rate_rad_s`` are kept, if they move (above :data:`AUTO_MOVING_RAD_S`). The cost
    is O(N) and the result has at most ``max_samples`` indices, so the fit's cost does not grow with N.
    """
    n = len(rate_rad_s)
    moving = np.isfinite(rate_rad_s) & (rate_rad_s > AUTO_MOVING_RAD_S)
    if n <= max_samples:
        return np.flatnonzero(moving)
    per = max(1, max_samples // blocks)
    size = math.ceil(n / blocks)
    padded = np.full(blocks * size, -np.inf)
    padded[:n] = np.where(moving, rate_rad_s, -np.inf)
    top = np.argpartition(padded.reshape(blocks, size), size - per, axis=1)[:, size - per :]
    idx = (top + size * np.arange(blocks)[:, None]).ravel()
    idx = np.sort(idx[idx < n])
    return idx[moving[idx]]


def _smallest_eigvec(m: FloatArray) -> tuple[FloatArray, FloatArray]:
    vals, vecs = np.linalg.eigh(m)
    return vecs[:, 0], vals


def _fit_elbow_axes_consistent(
    q_upper_from_forearm: FloatArray, w_rel_upper: FloatArray
) -> tuple[FloatArray, FloatArray, dict[str, float]]:
    """Flexion axis ``j1`` (upper band frame) and pronation axis ``j2`` (forearm band frame).

    Needs heading-consistent orientations (``q_upper_from_forearm`` (M, 4)) and the relative angular
    velocity of the forearm in the upper band frame ``w_rel_upper = j1 df/dt + R_uf j2 dp/dt`` (M, 3)
    rad/s. The 2-DoF elbow makes ``det[j1, R_uf j2, w_rel] = 0``, linear in each axis when the other
    is fixed: alternating smallest-eigenvector solutions (global for each axis, no start needed),
    Cauchy-weighted with scale :data:`AXIS_RESIDUAL_SCALE_RAD_S`, with Gaussian priors (std
    :data:`AXIS_PRIOR_STD_RAD`) that ``j1`` is perpendicular to the upper band's x and ``j2`` along the
    forearm band's x. Signs are arbitrary here (see :func:`_choose_signs`).

    Diagnostics: ``flexion_information_rad_s`` (the weakest data direction of ``j1`` in the plane
    perpendicular to the band's x: sqrt of the eigenvalue of the mean information), the same for
    ``pronation_information_rad_s``, and ``residual_rms_rad_s``.
    """
    ex = X_AXIS
    w = w_rel_upper
    n = len(w)
    j2 = ex.copy()
    wts = np.ones(n)
    prior = 1.0 / AXIS_PRIOR_STD_RAD**2
    s2 = AXIS_RESIDUAL_SCALE_RAD_S**2
    p_perp = np.eye(3) - np.outer(ex, ex)
    j1 = Z_AXIS.copy()
    info1 = info2 = 0.0
    for _ in range(AXIS_FIT_ROUNDS):
        b = qrotate(q_upper_from_forearm, j2)
        g = np.cross(b, w)  # j1 . g = det[j1, b, w]
        m1 = (g * wts[:, None]).T @ g / s2
        j1_new, _ = _smallest_eigvec(m1 + prior * np.outer(ex, ex))
        j1 = j1_new if float(j1_new @ j1) >= 0 else -j1_new
        # information within the plane perpendicular to x (where the prior leaves j1 free)
        e_perp = np.cross(ex, j1)
        e_perp /= max(float(np.linalg.norm(e_perp)), 1e-12)
        info1 = float(e_perp @ m1 @ e_perp) * s2 / max(float(wts.sum()), 1e-12)
        h = qrotate(qconj(q_upper_from_forearm), np.cross(w, j1))  # j2 . h = det
        m2 = (h * wts[:, None]).T @ h / s2
        j2_new, _ = _smallest_eigvec(m2 + prior * p_perp)
        j2 = j2_new if float(j2_new @ ex) >= 0 else -j2_new
        info2 = float(np.min(np.linalg.eigvalsh(p_perp @ m2 @ p_perp + 1e9 * np.outer(ex, ex)))) * s2
        info2 /= max(float(wts.sum()), 1e-12)
        r = np.einsum("ij,j->i", g, j1)
        wts = 1.0 / (1.0 + r * r / s2)
    r = np.einsum("ij,j->i", np.cross(qrotate(q_upper_from_forearm, j2), w), j1)
    diag = {
        "flexion_information_rad_s": math.sqrt(max(info1, 0.0)),
        "pronation_information_rad_s": math.sqrt(max(info2, 0.0)),
        "residual_rms_rad_s": float(np.sqrt(np.mean(r * r))) if n else float("nan"),
        "relative_rate_rms_rad_s": float(np.sqrt(np.mean(np.sum(w * w, axis=1)))) if n else 0.0,
    }
    return j1, j2, diag


def _prior_mounting(flipped: bool) -> FloatArray:
    """The default mounting, or with x pointing proximally (a half turn about the segment's Z)."""
    q = Q_SEGMENT_FROM_SENSOR_DEFAULT.copy()
    return qmult(np.array([0.0, 0.0, 0.0, 1.0]), q) if flipped else q


def _mountings_from_axes(
    j1: FloatArray, j2: FloatArray, s_u: float, s_z: float, s_f: float
) -> tuple[FloatArray, FloatArray]:
    """Mountings for one sign choice: upper ``Y = s_u * (-x)`` orthogonalised to ``Z = s_z j1``;
    forearm ``Y = s_f * (-j2)`` with the prior twist (default, or flipped when ``s_f < 0``)."""
    return _upper_mounting(j1, s_u, s_z), _forearm_mounting(j2, s_f)


def _upper_mounting(j1: FloatArray, s_u: float, s_z: float) -> FloatArray:
    """The upper mounting of :func:`_mountings_from_axes`."""
    return quat_segment_from_axes(-s_u * X_AXIS, z_s=s_z * j1)


def _forearm_mounting(j2: FloatArray, s_f: float) -> FloatArray:
    """The forearm mounting of :func:`_mountings_from_axes`."""
    return align_axis(_prior_mounting(s_f < 0), Y_AXIS, -s_f * j2)


def _sign_cues(
    upper: tuple[FloatArray, FloatArray, float], forearm: tuple[FloatArray, FloatArray]
) -> tuple[float, float, float]:
    """Physical cues for one candidate (uniform subsample, heading-consistent orientations), from its
    per-band parts (:func:`_upper_sign_cues`, :func:`_forearm_sign_cues`, computed once per mounting).

    ``outside``: fraction of ISB flexion angles outside :data:`FLEXION_RANGE_RAD` (the elbow bends
    one way, mostly > 0); ``down``: mean vertical component of both segments' distal directions
    (-Y; negative when the arm mostly hangs below horizontal); ``behind``: fraction of elevated
    (> 30 deg) samples with the humerus raised behind the frontal plane, relative to where its X
    points while hanging (arms are raised in front of the body far more than behind it).
    """
    from armtrack.core.anatomy import elbow_angles_from_quat

    q_wh, down_h, behind = upper
    q_wfs, down_f = forearm
    flex, _, _ = elbow_angles_from_quat(qmult(qconj(q_wh), q_wfs))
    outside = float(np.mean((flex < FLEXION_RANGE_RAD[0]) | (flex > FLEXION_RANGE_RAD[1])))
    down = float(np.mean(down_h + down_f) / 2)
    return outside, down, behind


def _forearm_sign_cues(q_ff: FloatArray, qwf: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The part of :func:`_sign_cues` that depends on the forearm mounting alone: the forearm segment's
    orientation and the vertical component of its distal direction."""
    q_wfs = qmult(qwf, qconj(q_ff))
    return q_wfs, qrotate(q_wfs, -Y_AXIS)[:, 2]


def _upper_sign_cues(q_hu: FloatArray, qwu: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """The part of :func:`_sign_cues` that depends on the upper mounting alone: the humerus'
    orientation, the vertical component of its distal direction and ``behind``."""
    q_wh = qmult(qwu, qconj(q_hu))
    d_h = qrotate(q_wh, -Y_AXIS)
    x_h = qrotate(q_wh, X_AXIS)
    hang = d_h[:, 2] < -math.cos(HANGING_MAX_RAD)
    fwd = x_h[hang].sum(axis=0)
    fwd = np.array([fwd[0], fwd[1], 0.0])
    up = d_h[:, 2] > -math.cos(math.radians(30.0))
    nf = float(np.linalg.norm(fwd))
    usable = up.sum() >= 10 and hang.sum() >= 10 and nf > 1e-9  # needs a hanging pose for "forward"
    behind = float(np.mean(d_h[up] @ fwd < -0.17 * nf)) if usable else float("nan")
    return q_wh, d_h[:, 2], behind


def _lever_arm_cue(acc_u: FloatArray, gyr_u: FloatArray, qwu: FloatArray) -> tuple[float, float]:
    """Where the shoulder is along the upper band's x, from the centripetal acceleration.

    The upper band sits ~0.2 m distal of the shoulder; rotating the humerus at ``w`` presses it
    towards the shoulder with ``|w x x|^2 r`` along x. Regress the band's free acceleration along x
    (``acc - up * g``, sensor frame) on ``|w x x|^2``: the slope ``k`` (m) is negative when x points
    away from the shoulder (distally). Returns ``(k, t)``, ``t`` the slope's t-statistic.
    """
    up = qrotate(qconj(qwu), np.array([0.0, 0.0, GRAVITY_M_S2]))
    a = acc_u[:, 0] - up[:, 0]
    p = np.sum(np.cross(gyr_u, X_AXIS) ** 2, axis=1)
    ok = np.isfinite(a) & np.isfinite(p)
    a, p = a[ok], p[ok]
    if len(a) < 10 or float(np.sum(p * p)) < 1e-9:
        return 0.0, 0.0
    pc, ac = p - p.mean(), a - a.mean()
    den = float(pc @ pc)
    if den < 1e-12:
        return 0.0, 0.0
    k = float(pc @ ac) / den
    res = ac - k * pc
    se = math.sqrt(float(res @ res) / max(len(a) - 2, 1) / den)
    return k, k / max(se, 1e-12)


def _choose_signs(
    j1: FloatArray,
    j2: FloatArray,
    qwu: FloatArray,
    qwf: FloatArray,
    lever: tuple[float, float],
) -> tuple[tuple[float, float, float], dict[str, Any]]:
    """The sign of each axis (upper long axis, flexion axis, forearm long axis) from several cues.

    All 8 candidates are scored by :func:`_sign_cues`. The elbow cue (flexion inside the
    physiological range) fixes the flexion axis' sign relative to the long axes and the relative
    direction of the two long axes. It cannot tell the arm from its twin turned end over end (both
    long axes reversed, carrying angle negated); three independent votes do: gravity (segments mostly
    pointing down), the centripetal lever arm of the upper band (:func:`_lever_arm_cue`, shoulder
    proximal) and the carrying angle (valgus, positive, in nearly everyone). The shoulder cue (arm
    raised in front rather than behind) is reported as ``sign_shoulder_agrees`` (advisory: its
    "forward" is the humerus X while hanging, which humeral rotation turns). ``sign_consistent`` is
    false when the votes tie or lose, or the flexion-axis sign wins by less than :data:`MIN_SIGN_MARGIN`.
    """
    combos = [(su, sz, sf) for su in (1.0, -1.0) for sz in (1.0, -1.0) for sf in (1.0, -1.0)]
    # as _mountings_from_axes for each combination; the upper mounting depends on (s_u, s_z) only
    # and the forearm's on s_f only, so each distinct one is built once
    uppers = {(su, sz): _upper_mounting(j1, su, sz) for su, sz, _ in combos}
    forearms = {sf: _forearm_mounting(j2, sf) for _, _, sf in combos}
    mounts = [(uppers[su, sz], forearms[sf]) for su, sz, sf in combos]
    # the per-band parts of the cues, once per distinct mounting
    upper_cues = {k: _upper_sign_cues(m, qwu) for k, m in uppers.items()}
    forearm_cues = {k: _forearm_sign_cues(m, qwf) for k, m in forearms.items()}
    cues = [_sign_cues(upper_cues[su, sz], forearm_cues[sf]) for su, sz, sf in combos]
    outside = np.array([c[0] for c in cues])
    # best elbow candidate for each upper long-axis direction
    best = {
        su: min((k for k in range(8) if combos[k][0] == su), key=lambda k: outside[k]) for su in (1.0, -1.0)
    }
    kp, km = best[1.0], best[-1.0]
    _, carry_p, _ = elbow_angles_from_quat_mean(*mounts[kp], qwu, qwf)
    votes = {
        "gravity": -float(np.sign(cues[kp][1] - cues[km][1]))
        if abs(cues[kp][1] - cues[km][1]) > 0.1
        else 0.0,
        "lever_arm": -float(np.sign(lever[0])) if abs(lever[1]) > 3.0 else 0.0,
        "carrying": float(np.sign(carry_p)) if abs(carry_p) > math.radians(3.0) else 0.0,
    }
    total = sum(votes.values())
    tied_ends = abs(outside[kp] - outside[km]) <= SIGN_TIE_FRACTION
    if tied_ends:
        k = kp if total >= 0 else km
    else:  # the elbow cue alone separates the long-axis directions (e.g. one band flipped)
        k = kp if outside[kp] < outside[km] else km
    twin = combos.index((combos[k][0], -combos[k][1], combos[k][2]))
    margin = float(outside[twin] - outside[k])
    b_k, b_t = cues[k][2], cues[twin][2]
    shoulder_ok = not (np.isfinite(b_k) and np.isfinite(b_t)) or b_k <= b_t
    s_u = combos[k][0]
    agree = [v for v in votes.values() if v == s_u]
    disagree = [v for v in votes.values() if v == -s_u]
    info = {
        "sign_flexion_outside_range": float(outside[k]),
        "sign_margin": margin,
        "sign_votes_upper_x_distal": votes,
        "lever_arm_m": lever[0],
        "lever_arm_t": lever[1],
        "sign_behind_fraction": b_k if np.isfinite(b_k) else None,
        "sign_behind_fraction_flipped": b_t if np.isfinite(b_t) else None,
        # advisory only: "forward" comes from the humerus X while hanging, which humeral rotation turns
        "sign_shoulder_agrees": bool(shoulder_ok),
        "sign_consistent": bool(margin >= MIN_SIGN_MARGIN and (not tied_ends or len(agree) > len(disagree))),
    }
    return combos[k], info


def auto_calibration(
    recording: Recording,
    q_world_from_upper: ArrayLike | None = None,
    q_world_from_forearm: ArrayLike | None = None,
    *,
    side: str = "right",
    height_m: float = DEFAULT_HEIGHT_M,
    flexion_pronation_rad: float = 0.0,
    axes: Elbow2DofAxes | None = None,
    gyr_norms: tuple[ArrayLike, ArrayLike] | None = None,
) -> Calibration:
    """Calibrate from the recording itself (the default when the user gives no calibration file).

    ``q_world_from_upper`` / ``q_world_from_forearm`` (N, 4) must share one heading (e.g. the forearm
    heading-corrected by :func:`armtrack.kinematics.elbow2dof.correct_heading_elbow_offline`, as
    ``armtrack process`` does): the axes are then read off the relative motion directly, and they are
    the axes that the correction made consistent. The cost is bounded: the axis fit and the sign tests
    run on at most :data:`AUTO_MAX_SAMPLES` samples (the most excited ones, spread over the recording;
    a uniform subsample for the sign tests and the heading), so it does not grow with N.

    1. Axes: flexion axis in the upper band frame = humerus ``Z``; pronation axis in the forearm band
       frame = forearm ``Y``; the upper band's long axis (x) gives the humerus ``Y`` (orthogonalised to
       ``Z``). When ``axes`` (those of the heading correction that produced the orientations, in the
       *unmirrored* sensor frames, signs arbitrary) are given and identified (``axes.excited``), they
       are used: their global twist + heading search resolves the trade-off between the upper band's
       twist and the relative heading that a fit on the already-corrected data cannot see. Otherwise
       the axes are fitted to the relative motion (:func:`_fit_elbow_axes_consistent`).
       ``quality["axes_source"]`` says which.
    2. Signs (:func:`_choose_signs`): elbow flexion mostly in the physiological range, segments mostly
       pointing down, arm raised in front; any band twist, either way round.
    3. The forearm band's twist about ``Y`` only shifts the pronation zero, which no motion reveals
       (the forearm is one rigid body about its long axis): the prior twist is kept (the default
       mounting, sensor z lateral at pronation 0, or its flipped twin). Use a T-pose or
       :func:`calibrate_functional` to set it.
    4. Fallback: when the motion does not identify the flexion axis (information below
       :data:`MIN_FLEXION_INFORMATION_RAD_S`), the fit is poor, or the sign cues disagree, the default
       mounting is kept (x direction per band from gravity) and ``quality["message"]`` says why;
       ``quality["flexion_excited"]`` is then false.
    5. Reference heading (needs ``q_world_from_upper``): the mean horizontal direction of the humerus'
       anterior axis X over samples with the humerus hanging still (within :data:`HANGING_MAX_RAD` of
       vertical, upper gyro below :data:`STATIC_GYR_MAX_RAD_S`; all samples if there are fewer than
       10). Limits: a 6D heading drifts, so the reference is right on average only.

    Without orientations the gyro-only hinge fit (:func:`hinge_axes_from_gyro`) refines the upper
    band's twist when the motion looks like a hinge (a subsample as well).
    ``flexion_pronation_rad`` applies to that gyro-only path (see :func:`calibrate_functional`).
    ``gyr_norms``: the upper and forearm rates' norms per sample (:func:`row_norm` of each gyroscope,
    ``(N,)``; a mirrored arm's are the same) when the caller has them (computed here otherwise).
    """
    _check_side(side)
    for name in ("upper", "forearm"):
        if name not in recording.sensors:
            raise ValueError(
                f"auto calibration needs both sensors; the recording has {recording.sensor_names}"
            )
    n = len(recording)
    su, sf = recording.sensors["upper"], recording.sensors["forearm"]
    uni = _uniform_subsample(n)
    acc_u, acc_f = _side_v(su.acc_m_s2[uni], side), _side_v(sf.acc_m_s2[uni], side)
    gyr_u_all = _side_v(su.gyr_rad_s, side, axial=True)
    gyr_f_all = _side_v(sf.gyr_rad_s, side, axial=True)
    assert acc_u is not None and acc_f is not None and gyr_u_all is not None and gyr_f_all is not None
    quality: dict[str, Any] = {}
    qwu = qwf = None
    if q_world_from_upper is not None and q_world_from_forearm is not None:
        qwu = _side_q(np.asarray(q_world_from_upper, float), side)
        qwf = _side_q(np.asarray(q_world_from_forearm, float), side)
        assert qwu is not None and qwf is not None
        for name, q in (("q_world_from_upper", qwu), ("q_world_from_forearm", qwf)):
            if q.shape != (n, 4):
                raise ValueError(f"{name} must have shape ({n}, 4), got {q.shape}")
    # band direction per band (x distal or proximal) from gravity: the fallback and the gyro-only path
    mounts = []
    for name, acc, gyr in (("upper", acc_u, gyr_u_all[uni]), ("forearm", acc_f, gyr_f_all[uni])):
        m = _static_mask(acc, gyr)
        sel = acc[m] if m.sum() >= 10 else acc
        x_mean = float(np.nanmean(sel[:, 0])) if len(sel) else -1.0
        quality[f"x_proximal_{name}"] = bool(x_mean > 0)
        mounts.append(_prior_mounting(x_mean > 0))
    q_hu, q_ff = mounts
    if qwu is not None and qwf is not None:
        acc_u_all = _side_v(su.acc_m_s2, side)
        assert acc_u_all is not None
        rate = None
        if gyr_norms is not None:
            norm_u, norm_f = (np.asarray(g, dtype=float) for g in gyr_norms)
            if norm_u.shape != (n,) or norm_f.shape != (n,):
                raise ValueError(f"gyr_norms must have shape ({n},) each, got {norm_u.shape}, {norm_f.shape}")
            rate = norm_u + norm_f
        found = _auto_from_orientations(
            qwu, qwf, acc_u_all, gyr_u_all, gyr_f_all, quality, axes, side, rate=rate
        )
        if found is not None:
            q_hu, q_ff = found
    else:
        q_hu = _auto_gyro_only(
            gyr_u_all, gyr_f_all, acc_u, acc_f, uni, q_hu, q_ff, flexion_pronation_rad, quality
        )
    quality["twist_upper_deg"] = math.degrees(mounting_twist(q_hu))
    quality["twist_forearm_deg"] = math.degrees(mounting_twist(q_ff))
    quality["pronation_zero"] = "prior: default forearm band twist (motion cannot reveal it)"
    return _finish_auto(qwu, uni, side, height_m, q_hu, q_ff, gyr_u_all[uni], quality)


def _auto_from_orientations(
    qwu: FloatArray,
    qwf: FloatArray,
    acc_u: FloatArray,
    gyr_u: FloatArray,
    gyr_f: FloatArray,
    quality: dict[str, Any],
    axes: Elbow2DofAxes | None = None,
    side: str = "right",
    *,
    rate: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray] | None:
    """Steps 1-2 and 4 of :func:`auto_calibration` (mirrored, heading-consistent inputs) or None.

    ``axes``: the heading corrector's axes in the unmirrored sensor frames (mirrored here for ``side``);
    used instead of the fit when ``axes.excited``. ``rate``: ``row_norm(gyr_u) + row_norm(gyr_f)``
    when the caller has it.
    """
    if rate is None:
        rate = row_norm(gyr_u) + row_norm(gyr_f)  # NaN rows are never picked
    idx = _excitation_subsample(rate)
    idx = idx[np.isfinite(qwu[idx]).all(axis=1) & np.isfinite(qwf[idx]).all(axis=1)]
    uni = _uniform_subsample(len(qwu), SIGN_MAX_SAMPLES)
    uni = uni[np.isfinite(qwu[uni]).all(axis=1) & np.isfinite(qwf[uni]).all(axis=1)]
    quality["fit_samples"] = len(idx)
    if len(idx) < MIN_FIT_SAMPLES or len(uni) < MIN_FIT_SAMPLES:
        quality["flexion_excited"] = False
        quality["message"] = (
            f"elbow barely moved ({len(idx)} moving samples, need {MIN_FIT_SAMPLES}):"
            " default mounting assumed"
        )
        return None
    q_uf = qmult(qconj(qwu[idx]), qwf[idx])
    w_rel = qrotate(q_uf, gyr_f[idx]) - gyr_u[idx]
    j1, j2, diag = _fit_elbow_axes_consistent(q_uf, w_rel)
    quality.update(diag)
    given = _given_axes(axes, side)
    if given is not None:
        j1, j2 = given
        quality["axes_source"] = "heading corrector (global twist + heading search)"
    else:
        quality["axes_source"] = "relative-motion fit" + (
            f" (corrector's axes not identified: {axes.message})" if axes is not None else ""
        )
    if diag["pronation_information_rad_s"] < MIN_FLEXION_INFORMATION_RAD_S:
        j2 = X_AXIS.copy()  # pronation not exercised: the forearm band's x is its long axis (prior)
        quality["pronation_axis"] = "prior (forearm band x): the motion did not exercise pronation"
    if given is not None:  # the fit quality of the axes actually used
        r = np.einsum("ij,j->i", np.cross(qrotate(q_uf, j2), w_rel), j1)
        diag["residual_rms_rad_s"] = float(np.sqrt(np.mean(r * r)))
        quality["residual_rms_rad_s"] = diag["residual_rms_rad_s"]
    fit_quality = 1.0 - diag["residual_rms_rad_s"] / max(diag["relative_rate_rms_rad_s"], 1e-9)
    quality["elbow_fit_quality"] = fit_quality
    lever = _lever_arm_cue(acc_u[idx], gyr_u[idx], qwu[idx])
    signs, info = _choose_signs(j1, j2, qwu[uni], qwf[uni], lever)
    quality.update(info)
    problems = []
    if given is None and diag["flexion_information_rad_s"] < MIN_FLEXION_INFORMATION_RAD_S:
        problems.append(
            f"the motion did not identify the flexion axis (information "
            f"{diag['flexion_information_rad_s']:.3f} < {MIN_FLEXION_INFORMATION_RAD_S} rad/s:"
            " bend the elbow)"
        )
    if fit_quality < MIN_ELBOW_FIT_QUALITY:
        problems.append(f"poor 2-DoF elbow fit (quality {fit_quality:.2f} < {MIN_ELBOW_FIT_QUALITY})")
    if not info["sign_consistent"]:
        problems.append("the axis-sign cues (elbow range, gravity, lever arm, carrying angle) disagree")
    q_hu, q_ff = _mountings_from_axes(j1, j2, *signs)
    _, carrying, _ = elbow_angles_from_quat_mean(q_hu, q_ff, qwu[uni], qwf[uni])
    quality["carrying_deg"] = math.degrees(carrying)
    if abs(carrying) > MAX_CARRYING_RAD:
        problems.append(f"implausible carrying angle {math.degrees(carrying):.0f} deg")
    if problems:
        quality["flexion_excited"] = False
        quality["message"] = "; ".join(problems) + ": default mounting assumed"
        return None
    quality["flexion_excited"] = True
    quality["x_proximal_upper"] = bool(signs[0] < 0)
    quality["x_proximal_forearm"] = bool(signs[2] < 0)
    quality["message"] = "mountings from the elbow's flexion and pronation axes"
    return q_hu, q_ff


def _given_axes(axes: Elbow2DofAxes | None, side: str) -> tuple[FloatArray, FloatArray] | None:
    """The corrector's ``(flexion_upper, pronation_forearm)`` as unit vectors in the (mirrored for a left
    arm) sensor frames, the pronation axis along the band's +x, or None when absent, not identified or
    not finite. Their signs are decided later by :func:`_choose_signs`."""
    if axes is None or not axes.excited:
        return None
    j1 = np.asarray(axes.flexion_upper, float)
    j2 = np.asarray(axes.pronation_forearm, float)
    if j1.shape != (3,) or j2.shape != (3,):
        raise ValueError(
            "axes.flexion_upper and axes.pronation_forearm must be 3-vectors,"
            f" got shapes {j1.shape} and {j2.shape}"
        )
    if not (np.all(np.isfinite(j1)) and np.all(np.isfinite(j2))):
        return None
    j1 = _unit(_side_v(j1, side), "axes.flexion_upper")
    j2 = _unit(_side_v(j2, side), "axes.pronation_forearm")
    return j1, (j2 if float(j2 @ X_AXIS) >= 0 else -j2)


def elbow_angles_from_quat_mean(
    q_hu: FloatArray, q_ff: FloatArray, qwu: FloatArray, qwf: FloatArray
) -> tuple[float, float, float]:
    """Median ISB elbow angles ``(flexion, carrying, pronation)`` (rad) for given mountings."""
    from armtrack.core.anatomy import elbow_angles_from_quat

    q_hf = qmult(qmult(q_hu, qmult(qconj(qwu), qwf)), qconj(q_ff))
    f, c, p = elbow_angles_from_quat(q_hf)
    return float(np.median(f)), float(np.median(c)), float(np.median(p))


def _auto_gyro_only(
    gyr_u_all: FloatArray,
    gyr_f_all: FloatArray,
    acc_u: FloatArray,
    acc_f: FloatArray,
    uni: NDArray[np.int_],
    q_hu: FloatArray,
    q_ff: FloatArray,
    flexion_pronation_rad: float,
    quality: dict[str, Any],
) -> FloatArray:
    """Upper band mounting from the gyro-only hinge fit (no orientations), or ``q_hu`` unchanged."""
    gyr_u, gyr_f = gyr_u_all[uni], gyr_f_all[uni]
    ok = np.all(np.isfinite(gyr_u), axis=1) & np.all(np.isfinite(gyr_f), axis=1)
    excitation = (
        float(np.sqrt(np.mean((np.linalg.norm(gyr_f[ok], axis=1) - np.linalg.norm(gyr_u[ok], axis=1)) ** 2)))
        if ok.any()
        else 0.0
    )
    quality["flexion_excitation_rad_s"] = excitation
    quality["flexion_excited"] = bool(excitation >= FLEXION_EXCITATION_MIN_RAD_S)
    if not quality["flexion_excited"]:
        quality["message"] = "elbow barely moved: default mounting assumed"
        return q_hu
    base = Calibration(q_hu, q_ff, method="auto")
    try:
        cal = calibrate_functional(
            flexion={"gyr_upper": gyr_u, "gyr_forearm": gyr_f, "acc_upper": acc_u, "acc_forearm": acc_f},
            base=base,
            side="right",  # data already mirrored: run as a right arm
            flexion_pronation_rad=flexion_pronation_rad,
        )
    except ValueError as exc:
        quality["flexion_excited"] = False
        quality["message"] = f"flexion axis not estimated: {exc}; default mounting assumed"
        return q_hu
    quality.update({k: v for k, v in cal.quality.items() if k.startswith("flexion")})
    if cal.quality.get("flexion_hinge_quality", 0.0) < MIN_HINGE_QUALITY:
        quality["flexion_excited"] = False
        quality["message"] = (
            "elbow motion does not fit a hinge (pronation during flexion, or too little upper-arm "
            "motion): default mounting assumed"
        )
        return q_hu
    quality["message"] = "upper band twist from the gyro-only hinge fit (no orientations given)"
    return cal.q_humerus_from_upper_sensor


def _finish_auto(
    qwu: FloatArray | None,
    uni: NDArray[np.int_],
    side: str,
    height_m: float,
    q_hu: FloatArray,
    q_ff: FloatArray,
    gyr_u: FloatArray,
    quality: dict[str, Any],
) -> Calibration:
    """Step 5 of :func:`auto_calibration` (reference heading, on the uniform subsample ``uni``; ``qwu``
    already mirrored, ``gyr_u`` the upper gyro at ``uni``) and the result."""
    lengths = segment_lengths(height_m)
    heading = 0.0
    quality["heading_source"] = "none (0)"
    if qwu is not None:
        q_wh = qmult(qwu[uni], qconj(q_hu))
        y_w = qrotate(q_wh, Y_AXIS)
        x_w = qrotate(q_wh, X_AXIS)
        hang = (
            (y_w[:, 2] > math.cos(HANGING_MAX_RAD))
            & np.all(np.isfinite(x_w), axis=1)
            & (row_norm(gyr_u) < STATIC_GYR_MAX_RAD_S)
        )
        sel = x_w[hang] if hang.sum() >= 10 else x_w[np.all(np.isfinite(x_w), axis=1)]
        if len(sel):
            h = math.atan2(float(np.sum(sel[:, 1])), float(np.sum(sel[:, 0])))
            heading = h if side == "right" else -h
            quality["heading_source"] = (
                "humerus X while hanging still" if hang.sum() >= 10 else "humerus X, all samples"
            )
    return Calibration(q_hu, q_ff, heading, lengths.upper_arm_m, lengths.forearm_m, side, "auto", quality)


# ---------------------------------------------------------------------------------------- file I/O
def calibration_to_dict(cal: Calibration) -> dict[str, Any]:
    """The JSON-able form (``{"version": 1, ...}``, quaternions as ``[w, x, y, z]`` lists)."""
    return {
        "version": CALIBRATION_VERSION,
        "side": cal.side,
        "method": cal.method,
        "q_humerus_from_upper_sensor_wxyz": [round(float(v), 9) for v in cal.q_humerus_from_upper_sensor],
        "q_forearm_from_forearm_sensor_wxyz": [round(float(v), 9) for v in cal.q_forearm_from_forearm_sensor],
        "heading_ref_deg": round(math.degrees(cal.heading_ref_rad), 6),
        "upper_arm_length_m": cal.upper_arm_length_m,
        "forearm_length_m": cal.forearm_length_m,
        "quality": _jsonable(cal.quality),
    }


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, float, np.integer, np.floating)):
        f = float(v)
        return f if np.isfinite(f) else None
    return str(v)


def save_calibration(cal: Calibration, path: str | Path) -> None:
    """Write ``cal`` as a small human-readable JSON file (see :func:`calibration_to_dict`)."""
    Path(path).write_text(json.dumps(calibration_to_dict(cal), indent=2) + "\n", encoding="utf-8")


def calibration_from_dict(d: Any, source: str = "<dict>") -> Calibration:
    """Parse the JSON form; errors name ``source`` and the key expected."""
    if not isinstance(d, dict):
        raise ValueError(f'{source}: expected a JSON object with "version": {CALIBRATION_VERSION}')
    if d.get("version") != CALIBRATION_VERSION:
        raise ValueError(f"{source}: key 'version' must be {CALIBRATION_VERSION}, got {d.get('version')!r}")

    def need(key: str) -> Any:
        if key not in d:
            raise ValueError(f"{source}: missing key {key!r}")
        return d[key]

    def quat(key: str) -> FloatArray:
        v = need(key)
        try:
            q = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            q = np.zeros(0)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 0.5:
            raise ValueError(
                f"{source}: key {key!r} must be a quaternion [w, x, y, z] of 4 numbers, got {v!r}"
            )
        return q

    def num(key: str) -> float:
        v = need(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{source}: key {key!r} must be a number, got {v!r}")
        return float(v)

    side = need("side")
    if side not in SIDES:
        raise ValueError(f"{source}: key 'side' must be one of {SIDES}, got {side!r}")
    quality = d.get("quality", {})
    if not isinstance(quality, dict):
        raise ValueError(f"{source}: key 'quality' must be an object, got {quality!r}")
    try:
        return Calibration(
            q_humerus_from_upper_sensor=quat("q_humerus_from_upper_sensor_wxyz"),
            q_forearm_from_forearm_sensor=quat("q_forearm_from_forearm_sensor_wxyz"),
            heading_ref_rad=math.radians(num("heading_ref_deg")),
            upper_arm_length_m=num("upper_arm_length_m"),
            forearm_length_m=num("forearm_length_m"),
            side=side,
            method=str(d.get("method", "file")),
            quality=quality,
        )
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from exc


def load_calibration(path: str | Path) -> Calibration:
    """Read a calibration JSON written by :func:`save_calibration`; errors name the file and key."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"{path}: cannot read calibration file ({exc.strerror})") from exc
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(
            f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
        ) from exc
    return calibration_from_dict(d, str(path))


__all__ = [
    "CALIBRATION_VERSION",
    "Calibration",
    "align_axis",
    "auto_calibration",
    "axis_in_sensor",
    "calibrate_functional",
    "calibrate_static",
    "calibrate_two_poses",
    "calibration_from_dict",
    "calibration_to_dict",
    "hinge_axes_from_gyro",
    "load_calibration",
    "mirror_quat",
    "mirror_vectors",
    "mounting_twist",
    "quat_segment_from_axes",
    "resolve_flexion_signs",
    "save_calibration",
]
