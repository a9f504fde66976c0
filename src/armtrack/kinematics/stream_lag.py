"""How late one sensor's stream is against the other's, from the joint centre's acceleration.

Two bands on two radio links are stamped on the host's clock, each up to its own link's latency;
what is left between the two streams is a lag of a few to tens of milliseconds. A relative
orientation read across a lag is wrong by what the forearm turned in it (measured on DIODEM with the
forearm 20 ms late: armtrack offline 0.62 / 0.45 / 0.70 -> 1.81 / 2.02 / 2.26 deg, docs/accuracy.md).

Convention: ``lag_s`` is how late the **forearm** sensor's stream is against the upper arm's on the
recording's clock: its row stamped ``t`` holds what it measured at ``t - lag_s`` (negative: the upper
arm's stream is the late one). Aligned, the forearm is read at ``t + lag_s``
(:func:`shifted_rows`, :func:`shifted_quats`).

The joint centre is one point of both segments, so its specific force has one magnitude seen from
both sensors, ``|a_u + Gamma_u(r_u)| = |a_f + Gamma_f(r_f)|`` (:mod:`armtrack.kinematics.joint_centre`,
orientation- and heading-free, any joint with a fixed centre). Read across a lag, the two sides are
of different instants and the fit's residual grows. :func:`estimate_forearm_lag` finds the shift of
the forearm's stream that minimises the fit's mean squared residual:

* both streams are resampled once onto a regular grid and shifted by a phase ramp on their spectra
  (an all-pass delay). A linear interpolation at a fractional shift averages neighbouring samples,
  which lowers their white noise and so makes fractional shifts fit better for no other reason
  (measured on a slow simulated motion with a Myo's noise and the streams in step: -9 ms at 50 Hz,
  -4.5 at 100 Hz; with the spectral shift -0.4 to -0.9);
* with the lag, each gyroscope's delay against its own accelerometer is searched too, within one
  sample period (a nuisance parameter: a rate reported as the mean over the sample interval, as the
  simulator's is, or a different low-pass delay for the two; the lag searched at no such delay was
  4-9 ms off on the simulator), on a grid of whole-sample lags by half-sample delays, then refined
  together (Nelder-Mead);
* the same is done, at that delay, on each of :data:`BLOCKS` consecutive parts of the recording.

The fit uses the rows where both segments turn (each gyroscope over the joint-centre fit's own
:data:`armtrack.kinematics.joint_centre.MIN_RATE_RAD_S`): a lag shows in the joint centre's force only
where both sides change. With one still, as an arm hanging while the forearm curls, a physical delay
between the two segments' motions fits instead (simulated ``planar_still`` and ``curl_nopron``, the
streams in step: minima 38-54 ms off, every part agreeing, before this rule).

The lag is applied (``applied``) only where both of these hold:

* the parts agree (``determined``): at least :data:`AGREEING_BLOCKS` of the :data:`BLOCKS` have their
  minimum within :data:`MIN_LAG_S` of the whole recording's (a majority, so one part with little
  motion does not decide). Where the model does not hold (the two-IMU arm recording data5, a band on
  the skin, fit residual 2.9 m/s^2) the parts' minima scatter over tens of ms;
* it is at least :data:`MIN_LAG_S`: a sensor on soft tissue follows its segment late, by the tissue's
  own dynamics, which the joint-centre model does not have; with no lag, DIODEM's foam pairs read
  -2.3 to 0.1 ms (its rigid ones 0.0-1.1), and a lag that small costs little.

Measured (docs/accuracy.md "Round 22"): DIODEM's six pairs as recorded 0.1 / 1.1 / 0.0 ms rigid,
-0.9 / -2.3 / 0.1 foam with the search run (the first check now skips it on five, foam s3-s4 5.9 ms),
none applied; with the forearm 20 ms late 20.0 / 19.8 / 20.2 and 20.9 / - / 20.3 applied (foam
s3-s4's parts do not agree on its busiest 60 s); OpenAXES circle-100 and circle-150 read 20.4 and
12.5 ms (applied; 40.4 and 32.2 with the forearm 20 ms later), circle-250 within a sample;
simulated Myo arms at 50 Hz (``random``, ``reach_forward``, ``drinking``; two seeds) with the
forearm 20 / -15 / 35 ms late:
within 1.7 ms but for one of 18 (4.1 ms off), in step within 0.8 ms; the sim review's 300 cases,
streams in step: none applied.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize

from armtrack.core.arrays import check_series
from armtrack.core.quat import slerp_series
from armtrack.kinematics.joint_centre import MIN_RATE_RAD_S, estimate_joint_centre

FloatArray = NDArray[np.float64]

#: Largest lag searched (s), either way: a Bluetooth LE link's latency is a few connection intervals
#: (7.5-30 ms each), and a band the host re-stamps late by more has lost samples, which ``t`` shows.
MAX_LAG_S = 0.1
#: Smallest lag applied (s): above what a soft mount puts on the estimate with no lag (module
#: docstring); also how close the parts' estimates must come to the whole recording's.
MIN_LAG_S = 0.010
#: Consecutive parts of the recording each estimated apart, for the agreement test.
BLOCKS = 4
#: Rows each part needs at least (the joint-centre fit's own minimum).
MIN_PART_ROWS = 50
#: Parts whose minimum must lie within :data:`MIN_LAG_S` of the whole recording's for the lag to apply.
AGREEING_BLOCKS = 3
#: Seconds of a recording the offline estimate looks at, at most: the span in which both segments
#: turned longest (a bounded cost: one search is 100-300 joint-centre fits).
MAX_SPAN_S = 60.0
#: Rows of the first check (the fit as stamped against a sample either way), which skips the search
#: where the streams are in step.
QUICK_ROWS = 1000
#: Rows (evenly spread) each joint-centre fit of the search uses at most: half the fit's own cap,
#: as a search makes 100-300 fits.
FIT_ROWS = 3000


@dataclass(frozen=True)
class ForearmLag:
    """Result of :func:`estimate_forearm_lag` (module docstring for the convention).

    ``lag_s`` the lag to apply: the estimate where ``applied``, else 0. ``determined`` whether the data
    determine the estimate (the parts agree: then a lag under :data:`MIN_LAG_S` is known to be small).
    ``estimate_s`` the whole recording's estimate (NaN where there is none: too little rotation, or a
    minimum at the search's edge); ``block_estimates_s`` each part's (NaN likewise);
    ``standard_error_s`` of the parts' mean (their spread, for information); ``residual_m_s2`` /
    ``residual_at_zero_m_s2`` the joint-centre fit's rms residual at the estimate and as stamped;
    ``message`` says what was found and done; ``gyro_delay_s`` how much later than its accelerometer
    each gyroscope is read in the fit (the search's nuisance parameter, within one sample period:
    module docstring).
    """

    lag_s: float
    estimate_s: float
    block_estimates_s: tuple[float, ...]
    standard_error_s: float
    residual_m_s2: float
    residual_at_zero_m_s2: float
    applied: bool
    determined: bool
    message: str
    gyro_delay_s: float = 0.0


def rows_at(t_s: ArrayLike, x: ArrayLike, at_s: ArrayLike) -> FloatArray:
    """``x`` (N, k) sampled at ``t_s`` (N,), read at the times ``at_s`` (linear; held at the ends)."""
    t = np.asarray(t_s, dtype=float)
    a = np.asarray(x, dtype=float)
    at = np.asarray(at_s, dtype=float)
    return np.column_stack([np.interp(at, t, a[:, k]) for k in range(a.shape[1])])


def shifted_rows(t_s: ArrayLike, x: ArrayLike, shift_s: ArrayLike) -> FloatArray:
    """``x`` (N, k) sampled at ``t_s``, each row read ``shift_s`` later (s; one shift, or one per row,
    as a causal run's :meth:`LagSchedule.lag_at`; linear, held at the ends)."""
    t = np.asarray(t_s, dtype=float)
    return rows_at(t, x, t + np.asarray(shift_s, dtype=float))


def shifted_quats(t_s: ArrayLike, q: ArrayLike, shift_s: ArrayLike) -> FloatArray:
    """Quaternions ``q`` (N, 4) at ``t_s``, each read ``shift_s`` later (s; one shift, or one per row;
    slerp, held at the ends)."""
    t = np.asarray(t_s, dtype=float)
    return slerp_series(t, q, t + np.asarray(shift_s, dtype=float))


class _Streams:
    """Both sensors' signals on a regular grid, any of them readable a fraction of a sample later.

    Resampled once onto ``t0 + k dt`` (linear, as both streams alike), each signal is shifted by a
    phase ramp on its spectrum: an all-pass delay that keeps white noise's variance. A linear
    interpolation at a fractional shift would average neighbouring samples and so lower the noise,
    making fractional shifts fit better for no reason but the noise (a slow simulated motion with a
    Myo's noise: -9 ms at 50 Hz, -4.5 at 100 Hz, with the streams in step)."""

    def __init__(self, t, a_u, w_u, a_f, w_f, dt: float) -> None:
        self.dt = dt
        self.t = t[0] + np.arange(int(np.floor((t[-1] - t[0]) / dt)) + 1) * dt
        self.n = len(self.t)
        self.a_u = rows_at(t, a_u, self.t)
        self._spec = {
            name: np.fft.rfft(rows_at(t, x, self.t), axis=0)
            for name, x in (("w_u", w_u), ("a_f", a_f), ("w_f", w_f))
        }
        self._freq = np.fft.rfftfreq(self.n)

    def read(self, name: str, shift: float) -> FloatArray:
        """Signal ``name`` read ``shift`` samples later."""
        ramp = np.exp(2j * np.pi * self._freq * shift)
        if self.n % 2 == 0:
            ramp[-1] = np.cos(np.pi * shift)  # the Nyquist bin of a real signal stays real
        return np.fft.irfft(self._spec[name] * ramp[:, None], n=self.n, axis=0)

    def residual2(self, lag: float, gyro: float, rows) -> float:
        """The joint-centre fit's mean squared residual ((m/s^2)^2) on ``rows`` with the forearm's
        stream read ``lag`` samples later and each gyroscope ``gyro`` samples later than its
        accelerometer."""
        jc = estimate_joint_centre(
            self.a_u,
            self.read("w_u", gyro),
            self.read("a_f", lag),
            self.read("w_f", lag + gyro),
            self.dt,
            candidates=rows,
            t_s=self.t,
        )
        return float(jc.residual_rms_m_s2) ** 2


def _refine(f, centre: float, step: float, half: int) -> tuple[float, float]:
    """``(x, f(x))``: the least of ``f`` over ``centre +- half steps``, moved to the vertex of the
    parabola through it and its neighbours where they bracket it."""
    xs = centre + np.arange(-half, half + 1) * step
    fs = np.array([f(x) for x in xs])
    if not np.isfinite(fs).any():
        return float("nan"), float("nan")
    j = int(np.nanargmin(fs))
    x = float(xs[j])
    if 0 < j < len(xs) - 1:
        a, b, c = fs[j - 1], fs[j], fs[j + 1]
        den = a - 2 * b + c
        if den > 0:
            x += 0.5 * (a - c) / den * step
    return x, float(fs[j])


def _lag_search(st: _Streams, gyro: float, rows, n_max: int) -> float:
    """The forearm's lag (samples) on ``rows`` at gyroscope delay ``gyro``: whole samples over
    +-``n_max``, then quarter samples about the least (:func:`_refine`); NaN where the least whole
    sample is at the range's edge, or no fit."""
    coarse = np.array([st.residual2(k, gyro, rows) for k in range(-n_max, n_max + 1)])
    if not np.isfinite(coarse).any():
        return float("nan")
    k = int(np.nanargmin(coarse))
    if k in (0, len(coarse) - 1):
        return float("nan")
    return _refine(lambda x: st.residual2(x, gyro, rows), float(k - n_max), 0.25, 4)[0]


def _search(st: _Streams, rows, n_max: int) -> tuple[float, float]:
    """``(lag, gyroscope delay)`` in samples on ``rows``: a grid of whole-sample lags by half-sample
    delays within +-1 sample, then both refined together (Nelder-Mead from the grid's least: they are
    correlated, and a lag searched at no delay is biased by the delay). NaN lag where undetermined."""
    gyros = np.arange(-2, 3) * 0.5
    grid = np.array([[st.residual2(k, g, rows) for k in range(-n_max, n_max + 1)] for g in gyros])
    if not np.isfinite(grid).any():
        return float("nan"), 0.0
    i, k = np.unravel_index(int(np.nanargmin(grid)), grid.shape)
    if k in (0, grid.shape[1] - 1):
        return float("nan"), 0.0
    # the two are correlated (a valley across the grid): refined together, from the grid's least
    start = np.array([k - n_max, gyros[i]], dtype=float)
    best = minimize(
        lambda x: st.residual2(x[0], float(np.clip(x[1], -1.0, 1.0)), rows),
        start,
        method="Nelder-Mead",
        options={
            "initial_simplex": start + np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 0.25]]),
            "xatol": 0.02,
            "fatol": 0.0,
            "maxfev": 80,
        },
    )
    lag, gyro = float(best.x[0]), float(np.clip(best.x[1], -1.0, 1.0))
    if abs(lag - start[0]) > 1.5:  # wandered off the grid's least: keep the grid's
        lag, gyro = float(start[0]), float(start[1])
    return lag, gyro


def _both_turn(w_u: FloatArray, w_f: FloatArray) -> NDArray[np.bool_]:
    """Rows where both gyroscopes read over :data:`armtrack.kinematics.joint_centre.MIN_RATE_RAD_S`."""
    return (np.linalg.norm(w_u, axis=1) > MIN_RATE_RAD_S) & (np.linalg.norm(w_f, axis=1) > MIN_RATE_RAD_S)


def _busiest_span(t: FloatArray, w_u: FloatArray, w_f: FloatArray) -> slice:
    """The rows of the :data:`MAX_SPAN_S` of ``t`` in which both gyroscopes read over
    :data:`armtrack.kinematics.joint_centre.MIN_RATE_RAD_S` the longest (the first such, on ties)."""
    count = np.concatenate([[0], np.cumsum(_both_turn(w_u, w_f))])
    ends = np.searchsorted(t, t + MAX_SPAN_S, side="right")
    starts = np.flatnonzero(ends < len(t))
    if len(starts) == 0:
        return slice(0, len(t))
    i = int(starts[np.argmax(count[ends[starts]] - count[starts])])
    return slice(i, int(ends[i]))


def estimate_forearm_lag(
    t_s: ArrayLike,
    acc_upper_m_s2: ArrayLike,
    gyr_upper_rad_s: ArrayLike,
    acc_forearm_m_s2: ArrayLike,
    gyr_forearm_rad_s: ArrayLike,
    gyro_delay_s: float | None = None,
) -> ForearmLag:
    """How late the forearm's stream is against the upper arm's (module docstring), and whether the
    data determine it well enough to apply. ``gyro_delay_s``: each gyroscope's delay against its
    accelerometer where known (then only the lag is searched), else found with the lag."""
    t = np.asarray(t_s, dtype=float)
    n = len(t)
    a_u = check_series("acc_upper_m_s2", acc_upper_m_s2, n)
    w_u = check_series("gyr_upper_rad_s", gyr_upper_rad_s, n)
    a_f = check_series("acc_forearm_m_s2", acc_forearm_m_s2, n)
    w_f = check_series("gyr_forearm_rad_s", gyr_forearm_rad_s, n)
    nan = float("nan")
    if n < 3 or not np.all(np.diff(t) > 0):
        return ForearmLag(
            0.0, nan, (), nan, nan, nan, False, False, "stream lag: too few samples to estimate"
        )
    dt = float(np.median(np.diff(t)))
    if t[-1] - t[0] > MAX_SPAN_S:
        # a bounded cost: the MAX_SPAN_S in which both segments turned longest
        sl = _busiest_span(t, w_u, w_f)
        t, a_u, w_u, a_f, w_f = t[sl], a_u[sl], w_u[sl], a_f[sl], w_f[sl]
    st = _Streams(t, a_u, w_u, a_f, w_f, dt)
    n_max = max(1, int(MAX_LAG_S / dt))
    # grid rows a second (and the search's range) from the ends, where the spectral shift wraps round,
    # and off any gap of the recording (interpolated across, not measured)
    margin = n_max + 2 + int(np.ceil(1.0 / dt))
    k = np.arange(st.n)
    inner = (k >= margin) & (k < st.n - margin)
    for g in np.flatnonzero(np.diff(t) > 1.5 * dt):
        inner &= (st.t < t[g] - (n_max + 2) * dt) | (st.t > t[g + 1] + (n_max + 2) * dt)
    # a lag shows in the joint centre's force only where both segments turn: the rows where both
    # gyroscopes read over the joint-centre fit's own threshold (with one still, as an arm hanging
    # while the forearm curls, a physical delay between the two segments' motions fits instead)
    inner &= _both_turn(rows_at(t, w_u, st.t), rows_at(t, w_f, st.t))
    rows = np.flatnonzero(inner)
    if len(rows) > FIT_ROWS:
        rows = rows[np.linspace(0, len(rows) - 1, FIT_ROWS).astype(int)]
    if len(rows) < BLOCKS * MIN_PART_ROWS:
        msg = (
            f"stream lag: not determined: both segments turned (over {MIN_RATE_RAD_S:g} rad/s) for"
            f" {int(inner.sum()) * dt:.1f} s only, {BLOCKS * MIN_PART_ROWS * dt:.0f} s needed; the streams"
            " are paired as stamped"
        )
        return ForearmLag(0.0, nan, (), nan, nan, nan, False, False, msg)
    quick = rows[np.linspace(0, len(rows) - 1, min(len(rows), QUICK_ROWS)).astype(int)]
    gyros = (0.0, 0.5) if gyro_delay_s is None else (gyro_delay_s / dt,)
    z = np.array([[st.residual2(k, g, quick) for k in (-1, 0, 1)] for g in gyros])
    r2 = z[int(np.argmin(z[:, 1]))]
    if np.isfinite(z).all() and np.all(z[:, 1] < np.minimum(z[:, 0], z[:, 2])):
        # a sample either way fits worse than as stamped, with each gyroscope read as stamped and half
        # a sample later (a rate averaged over its interval): the search is skipped
        msg = (
            "stream lag: the streams are within a sample of each other (the joint centre's fit is"
            " best as stamped, a sample either way fits worse); paired as stamped"
        )
        return ForearmLag(0.0, 0.0, (), nan, nan, float(np.sqrt(r2[1])), False, True, msg)
    if gyro_delay_s is None:
        lag_k, gyro_k = _search(st, rows, n_max)
    else:
        gyro_k = float(gyro_delay_s) / dt
        lag_k = _lag_search(st, gyro_k, rows, n_max)
    gyro = gyro_k * dt
    lag = lag_k * dt
    zero = float(np.sqrt(st.residual2(0.0, gyro_k, rows)))
    blocks = tuple(_lag_search(st, gyro_k, part, n_max) * dt for part in np.array_split(rows, BLOCKS))
    parts = " / ".join("-" if not np.isfinite(b) else f"{b * 1e3:.1f}" for b in blocks)
    if not np.isfinite(lag):
        msg = (
            "stream lag: not determined (too little rotation, or no minimum of the joint centre's fit within"
            f" +-{MAX_LAG_S * 1e3:.0f} ms); the streams are paired as stamped"
        )
        return ForearmLag(0.0, lag, blocks, nan, nan, zero, False, False, msg, gyro)
    res = float(np.sqrt(st.residual2(lag_k, gyro_k, rows)))
    det = np.array([b for b in blocks if np.isfinite(b)])
    se = float(np.std(det, ddof=1) / np.sqrt(len(det))) if len(det) >= 2 else nan
    agree = int(np.sum(np.abs(det - lag) <= MIN_LAG_S)) >= AGREEING_BLOCKS
    found = (
        f"stream lag: the forearm's stream reads {abs(lag) * 1e3:.1f} ms"
        f" {'late' if lag > 0 else 'early'} against the upper arm's (the joint centre's acceleration;"
        f" the recording's {BLOCKS} parts: {parts} ms)"
    )
    out = {"estimate_s": lag, "block_estimates_s": blocks, "standard_error_s": se, "residual_m_s2": res}
    out |= {"residual_at_zero_m_s2": zero, "gyro_delay_s": gyro, "determined": agree}
    if not agree:
        msg = f"{found}: the parts do not agree on it, so the streams are paired as stamped"
        return ForearmLag(lag_s=0.0, applied=False, message=msg, **out)
    if abs(lag) < MIN_LAG_S:
        msg = f"{found}: under {MIN_LAG_S * 1e3:.0f} ms, not told from a soft mount's; paired as stamped"
        return ForearmLag(lag_s=0.0, applied=False, message=msg, **out)
    msg = (
        f"{found}: the forearm's samples are read {abs(lag) * 1e3:.1f} ms {'later' if lag > 0 else 'earlier'}"
        f" for the arm (fit residual {zero:.2f} -> {res:.2f} m/s^2)"
    )
    return ForearmLag(lag_s=lag, applied=True, message=msg, **out)


#: ``--online``: seconds of recording before the first causal estimate of the lag; the later ones
#: come at twice the time of the one before (10, 20, 40, 80, 160 s) until they are
#: :data:`ONLINE_MAX_SPACING_S` apart (280, 400, 520 s, ...: :func:`online_due_s`), each on the last
#: :data:`ONLINE_WINDOW_S` (up to 1-3 s of one core each where a lag is found, a first check of 6
#: fits where the streams are in step; 33 in an hour). 10 s gives
#: each of the 4 parts 2.5 s, a few movements; the rows before are paired as stamped (round 23: from
#: 20 s, DIODEM rigid with the forearm 20 ms late online 1.48 / 1.24 / 1.61 deg, from 10 s 1.31 /
#: 0.62 / 1.23; from 5 s, parts of about one movement, foam s2-s3 in step had -21.5 ms applied).
ONLINE_FIRST_S = 10.0
ONLINE_WINDOW_S = MAX_SPAN_S
#: The longest spacing (s) of the causal estimates: two windows, so that a lag that changes
#: mid-session (a band's link reconnected) is followed within at most 3 minutes; with the spacing
#: doubling on (before round 23) an hour-long session's last estimates were 21 and 43 minutes apart.
ONLINE_MAX_SPACING_S = 2.0 * ONLINE_WINDOW_S


def online_due_s(k: int) -> float:
    """Seconds after the first sample at which a causal run makes its ``k``-th lag estimate (from 0):
    :data:`ONLINE_FIRST_S`, then each spacing twice the one before up to :data:`ONLINE_MAX_SPACING_S`."""
    due = ONLINE_FIRST_S
    for _ in range(k):
        due += min(due, ONLINE_MAX_SPACING_S)
    return due


@dataclass(frozen=True)
class LagSchedule:
    """A causal run's lags: ``rows[j]`` the first row from which ``lags_s[j]`` applies (the lag in use
    before the first is 0); ``estimates`` every causal estimate with the row it was made at."""

    rows: tuple[int, ...]
    lags_s: tuple[float, ...]
    estimates: tuple[tuple[int, ForearmLag], ...]

    def lag_at(self, n: int) -> FloatArray:
        """The lag in use (s) at each of ``n`` rows."""
        out = np.zeros(n)
        for r, lag in zip(self.rows, self.lags_s, strict=True):
            out[r:] = lag
        return out


def causal_lag_schedule(
    t_s: ArrayLike,
    acc_upper_m_s2: ArrayLike,
    gyr_upper_rad_s: ArrayLike,
    acc_forearm_m_s2: ArrayLike,
    gyr_forearm_rad_s: ArrayLike,
) -> LagSchedule:
    """The lags a causal run uses: estimated (:func:`estimate_forearm_lag`, on the streams as stamped)
    at :func:`online_due_s` after the first sample, each on the last :data:`ONLINE_WINDOW_S` up to that
    row, and applied from the next row on: the latest applied estimate, or 0 again where the data
    determine a lag under :data:`MIN_LAG_S`."""
    t = np.asarray(t_s, dtype=float)
    arrays = [
        np.asarray(a, dtype=float)
        for a in (acc_upper_m_s2, gyr_upper_rad_s, acc_forearm_m_s2, gyr_forearm_rad_s)
    ]
    rows: list[int] = []
    lags: list[float] = []
    estimates: list[tuple[int, ForearmLag]] = []
    if len(t) == 0:
        return LagSchedule((), (), ())
    current = 0.0
    n_est = 0
    while (due := t[0] + online_due_s(n_est)) <= t[-1]:
        n_est += 1
        k = int(np.searchsorted(t, due, side="right"))  # rows < k are stamped up to ``due``
        lo = int(np.searchsorted(t, t[k - 1] - ONLINE_WINDOW_S))
        est = estimate_forearm_lag(t[lo:k], *(a[lo:k] for a in arrays))
        estimates.append((k - 1, est))
        new = est.lag_s if est.applied else (0.0 if est.determined else current)
        if new != current and k < len(t):
            rows.append(k)
            lags.append(new)
            current = new
    return LagSchedule(tuple(rows), tuple(lags), tuple(estimates))
