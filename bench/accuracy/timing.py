"""DIODEM rigid: does the estimate lead or lag its truth? (sample-time convention check)

    python -m bench.accuracy.timing

For each rigid pair, aligned with gyroscope samples read as instantaneous (``--instant-sync``) and as
the estimators read them (the rate over the step ending at ``t_k``, the default), regresses armtrack's
offline error about the hinge axis on ``[1, w_rel]`` (``w_rel`` the relative rate about the hinge,
rad/s). The slope is the time (ms) by which the estimate leads the truth; a lead of ``dt/2`` is the
signature of the convention mismatch described in docs/accuracy.md.
"""

from __future__ import annotations

import sys

import numpy as np
from bench.accuracy import anchors, data, metrics

from armtrack.core.quat import qconj, qmult
from armtrack.kinematics.constraint_projection import swing_twist
from armtrack.kinematics.heading import correct_heading_offline


def lead_ms(tr: data.PairTrial) -> tuple[float, float, float]:
    """(lead ms, mean |error| deg, mean |error| after removing the fitted lead deg)."""
    q_u, q_f = anchors.offline_pair(tr)
    hc = correct_heading_offline(
        tr.t, q_u, q_f, tr.upper.gyr, tr.forearm.gyr, tr.upper.acc, tr.forearm.acc, dof=1
    )
    q_rel = qmult(qconj(q_u), hc.q_world_from_forearm)
    q_true = qmult(qconj(tr.q_true_upper), tr.q_true_forearm)
    _, err = swing_twist(qmult(qconj(q_true), q_rel), hc.axes.j_forearm)
    w_rel = tr.forearm.gyr @ hc.axes.j_forearm - tr.upper.gyr @ hc.axes.j_upper
    m = tr.valid & (tr.t >= tr.t[0] + metrics.SKIP_S)
    X = np.column_stack([np.ones(m.sum()), w_rel[m]])
    coef, *_ = np.linalg.lstsq(X, err[m], rcond=None)
    rest = err[m] - X @ coef
    return (
        float(coef[1] * 1e3),
        float(np.rad2deg(np.mean(np.abs(err[m])))),
        float(np.rad2deg(np.mean(np.abs(rest)))),
    )


def main() -> int:
    if not data.available():
        print(f"data directory {data.DATA_ROOT} not found", file=sys.stderr)
        return 2
    cols = ("pair", "alignment", "offset ms", "estimate leads truth by, ms", "mean abs hinge-angle error")
    print("| " + " | ".join(cols) + " | after removing the lead |")
    print("|---|---|---|---|---|---|")
    for interval in (False, True):
        label = "interval (default)" if interval else "instantaneous"
        for tr in data.load_diodem(True, interval_convention=interval):
            lead, e, r = lead_ms(tr)
            off = tr.meta["sync_offset_ms"]
            print(f"| {tr.name} | {label} | {off} | {lead:+.1f} | {e:.2f} | {r:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
