"""Running a per-sample online heading stage over whole arrays (``process`` of the online filters).

Every causal heading corrector (:class:`armtrack.kinematics.heading.OnlineHeadingCorrector`,
:class:`armtrack.kinematics.elbow2dof.OnlineElbowHeadingCorrector`,
:class:`armtrack.kinematics.joint_model.OnlineElbowOrHingeCorrector`) has one ``update`` per sample
pair: ``update(q_world_from_upper (4,), q_world_from_forearm (4,), gyr_upper (3,) rad/s, gyr_forearm,
acc_upper (3,) m/s^2 or None, acc_forearm or None, dt_s) -> q_world_from_forearm corrected (4,)``.
:func:`run_stage` checks the arrays once (naming the array and the first bad sample) and feeds them
through it; with ``t`` (N,) s the first sample's period is the stage's own ``dt_s`` (``dt_s=None``),
later ones ``diff(t)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.arrays import check_series

FloatArray = NDArray[np.float64]
UpdateFn = Callable[..., FloatArray]


#: check_sample's inputs in order, with the shape each must have: ``(width,)``
_SAMPLE_INPUTS = (
    ("q_world_from_upper", 4),
    ("q_world_from_forearm", 4),
    ("gyr_upper", 3),
    ("gyr_forearm", 3),
    ("acc_upper", 3),
    ("acc_forearm", 3),
)


def check_sample(
    sample: int,
    q_world_from_upper: FloatArray,
    q_world_from_forearm: FloatArray,
    gyr_upper: FloatArray,
    gyr_forearm: FloatArray,
    acc_upper: ArrayLike | None,
    acc_forearm: ArrayLike | None,
    dt_s: float,
) -> None:
    """Raise ``ValueError`` unless one ``update``'s inputs are usable: quaternions (4,), rates and
    accelerations (3,), all finite, ``dt_s`` positive. ``sample`` (0-based, the samples this stage
    has taken before) is named in the message. Called before any state changes, so a stage that
    raised can be fed the next sample as if the bad one had not come.

    Good path: one Python sum over all values (a NaN or inf anywhere makes it non-finite), 2-4 us per
    call; the per-array pass below only runs to name what is wrong.
    """
    values = (q_world_from_upper, q_world_from_forearm, gyr_upper, gyr_forearm, acc_upper, acc_forearm)
    total = 0.0
    for a, (_, width) in zip(values, _SAMPLE_INPUTS, strict=True):
        if a is None:
            continue
        arr = np.asarray(a)
        if arr.shape != (width,):
            break
        total += sum(arr.tolist())
    else:
        if math.isfinite(total) and math.isfinite(dt_s) and dt_s > 0:
            return
    for a, (name, width) in zip(values, _SAMPLE_INPUTS, strict=True):
        if a is None:
            continue
        arr = np.asarray(a)
        if arr.shape != (width,):
            raise ValueError(f"{name} at sample {sample} must have shape ({width},), got {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(
                f"{name} at sample {sample} has non-finite values {arr.tolist()}; expected finite"
            )
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s at sample {sample} must be positive and finite, got {dt_s}")


def run_stage(
    update: UpdateFn,
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    gyr_upper: ArrayLike,
    gyr_forearm: ArrayLike,
    acc_upper: ArrayLike | None = None,
    acc_forearm: ArrayLike | None = None,
    t: ArrayLike | None = None,
) -> FloatArray:
    """``update`` on every sample pair of ``(N, 4)`` quaternions and ``(N, 3)`` rates (and optional
    ``(N, 3)`` accelerations, ``t`` (N,) s); the corrected forearm orientations ``(N, 4)``."""
    n = len(np.asarray(q_world_from_upper))
    q_u = check_series("q_world_from_upper", q_world_from_upper, n, 4)
    q_f = check_series("q_world_from_forearm", q_world_from_forearm, n, 4)
    g_u = check_series("gyr_upper", gyr_upper, n, 3)
    g_f = check_series("gyr_forearm", gyr_forearm, n, 3)
    with_acc = acc_upper is not None and acc_forearm is not None
    a_u = check_series("acc_upper", acc_upper, n, 3) if with_acc else None
    a_f = check_series("acc_forearm", acc_forearm, n, 3) if with_acc else None
    if t is None:
        dts: list[float | None] = [None] * n
    else:
        tt = np.asarray(t, dtype=float)
        if tt.shape != (n,):
            raise ValueError(f"t must have shape ({n},), got {tt.shape}")
        if not np.isfinite(tt).all():
            raise ValueError(f"t has non-finite values at sample {int(np.argmax(~np.isfinite(tt)))}")
        steps = np.diff(tt)
        if n > 1 and not (steps > 0).all():
            raise ValueError(f"t must increase strictly (sample {int(np.argmax(steps <= 0)) + 1})")
        dts = [None, *steps.tolist()]
    out = np.empty((n, 4))
    for i in range(n):
        out[i] = update(
            q_u[i],
            q_f[i],
            g_u[i],
            g_f[i],
            None if a_u is None else a_u[i],
            None if a_f is None else a_f[i],
            dts[i],
        )
    return out


class OnlineStage:
    """Base of the causal heading correctors: :meth:`process` runs the subclass's per-sample
    ``update`` over arrays (:func:`run_stage`)."""

    update: UpdateFn

    def process(
        self,
        q_world_from_upper: ArrayLike,
        q_world_from_forearm: ArrayLike,
        gyr_upper: ArrayLike,
        gyr_forearm: ArrayLike,
        acc_upper: ArrayLike | None = None,
        acc_forearm: ArrayLike | None = None,
        t: ArrayLike | None = None,
    ) -> FloatArray:
        """Arrays in (``(N, 4)`` quaternions, ``(N, 3)`` rates rad/s, optional ``(N, 3)`` accelerations
        m/s^2 and ``t`` (N,) s), the corrected forearm ``(N, 4)`` out (module docstring)."""
        args = (q_world_from_upper, q_world_from_forearm, gyr_upper, gyr_forearm, acc_upper, acc_forearm)
        return run_stage(self.update, *args, t=t)
