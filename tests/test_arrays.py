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
