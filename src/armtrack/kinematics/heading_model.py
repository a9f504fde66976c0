"""The elbow's kinematic constraints as functions of the relative heading offset, and the noise model.

Shared by the offline smoother and the online filter of :mod:`armtrack.kinematics.heading`.

Conventions: ``delta`` (rad) is the heading (rotation about world z) that, applied in the world frame
to the forearm sensor's orientation, makes it consistent with the upper arm's:
``q_world_from_forearm_corr = heading_quat(delta) * q_world_from_forearm``.

* 1 DoF (hinge): ``a_u = q_world_from_upper j_u`` and ``a_f = q_world_from_forearm j_f`` are one
  physical axis, so ``Rz(delta) a_f = a_u``. Only the horizontal parts depend on ``delta``; the residual
  is the 2-vector ``R(delta) h_f - h_u`` (``h`` = horizontal part). It is informative in proportion to
  ``|h_f|``: a vertical axis says nothing about heading (Laidig, Müller, Seel 2017).
* 2 DoF (flexion in the upper frame ``j1``, pronation in the forearm frame ``j2``): the world axes
  keep a constant angle, ``a1 . Rz(delta) a2 = c`` (Laidig, Lehmann, Bégin, Seel, EMBC 2019). Scalar
  residual; informative when ``d/d delta`` is large, i.e. when both axes are far from vertical and
  from the same vertical plane.

Noise model (physically motivated, the same for every recording):

* :data:`AXIS_NOISE_RAD` — how far the world axes may disagree at one instant (soft-tissue motion of
  a band, axis-estimate error, inclination error of the 6D filters): 3 deg.
* :data:`CORRELATION_TIME_S` — those errors are correlated over about a movement's duration; each
  sample's variance is inflated by ``CORRELATION_TIME_S / dt`` so a second of data counts once.
* :data:`ANGLE_RW_RAD_SQRT_S`, :data:`RATE_RW_RAD_S_SQRT_S` — the relative heading drifts as the
  integral of the two 6D filters' residual gyro-bias error about the vertical (a slowly varying rate:
  random walk of 0.05 deg/s per sqrt(s)), plus a small random walk for the filters' heading jumps
  during fast motion (0.3 deg per sqrt(s)).
* :data:`HUBER_K` — residuals beyond 2.5 sigma are down-weighted linearly (Huber): rests on a soft
  mount, impacts and wrong axes do not pull the estimate.
* Rests (:func:`rest_mask`: both gyroscopes below :data:`REST_RATE_RAD_S` for at least
  :data:`REST_MIN_S`, VQF's own rest-detection defaults): a 6D filter at rest estimates its gyro bias
  (VQF: converged to ``biasSigmaRest`` = 0.03 deg/s), so the relative heading does not keep drifting
  at the rate it had during motion. :func:`smoothness_prior` adds, over each rest, a prior on the
  mean drift rate of standard deviation :data:`REST_RATE_STD_RAD_S` (the two filters' residual bias);
  without it the smoother extrapolated the pre-rest rate through the rest.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from armtrack.core.arrays import row_norm, true_runs

FloatArray = NDArray[np.float64]

AXIS_NOISE_RAD = np.deg2rad(3.0)
CORRELATION_TIME_S = 1.0
ANGLE_RW_RAD_SQRT_S = np.deg2rad(0.3)
RATE_RW_RAD_S_SQRT_S = np.deg2rad(0.05)
HUBER_K = 2.5
#: How far the joint centre's specific force seen from the two sensors may disagree (m/s^2): accelerometer
#: noise and the differenced angular acceleration (0.2-0.3 m/s^2 rms magnitude residual on rigid mounts)
#: plus ~1 deg of 6D inclination error times g (0.17 m/s^2).
JOINT_ACC_NOISE_M_S2 = 0.5
#: Prior standard deviation of the initial drift rate (rad/s): 6D VQF's residual heading drift.
INITIAL_RATE_STD_RAD_S = np.deg2rad(0.5)


#: Rest detection (VQF's defaults ``restThGyr`` = 2 deg/s, ``restMinT`` = 1.5 s), both sensors.
REST_RATE_RAD_S = np.deg2rad(2.0)
REST_MIN_S = 1.5
#: Drift-rate standard deviation of the relative heading during a rest (rad/s): each 6D filter's
#: converged rest bias uncertainty (VQF ``biasSigmaRest``, 0.03 deg/s), two filters.
REST_RATE_STD_RAD_S = float(np.deg2rad(0.03) * np.sqrt(2.0))
#: Width (s) of the window that spreads the angle random walk over the rate's in the smoother prior.
PRIOR_WINDOW_S = 5.0


def rest_mask(t: FloatArray, gyr_u: FloatArray, gyr_f: FloatArray) -> NDArray[np.bool_]:
    """Samples (N,) inside a rest: both rates below :data:`REST_RATE_RAD_S` for >= :data:`REST_MIN_S`."""
    still = (row_norm(gyr_u) < REST_RATE_RAD_S) & (row_norm(gyr_f) < REST_RATE_RAD_S)
    out = np.zeros(len(t), dtype=bool)
    if not still.any():
        return out
    for a, b in true_runs(still):
        if t[b - 1] - t[a] >= REST_MIN_S:
            out[a:b] = True
    return out


class StartClock:
    """When an online filter started correcting, in seconds since its first sample (both filters).

    :meth:`tick` at the top of each update (with that sample's ``dt``), :meth:`mark` at its end with
    the filter's ``initialized``; :attr:`started_at_s` stays None until the first marked start.
    """

    def __init__(self) -> None:
        self.elapsed_s: float | None = None  # None before the first sample
        self.started_at_s: float | None = None
        self.samples = 0  # samples ticked so far

    def tick(self, dt: float) -> None:
        self.elapsed_s = 0.0 if self.elapsed_s is None else self.elapsed_s + dt
        self.samples += 1

    def mark(self, initialized: bool) -> None:
        if initialized and self.started_at_s is None:
            self.started_at_s = self.elapsed_s


def refit_due_s(schedule_s: tuple[float, ...], repeat_s: float, k: int) -> float:
    """Seconds of motion at which an online filter's ``k``-th re-fit (from 0) is due: its start-up
    ``schedule_s``, then every ``repeat_s`` after the schedule's last."""
    n = len(schedule_s)
    return schedule_s[k] if k < n else schedule_s[-1] + repeat_s * (k + 1 - n)


#: A re-fit that moves an axis (in its band's frame) this far from where it had settled says the band
#: moved on the limb (slid round it, or was taken off and put back): 10 deg, beyond the re-fits' own
#: scatter on natural motion (at most 3 deg between successive fits in simulated 400 s sessions) and
#: the 6 deg the online filters ask of two fits to agree before first use.
AXES_MOVED_RAD = float(np.deg2rad(10.0))


def axis_angle_signless(a: FloatArray, b: FloatArray) -> float:
    """Angle (rad) between two axis directions, sign-blind (an axis has no sign to the constraint)."""
    c = abs(float(a @ b)) / (float(np.linalg.norm(a)) * float(np.linalg.norm(b)))
    return float(np.arccos(min(1.0, c)))


#: Re-fits that move the axes within this many seconds of a reported move belong to the same move (a
#: fit on a window follows a slide over several re-fits, as the window fills with the new mounting).
AXES_MOVE_MERGE_S = 60.0


class AxesMoveWatch:
    """Tells when an online filter's re-fitted joint axes moved away from where they had settled.

    :meth:`observe` with each accepted re-fit (time s since the first sample, the axis in the upper
    band's frame, the axis in the forearm band's frame): the first sets the reference; a later one
    further than :data:`AXES_MOVED_RAD` from it (either axis) is recorded in :attr:`moves` as
    ``(time_s, angle_deg)`` and becomes the new reference. Further moves within
    :data:`AXES_MOVE_MERGE_S` of a recorded one extend it (its angle then counts from the axes before
    it), so one slide is one entry. The filters follow the move by themselves; a segment calibration
    made before it no longer holds.
    """

    def __init__(self) -> None:
        self._ref: tuple[FloatArray, FloatArray] | None = None
        self._before: tuple[FloatArray, FloatArray] | None = None  # the axes before the latest move
        self._last_s = -np.inf
        self.moves: list[tuple[float, float]] = []

    def observe(self, time_s: float, axis_upper: FloatArray, axis_forearm: FloatArray) -> float | None:
        """Record a re-fit; returns the (possibly extended) move (deg) when it counts as one, else None."""
        u, f = np.asarray(axis_upper, float), np.asarray(axis_forearm, float)
        if self._ref is None:
            self._ref = (u, f)
            return None
        if max(axis_angle_signless(self._ref[0], u), axis_angle_signless(self._ref[1], f)) <= AXES_MOVED_RAD:
            return None
        extend = self._before is not None and time_s - self._last_s <= AXES_MOVE_MERGE_S
        if not extend:
            self._before = self._ref
        assert self._before is not None
        ang = max(axis_angle_signless(self._before[0], u), axis_angle_signless(self._before[1], f))
        entry = (self.moves[-1][0] if extend else float(time_s), float(np.rad2deg(ang)))
        if extend:
            self.moves[-1] = entry
        else:
            self.moves.append(entry)
        self._ref = (u, f)
        self._last_s = float(time_s)
        return entry[1]


class RestTracker:
    """Causal twin of :func:`rest_mask` for the online filters: :meth:`update` per sample.

    ``at_rest`` once both rates have stayed below :data:`REST_RATE_RAD_S` for :data:`REST_MIN_S`.
    """

    def __init__(self) -> None:
        self.still_s = 0.0
        self.at_rest = False

    def update(self, gyr_u: FloatArray, gyr_f: FloatArray, dt_s: float) -> int:
        """Advance by one sample (rad/s, s); returns +1 when a rest starts, -1 when it ends, else 0."""
        gu, gf = gyr_u, gyr_f
        th2 = REST_RATE_RAD_S * REST_RATE_RAD_S
        still = (
            gu[0] * gu[0] + gu[1] * gu[1] + gu[2] * gu[2] < th2
            and gf[0] * gf[0] + gf[1] * gf[1] + gf[2] * gf[2] < th2
        )
        self.still_s = self.still_s + dt_s if still else 0.0
        was = self.at_rest
        self.at_rest = self.still_s >= REST_MIN_S
        return int(self.at_rest) - int(was)


def rest_transition(
    P: tuple[float, float, float], rate: float, event: int
) -> tuple[tuple[float, float, float], float]:
    """The online filters' ``[delta, rate]`` covariance ``(P00, P01, P11)`` and rate at a rest's start
    (``event`` +1) or end (-1), as in :func:`smoothness_prior`: at a rest's start the rate becomes the
    rest rate, ``N(0, REST_RATE_STD_RAD_S^2)``, independent of the rate before; at its end it is free
    again (:data:`INITIAL_RATE_STD_RAD_S`). During the rest :func:`predict_drift` adds no noise.
    """
    p00, _, p11 = P
    if event > 0:
        return (p00, 0.0, REST_RATE_STD_RAD_S**2), 0.0
    if event < 0:
        return (p00, 0.0, max(p11, INITIAL_RATE_STD_RAD_S**2)), rate
    return P, rate


def predict_drift(P: tuple[float, float, float], dt_s: float, at_rest: bool) -> tuple[float, float, float]:
    """Covariance ``(P00, P01, P11)`` of ``[delta, rate]`` after ``dt_s`` of ``delta += rate dt``, with
    the angle and rate random walks (:data:`ANGLE_RW_RAD_SQRT_S`, :data:`RATE_RW_RAD_S_SQRT_S`); none
    at rest."""
    p00, p01, p11 = P
    q1 = 0.0 if at_rest else ANGLE_RW_RAD_SQRT_S**2
    q2 = 0.0 if at_rest else RATE_RW_RAD_S_SQRT_S**2
    dt = dt_s
    return (
        p00 + 2 * dt * p01 + dt * dt * p11 + q1 * dt + q2 * dt**3 / 3,
        p01 + dt * p11 + q2 * dt * dt / 2,
        p11 + q2 * dt,
    )


def smoothness_prior(
    t: FloatArray, knot_s: float, n_knots: int, rest: NDArray[np.bool_] | None
) -> FloatArray:
    """Prior of the knot values ``delta_k`` (knots every ``knot_s`` from ``t[0]``) as a banded matrix.

    Upper form ``(3, K)`` as :func:`banded_sym_times` / ``scipy.linalg.solveh_banded`` use it.
    Integrated random walk of the drift rate (second differences, :data:`RATE_RW_RAD_S_SQRT_S`; the
    angle random walk spread over a :data:`PRIOR_WINDOW_S` window). For every rest (``rest`` (N,)
    from :func:`rest_mask`; the knot intervals wholly inside it): a prior on its mean drift rate,
    ``N(0, REST_RATE_STD_RAD_S^2)`` (first differences, each weighted ``1 / n`` of the rest's ``n``
    intervals, so a constant rate through the rest costs ``(rate / std)^2`` once), and no rate
    continuity across the rest's two ends: a 6D filter re-estimates its gyro bias when a rest starts,
    so its drift rate changes there at once, not as a random walk.
    """
    K = n_knots
    q_eff = RATE_RW_RAD_S_SQRT_S**2 + 3 * ANGLE_RW_RAD_SQRT_S**2 / PRIOR_WINDOW_S**2
    w2 = np.full(max(K - 2, 0), 1.0 / (q_eff * knot_s**3))  # second difference i: knots i, i+1, i+2
    runs: list[tuple[int, int]] = []
    if rest is not None and np.any(rest) and K >= 2:
        # knot interval i = [t0 + i knot_s, t0 + (i + 1) knot_s): at rest when all its samples are
        k = np.minimum(((t - t[0]) / knot_s).astype(int), K - 2)
        n_in = np.bincount(k, minlength=K - 1)
        n_rest = np.bincount(k, weights=rest.astype(float), minlength=K - 1)
        at_rest = (n_in > 0) & (n_rest == n_in)
        runs = true_runs(at_rest)
        for a, b in runs:  # rest intervals [a, b); rate changes freely at knots a and b
            for centre in (a, b):
                if 1 <= centre <= K - 2:
                    w2[centre - 1] = 0.0
    P = np.zeros((3, K))
    if K >= 3:
        P[2, : K - 2] += w2
        P[2, 1 : K - 1] += 4.0 * w2
        P[2, 2:] += w2
        P[1, 1 : K - 1] += -2.0 * w2
        P[1, 2:] += -2.0 * w2
        P[0, 2:] += w2
    for a, b in runs:
        w1 = 1.0 / (REST_RATE_STD_RAD_S**2 * knot_s**2 * (b - a))
        P[2, a:b] += w1
        P[2, a + 1 : b + 1] += w1
        P[1, a + 1 : b + 1] += -w1
    return P


def measurement_variance(dt_s: float) -> float:
    """Per-sample variance of a constraint residual (dimensionless, unit axes), see module docstring."""
    return float(AXIS_NOISE_RAD**2 * max(CORRELATION_TIME_S / dt_s, 1.0))


def rotate_heading(v: FloatArray, delta: FloatArray | float) -> FloatArray:
    """Rotate world vectors ``v`` (..., 3) about z by ``delta`` (broadcast)."""
    c, s = np.cos(delta), np.sin(delta)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1], v[..., 2]], axis=-1)


def residual_1dof(a_u: FloatArray, a_f: FloatArray, delta: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Hinge residual ``R(delta) h_f - h_u`` (N, 2) and its derivative by ``delta`` (N, 2)."""
    c, s = np.cos(delta), np.sin(delta)
    rx = c * a_f[:, 0] - s * a_f[:, 1]
    ry = s * a_f[:, 0] + c * a_f[:, 1]
    r = np.stack([rx - a_u[:, 0], ry - a_u[:, 1]], axis=1)
    d = np.stack([-ry, rx], axis=1)
    return r, d


def residual_2dof(
    a1: FloatArray, a2: FloatArray, delta: FloatArray, c_axes: float
) -> tuple[FloatArray, FloatArray]:
    """2-DoF residual ``a1 . Rz(delta) a2 - c`` (N, 1) and its derivative by ``delta`` (N, 1)."""
    c, s = np.cos(delta), np.sin(delta)
    vx = c * a2[:, 0] - s * a2[:, 1]
    vy = s * a2[:, 0] + c * a2[:, 1]
    r = a1[:, 0] * vx + a1[:, 1] * vy + a1[:, 2] * a2[:, 2] - c_axes
    d = -a1[:, 0] * vy + a1[:, 1] * vx
    return r[:, None], d[:, None]


def huber_weights(r: FloatArray, sigma: float) -> FloatArray:
    """IRLS weights (N,) of vector residuals ``r`` (N, m) with scale ``sigma`` (Huber, :data:`HUBER_K`)."""
    u = np.linalg.norm(r, axis=1) / sigma
    return np.where(u <= HUBER_K, 1.0, HUBER_K / np.maximum(u, 1e-12))


def wrap(a: FloatArray | float) -> FloatArray:
    """Wrap angle(s) to ``(-pi, pi]``."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2 * np.pi)


def heading_gap_rad(a_rad: float, b_rad: float) -> float:
    """How far apart two headings are (rad, in ``[0, pi]``); more than ``pi / 2`` puts ``a`` nearer
    ``b``'s mirror half a turn away than ``b`` (the online filters' running-side rules)."""
    return abs(float(wrap(a_rad - b_rad)))


def banded_sym_times(P: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``A @ x`` for the symmetric pentadiagonal ``A`` stored in upper form ``P`` (3, K), the layout of
    ``scipy.linalg.solveh_banded``: ``P[2]`` the diagonal, ``P[1, 1:]`` and ``P[0, 2:]`` the first and
    second super-diagonals."""
    y = P[2] * x
    y[1:] += P[1, 1:] * x[:-1]
    y[:-1] += P[1, 1:] * x[1:]
    y[2:] += P[0, 2:] * x[:-2]
    y[:-2] += P[0, 2:] * x[2:]
    return y
