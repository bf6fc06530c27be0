"""Reductions over a short last axis, as folds over its columns.

NumPy reduces a short last axis slowly: ``x.min(-1)`` of a (1024, 8) array took 52 us here,
folding its 8 columns with ``np.minimum`` 8 us (``python benchmarks/numpy_costs.py`` measures
both). The minimum is exact, so the fold gives the same bits as the reduction.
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
