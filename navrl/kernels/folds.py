"""Reductions over a short last axis, as folds over its columns; NumPy's summation order.

NumPy reduces a short last axis slowly: ``x.min(-1)`` of a (1024, 8) array took 52 us here,
folding its 8 columns with ``np.minimum`` 8 us (``python benchmarks/numpy_costs.py`` measures
both). The minimum is exact, so the fold gives the same bits as the reduction. A sum is not
exact, so its one-world form (``pairwise_sum1``) adds in NumPy's order.
"""

from __future__ import annotations

import numpy as np

# Below this many rows NumPy's reduction is the cheaper one: a fold makes N calls.
FOLD_FROM_ROWS = 64


def min_last(x: np.ndarray) -> np.ndarray:
    """``x.min(-1)`` for x (..., N) with N >= 1, by folding the N columns when there are at
    least ``FOLD_FROM_ROWS`` rows."""
    if x.size < FOLD_FROM_ROWS * x.shape[-1]:
        return x.min(-1)
    out = x[..., 0].copy()
    for i in range(1, x.shape[-1]):
        np.minimum(out, x[..., i], out=out)
    return out


def min_groups(x: np.ndarray, groups: int, per: int) -> np.ndarray:
    """(B, >= groups x per) columns laid out group by group (``per`` each; any further columns
    are ignored) -> (B, groups) minimum per group, by strided folds from ``FOLD_FROM_ROWS``
    rows on."""
    n = groups * per
    if x.shape[0] < FOLD_FROM_ROWS:  # few rows: one reduction beats ``per`` folds
        return x[:, :n].reshape(-1, groups, per).min(-1)
    out = x[:, 0:n:per].copy()
    for i in range(1, per):
        np.minimum(out, x[:, i:n:per], out=out)
    return out


_PAIRWISE_UNROLL = 8  # NumPy's pairwise summation: 8 partial sums ...
_PAIRWISE_BLOCK = 128  # ... over blocks of at most this many values, halved recursively


def pairwise_sum1(values: list[float]) -> float:
    """``np.add.reduce`` of a contiguous float64 run, in Python floats and NumPy's order, so
    the same bits: the identity 0.0 plus the pairwise sum (fewer than 8 values in turn; up to
    128 in 8 interleaved partial sums, combined pairwise, then the rest in turn; more, halved)."""
    n = len(values)
    if _PAIRWISE_UNROLL <= n < 2 * _PAIRWISE_UNROLL:  # one block: a step's reward terms
        v = values
        res = ((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7]))
        for i in range(_PAIRWISE_UNROLL, n):
            res += v[i]
        return 0.0 + res
    return 0.0 + _pairwise(values)


def _pairwise(values: list[float]) -> float:
    n = len(values)
    if n < _PAIRWISE_UNROLL:
        res = -0.0
        for v in values:
            res += v
        return res
    if n <= _PAIRWISE_BLOCK:
        r = values[:_PAIRWISE_UNROLL]
        whole = n - n % _PAIRWISE_UNROLL
        for i in range(_PAIRWISE_UNROLL, whole, _PAIRWISE_UNROLL):
            for j in range(_PAIRWISE_UNROLL):
                r[j] += values[i + j]
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        for v in values[whole:]:
            res += v
        return res
    half = n // 2
    half -= half % _PAIRWISE_UNROLL
    return _pairwise(values[:half]) + _pairwise(values[half:])
