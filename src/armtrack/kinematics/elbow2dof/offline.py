"""The offline correction: :func:`correct_heading_elbow_offline` over a whole recording (non-causal).

One set of axes for the recording (:func:`_correct_offline`: the axes fitted or given, the heading
smoothed on the samples decimated to :data:`armtrack.kinematics.elbow2dof.result.SMOOTH_RATE_HZ` and
interpolated to every sample, the mirror twin resolved with the accelerometers); or, where a band slid
round the arm (:func:`armtrack.kinematics.elbow2dof.slide.slide_splits`), the parts between the slides
each on their own (:func:`_correct_in_parts`).
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from armtrack.core.arrays import check_series as _check
from armtrack.core.arrays import map_rows, median_step
from armtrack.core.quat import turn_heading
from armtrack.kinematics import heading_model as hm
from armtrack.kinematics.elbow2dof.fit import _estimate_axes, _fit, _inputs, decimation_stride
from armtrack.kinematics.elbow2dof.mirror import _resolve_twin
from armtrack.kinematics.elbow2dof.result import (
    SMOOTH_RATE_HZ,
    Accelerations,
    DecimatedSamples,
    Elbow2DofAxes,
    ElbowHeadingCorrection,
)
from armtrack.kinematics.elbow2dof.slide import SLIDE_BLOCK_S, slide_splits

#: Offline, the shortest part (s) a recording is split into at a slide (enough motion to fit its axes).
MIN_PART_S = 30.0


def correct_heading_elbow_offline(
    t: ArrayLike,
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    gyr_upper: ArrayLike,
    gyr_forearm: ArrayLike,
    acc_upper: ArrayLike | None = None,
    acc_forearm: ArrayLike | None = None,
    axes: Elbow2DofAxes | None = None,
    *,
    step_s: float | None = None,
) -> ElbowHeadingCorrection:
    """Correct the forearm's heading over a whole recording with the 2-DoF elbow (non-causal).

    Shapes: ``t`` (N,) s, ``q_*`` (N, 4), ``gyr_*`` (N, 3) rad/s. ``axes`` None: estimated from the
    motion (on a bounded, informative subsample, :func:`estimate_elbow_axes_2dof`). The heading is then
    smoothed on the samples decimated to :data:`SMOOTH_RATE_HZ` and its piecewise-linear knots are
    evaluated at every sample; ``weight`` of a sample is that of the last smoothed sample before it.
    With ``axes`` None and at least two :data:`SLIDE_BLOCK_S` blocks, a band that slid round the arm
    (:func:`slide_splits`) splits the recording into parts corrected on their own (``axes_moves``).
    Cost: a few vectorised passes over the N samples plus work bounded per knot. ``step_s``:
    :func:`median_step` of ``t`` when the caller has it (computed once here otherwise).
    """
    t, q_u, q_f, gyr_u, gyr_f = _inputs(t, q_world_from_upper, q_world_from_forearm, gyr_upper, gyr_forearm)
    acc = _accelerations(len(t), acc_upper, acc_forearm)
    step = median_step(t) if step_s is None else step_s
    if axes is None and t[-1] - t[0] >= 2 * SLIDE_BLOCK_S:
        # the 5 Hz samples, gathered once for the search and, when it finds no slide, the correction
        sub = DecimatedSamples.of(decimation_stride(t, SMOOTH_RATE_HZ, step), t, q_u, q_f, gyr_u, gyr_f)
        splits = slide_splits(t, q_u, q_f, gyr_u, gyr_f, step, decimated=sub)
        if splits:
            return _correct_in_parts(t, q_u, q_f, gyr_u, gyr_f, [ts for ts, _ in splits], acc, step)
        return _correct_offline(t, q_u, q_f, gyr_u, gyr_f, axes, acc, step, sub)
    return _correct_offline(t, q_u, q_f, gyr_u, gyr_f, axes, acc, step)


def _accelerations(n: int, acc_u: ArrayLike | None, acc_f: ArrayLike | None) -> Accelerations | None:
    """Both accelerometers, each checked ``(n, 3)`` (no joined copy), or None without them."""
    if acc_u is None or acc_f is None:
        return None
    return _check("acc_upper", acc_u, n, 3), _check("acc_forearm", acc_f, n, 3)


def _correct_in_parts(
    t,
    q_u,
    q_f,
    gyr_u,
    gyr_f,
    split_s: list[float],
    acc: Accelerations | None = None,
    step_s: float | None = None,
) -> ElbowHeadingCorrection:
    """:func:`_correct_offline` on each part between the ``split_s`` times (s), joined.

    A split closer than :data:`MIN_PART_S` to the start, the end or the split before it is dropped
    (too little motion to fit a part's axes). The moves reported are the angles between consecutive
    parts' fitted flexion axes; ``axes`` are those of the longest part whose axes are identified
    (else of the longest part). ``step_s``: :func:`median_step` of the whole ``t`` when known (each
    part has its own).
    """
    cuts = [0]
    for ts in split_s:
        c = int(np.searchsorted(t, ts))
        if t[c] - t[cuts[-1]] >= MIN_PART_S and t[-1] - t[c] >= MIN_PART_S:
            cuts.append(c)
    cuts.append(len(t))
    if len(cuts) == 2:
        return _correct_offline(t, q_u, q_f, gyr_u, gyr_f, None, acc, step_s)
    parts = [
        _correct_offline(
            t[a:b],
            q_u[a:b],
            q_f[a:b],
            gyr_u[a:b],
            gyr_f[a:b],
            None,
            None if acc is None else (acc[0][a:b], acc[1][a:b]),
        )
        for a, b in itertools.pairwise(cuts)
    ]
    length = np.diff(cuts)
    excited = [p.axes.excited for p in parts]
    pick = int(np.argmax(np.where(excited, length, -1))) if any(excited) else int(np.argmax(length))
    moves = [
        (
            float(t[c] - t[0]),
            float(np.rad2deg(hm.axis_angle_signless(a.axes.flexion_upper, b.axes.flexion_upper))),
        )
        for c, (a, b) in zip(cuts[1:-1], itertools.pairwise(parts), strict=True)
    ]
    return ElbowHeadingCorrection(
        np.concatenate([p.q_world_from_forearm for p in parts]),
        np.concatenate([p.delta_rad for p in parts]),
        parts[pick].axes,
        np.concatenate([p.weight for p in parts]),
        moves,
    )


def _correct_offline(
    t,
    q_u,
    q_f,
    gyr_u,
    gyr_f,
    axes: Elbow2DofAxes | None,
    acc: Accelerations | None = None,
    step_s: float | None = None,
    decimated: DecimatedSamples | None = None,
) -> ElbowHeadingCorrection:
    """One set of axes for the whole of ``t`` (checked arrays); with the accelerometers (``acc``,
    upper and forearm) the mirror twin is resolved (:mod:`armtrack.kinematics.elbow_twin`).
    ``step_s``: :func:`median_step` of ``t`` when known; ``decimated``: the samples decimated to
    :data:`SMOOTH_RATE_HZ` (:func:`decimation_stride`) when the caller has them (used when they are
    the ones smoothed here: at least two)."""
    if step_s is None:
        step_s = median_step(t)
    if axes is None:
        axes = _estimate_axes(t, q_u, q_f, gyr_u, gyr_f, step_s)
    stride = decimation_stride(t, SMOOTH_RATE_HZ, step_s)
    if len(t) <= stride:  # fewer than two smoothed samples: smooth them all
        stride = 1
    sub = decimated
    if sub is None or sub.stride != stride:
        sub = DecimatedSamples.of(stride, t, q_u, q_f, gyr_u, gyr_f)
    dt_s = median_step(sub.t)
    _, _, wts_s, (t_knots, knots) = _fit(sub.t, sub.q_u, sub.q_f, sub.gyr_u, sub.gyr_f, dt_s, axes)
    delta = np.interp(t, t_knots, knots)
    # the weight of the last smoothed sample at or before each sample (``t`` increases strictly, so
    # sample i follows smoothed sample i // stride)
    wts = np.repeat(wts_s, stride)[: len(t)]
    used = replace(axes)
    if acc is not None:
        delta, used = _resolve_twin(t, q_u, q_f, gyr_u, gyr_f, acc, delta, used)
    return ElbowHeadingCorrection(map_rows(turn_heading, q_f, delta), delta, used, wts)
