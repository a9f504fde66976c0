"""Validation of the sample arrays every stage takes (one clear error naming the array and sample), and
the runs of a boolean mask."""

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


def true_runs(mask: ArrayLike) -> list[tuple[int, int]]:
    """The runs ``[a, b)`` of consecutive ``True`` in a 1-D boolean ``mask``, in order."""
    m = np.asarray(mask, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], m.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
