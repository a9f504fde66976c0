"""The online correction: :class:`OnlineElbowHeadingCorrector`, a causal streaming stage.

An extended Kalman filter on ``[delta, rate]`` with the residuals in plain floats per sample
(:func:`_sample_coefficients`, :func:`_rot`); its axes and a fresh heading come from re-fits
(:func:`armtrack.kinematics.elbow2dof.fit._fit`) on a buffer of the last :data:`ONLINE_WINDOW_S` of
samples, on the schedule :data:`ONLINE_SCHEDULE_S` and then every :data:`ONLINE_REPEAT_S` of motion,
each re-fit checked against its mirror twin (:mod:`armtrack.kinematics.elbow2dof.mirror`). Method:
:mod:`armtrack.kinematics.elbow2dof`.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.typing import ArrayLike

from armtrack.core.arrays import median_step
from armtrack.core.quat import turn_heading
from armtrack.kinematics import elbow2dof_model as em
from armtrack.kinematics import heading_model as hm
from armtrack.kinematics.elbow2dof.fit import FIT_RATE_HZ, MOVING_RATE_RAD_S, WINDOW_S, _fit
from armtrack.kinematics.elbow2dof.mirror import _flexion_prior, _mirror, _twin_costs_causal
from armtrack.kinematics.elbow2dof.result import _BAND_X, Elbow2DofAxes, FloatArray, _unit
from armtrack.kinematics.elbow_range import LeastFlexionHeading
from armtrack.kinematics.online_stage import OnlineStage, check_sample

_NO_ACC = np.full(6, np.nan)
#: Online, an undecided re-fit keeps the running side when it lands at least this much nearer to the
#: running heading or to its half-turn (rad; from 90 deg). Nearer to 90 deg both are as far, the
#: running heading is no evidence (early re-fits with wrong axes leave it 80-90 deg off), and the
#: smaller-flexion tie-break decides where it can.
RUNNING_SIDE_CLEAR_RAD = float(np.deg2rad(30.0))

ONLINE_SCHEDULE_S = (1.5, 3.0, 6.0, 12.0, 24.0, 48.0, 96.0)
#: Online, a re-fit whose window does not identify the axes keeps the ones in use unless their
#: unexplained relative rate (``1 - quality``) is, squared, more than this times the re-fit's: the
#: variance ratio by which :mod:`joint_model` prefers one joint model to another.
KEEP_UNEXPLAINED_RATIO = 2.0
#: After the schedule, seconds of motion between re-fits (one costs ~20 ms on the window).
ONLINE_REPEAT_S = 15.0
#: Seconds of the most recent samples (at :data:`FIT_RATE_HZ`) a re-fit sees: a minute of natural
#: motion identifies both axes (the schedule's first fits use less), and a band that slid is
#: followed within about half of it.
ONLINE_WINDOW_S = 60.0


def _rot(q: list[float], v: list[float]) -> tuple[float, float, float]:
    """``q v q*`` for one unit quaternion ``[w, x, y, z]`` and 3-vector (plain floats, per-sample path)."""
    w, x, y, z = q
    vx, vy, vz = v
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + y * tz - z * ty,
        vy + w * ty + z * tx - x * tz,
        vz + w * tz + x * ty - y * tx,
    )


def _sample_coefficients(q_u, q_f, g_u, g_f, j1, j2, c_axes, j_twist=None):
    """One sample's ``[[A, B, C] of r_g, [A, B, C] of r_o]``, ``[sigma_g, sigma_o]`` and, with
    ``j_twist = x_band x j1``, the ``[A, B, C]`` of the orientation residual's twist sensitivity
    (``a_twist . Rz(delta) q``; None without ``j_twist``).

    Plain-float twin of :func:`elbow2dof_model.coefficients` / :func:`elbow2dof_model.sigmas` /
    :func:`elbow2dof_model.twist_sensitivity` for the online filter (tested equal).
    """
    a1 = _rot(q_u, j1)
    q = _rot(q_f, j2)
    wu = _rot(q_u, g_u)
    p = _rot(q_f, g_f)
    m = (q[1] * p[2] - q[2] * p[1], q[2] * p[0] - q[0] * p[2], q[0] * p[1] - q[1] * p[0])
    n = (a1[1] * wu[2] - a1[2] * wu[1], a1[2] * wu[0] - a1[0] * wu[2], a1[0] * wu[1] - a1[1] * wu[0])
    coef = (
        (
            a1[0] * m[0] + a1[1] * m[1] + n[0] * q[0] + n[1] * q[1],
            a1[1] * m[0] - a1[0] * m[1] + n[1] * q[0] - n[0] * q[1],
            a1[2] * m[2] + n[2] * q[2],
        ),
        (a1[0] * q[0] + a1[1] * q[1], a1[1] * q[0] - a1[0] * q[1], a1[2] * q[2] - c_axes),
    )
    rate = math.sqrt(g_u[0] ** 2 + g_u[1] ** 2 + g_u[2] ** 2) + math.sqrt(
        g_f[0] ** 2 + g_f[1] ** 2 + g_f[2] ** 2
    )
    twist = None
    if j_twist is not None:
        a = _rot(q_u, j_twist)
        twist = (a[0] * q[0] + a[1] * q[1], a[1] * q[0] - a[0] * q[1], a[2] * q[2])
    return coef, (em.GYRO_NOISE_RAD_S + em.AXIS_NOISE_RAD * rate, em.ORIENT_NOISE), twist


class OnlineElbowHeadingCorrector(OnlineStage):
    """Causal 2-DoF heading correction, a streaming stage (see the package docstring).

    ``update(q_u, q_f, gyr_u, gyr_f, acc_u, acc_f, dt_s)`` takes one sample of both sensors
    (``q_world_from_*`` (4,), rad/s, m/s^2; ``acc_*`` resolve each re-fit's mirror twin,
    :meth:`_resolve_twin`, and may be None) and returns the corrected
    ``q_world_from_forearm`` (4,); :meth:`process` does the same for ``(N, ·)`` arrays and returns
    ``(N, 4)``. :attr:`delta_rad` is the current heading offset, :attr:`axes` the current axes
    (None until the first estimate), :attr:`initialized` whether the correction has started,
    :attr:`fit_residual` how well the latest re-fit explains the motion it was fitted on
    (:func:`armtrack.kinematics.elbow2dof_model.normalised_residual` with its smoothed heading: ~1 or
    less where the 2-DoF model holds; nan before the first re-fit or without motion).
    """

    def __init__(self, dt_s: float, axes: Elbow2DofAxes | None = None) -> None:
        if not dt_s > 0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        self.dt_s = float(dt_s)
        self._given_axes = axes
        self.reset()

    @property
    def started_at_s(self) -> float | None:
        """Time (s since the first sample) at which the correction started; None while it has not."""
        return self._clock.started_at_s

    def reset(self) -> None:
        """Forget all state (axes given to the constructor are kept)."""
        self.axes: Elbow2DofAxes | None = self._given_axes
        self.initialized = False
        self.fit_residual = float("nan")
        self._clock = hm.StartClock()
        self.delta_rad = 0.0
        self._rate = 0.0
        self._P = (0.0, 0.0, 0.0)  # covariance of [delta, rate]: (var, cov, var)
        self._t = 0.0
        self._stride = max(1, round(1.0 / (FIT_RATE_HZ * self.dt_s)))
        self._count = 0
        self._buf: deque[tuple[float, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]] = deque(
            maxlen=max(10, round(ONLINE_WINDOW_S / (self._stride * self.dt_s)))
        )
        self._moving_s = 0.0
        self._next = 0
        self._rest = hm.RestTracker()
        self._next_s = ONLINE_SCHEDULE_S[0]
        self._axes_id: Elbow2DofAxes | None = None
        self._j1: list[float] = []
        self._j2: list[float] = []
        self._j_twist: list[float] | None = None
        self._twist_std = 0.0
        self._axes_watch = hm.AxesMoveWatch()
        self._start = LeastFlexionHeading()

    @property
    def start_heading_rad(self) -> float:
        """The heading applied before the correction starts (rad): the one that bends the elbow least
        over the samples so far (:class:`armtrack.kinematics.elbow_range.LeastFlexionHeading`), held
        from the first fit on."""
        return self._start.heading_rad

    @property
    def refits(self) -> int:
        """How many re-fits have run (each sets :attr:`axes` and :attr:`fit_residual`)."""
        return self._next

    @property
    def axes_moves(self) -> list[tuple[float, float]]:
        """Re-fits that moved the axes (a band moved on the limb): ``(s since the first sample, deg)``."""
        return self._axes_watch.moves

    # -- axes and a fresh heading from the (decimated, capped) history
    def _collect(self, q_u, q_f, gyr_u, gyr_f, acc_u, acc_f, dt) -> None:
        self._t += dt
        if max(math.sqrt(gyr_u @ gyr_u), math.sqrt(gyr_f @ gyr_f)) > MOVING_RATE_RAD_S:
            self._moving_s += dt
        if self._count % self._stride == 0:
            acc = _NO_ACC if acc_u is None or acc_f is None else np.concatenate([acc_u, acc_f]).astype(float)
            self._buf.append((self._t, q_u.copy(), q_f.copy(), gyr_u.copy(), gyr_f.copy(), acc))
        self._count += 1
        if self._moving_s < self._next_s or len(self._buf) < 10:
            return
        self._next += 1
        self._next_s = hm.refit_due_s(ONLINE_SCHEDULE_S, ONLINE_REPEAT_S, self._next)
        t = np.array([b[0] for b in self._buf])
        cols = [np.array([b[k] for b in self._buf]) for k in range(1, 5)]
        dt_fit = median_step(t)
        axes, delta, _, _ = _fit(t, *cols, dt_fit, self._given_axes)
        if self._given_axes is None and self.axes is not None and self.axes.excited and not axes.excited:
            # this window did not identify the axes (a long rest, no forearm rotation): keep ours,
            # unless they leave far more of its relative rate unexplained than its own fit does
            kept = _fit(t, *cols, dt_fit, self.axes)
            if (1.0 - kept[0].quality) ** 2 <= KEEP_UNEXPLAINED_RATIO * (1.0 - axes.quality) ** 2:
                axes, delta = kept[0], kept[1]
        acc = np.array([b[5] for b in self._buf])
        if np.isfinite(acc).all():
            delta, axes = self._resolve_twin(t, cols, acc, delta, axes)
        self.axes = axes  # given axes: the fit's copy (the mirror twin's carrying cosine, if it won)
        self.fit_residual = em.normalised_residual(
            cols[0],
            turn_heading(cols[1], delta),
            cols[2],
            cols[3],
            axes.flexion_upper,
            axes.pronation_forearm,
        )
        if self._given_axes is None and axes.excited and self._next >= len(ONLINE_SCHEDULE_S):
            # settled: watch for a band move
            self._axes_watch.observe(self._clock.elapsed_s or 0.0, axes.flexion_upper, axes.pronation_forearm)
        tail = t >= t[-1] - WINDOW_S
        rate = float(np.polyfit(t[tail] - t[-1], delta[tail], 1)[0]) if tail.sum() > 2 else 0.0
        # the buffer ends at this sample: continue from the smoothed heading and its slope
        d_end = float(delta[-1])
        self.delta_rad = d_end + 2 * np.pi * round((self.delta_rad - d_end) / (2 * np.pi))
        self._rate = rate
        self._P = (float(np.deg2rad(2.0)) ** 2, 0.0, hm.INITIAL_RATE_STD_RAD_S**2 / 4)
        self.initialized = True

    def _resolve_twin(self, t, cols, acc, delta, axes):
        """A re-fit or its mirror twin (:mod:`armtrack.kinematics.elbow_twin`), decided causally by the
        joint-centre test on the buffer (:func:`_twin_costs_causal`). Where the test does not decide,
        the side the running filter is on is kept: a re-fit that lands half a turn from the running
        heading has only the search's weak heading prior for that side, while the running heading
        carries the earlier re-fits' decisions and the filter's tracking since. Before the first
        correction (no running heading) an undecided re-fit takes the side that bends the elbow less
        (:func:`_flexion_prior`), and so does one that lands within
        :data:`RUNNING_SIDE_CLEAR_RAD` of 90 deg from the running heading (no evidence either way),
        where that tie-break decides."""
        costs = _twin_costs_causal(t, *cols, acc, delta, axes)
        if costs.twin_wins or costs.keep_wins:
            twin = costs.twin_wins
        elif not self.initialized:
            twin = _flexion_prior(cols[0], cols[1], delta, axes) < 0
        else:
            gap = hm.heading_gap_rad(float(delta[-1]), self.delta_rad)
            clear = abs(gap - 0.5 * np.pi) >= RUNNING_SIDE_CLEAR_RAD
            prior = 0 if clear else _flexion_prior(cols[0], cols[1], delta, axes)
            twin = prior < 0 if prior else gap > 0.5 * np.pi
        return _mirror(delta, axes) if twin else (delta, axes)

    def update(
        self,
        q_world_from_upper: ArrayLike,
        q_world_from_forearm: ArrayLike,
        gyr_upper: ArrayLike,
        gyr_forearm: ArrayLike,
        acc_upper: ArrayLike | None = None,
        acc_forearm: ArrayLike | None = None,
        dt_s: float | None = None,
    ) -> FloatArray:
        """One sample in, corrected ``q_world_from_forearm`` (4,) out."""
        dt = self.dt_s if dt_s is None else float(dt_s)
        q_u = np.asarray(q_world_from_upper, dtype=float)
        q_f = np.asarray(q_world_from_forearm, dtype=float)
        g_u = np.asarray(gyr_upper, dtype=float)
        g_f = np.asarray(gyr_forearm, dtype=float)
        was = self.initialized
        check_sample(self._clock.samples, q_u, q_f, g_u, g_f, acc_upper, acc_forearm, dt)
        self._clock.tick(dt)
        event = self._rest.update(g_u, g_f, dt)
        if event and was:
            self._P, self._rate = hm.rest_transition(self._P, self._rate, event)
        if was:
            self._step(q_u, q_f, g_u, g_f, dt)
        else:
            self._start.update(q_u, q_f)
            self.delta_rad = self._start.heading_rad
        self._collect(q_u, q_f, g_u, g_f, acc_upper, acc_forearm, dt)
        self._clock.mark(self.initialized)
        h = 0.5 * self.delta_rad
        c, s = math.cos(h), math.sin(h)
        w, x, y, z = q_f.tolist()
        return np.array([c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w])

    def _step(self, q_u, q_f, g_u, g_f, dt) -> None:
        assert self.axes is not None
        if self._axes_id is not self.axes:
            self._j1 = _unit(self.axes.flexion_upper).tolist()
            self._j2 = _unit(self.axes.pronation_forearm).tolist()
            self._axes_id = self.axes
            self._twist_std = self.axes.twist_std_rad
            self._j_twist = np.cross(_BAND_X, self._j1).tolist() if self._twist_std > 0 else None
        self.delta_rad += self._rate * dt
        p00, p01, p11 = hm.predict_drift(self._P, dt, self._rest.at_rest)
        ax = self.axes
        coef, sig, twist = _sample_coefficients(
            q_u.tolist(),
            q_f.tolist(),
            g_u.tolist(),
            g_f.tolist(),
            self._j1,
            self._j2,
            ax.carrying_cos,
            self._j_twist,
        )
        inflation = max(hm.CORRELATION_TIME_S / dt, 1.0)
        c, s = math.cos(self.delta_rad), math.sin(self.delta_rad)
        if twist is not None:  # the axes' flexion twist is uncertain (package docstring)
            d = twist[0] * c + twist[1] * s + twist[2]
            sig = (sig[0], math.sqrt(sig[1] ** 2 + (d * self._twist_std) ** 2))
        for k in range(2):
            ck = coef[k]
            r = ck[0] * c + ck[1] * s + ck[2]
            hs = -ck[0] * s + ck[1] * c
            var = sig[k] * sig[k] * inflation
            u = abs(r) / math.sqrt(hs * hs * p00 + var)
            if u > hm.HUBER_K:
                var *= u / hm.HUBER_K
            S = hs * hs * p00 + var
            k0, k1 = p00 * hs / S, p01 * hs / S
            self.delta_rad -= k0 * r
            self._rate -= k1 * r
            p00, p01, p11 = p00 - k0 * hs * p00, p01 - k0 * hs * p01, p11 - k1 * hs * p01
            c, s = math.cos(self.delta_rad), math.sin(self.delta_rad)
        self._P = (p00, p01, p11)
