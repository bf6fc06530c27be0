"""navrl.kernels.folds against NumPy's own reductions: a fold of the minimum is exact, so bit-equal."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from navrl.kernels.folds import min_groups, min_last


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=1, max_dims=3, min_side=1, max_side=9),
                  elements=st.floats(allow_nan=False)))
def test_min_last_equals_numpy_min_over_the_last_axis(x):
    got = min_last(np.repeat(x[None], 70, 0))[0]  # past FOLD_FROM_ROWS: the fold itself
    assert got.shape == x.shape[:-1]
    np.testing.assert_array_equal(got, x.min(-1))
    np.testing.assert_array_equal(min_last(x), x.min(-1))


def test_min_last_does_not_alias_its_input():
    x = np.tile([[3.0, 1.0], [2.0, 5.0]], (40, 1))
    out = min_last(x)
    out[:] = -1.0
    np.testing.assert_array_equal(x, np.tile([[3.0, 1.0], [2.0, 5.0]], (40, 1)))


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 5), st.integers(1, 4), st.integers(0, 3), st.sampled_from([1, 3, 80]),
       st.integers(0, 2 ** 32 - 1))
def test_min_groups_equals_the_minimum_of_each_group(groups, per, extra, rows, seed):
    x = np.random.default_rng(seed).normal(size=(rows, groups * per + extra))
    ref = np.array([[x[r, g * per:(g + 1) * per].min() for g in range(groups)]
                    for r in range(rows)])
    np.testing.assert_array_equal(min_groups(x, groups, per), ref)
