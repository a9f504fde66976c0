"""The 2-DoF elbow's data types and what more than one of its stages reads.

:class:`Elbow2DofAxes` (the fitted axes, :mod:`armtrack.kinematics.elbow2dof.fit`),
:class:`ElbowHeadingCorrection` (the offline correction's result,
:mod:`armtrack.kinematics.elbow2dof.offline`), :class:`DecimatedSamples` (the samples the heading is
smoothed on, gathered once for the band-slide search and the correction), the array aliases, the
band's long axis, and the two constants the stages share: the smoother's rate
(:data:`SMOOTH_RATE_HZ`) and the number of samples the smaller-flexion tie-break looks at
(:data:`PRIOR_SAMPLES`). Conventions as :mod:`armtrack.kinematics.elbow2dof`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
#: Both accelerometers' specific forces (m/s^2), ``(acc_upper, acc_forearm)``, each ``(N, 3)``.
Accelerations = tuple[FloatArray, FloatArray]
#: The band's long axis in its own frame (the flexion axis' twist is about the upper band's).
_BAND_X = np.array([1.0, 0.0, 0.0])

#: Target rate (Hz) of the samples entering the final heading smoother: its knots are
#: :data:`KNOT_S` apart and each sample's variance is inflated by the correlation time over its period,
#: so decimating loses no information the model uses; the result is interpolated to all samples.
SMOOTH_RATE_HZ = 5.0
#: The smaller-flexion tie-break looks at at most this many samples, spread over the recording.
PRIOR_SAMPLES = 6000


@dataclass
class Elbow2DofAxes:
    """Flexion axis (upper sensor frame), pronation axis (forearm sensor frame), unit vectors.

    ``carrying_cos`` is the constant cosine of the angle between their world directions;
    ``quality`` in [0, 1] is ``1 - rms(gyro residual) / rms(relative rate)`` on the moving samples;
    ``excited`` whether the motion identified the axes (enough motion, a unique twist), with the
    reason in ``message``. ``twist_gap`` is the chi-square gap of the twist search (gyroscopes
    alone), ``twist_std_rad`` the flexion axis' twist uncertainty from the whole fit, the heading held
    (:func:`_twist_std_at_fit`; 0: axes taken as exact, as for axes given from outside). It weighs
    the orientation residual; it is not the axis' accuracy: conditional on the fitted heading, it
    does not see the twist/heading trade-off of a hanging upper arm (there it can be ~1 deg with the
    twist 60 deg off), which ``excited`` and ``message`` report.
    """

    flexion_upper: FloatArray
    pronation_forearm: FloatArray
    carrying_cos: float
    quality: float
    excited: bool
    message: str
    twist_gap: float = float("nan")
    twist_std_rad: float = 0.0


@dataclass
class ElbowHeadingCorrection:
    """Result of :func:`correct_heading_elbow_offline`.

    ``q_world_from_forearm`` (N, 4) corrected forearm orientation, ``delta_rad`` (N,) heading applied,
    ``axes`` used, ``weight`` (N,) robust weight of each sample's constraints (0 rejected .. 1 trusted).
    ``axes_moves``: where the flexion axis moved in the upper band's frame (a band slid round the arm),
    ``(s since the first sample, deg)``; the recording was then corrected in parts, each with its own
    axes, and ``axes`` are those of the longest part whose axes are identified (else the longest).
    """

    q_world_from_forearm: FloatArray
    delta_rad: FloatArray
    axes: Elbow2DofAxes
    weight: FloatArray
    axes_moves: list[tuple[float, float]] = field(default_factory=list)
    carrying_cos: float = field(init=False)

    def __post_init__(self) -> None:
        self.carrying_cos = self.axes.carrying_cos


@dataclass(frozen=True)
class DecimatedSamples:
    """Every ``stride``-th sample of a recording from the first (checked arrays): the samples the
    heading is smoothed on (:data:`SMOOTH_RATE_HZ`), gathered once for the band-slide search and the
    correction that follows it. Shapes as :func:`correct_heading_elbow_offline`'s, ``len(t)`` rows."""

    stride: int
    t: FloatArray
    q_u: FloatArray
    q_f: FloatArray
    gyr_u: FloatArray
    gyr_f: FloatArray

    @classmethod
    def of(cls, stride: int, t, q_u, q_f, gyr_u, gyr_f) -> DecimatedSamples:
        """The samples ``0, stride, 2 stride, ...`` of the given arrays."""
        idx = np.arange(0, len(t), stride)
        return cls(stride, *(np.take(a, idx, axis=0) for a in (t, q_u, q_f, gyr_u, gyr_f)))


def _unit(v: ArrayLike) -> FloatArray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)
