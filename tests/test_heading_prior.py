"""The heading smoothers' prior (heading_model.smoothness_prior): properties of the banded matrix."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.kinematics import heading_model as hm


def _dense(P: np.ndarray) -> np.ndarray:
    K = P.shape[1]
    A = np.diag(P[2].copy())
    for k in (1, 2):
        off = P[2 - k, k:]
        A += np.diag(off, k) + np.diag(off, -k)
    assert A.shape == (K, K)
    return A


@settings(max_examples=40, deadline=None)
@given(
    n_knots=st.integers(4, 60),
    rest_span=st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0)),
    offset=st.floats(-3.0, 3.0),
    rate=st.floats(-0.05, 0.05),
)
def test_prior_is_psd_and_prices_what_the_model_says(n_knots, rest_span, offset, rate):
    knot_s = 0.1
    t = np.arange(0.0, (n_knots - 2) * knot_s, 0.01)
    a, b = sorted(rest_span)
    rest = (t >= a * t[-1]) & (t <= b * t[-1])
    P = hm.smoothness_prior(t, knot_s, n_knots, rest)
    A = _dense(P)
    np.testing.assert_allclose(A, A.T)
    assert np.linalg.eigvalsh(A).min() > -1e-6 * max(1.0, np.abs(A).max())
    scale = np.abs(A).max() * n_knots
    x = np.arange(n_knots) * 1.0
    np.testing.assert_allclose(hm.banded_sym_times(P, x), A @ x, rtol=1e-9, atol=1e-12 * scale)
    const = np.full(n_knots, offset)
    assert const @ A @ const < 1e-6 * max(1.0, np.abs(A).max())  # a constant heading costs nothing
    ramp = offset + rate * knot_s * np.arange(n_knots)
    cost = ramp @ A @ ramp
    P0 = hm.smoothness_prior(t, knot_s, n_knots, None)
    assert ramp @ _dense(P0) @ ramp < 1e-6 * max(1.0, np.abs(A).max())  # no rest: a constant rate is free
    # with rests, a constant rate costs (rate / REST_RATE_STD)^2 once per rest run
    k = np.minimum((t / knot_s).astype(int), n_knots - 2)
    n_in = np.bincount(k, minlength=n_knots - 1)
    n_rest = np.bincount(k, weights=rest.astype(float), minlength=n_knots - 1)
    at_rest = (n_in > 0) & (n_rest == n_in)
    runs = int(np.sum(np.diff(np.concatenate([[0], at_rest.astype(int)])) == 1))
    expected = runs * (rate / hm.REST_RATE_STD_RAD_S) ** 2
    np.testing.assert_allclose(cost, expected, rtol=1e-6, atol=1e-9 * scale)


def test_the_rate_may_change_at_a_rests_ends_for_free():
    """Drift before a rest, none during it, drift again after: costs nothing (a 6D filter re-estimates
    its bias when a rest starts); the same kink outside a rest is priced by the rate random walk."""
    knot_s, K = 0.1, 101
    t = np.arange(0.0, (K - 2) * knot_s + 1e-9, 0.01)
    rest = (t >= 3.0) & (t < 6.0)
    knots_t = np.arange(K) * knot_s
    rate = 0.01
    path = rate * np.clip(knots_t, None, 3.0) + rate * np.clip(knots_t - 6.0, 0.0, None)
    A = _dense(hm.smoothness_prior(t, knot_s, K, rest))
    assert path @ A @ path < 1e-6
    A0 = _dense(hm.smoothness_prior(t, knot_s, K, None))
    assert path @ A0 @ path > 1.0
