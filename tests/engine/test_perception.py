"""State vector S = [D V I U] and the state classes, against values worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navrl.engine.perception import (
    distance_levels,
    state_class,
    state_vector,
    target_region,
    zone,
)
from navrl.spaces import CS, DS, FS, SS, WS


@pytest.mark.parametrize("d, level", [(0.0, 0), (0.19, 0), (0.2, 1), (0.6, 3), (0.59, 2),
                                      (1.0, 5), (1.99, 9), (2.0, 10), (5.0, 10)],
                         ids=lambda v: str(v))
def test_distance_levels_are_whole_steps_of_q(d, level):
    # 0.6 / 0.2 is 2.9999999999999996 in floating point: the level must still be 3
    assert distance_levels(np.array([d]), 0.2, 10)[0] == level


@pytest.mark.parametrize("bearing_deg, region", [
    (-90, 1), (-76, 1), (-74, 2), (-30, 3), (0, 4), (14, 4), (16, 5), (60, 6), (90, 7),
    (104, 7), (106, 8), (179, 8), (-106, 9), (-179, 9)], ids=lambda v: str(v))
def test_front7_regions(bearing_deg, region):
    assert target_region(np.array([math.radians(bearing_deg)]))[0] == region


@pytest.mark.parametrize("bearing_deg, region", [(-179, 1), (-141, 1), (-139, 2), (0, 5),
                                                 (19, 5), (21, 6), (179, 9)], ids=lambda v: str(v))
def test_uniform9_regions(bearing_deg, region):
    assert target_region(np.array([math.radians(bearing_deg)]), "uniform9")[0] == region


def test_state_vector_layout_scaled_and_onehot():
    danger = np.array([[0, 1, 2, 3, 4, 5, 10]])
    wall = np.array([[1, 0, 0, 0, 0, 0, 1]], bool)
    s = state_vector(danger, 10, np.array([4]), np.array([True]), wall)
    assert s.shape == (1, 16)
    np.testing.assert_allclose(s[0, :7], [0, .1, .2, .3, .4, .5, 1.0])
    assert s[0, 7] == pytest.approx(4 / 9) and s[0, 8] == 1.0
    np.testing.assert_array_equal(s[0, 9:], [1, 0, 0, 0, 0, 0, 1])
    h = state_vector(danger, 10, np.array([9]), np.array([False]), wall, "onehot")
    assert h.shape == (1, 24)
    np.testing.assert_array_equal(h[0, 7:16], [0] * 8 + [1])
    assert h[0, 16] == 0.0
    np.testing.assert_array_equal(h[0, 17:], [1, 0, 0, 0, 0, 0, 1])


def test_classes_in_spec_order():
    d_min = np.array([2.0, 1.5, 0.5, 2.0, 0.5])
    z = zone(d_min, 2.0, 1.0)
    np.testing.assert_array_equal(z, [SS, CS, DS, SS, DS])
    clearance = np.array([3.0, 1.5, 0.5, 3.0, 0.25])
    wp_dist = np.array([5.0, 5.0, 5.0, 0.3, 0.1])  # the last one wins but also touches
    np.testing.assert_array_equal(state_class(clearance, wp_dist, z, 0.25, 0.3),
                                  [SS, CS, DS, WS, FS])
