"""Each rule's one-world form (Python floats) against its array form, bit for bit, on random
inputs and on the edges where a rule changes its answer: exact thresholds, distances at
multiples of q, bearings on sector and region edges. The random ones are marked slow; the
edges run in the quick suite."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from navrl.engine import perception as per
from navrl.engine.behaviours.wander import wander_goal1, wander_goals
from navrl.engine.reward import (
    TERMS,
    Table1,
    reward_sum,
    reward_sum1,
    reward_table,
    reward_terms1,
)
from navrl.engine.sim import ActionMoves
from navrl.engine.single import trig_agrees
from navrl.kernels import geometry as geo
from navrl.kernels.folds import pairwise_sum1
from navrl.spaces import CS, DS, FS, SS, WS
from navrl.world.schema import Reward, Robot, Thresholds

TH = Thresholds(d_col=0.25, d_warn=0.6, d_cozy=1.4, d_win=0.3, level_width=0.2)
D_BOU = 2.0
Q_VALUES = (0.1, 0.2, 0.25, 0.3)


def same_bits(scalar, array) -> bool:
    """A Python float (or list of them) and a float64 array hold the same bits."""
    return np.array(scalar, np.float64).tobytes() == np.asarray(array, np.float64).tobytes()


def around(x: float) -> list[float]:
    """x and its two neighbouring floats."""
    return [math.nextafter(x, -math.inf), x, math.nextafter(x, math.inf)]


distances = st.floats(0.0, 6.0, allow_nan=False)
bearings = st.floats(-math.pi, math.pi, allow_nan=False, exclude_max=True)
EDGE_BEARINGS = [b for deg in [-180, *range(-105, 106, 30), *range(-180, 181, 40)]
                 for b in around(math.radians(deg)) if -math.pi <= b < math.pi]


# ----------------------------------------------------------------------------- D
@pytest.mark.slow
@settings(max_examples=400, deadline=None)
@given(d=st.lists(distances, min_size=1, max_size=9), q=st.sampled_from(Q_VALUES),
       n=st.integers(1, 20))
def test_distance_levels1_is_distance_levels(d, q, n):
    levels = per.distance_levels1(d, q, n)
    assert levels == per.distance_levels(np.array(d), q, n).tolist()
    # the one-world engine takes the level of the nearest reading as the least level
    assert min(levels) == per.distance_levels(np.array([min(d)]), q, n)[0]


@pytest.mark.parametrize("q", Q_VALUES)
def test_distance_levels1_at_multiples_of_q(q):
    n = 10
    ds = [x for k in range(n + 3) for x in around(k * q) if x >= 0.0]
    assert per.distance_levels1(ds, q, n) == per.distance_levels(np.array(ds), q, n).tolist()


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(levels=st.lists(st.integers(0, 10), min_size=7, max_size=7))
def test_danger1_is_danger(levels):
    assert per.danger1(levels, 10) == per.danger(np.array([levels]), 10)[0].tolist()


# ----------------------------------------------------------------------------- V
@pytest.mark.parametrize("mode", ["front7", "uniform9"])
@pytest.mark.slow
@settings(max_examples=400, deadline=None)
@given(bearing=bearings)
def test_target_region1_is_target_region(mode, bearing):
    assert per.target_region1(bearing, mode) == per.target_region(np.array([bearing]), mode)[0]


@pytest.mark.parametrize("mode", ["front7", "uniform9"])
def test_target_region1_on_sector_and_region_edges(mode):
    got = [per.target_region1(b, mode) for b in EDGE_BEARINGS]
    assert got == per.target_region(np.array(EDGE_BEARINGS), mode).tolist()
    assert set(got) == set(range(1, 10))  # the edges reach every region


# ----------------------------------------------------------------------------- S
@pytest.mark.parametrize("encoding", ["scaled", "onehot"])
@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(danger=st.lists(st.integers(0, 10), min_size=7, max_size=7), region=st.integers(1, 9),
       detected=st.booleans(), wall=st.lists(st.booleans(), min_size=7, max_size=7),
       n=st.integers(1, 20))
def test_state_vector1_is_state_vector(encoding, danger, region, detected, wall, n):
    one = per.state_vector1(danger, n, region, detected, wall, encoding)
    arr = per.state_vector(np.array([danger]), n, np.array([region]), np.array([detected]),
                           np.array([wall]), encoding)
    assert len(one) == per.observation_size(encoding) and same_bits(one, arr[0])


def test_obs_layout_names_the_parts_of_both_encodings():
    assert per.SCALED == per.ObsLayout(slice(0, 7), slice(7, 8), 8, slice(9, 16), 16)
    assert per.ONEHOT == per.ObsLayout(slice(0, 7), slice(7, 16), 16, slice(17, 24), 24)


# ----------------------------------------------------------------------------- classes
@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(d_min=st.one_of(distances, st.sampled_from(around(D_BOU) + around(TH.d_cozy))))
def test_zone1_is_zone(d_min):
    assert per.zone1(d_min, D_BOU, TH.d_cozy) == per.zone(np.array([d_min]), D_BOU, TH.d_cozy)[0]


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(clear=st.one_of(st.floats(-1.0, 3.0), st.sampled_from(around(TH.d_col))),
       to_wp=st.one_of(distances, st.sampled_from(around(TH.d_win))),
       z=st.sampled_from([SS, CS, DS]))
def test_state_class1_is_state_class(clear, to_wp, z):
    assert per.state_class1(clear, to_wp, z, TH.d_col, TH.d_win) == per.state_class(
        np.array([clear]), np.array([to_wp]), np.array([z]), TH.d_col, TH.d_win)[0]


# ----------------------------------------------------------------------------- Table 1
OPTIONS = [Reward(), Reward(step_cost=0.01, progress=0.5, r6=-0.6), Reward(r1=-2.0, r7=0.3)]
dmins = st.one_of(distances, st.sampled_from(around(TH.d_warn) + around(TH.d_cozy)))


@st.composite
def transitions(draw):
    prev_dmin, dmin = draw(dmins), draw(dmins)
    z = per.zone1(dmin, D_BOU, TH.d_cozy)
    cls = draw(st.sampled_from([z, WS, FS]))
    q, n = TH.level_width, 10
    return (per.zone1(prev_dmin, D_BOU, TH.d_cozy), cls, z, per.distance_levels1([prev_dmin], q, n)[0],
            per.distance_levels1([dmin], q, n)[0], prev_dmin, dmin,
            draw(st.floats(-0.5, 0.5, allow_nan=False)))


@pytest.mark.parametrize("opts", OPTIONS, ids=["paper", "shaped", "r1-r7"])
@pytest.mark.slow
@settings(max_examples=500, deadline=None)
@given(t=transitions())
@example(t=(DS, DS, DS, 6, 3, 1.2, 0.6, 0.0))  # approaching by 3 levels, at d_warn exactly
@example(t=(DS, DS, DS, 2, 3, 0.5, 0.6, 0.0))  # evading out of the warning zone
@example(t=(CS, DS, DS, 7, 6, 1.5, 1.3, -0.1))  # CS -> DS
@example(t=(DS, SS, SS, 6, 10, 1.3, 2.0, 0.2))  # DS -> SS
def test_reward_terms1_is_reward_table(opts, t):
    arrays = [np.array([v]) for v in t]
    table = reward_table(*arrays, TH, opts)
    one = reward_terms1(Table1.of(TH, opts), *t)
    assert len(one) == len(TERMS) and same_bits(one, table[:, 0])
    assert same_bits(reward_sum1(one), reward_sum(table))


@pytest.mark.slow
@settings(max_examples=500, deadline=None)
@given(values=st.lists(st.floats(-1e6, 1e6, allow_nan=False), max_size=300))
@example(values=[-0.0] * 9)
@example(values=[1e16, 1.0, -1e16, 1.0, 0.5, 0.25, 3.0, -7.0, 1e-3])
def test_pairwise_sum1_adds_in_numpys_order(values):
    # as a (N, 1) column, the layout of one world's terms (T, B = 1)
    assert same_bits(pairwise_sum1(values), np.array(values).reshape(-1, 1).sum(0)[0])


# ----------------------------------------------------------------------------- motion
@pytest.mark.slow
@settings(max_examples=400, deadline=None)
@given(a=st.floats(-40.0, 40.0))
@example(a=math.pi)
@example(a=-math.pi)
@example(a=math.nextafter(math.pi, 0.0))
def test_wrap_angle1_is_wrap_angle(a):
    assert same_bits(geo.wrap_angle1(a), geo.wrap_angle(np.array([a]))[0])


@pytest.mark.skipif(not trig_agrees(), reason="math.cos / math.sin differ from NumPy's here")
@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(turn=st.floats(-math.pi, math.pi), travel=st.floats(-1.0, 1.0))
@example(turn=0.0, travel=0.2)
def test_arc_endpoint1_is_arc_endpoint(turn, travel):
    arr = geo.arc_endpoint(0.0, 0.0, 0.0, np.array([turn]), travel)
    assert same_bits(list(geo.arc_endpoint1(turn, travel)), [a[0] for a in arr])


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(p=st.tuples(st.floats(-5, 15), st.floats(-5, 15)),
       a=st.tuples(st.floats(0, 10), st.floats(0, 10)),
       b=st.tuples(st.floats(0, 10), st.floats(0, 10)))
@example(p=(1.0, 1.0), a=(2.0, 2.0), b=(2.0, 2.0))  # a zero-length segment
def test_segment_distance1_is_segment_sets(p, a, b):
    seg = geo.SegmentSet(np.array([a]), np.array([b]))
    assert same_bits(geo.segment_distance1(*p, *seg.rows()[0]),
                     seg.to_points(np.array([p]))[0, 0])


@pytest.mark.parametrize("limit", [None, 60.0])
@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(bearing=bearings, heading=bearings)
def test_goal_turn1_is_goal_turn(limit, bearing, heading):
    moves = ActionMoves.of(Robot(goal_turn_max_deg=limit))
    assert same_bits(moves.goal_turn1(bearing, heading),
                     moves.goal_turn(np.array([bearing]), np.array([heading]))[0])


class _Arena:
    arena = (10.0, 7.0)


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(key=st.integers(0, 2**64 - 1), count=st.integers(0, 1000), slot=st.integers(0, 50),
       bound=st.floats(0.05, 1.0))
def test_wander_goal1_is_wander_goals(key, count, slot, bound):
    arr = wander_goals(_Arena, np.array([key], np.uint64), np.array([[count]]), np.array([slot]),
                       np.array([[bound]]))
    assert same_bits(list(wander_goal1(_Arena.arena, key, count, slot, bound)), arr[0, 0])


# ----------------------------------------------------------------------------- quick edges
def test_zone1_and_state_class1_at_their_thresholds():
    ds = [x for t in (D_BOU, TH.d_cozy, 0.0) for x in around(t) if x >= 0.0]
    assert [per.zone1(d, D_BOU, TH.d_cozy) for d in ds] == \
        per.zone(np.array(ds), D_BOU, TH.d_cozy).tolist()
    cases = [(c, w, z) for c in around(TH.d_col) for w in around(TH.d_win) for z in (SS, CS, DS)]
    clear, to_wp, z = (np.array(v) for v in zip(*cases))
    assert [per.state_class1(*c, TH.d_col, TH.d_win) for c in cases] == \
        per.state_class(clear, to_wp, z, TH.d_col, TH.d_win).tolist()


EDGE_DMINS = [0.1, *around(TH.d_warn), 0.8, 1.2, *around(TH.d_cozy), 1.7, D_BOU]


@pytest.mark.parametrize("opts", OPTIONS, ids=["paper", "shaped", "r1-r7"])
def test_reward_terms1_on_every_pair_of_edge_distances(opts):
    q, n = TH.level_width, 10
    cases = [(per.zone1(d0, D_BOU, TH.d_cozy), cls, z, per.distance_levels1([d0], q, n)[0],
              per.distance_levels1([d1], q, n)[0], d0, d1, 0.125)
             for d0 in EDGE_DMINS for d1 in EDGE_DMINS
             for z in [per.zone1(d1, D_BOU, TH.d_cozy)] for cls in (z, WS, FS)]
    table = reward_table(*(np.array(v) for v in zip(*cases)), TH, opts)
    t1 = Table1.of(TH, opts)
    for j, c in enumerate(cases):
        one = reward_terms1(t1, *c)
        assert same_bits(one, table[:, j]), c
        assert same_bits(reward_sum1(one), reward_sum(table[:, j:j + 1])), c


@pytest.mark.parametrize("encoding", ["scaled", "onehot"])
@pytest.mark.parametrize("region", range(1, 10))
def test_state_vector1_for_every_region(encoding, region):
    danger, wall = [0, 1, 2, 3, 4, 5, 10], [True, False, False, True, False, False, True]
    arr = per.state_vector(np.array([danger]), 10, np.array([region]), np.array([True]),
                           np.array([wall]), encoding)
    assert same_bits(per.state_vector1(danger, 10, region, True, wall, encoding), arr[0])


def test_wrap_and_goal_turn_at_the_half_turn():
    angles = [a for x in (math.pi, -math.pi, 3 * math.pi, 0.0) for a in around(x)]
    assert same_bits([geo.wrap_angle1(a) for a in angles], geo.wrap_angle(np.array(angles)))
    moves = ActionMoves.of(Robot(goal_turn_max_deg=60.0))
    limit = math.radians(60.0)
    bearings_ = [b for x in (limit, -limit, math.pi) for b in around(x)]
    assert same_bits([moves.goal_turn1(b, 0.0) for b in bearings_],
                     moves.goal_turn(np.array(bearings_), np.zeros(len(bearings_))))
