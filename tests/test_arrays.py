"""core.arrays helpers: the fast row norm equals numpy's, bit for bit, whatever the array layout."""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.core.arrays import row_norm


@pytest.mark.parametrize("n", [1, 2, 7, 8, 9, 1000, 8193, 100_003])
def test_row_norm_is_numpys_bit_for_bit(n):
    rng = np.random.default_rng(n)
    base = rng.normal(size=(n, 8)) * rng.lognormal(sigma=3.0, size=(n, 1))
    layouts = {
        "C": np.ascontiguousarray(base[:, :3]),
        "F": np.asfortranarray(base[:, :3]),
        "column slice": base[:, 2:5],
        "row stride": base[::3, :3],
        "gathered": base[rng.integers(0, n, n), 3:6],
    }
    for name, v in layouts.items():
        assert np.array_equal(row_norm(v), np.linalg.norm(v, axis=1)), name


def test_row_norm_special_values():
    v = np.array([[np.nan, 1.0, 2.0], [np.inf, 1.0, 2.0], [-0.0, 0.0, -0.0], [1e-300, 1e-300, 0.0]])
    np.testing.assert_array_equal(row_norm(v), np.linalg.norm(v, axis=1))


def test_map_rows_equals_the_whole_series_call():
    from armtrack.core.anatomy import elbow_angles_from_quat
    from armtrack.core.arrays import ROW_BLOCK, map_rows
    from armtrack.core.quat import normalize, qconj_mult

    rng = np.random.default_rng(5)
    n = 2 * ROW_BLOCK + 17
    a, b = normalize(rng.normal(size=(n, 4))), normalize(rng.normal(size=(n, 4)))

    def chain(a, b):
        return elbow_angles_from_quat(qconj_mult(a, b))

    for got, ref in zip(map_rows(chain, a, b), chain(a, b), strict=True):
        assert np.array_equal(got, ref)
    assert np.array_equal(map_rows(qconj_mult, a, b), qconj_mult(a, b))
    # broadcasting (one quaternion against a series) is evaluated whole
    assert np.array_equal(map_rows(qconj_mult, a[0], b), qconj_mult(a[0], b))


@pytest.mark.parametrize("n", [1, 2, 5, 8192, 8193, 8194, 2 * 8192 + 1, 2 * 8192 + 17, 180_000])
def test_rows_matmul_is_the_matmul_bit_for_bit(n):
    from armtrack.core.arrays import rows_matmul
    from armtrack.core.quat import _left_matrix, _right_matrix

    rng = np.random.default_rng(n)
    base = rng.normal(size=(n, 6)) * rng.lognormal(sigma=2.0, size=(n, 1))
    c = rng.normal(size=4)
    layouts = {
        "C": np.ascontiguousarray(base[:, :4]),
        "column slice": base[:, 1:5],
        "F": np.asfortranarray(base[:, :4]),
    }
    for name, a in layouts.items():
        for m in (_left_matrix(c).T, _right_matrix(c).T, rng.normal(size=(4, 3))):
            assert np.array_equal(rows_matmul(a, m), a @ m), name


def test_remainder_2pi_is_numpys_bit_for_bit():
    from armtrack.core.arrays import remainder_2pi

    rng = np.random.default_rng(3)
    two_pi = 2 * np.pi
    k = rng.integers(-5, 6, 2000)
    x = np.concatenate(
        [
            rng.uniform(-10.0, 10.0, 100_000),
            rng.normal(size=20_000) * rng.lognormal(sigma=6.0, size=20_000),
            k * two_pi,  # exact multiples: fmod gives -0.0 for the negative ones
            np.nextafter(k * two_pi, np.inf),
            np.nextafter(k * two_pi, -np.inf),
            [0.0, -0.0, 1e-300, -1e-300, -5e-324, np.pi, -np.pi, two_pi, -two_pi, np.inf, -np.inf, np.nan],
        ]
    )
    with np.errstate(invalid="ignore"):  # inf: nan, as numpy's (which warns alike)
        got, ref = remainder_2pi(x), np.remainder(x, two_pi)
    assert np.array_equal(got, ref, equal_nan=True)
    assert np.array_equal(np.signbit(got), np.signbit(ref))


def test_median_step_is_numpys_median_bit_for_bit():
    from armtrack.core.arrays import median_step

    rng = np.random.default_rng(7)
    cases = [np.cumsum(rng.uniform(0.019, 0.021, n)) for n in (2, 3, 4, 5, 1000, 1001, 180_000)]
    cases += [np.arange(1000) / 50.0, np.round(np.cumsum(rng.uniform(0, 1, 999)), 2)]  # ties
    cases += [rng.normal(size=n) for n in (2, 10, 11, 5000)]  # not increasing: negative steps too
    cases += [np.zeros(5), np.array([0.0, 1.0, np.nan, 3.0]), np.array([0.0, 0.0, 1.0, 1.0])]
    for t in cases:
        with np.errstate(invalid="ignore"):
            ref = float(np.median(np.diff(t)))
        got = median_step(t)
        assert np.array_equal(got, ref, equal_nan=True) and np.signbit(got) == np.signbit(ref), len(t)


@pytest.mark.parametrize("step", [1.0, 3.0, 5.0, 60.0])
def test_floor_quotient_is_numpys_floor_divide_bit_for_bit(step):
    from armtrack.core.arrays import floor_quotient

    rng = np.random.default_rng(int(step))
    k = np.arange(-800, 800) * step  # exact multiples and their neighbours: where x / step rounds
    x = np.concatenate(
        [
            k,
            np.nextafter(k, np.inf),
            np.nextafter(k, -np.inf),
            np.nextafter(np.nextafter(k, -np.inf), -np.inf),
            rng.uniform(-4000.0, 4000.0, 100_000),
            np.cumsum(rng.uniform(0.019, 0.021, 50_000)),
            [0.0, -0.0, 1e-300, -1e-300, 5e-324, -5e-324],
        ]
    )
    got, ref = floor_quotient(x, step), np.floor_divide(x, step)
    assert np.array_equal(got, ref) and np.array_equal(np.signbit(got), np.signbit(ref))
    with pytest.raises(ValueError):
        floor_quotient(x, 0.1)
