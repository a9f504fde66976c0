"""Validation of the sample arrays every stage takes (one clear error naming the array and sample), the
runs of a boolean mask, the per-row norm of a 3-vector series, blockwise evaluation of per-row
arithmetic (:func:`map_rows`), a series times a small matrix (:func:`rows_matmul`), the remainder
by a full turn (:func:`remainder_2pi`) and the floor quotient by a whole number (:func:`floor_quotient`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
R = TypeVar("R")

#: Rows per block of :func:`map_rows`: a block's float64 temporaries (64 KiB per column) stay in the
#: CPU's cache through a chain of operations.
ROW_BLOCK = 8192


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


def median_step(t: ArrayLike) -> float:
    """Median step (s) of the sample times ``t`` (at least two samples): the nominal sample period.

    An O(N) pass over the whole series: the offline correction takes it once per recording and
    hands it down (``step_s`` arguments) rather than recomputing it at every stage.

    ``np.median`` of the steps bit for bit: the middle order statistic (the mean of the two middle
    ones for an even count, ``(a + b) / 2`` as ``np.mean`` computes it) of one partial sort, without
    ``np.median``'s own partition, which also places the maximum for its nan check (here: one pass of
    ``np.isnan``). Steps with a nan, and a zero median (whose sign numpy's partition decides), go to
    ``np.median`` itself.
    """
    d = np.diff(np.asarray(t, dtype=float))
    n = len(d)
    if n == 0 or np.isnan(d).any():
        return float(np.median(d))
    k = n // 2
    if n % 2:
        m = np.partition(d, k)[k]
    else:
        part = np.partition(d, [k - 1, k])
        m = (part[k - 1] + part[k]) / 2
    return float(m) if m != 0 else float(np.median(d))


def row_norm(v: ArrayLike) -> FloatArray:
    """Euclidean norm of each row of ``v`` ``(N, 3)``: ``np.linalg.norm(v, axis=1)`` bit for bit.

    The same squares summed in the same order (``(x^2 + y^2) + z^2``, as numpy's reduction over the
    row), written out: numpy's reduction over a length-3 axis costs about three times as much. The
    sums go straight into the output, :data:`ROW_BLOCK` rows at a time (their temporaries stay in the
    CPU cache).
    """
    a = np.asarray(v, dtype=float)
    out = np.empty(len(a))
    for b in row_blocks(len(a)):
        x, y, z = a[b, 0], a[b, 1], a[b, 2]
        o = out[b]
        np.multiply(x, x, out=o)
        o += y * y
        o += z * z
        np.sqrt(o, out=o)
    return out


def row_blocks(n: int, block: int = ROW_BLOCK) -> list[slice]:
    """Consecutive slices of ``block`` rows covering ``n`` rows; a last block of one row joins the one
    before (numpy computes a single row's matrix product as a vector product, whose sums may differ in
    the last bit from the matrix product's: :func:`rows_matmul`)."""
    out = []
    i = 0
    while i < n:
        j = n if n - i <= block + 1 else i + block
        out.append(slice(i, j))
        i = j
    return out


def map_rows(fn: Callable[..., R], *series: Any, block: int = ROW_BLOCK) -> R:
    """``fn(*series)``, evaluated on consecutive blocks of :data:`ROW_BLOCK` rows and joined.

    ``series`` are arrays with the rows along their first axis (all of one length); ``fn`` returns an
    array or a tuple of arrays with the rows along the first axis. For a ``fn`` that treats each row on
    its own (elementwise arithmetic: no reductions, scans or matrix products across rows) the result is
    the whole-series call's, bit for bit, but a long chain of operations on a long series runs on
    blocks that stay in the CPU cache instead of streaming every temporary through memory (the blocks
    of :func:`row_blocks`: no single-row block, so a ``fn`` that multiplies by a constant matrix,
    :func:`rows_matmul`, sees the same products as on the whole series). Series of different lengths
    (broadcasting) or shorter than a block are evaluated whole.
    """
    n = len(series[0])
    if n <= block or any(np.ndim(s) == 0 or len(s) != n for s in series):
        return fn(*series)
    parts = [fn(*(s[b] for s in series)) for b in row_blocks(n, block)]
    if isinstance(parts[0], tuple):
        return tuple(np.concatenate(p) for p in zip(*parts, strict=True))  # type: ignore[return-value]
    return np.concatenate(parts)  # type: ignore[return-value]


def rows_matmul(a: ArrayLike, m: ArrayLike) -> FloatArray:
    """``a @ m`` for a series ``a`` ``(N, k)`` and a small matrix ``m`` ``(k, p)``, bit for bit.

    Each row's product is the BLAS's own (the same kernel, the same sums), computed on consecutive
    blocks of :data:`ROW_BLOCK` rows written straight into one output. A block is below the size at
    which OpenBLAS splits a product over threads, so the product runs on the calling thread: on a
    busy machine a whole-series product waits for a second core (70 ms instead of 0.5 ms for
    180 000 quaternions with the other core loaded), and its worker thread then spins against the
    rest of the pipeline. The blocks are :func:`row_blocks` (none a single row, which numpy computes
    as a vector product). Series of at most one block, and other shapes, are one ``a @ m``.
    """
    x = np.asarray(a, dtype=float)
    mat = np.asarray(m, dtype=float)
    if x.ndim != 2 or mat.ndim != 2 or len(x) <= ROW_BLOCK:
        return x @ mat
    out = np.empty((len(x), mat.shape[1]))
    for b in row_blocks(len(x)):
        np.matmul(x[b], mat, out=out[b])
    return out


def remainder_2pi(x: ArrayLike) -> FloatArray:
    """``np.remainder(x, 2 * np.pi)`` bit for bit (in ``[0, 2 pi]``, the sign of the divisor).

    numpy's own definition for a positive divisor, written out: the exact ``np.fmod``, plus ``2 pi``
    where that is negative (one rounding, as numpy's), plus ``0.0`` elsewhere (which turns a ``-0.0``
    into numpy's ``+0.0`` and changes nothing else; nan and inf give nan). About three times as fast
    as ``np.remainder``, which computes the floor quotient as well.
    """
    two_pi = 2 * np.pi
    m = np.fmod(np.asarray(x, dtype=float), two_pi)
    return m + np.where(m < 0, two_pi, 0.0)


def floor_quotient(x: ArrayLike, step: float) -> FloatArray:
    """``np.floor_divide(x, step)`` bit for bit, for finite ``x`` with ``|x / step| < 2**52`` and a
    positive whole-number ``step`` (such as a window length of 5 s).

    numpy's floor division is the floor of the exact quotient (its remainder is exact). The floor of
    the rounded quotient ``x / step`` is that, or one more where the rounding went up to a whole number;
    ``q * step`` is exact (whole numbers below ``2**53``), so ``q * step > x`` tells, and that case is
    taken back by one. About four times as fast as ``np.floor_divide``, which computes the remainder
    (``np.fmod``) as well.
    """
    d = float(step)
    if not (d > 0 and d.is_integer()):
        raise ValueError(f"step must be a positive whole number, got {step!r}")
    xa = np.asarray(x, dtype=float)
    q = np.floor(xa / d)
    q -= q * d > xa
    return q


def true_runs(mask: ArrayLike) -> list[tuple[int, int]]:
    """The runs ``[a, b)`` of consecutive ``True`` in a 1-D boolean ``mask``, in order."""
    m = np.asarray(mask, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], m.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
