"""Validation of the sample arrays every stage takes (one clear error naming the array and sample), the
runs of a boolean mask, and the per-row norm of a 3-vector series."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def check_series(name: str, a: ArrayLike, n: int | None = None, width: int = 3) -> FloatArray:
    """``a`` as a finite float array of shape ``(n, width)`` (any ``n`` when None).

    Raises ``ValueError`` naming ``name``: the expected shape, or the first sample with a non-finite
    value.
    """
    arr = np.asarray(a, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != width or (n is not None and len(arr) != n):
        expected = f"({'N' if n is None else n}, {width})"
        raise ValueError(f"{name} must have shape {expected}, got {arr.shape}")
    finite = np.isfinite(arr)
    if not finite.all():  # one flat pass; the per-sample reduction (slow on short rows) only on failure
        bad = ~finite.all(axis=1)
        raise ValueError(f"{name} has non-finite values at sample {int(np.argmax(bad))}")
    return arr


def row_norm(v: ArrayLike) -> FloatArray:
    """Euclidean norm of each row of ``v`` ``(N, 3)``: ``np.linalg.norm(v, axis=1)`` bit for bit.

    The same squares summed in the same order (``(x^2 + y^2) + z^2``, as numpy's reduction over the
    row), written out: numpy's reduction over a length-3 axis costs about three times as much.
    """
    a = np.asarray(v, dtype=float)
    x, y, z = a[:, 0], a[:, 1], a[:, 2]
    return np.sqrt(x * x + y * y + z * z)


def true_runs(mask: ArrayLike) -> list[tuple[int, int]]:
    """The runs ``[a, b)`` of consecutive ``True`` in a 1-D boolean ``mask``, in order."""
    m = np.asarray(mask, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], m.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
