"""The 2-DoF elbow's mirror twin: a heading half a turn off that the gyroscopes cannot tell apart.

Conventions as :mod:`armtrack.kinematics.elbow2dof`: ``q_world_from_*`` (N, 4) scalar first, rates
rad/s and specific forces m/s^2 in each sensor frame, ``delta`` (rad) the heading applied to the
forearm (``heading_quat(delta) * q_world_from_forearm``), ``j1`` the flexion axis (upper frame),
``j2`` the pronation axis (forearm frame), ``c`` the cosine of the angle between their world directions.

When every rotation of both segments is about one horizontal world axis (the arm moving in a
vertical plane: lifted forward with the elbow flexing, the 2017 report's own experiments), turning the
forearm half a turn about the vertical maps that axis to its opposite: the relative angular velocity
still lies along the flexion axis, so the 2-DoF gyroscope residual is the same for ``delta`` and
``delta + pi``, and the constant-angle residual is the same with ``c`` and ``-c``. The search then
picks either (its weak heading prior decides), and the twin is the elbow bent the wrong way
round: simulated report motion, 3 of 4 recordings 75-100 deg off.

What tells them apart is where the elbow is: the joint centre is one point of both segments, so its
specific force, seen from each sensor and turned into the world (``b = R (a + Gamma(r))``, see
:mod:`armtrack.kinematics.joint_centre`, positions from the heading-free magnitude fit), must agree
after the heading correction. Only the horizontal part depends on ``delta``, and in a planar swing
the elbow accelerates horizontally in the plane, which the twin reverses. :func:`hypothesis_costs`
computes the two hypotheses' robust costs, gyroscope residuals (the smoother's noise model) and
joint-centre residuals (:data:`armtrack.kinematics.heading_model.JOINT_ACC_NOISE_M_S2`), on the same
moving samples. Outside planar motion the gyroscope cost of the twin is far the larger and the
gyroscopes decide alone (:attr:`TwinCosts.by_gyro`). Otherwise the accelerations decide where they
can, and the gyroscope costs are not added to them: they are evaluated at the parameters the fit
optimised for "keep", and their residual from axis errors grows with the relative rate, which the
twin changes from ``|w_f - w_u|`` to ``|w_f + w_u|``; so they favour the fitted hypothesis whichever
is right (simulated report motion, 142 online re-fits: where the twin was right, 19 times, the
gyroscope costs favoured it once and the accelerations every time). The accelerations decide for
the hypothesis whose joint-centre cost is lower by :data:`MIN_GAP` and at most 1 /
:data:`ACC_REVERSAL_RATIO` of the other's: the reversed horizontal acceleration must stand out of
the residual. Where they decide neither way (a joint centre that hardly accelerates: the upper arm
held still) and do not lean to the fit, the gyroscope costs decide by the same gap; their bias is
towards the fit, so a preference for the twin is evidence despite it (a review's offline recording
with the upper arm still: gyroscope costs 81.3 / 71.6 for the right twin, joint-centre costs tied
36.5 / 35.8). Where the accelerations lean to the fit, however weakly, the gyroscopes do not
overturn it (a noisy recording's online re-fit: gyroscope costs 83.4 / 70.7, joint-centre 143.8 /
248.2, the fit right).

Before the accelerations, the elbow's range of motion decides where it can
(:mod:`armtrack.kinematics.elbow_range`, :attr:`TwinCosts.by_range`): with the upper arm raised, the
twin bends the elbow past the upper arm. It needs no joint-centre fit, so it also decides where the
elbow hardly accelerates (the upper arm held still).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armtrack.core.arrays import median_step
from armtrack.core.quat import qrotate
from armtrack.kinematics import elbow2dof_model as em
from armtrack.kinematics import heading_model as hm
from armtrack.kinematics.axis import moving_mask
from armtrack.kinematics.elbow_range import bands_along_limb, range_verdict
from armtrack.kinematics.joint_centre import estimate_joint_centre, point_specific_force

FloatArray = NDArray[np.float64]

#: At most this many samples are compared (evenly spread over the moving ones).
MAX_SAMPLES = 6000
#: Fewest moving samples for the gyroscope parts.
MIN_MOVING = 10
#: The twin is taken only when it costs at least this much less (summed squared normalised residuals:
#: a 3-sigma preference, as the twist search's gap ``elbow2dof.MIN_ALPHA_GAP``); a tie (both explaining
#: the accelerations equally badly: IMUs not on the joint the model assumes) keeps the fit.
MIN_GAP = 9.0
#: ... and, decided by the accelerations, only when the kept hypothesis's joint-centre cost is at
#: least this times the twin's. The wrong hypothesis's residual is the right one's plus the reversed
#: horizontal joint-centre acceleration, twice that acceleration ``s``: expected costs ``N`` and
#: ``N + 4 s^2``, and a ratio of 2 is ``|2 s|`` as large as the residual itself (signal to noise 1).
#: Below it a wrong joint-centre fit (few fast samples) moves both costs as much as the hypothesis
#: does (simulated report motion online: a flip at costs 49.7 / 30.1 from 2.7 s of fast motion was
#: wrong; the right flips came at ratios 3.4-7.4).
ACC_REVERSAL_RATIO = 2.0


@dataclass(frozen=True)
class TwinCosts:
    """Robust costs (sums of Huber-capped squared normalised residuals) of ``(delta, c)`` ("keep") and
    of its twin ``(delta + pi, -c)``: the 2-DoF gyroscope residuals and the joint-centre residuals.
    A part is nan when it could not be computed (too little motion, no joint-centre fit); the
    joint-centre parts are 0 and ``by_gyro`` is true when the gyroscope parts differ by more than
    the accelerations could change (outside planar motion: the twin's gyroscope cost alone is far
    larger)."""

    gyro_keep: float
    gyro_twin: float
    acc_keep: float
    acc_twin: float
    by_gyro: bool = False
    #: The elbow's range of motion (:func:`armtrack.kinematics.elbow_range.range_verdict`): +1 rules
    #: out the twin, -1 rules out "keep", 0 cannot tell. It decides where the gyroscopes alone do not.
    by_range: int = 0

    @property
    def decided(self) -> bool:
        """Whether all four parts were computed (the test can decide)."""
        return bool(np.isfinite([self.gyro_keep, self.gyro_twin, self.acc_keep, self.acc_twin]).all())

    @property
    def twin_wins(self) -> bool:
        """Whether the test decided for the twin: by the gyroscope costs alone where they are decisive
        (:attr:`by_gyro`); else by the joint-centre costs where they decide either way (module
        docstring), and where they do not and do not lean to the fit, by the gyroscope costs; by at
        least :data:`MIN_GAP`. The range of motion decides before the accelerations (module
        docstring)."""
        if not self.by_gyro and self.by_range:
            return self.by_range < 0
        if not self.decided:
            return False
        if not self.by_gyro:
            if _acc_decides(self.acc_keep, self.acc_twin):
                return True
            if _acc_decides(self.acc_twin, self.acc_keep):
                return False
            if self.acc_twin > self.acc_keep:
                return False  # the accelerations lean to the fit: no flip on the gyroscopes' word
        # the gyroscopes alone: decisive outside planar motion; else their bias is towards the fitted
        # side, so a preference for the twin by the gap is evidence despite it
        return self.gyro_twin <= self.gyro_keep - MIN_GAP

    @property
    def keep_wins(self) -> bool:
        """Whether the test decided for "keep" on evidence: by the gyroscope costs where they are
        decisive alone, else by the joint-centre costs. Not by a gyroscope preference for "keep"
        outside that regime: their bias is towards the fit, so it is expected whichever is right. The
        range of motion decides before the accelerations."""
        if not self.by_gyro and self.by_range:
            return self.by_range > 0
        if not self.decided:
            return False
        if self.by_gyro:
            return self.gyro_keep <= self.gyro_twin - MIN_GAP
        return _acc_decides(self.acc_twin, self.acc_keep)

    @property
    def keep(self) -> float:
        return self.gyro_keep + self.acc_keep

    @property
    def twin(self) -> float:
        return self.gyro_twin + self.acc_twin


def _acc_decides(cost_against: float, cost_for: float) -> bool:
    """Whether the joint-centre costs decide for the hypothesis costing ``cost_for`` (module
    docstring: lower by :data:`MIN_GAP`, and at most 1 / :data:`ACC_REVERSAL_RATIO` of the other)."""
    return cost_for <= cost_against - MIN_GAP and cost_against >= ACC_REVERSAL_RATIO * cost_for


def hypothesis_costs(
    t: FloatArray,
    q_u: FloatArray,
    q_f: FloatArray,
    gyr_u: FloatArray,
    gyr_f: FloatArray,
    acc_u: FloatArray,
    acc_f: FloatArray,
    delta: FloatArray,
    j1: FloatArray,
    j2: FloatArray,
    c: float,
) -> TwinCosts:
    """The two hypotheses' costs (:class:`TwinCosts`) on the moving samples.

    ``t`` (N,) s; the arrays are one recording's (or window's) consecutive samples. The gyroscope
    parts need :data:`MIN_MOVING` moving samples, the joint-centre parts a joint-centre fit
    (:func:`armtrack.kinematics.joint_centre.estimate_joint_centre`: 50 samples turning > 0.3 rad/s).
    """
    nan = float("nan")
    n = len(t)
    cand = np.arange(0, n, max(1, n // (4 * MAX_SAMPLES)))  # a long recording: every k-th sample
    sel = cand[moving_mask(gyr_u[cand], gyr_f[cand])]  # moving: the axis fits' threshold
    if n < 3 or len(sel) < MIN_MOVING:
        return TwinCosts(nan, nan, nan, nan)
    if len(sel) > MAX_SAMPLES:
        sel = sel[np.linspace(0, len(sel) - 1, MAX_SAMPLES).astype(int)]
    w_u, w_f, d = gyr_u[sel], gyr_f[sel], delta[sel]
    sig = em.sigmas(w_u, w_f)
    k2 = hm.HUBER_K**2
    vectors = em.world_vectors(q_u[sel], q_f[sel], w_u, w_f, j1, j2)  # the same for both hypotheses

    def gyro(dd: FloatArray, cc: float) -> float:
        coef = em.coefficients(*vectors, cc)
        r, _ = em.evaluate(coef, dd)
        return float(np.minimum((r / sig) ** 2, k2).sum())

    g_keep, g_twin = gyro(d, c), gyro(d + np.pi, -c)
    if abs(g_twin - g_keep) > k2 * len(sel):
        # each sample's joint-centre cost is capped at k2: the accelerations cannot change the verdict
        return TwinCosts(g_keep, g_twin, 0.0, 0.0, by_gyro=True)
    by_range = 0
    if bands_along_limb(j1, j2):
        by_range = range_verdict(float(t[cand[-1]] - t[cand[0]]), q_u[cand], q_f[cand], delta[cand], j1)
    jc = estimate_joint_centre(acc_u, gyr_u, acc_f, gyr_f, median_step(t), candidates=cand, t_s=t)
    if not np.isfinite(jc.residual_rms_m_s2):
        return TwinCosts(g_keep, g_twin, nan, nan, by_range=by_range)
    b_u = qrotate(q_u[sel], _joint_acc(acc_u, gyr_u, t, jc.r_upper, sel))
    b_f = qrotate(q_f[sel], _joint_acc(acc_f, gyr_f, t, jc.r_forearm, sel))

    def acc(dd: FloatArray) -> float:
        co, si = np.cos(dd), np.sin(dd)
        ex = b_u[:, 0] - (co * b_f[:, 0] - si * b_f[:, 1])
        ey = b_u[:, 1] - (si * b_f[:, 0] + co * b_f[:, 1])
        return float(np.minimum((ex * ex + ey * ey) / hm.JOINT_ACC_NOISE_M_S2**2, k2).sum())

    return TwinCosts(g_keep, g_twin, acc(d), acc(d + np.pi), by_range=by_range)


def _joint_acc(
    acc: FloatArray, gyr: FloatArray, t: FloatArray, r: FloatArray, sel: NDArray[np.intp]
) -> FloatArray:
    """``a + w x (w x r) + w_dot x r`` at the samples ``sel`` (central difference of the full series)."""
    lo, hi = np.maximum(sel - 1, 0), np.minimum(sel + 1, len(t) - 1)
    w_dot = (gyr[hi] - gyr[lo]) / np.maximum(t[hi] - t[lo], 1e-9)[:, None]
    return point_specific_force(acc[sel], gyr[sel], w_dot, r)
