"""The elbow's range of motion as evidence between a heading and its mirror twin.

Conventions as :mod:`armtrack.kinematics.elbow_twin`: ``q_world_from_*`` (N, 4) scalar first,
``delta`` (rad) the heading applied to the forearm (``heading_quat(delta) * q_world_from_forearm``),
``j1`` the flexion axis (upper band frame), ``j2`` the pronation axis (forearm band frame); band +x
along the limb (the Myo convention, :doc:`conventions`), on both bands the same way.

In motion about one horizontal world axis the mirror twin (``delta + pi``) turns the forearm half a
turn about the vertical. Its flexion is not the true one: with the humerus elevated by ``phi`` in
the plane of motion (towards its front, where the elbow bends) and the elbow flexed by ``theta``,
the twin's signed angle from the upper band's x to the forearm band's x about the flexion axis is
``-(2 phi + theta)``: the elbow bent the other way, by twice the elevation more. A forearm raised with
the upper arm soon goes past what an elbow can do (``2 phi + theta`` above ~160 deg: the forearm
through the upper arm), while the true angle stays in the joint's range. It decides where neither the
gyroscopes nor the joint-centre accelerations can: a forearm curled under a still, raised upper arm
(a review's 48 simulated recordings, elevation 15-40 deg, flexion 5-120 deg: offline 23 -> 7 over
2 deg of elbow-angle error). With the upper arm raised less than ~25 deg the twin stays inside the
range and the test cannot tell.

:func:`range_verdict` measures, for each hypothesis, how long its signed flexion lies outside
``[-ELBOW_HYPEREXTENSION_RAD, ELBOW_FLEXION_MAX_RAD]`` (for the better of the flexion axis's two
signs: the fitted axis's sign is arbitrary), and decides for the one inside when the other is
outside for at least :data:`MIN_OUTSIDE_S`. It needs the bands' x along the limb, which the fitted
axes show (:func:`bands_along_limb`): the flexion axis across the upper band's x, the pronation axis
along the forearm band's x. Elsewhere (IMUs placed any way on a mechanical hinge) it does not decide.
A band worn the other way round on one segment only (x proximal on one, distal on the other) turns
the measured flexion by half a turn and defeats the test; that mounting also turns the report's
arm-vector angle and the default mounting the online path assumes.

:func:`flexion_prior` is a tie-break for where no test decides: the twin bends the elbow ``2 phi``
more, and in planar motion the upper arm is mostly raised towards the side the elbow bends to.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from armtrack.core.quat import qrotate, unit_frame_axis

FloatArray = NDArray[np.float64]

#: Largest hyperextension (rad) of the measured flexion: lax elbows reach 10-15 deg; the margin covers
#: the bands' tilt on the limb (a band on the conical forearm, ~5 deg) and soft-tissue motion.
ELBOW_HYPEREXTENSION_RAD = float(np.deg2rad(25.0))
#: Largest flexion (rad): passive flexion stops at 145-160 deg where forearm and upper arm meet.
ELBOW_FLEXION_MAX_RAD = float(np.deg2rad(165.0))
#: A hypothesis is impossible when its flexion is outside the range for this long (s; a brief
#: excursion is a fast move's soft-tissue swing or an orientation error) ...
MIN_OUTSIDE_S = 0.5
#: ... and the other hypothesis is outside for at most this fraction of that time.
OTHER_OUTSIDE_RATIO = 0.1
#: Largest angle (rad) between a band's x and the limb's long axis the fitted axes may show for the
#: test to apply (the flexion axis within this of perpendicular to the upper band's x, the pronation
#: axis within this of the forearm band's x).
BAND_ALONG_LIMB_RAD = float(np.deg2rad(30.0))
#: The smaller-flexion prior decides only when the two hypotheses' mean flexions differ by this much
#: (rad): the twin bends ``2 phi`` more, so an upper arm raised at least 10 deg towards the side the
#: elbow bends to.
PRIOR_FLEXION_GAP_RAD = float(np.deg2rad(20.0))


def _x_cos(j: FloatArray) -> float:
    """``|cos|`` of the angle between an axis (band frame) and the band's x."""
    v = np.asarray(j, dtype=float)
    return abs(float(v[0])) / float(np.linalg.norm(v))


def bands_along_limb(j1: FloatArray, j2: FloatArray) -> bool:
    """Whether 2-DoF axes show both bands' x along the limb (:data:`BAND_ALONG_LIMB_RAD`): the
    flexion axis ``j1`` across the upper band's x, the pronation axis ``j2`` along the forearm's."""
    return _x_cos(j1) <= float(np.sin(BAND_ALONG_LIMB_RAD)) and _x_cos(j2) >= float(
        np.cos(BAND_ALONG_LIMB_RAD)
    )


def hinge_across_bands(j_u: FloatArray, j_f: FloatArray) -> bool:
    """Whether a hinge axis (in each band's frame) lies across both bands' x, as an elbow's flexion
    axis does with the bands along the limb (:data:`BAND_ALONG_LIMB_RAD`)."""
    s = float(np.sin(BAND_ALONG_LIMB_RAD))
    return _x_cos(j_u) <= s and _x_cos(j_f) <= s


def signed_flexion_rad(q_u: FloatArray, q_f: FloatArray, delta: FloatArray, j1: FloatArray) -> FloatArray:
    """Signed angle (rad, (N,), ``(-pi, pi]``) from the upper band's x to the heading-corrected forearm
    band's x about the flexion axis (both projected on the plane normal to it, which removes the
    carrying angle); positive about ``+j1``."""
    return _signed_flexion(*_flexion_vectors(q_u, q_f, delta, j1))


def _flexion_and_twin(
    q_u: FloatArray, q_f: FloatArray, delta: FloatArray, j1: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """:func:`signed_flexion_rad` at ``delta`` and at ``delta + pi``, from one set of rotations (half a
    turn about the vertical negates the forearm band's horizontal components)."""
    pu, xf, a = _flexion_vectors(q_u, q_f, delta, j1)
    return _signed_flexion(pu, xf, a), _signed_flexion(pu, xf * np.array([-1.0, -1.0, 1.0]), a)


def _flexion_vectors(
    q_u: FloatArray, q_f: FloatArray, delta: FloatArray, j1: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The upper band's x projected on the plane normal to the flexion axis, the forearm band's x
    turned by ``delta``, and the flexion axis, all in the world (N, 3)."""
    xu = unit_frame_axis(q_u, 0)
    xf = unit_frame_axis(q_f, 0)
    a = qrotate(q_u, np.asarray(j1, dtype=float) / np.linalg.norm(j1))
    c, s = np.cos(delta), np.sin(delta)
    xf = np.stack([c * xf[:, 0] - s * xf[:, 1], s * xf[:, 0] + c * xf[:, 1], xf[:, 2]], axis=1)
    return xu - np.sum(xu * a, axis=1)[:, None] * a, xf, a


def _signed_flexion(pu: FloatArray, xf: FloatArray, a: FloatArray) -> FloatArray:
    """Signed angle (rad) from ``pu`` to ``xf`` projected on the plane normal to ``a``, about ``a``."""
    pf = xf - np.sum(xf * a, axis=1)[:, None] * a
    return np.arctan2(np.sum(np.cross(pu, pf) * a, axis=1), np.sum(pu * pf, axis=1))


def _inside(v: FloatArray) -> FloatArray:
    """Whether each flexion (rad) lies in the elbow's range."""
    return (v <= ELBOW_FLEXION_MAX_RAD) & (v >= -ELBOW_HYPEREXTENSION_RAD)


def outside_fraction(theta: FloatArray) -> float:
    """Fraction of the samples outside the elbow's range, for the better sign of the flexion axis."""
    if len(theta) == 0:
        return 0.0
    return 1.0 - max(float(np.mean(_inside(s * theta))) for s in (1.0, -1.0))


def range_verdict(
    duration_s: float,
    q_u: FloatArray,
    q_f: FloatArray,
    delta: FloatArray,
    j1: FloatArray,
) -> int:
    """``+1`` when the range of motion rules out the twin ``delta + pi`` (keep), ``-1`` when it rules
    out ``delta`` (take the twin), ``0`` when it cannot tell (module docstring). The caller checks
    that the test applies (:func:`bands_along_limb`, :func:`hinge_across_bands`).

    The samples (``q_*`` (N, 4), ``delta`` (N,)) are spread evenly over ``duration_s`` seconds.
    """
    if len(delta) == 0:
        return 0
    keep, twin = (outside_fraction(th) * duration_s for th in _flexion_and_twin(q_u, q_f, delta, j1))
    if keep >= MIN_OUTSIDE_S and twin <= OTHER_OUTSIDE_RATIO * keep:
        return -1
    if twin >= MIN_OUTSIDE_S and keep <= OTHER_OUTSIDE_RATIO * twin:
        return 1
    return 0


def mean_flexion(theta: FloatArray) -> float:
    """Mean flexion (rad) for the flexion axis's sign that puts more samples in the range (ties: the
    one that makes the median positive), unwrapped to ``[-pi/2, 3 pi/2)`` so that a flexion past the
    upper arm counts as more than half a turn, not as a hyperextension."""
    med = 1.0 if float(np.median(theta)) >= 0.0 else -1.0
    s = max((med, -med), key=lambda k: float(np.mean(_inside(k * theta))))
    v = s * theta
    return float(np.mean(np.where(v < -0.5 * np.pi, v + 2.0 * np.pi, v)))


def flexion_prior(q_u: FloatArray, q_f: FloatArray, delta: FloatArray, j1: FloatArray) -> int:
    """A tie-break, not a test: ``+1`` keeps ``delta``, ``-1`` prefers its twin ``delta + pi``, ``0``
    when their mean flexions are within :data:`PRIOR_FLEXION_GAP_RAD`.

    It prefers the hypothesis that bends the elbow less. The twin bends it by ``2 phi`` more, with
    ``phi`` the upper arm's elevation towards the side the elbow flexes to; in planar motion (the only
    motion with a twin) that is the arm raised forwards with the hand rising (lifting, reaching, the
    2017 report's experiments) or sideways with the forearm turned up, against the less common
    elevation away from it (the shoulder extended backwards, the arm out to the side with the forearm
    hanging). Callers use it only where nothing decided and the alternative is a guess (the heading
    prior's side).
    """
    if len(delta) == 0:
        return 0
    keep, twin = (mean_flexion(th) for th in _flexion_and_twin(q_u, q_f, delta, j1))
    if keep - twin > PRIOR_FLEXION_GAP_RAD:
        return -1
    if twin - keep > PRIOR_FLEXION_GAP_RAD:
        return 1
    return 0


def least_flexion_heading(q_world_from_upper: FloatArray, q_world_from_forearm: FloatArray) -> float:
    """:attr:`LeastFlexionHeading.heading_rad` over all the samples given at once (``(N, 4)`` each),
    rad ``(-pi, pi]``; 0 where no sample has both segments off the vertical."""
    u = unit_frame_axis(np.asarray(q_world_from_upper, dtype=float), 0)
    f = unit_frame_axis(np.asarray(q_world_from_forearm, dtype=float), 0)
    re = float(np.sum(u[:, 0] * f[:, 0] + u[:, 1] * f[:, 1]))
    im = float(np.sum(u[:, 1] * f[:, 0] - u[:, 0] * f[:, 1]))
    return _heading_of_sums(re, im)


def _heading_of_sums(re: float, im: float) -> float:
    """The least-flexion heading (rad) from its summed ``(u_x + i u_y) conj(f_x + i f_y)``; 0 for none."""
    return 0.0 if re == 0.0 and im == 0.0 else float(np.arctan2(im, re))


class LeastFlexionHeading:
    """The heading (rad) that bends the elbow least over the samples given so far: a start for a causal
    correction before its first fit, where nothing else tells the heading.

    Turning the forearm by ``delta`` about the vertical moves its band's x round a cone; the angle from
    the upper band's x is smallest where both have the same horizontal direction. Over samples that
    is ``delta = arg sum (u_x + i u_y) conj(f_x + i f_y)``, with ``u``, ``f`` the bands' x in the world
    (each sample weighted by the product of their horizontal lengths, so that a segment hanging
    plumb, whose heading does not change the angle, hardly counts). With the arm at rest hanging or
    stretched out it is the true heading up to the forearm's deviation out of the upper arm's
    vertical plane (carrying angle, flexion out of that plane): with a hanging, nearly straight arm
    that can be 30-50 deg of heading, where the heading matters little to the elbow angle (up to
    ~6 deg of elbow-angle error at rest on simulated report motion); the 6D headings it replaces are
    anything (each sensor's heading starts where its filter happened to start). The bands' x along
    the limb, both the same way (the module's convention), is assumed; :attr:`heading_rad` is 0
    before any sample with both segments off the vertical.
    """

    def __init__(self) -> None:
        self._re = 0.0
        self._im = 0.0

    def update(self, q_world_from_upper: FloatArray, q_world_from_forearm: FloatArray) -> None:
        """Add one sample (``q_world_from_*`` (4,), scalar first)."""
        w, x, y, z = (float(v) for v in q_world_from_upper)
        ux, uy = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z)
        w, x, y, z = (float(v) for v in q_world_from_forearm)
        fx, fy = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z)
        self._re += ux * fx + uy * fy
        self._im += uy * fx - ux * fy

    @property
    def heading_rad(self) -> float:
        """The least-flexion heading so far, ``(-pi, pi]``; 0 while there is none."""
        return _heading_of_sums(self._re, self._im)
