"""Offline band-slide detection: where the flexion axis' twist in the upper band's frame moved.

Per :data:`armtrack.kinematics.elbow2dof.fit.WINDOW_S` window, the gyro residual's cost as a quadratic
form in twist and heading (:func:`_window_forms`, :func:`_form_cost`); the twist per
:data:`SLIDE_BLOCK_S` block (:func:`block_twists`); the moves between identified blocks
(:func:`_twist_moves`); and the times to split a recording at (:func:`slide_splits`), whose parts
:func:`armtrack.kinematics.elbow2dof.offline.correct_heading_elbow_offline` then corrects on their own.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armtrack.core.arrays import median_step
from armtrack.core.quat import qrotate
from armtrack.kinematics import elbow2dof_model as em
from armtrack.kinematics import heading_model as hm
from armtrack.kinematics.elbow2dof.fit import (
    ALPHA_BINS,
    DELTA_BINS,
    MIN_ALPHA_GAP,
    _twist_coefficients,
    _twist_grid,
    _windows,
    decimation_stride,
)
from armtrack.kinematics.elbow2dof.result import SMOOTH_RATE_HZ, DecimatedSamples, FloatArray

#: Offline, blocks (s) whose flexion-axis twist is searched on their own to find a band that slid
#: round the arm (as the online re-fit window: a minute of natural motion identifies the twist).
SLIDE_BLOCK_S = 60.0


def _window_forms(sub: DecimatedSamples):
    """Per :data:`WINDOW_S` window, the gyro residual's cost as a function of twist and heading.

    On the samples decimated to :data:`SMOOTH_RATE_HZ`, the residual of the flexion-axis twist
    ``alpha`` about the upper band's x and heading ``delta`` is ``u(delta) . (cos alpha c_y + sin alpha
    c_z)`` with ``u = (cos delta, sin delta, 1)`` (as :func:`_twist_search`, uncapped), so a window's
    cost is ``u^T M(alpha) u`` with ``M = cos^2 Syy + sin^2 Szz + cos sin Syz`` from three 3x3 sums.
    Returns ``(window start times (W,), syy, szz, syz (W, 3, 3))``, normalised by the noise model
    (variances inflated by the correlation time). ``sub``: the samples decimated to
    :data:`SMOOTH_RATE_HZ`.
    """
    t, q_u, q_f, gyr_u, gyr_f = sub.t, sub.q_u, sub.q_f, sub.gyr_u, sub.gyr_f
    dt = median_step(t)
    scale = 1.0 / math.sqrt(max(hm.CORRELATION_TIME_S / dt, 1.0))
    inv = scale / em.sigmas(gyr_u, gyr_f)[:, 0:1]
    cy, cz = _twist_coefficients(q_u, q_f, qrotate(q_u, gyr_u), qrotate(q_f, gyr_f))
    cy, cz = cy * inv, cz * inv
    _, bounds = _windows(t)
    win = bounds[:-1]
    syy = np.add.reduceat(cy[:, :, None] * cy[:, None, :], win, axis=0)
    szz = np.add.reduceat(cz[:, :, None] * cz[:, None, :], win, axis=0)
    syz = np.add.reduceat(cy[:, :, None] * cz[:, None, :], win, axis=0)
    return t[win], syy, szz, syz + syz.transpose(0, 2, 1)


def _form_cost(syy, szz, syz, alpha: FloatArray, delta: FloatArray) -> FloatArray:
    """Window costs ``(W, len(alpha), len(delta))`` of :func:`_window_forms`'s quadratic forms."""
    ca, sa = np.cos(alpha)[None, :, None, None], np.sin(alpha)[None, :, None, None]
    m = ca * ca * syy[:, None] + sa * sa * szz[:, None] + ca * sa * syz[:, None]  # (W, A, 3, 3)
    u = np.stack([np.cos(delta), np.sin(delta), np.ones_like(delta)], axis=1)
    uu = (u[:, :, None] * u[:, None, :]).reshape(len(delta), 9)
    return m.reshape(len(m), len(alpha), 9) @ uu.T


def block_twists(t_win: FloatArray, wcost: FloatArray) -> tuple[NDArray[np.intp], FloatArray, FloatArray]:
    """The flexion axis' twist per :data:`SLIDE_BLOCK_S` block from window costs ``(W, ALPHA_BINS)``
    (minimised over the heading, which is free between windows; windows starting at ``t_win``).

    Returns ``(block of each window (W,), alpha per block (B,) rad in [0, pi) refined between grid
    bins, gap per block (B,))``, ``gap`` as :func:`_twist_search`'s (identified from
    :data:`MIN_ALPHA_GAP`).
    """
    agrid = _twist_grid()
    block = ((t_win - t_win[0]) // SLIDE_BLOCK_S).astype(np.intp)
    total = np.zeros((int(block[-1]) + 1, ALPHA_BINS))
    np.add.at(total, block, wcost)
    best = np.argmin(total, axis=1)
    rows = np.arange(len(total))
    # parabola through the best bin and its neighbours (the twist is periodic in pi)
    c0, cm, cp = total[rows, best], total[rows, (best - 1) % ALPHA_BINS], total[rows, (best + 1) % ALPHA_BINS]
    curv = cm + cp - 2 * c0
    shift = np.where(curv > 0, 0.5 * (cm - cp) / np.where(curv > 0, curv, 1.0), 0.0)
    alpha = (agrid[best] + np.clip(shift, -0.5, 0.5) * np.pi / ALPHA_BINS) % np.pi
    far = np.abs(hm.wrap(2 * (agrid[None, :] - agrid[best][:, None]))) / 2 >= np.deg2rad(20.0)
    gap = np.min(np.where(far, total, np.inf), axis=1) - c0
    return block, alpha, gap


def _twist_diff(a: float, b: float) -> float:
    """Angle (rad) between two twists (axes without sign: period pi)."""
    return abs(float(hm.wrap(2.0 * (a - b)))) / 2.0


def _twist_moves(block, alpha, gap, wcost) -> list[tuple[int, float]]:
    """Twist changes between identified blocks: ``[(window index of the split, angle rad)]``.

    A block further than :data:`heading_model.AXES_MOVED_RAD` from the current part's twist is a move
    when the next identified block is too (else it is one odd block, ignored); the new part's twist is
    that of both, or of the next alone when the first lies between (the slide happened inside it).
    The first part needs two identified blocks before anything can split from it (its first block
    could be the odd one). The split is the window boundary, from the part's last block to the end
    of the new part's first, that best separates the old twist from the new.
    """
    ident = [b for b in range(len(alpha)) if gap[b] >= MIN_ALPHA_GAP]
    agrid = _twist_grid()

    def circ_mean(blocks: list[int]) -> float:
        return float(np.angle(np.mean(np.exp(2j * alpha[blocks]))) / 2.0) % np.pi

    def nearest_bin(a: float) -> int:
        return int(np.argmin([_twist_diff(a, g) for g in agrid]))

    def far(b: int, ref: float) -> bool:
        return _twist_diff(alpha[b], ref) > hm.AXES_MOVED_RAD

    moves: list[tuple[int, float]] = []
    part = ident[:1]
    first_part = True
    k = 1
    while k < len(ident):
        ref = circ_mean(part)
        b = ident[k]
        if not far(b, ref):
            part.append(b)
            k += 1
            continue
        nxt = ident[k + 1] if k + 1 < len(ident) else None
        if nxt is None or not far(nxt, ref):
            k += 1  # one odd block (or the last one, which nothing confirms)
            continue
        if first_part and len(part) < 2:
            part = [b]  # the first block was the odd one
            k += 1
            continue
        new_blocks = [b, nxt] if not far(nxt, alpha[b]) else [nxt]
        new = circ_mean(new_blocks)
        w0 = int(np.flatnonzero(block == part[-1])[0])
        w1 = int(np.flatnonzero(block == new_blocks[0])[-1]) + 1
        a_old, a_new = nearest_bin(ref), nearest_bin(new)
        before = np.concatenate([[0.0], np.cumsum(wcost[w0:w1, a_old])])
        after = np.concatenate([np.cumsum(wcost[w0:w1, a_new][::-1])[::-1], [0.0]])
        s = w0 + int(np.argmin(before + after))
        if 0 < s < len(wcost):
            moves.append((s, _twist_diff(new, ref)))
        part = new_blocks
        first_part = False
        k = ident.index(new_blocks[-1]) + 1
    return moves


def slide_splits(
    t, q_u, q_f, gyr_u, gyr_f, step_s: float | None = None, *, decimated: DecimatedSamples | None = None
) -> list[tuple[float, float]]:
    """Where a band slid round the arm: ``[(time s, angle rad), ...]`` (checked arrays).

    The flexion axis' twist in the upper band's frame per :data:`SLIDE_BLOCK_S` block
    (:func:`block_twists`, from :func:`_window_forms`): identified blocks in order, a block further
    than :data:`heading_model.AXES_MOVED_RAD` from the current part's twist (circular mean of its
    blocks) starts a new part when the next identified block confirms it (one odd block is ignored),
    split at the window boundary between them that best separates the old twist from the new. Not
    seen: a slide of the forearm band about its own axis (the pronation axis is that axis), and one
    while the twist is not identified (an upper arm hanging still: the band's turn is then a heading
    step, and splitting there does not help, since each part's twist is as unknown). ``step_s``:
    :func:`median_step` of ``t`` when known; ``decimated``: the samples decimated to
    :data:`SMOOTH_RATE_HZ` (:func:`decimation_stride`) when the caller has them (gathered here otherwise).
    """
    if decimated is None:
        decimated = DecimatedSamples.of(
            decimation_stride(t, SMOOTH_RATE_HZ, step_s), t, q_u, q_f, gyr_u, gyr_f
        )
    t_win, syy, szz, syz = _window_forms(decimated)
    if len(t_win) < 2:
        return []
    wcost = _form_cost(syy, szz, syz, _twist_grid(), np.linspace(-np.pi, np.pi, DELTA_BINS, endpoint=False))
    wcost = wcost.min(axis=2)
    block, alpha, gap = block_twists(t_win, wcost)
    return [(float(t_win[w]), ang) for w, ang in _twist_moves(block, alpha, gap, wcost)]
