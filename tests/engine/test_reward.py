"""Each Table 1 rule (as docs/paper.md reads it) on a hand-made transition."""

from __future__ import annotations

import numpy as np
import pytest

from navrl.engine.perception import distance_levels
from navrl.engine.reward import TERMS, reward_table
from navrl.spaces import CS, DS, FS, SS, WS
from navrl.world.schema import Reward, Thresholds

# d_cozy raised to 1.4 m so that DS -> DS transitions outside the warning zone can close in by
# two or three levels (with the default 1.0 m, DS outside d_warn spans levels 3..4 only).
TH = Thresholds(d_col=0.25, d_warn=0.6, d_cozy=1.4, d_win=0.3, level_width=0.2)
ZONE = {"SS": SS, "CS": CS, "DS": DS}


def one(prev_zone, cls, zone, prev_dmin, dmin, progress=0.0, opts=Reward()):
    lv = lambda d: distance_levels(np.array([d]), TH.level_width, 10)  # noqa: E731
    table = reward_table(np.array([prev_zone]), np.array([cls]), np.array([zone]), lv(prev_dmin),
                         lv(dmin), np.array([prev_dmin]), np.array([dmin]),
                         np.array([progress]), TH, opts)
    return {k: float(v[0]) for k, v in zip(TERMS, table)}


CASES = [
    # id, prev zone, class reached, zone reached, d_min before, d_min after, expected total
    ("R1 DS->FS", DS, FS, DS, 0.4, 0.2, -1.0),
    ("R1 CS->FS fast obstacle", CS, FS, DS, 1.5, 0.2, -1.0),
    ("R2 SS->WS", SS, WS, SS, 2.0, 2.0, 1.0),
    ("R2 DS->WS", DS, WS, DS, 0.5, 0.5, 1.0),
    ("R2 beats approaching", DS, WS, DS, 0.8, 0.59, 1.0),
    ("R1 beats evading", DS, FS, DS, 0.5, 0.7, -1.0),
    ("R3 SS->CS", SS, CS, CS, 2.0, 1.5, 0.0),
    ("R4 CS->SS", CS, SS, SS, 1.9, 2.0, 0.0),
    ("R5 DS->CS", DS, CS, CS, 1.3, 1.5, 0.6),
    ("R6 CS->DS as printed", CS, DS, DS, 1.5, 1.3, 0.0),
    ("R7 DS->SS", DS, SS, SS, 1.3, 2.0, 0.6),
    ("R8 SS->DS", SS, DS, DS, 2.0, 1.3, 0.0),
    # approaching, outside the warning zone: levels 6 -> 5 -> 4 -> 3 at 1.2, 1.0, 0.8, 0.6 m
    ("approach out d1", DS, DS, DS, 1.2, 1.0, 0.0),
    ("approach out d2", DS, DS, DS, 1.2, 0.8, -0.3),
    ("approach out d3", DS, DS, DS, 1.2, 0.6, -1.0),
    # approaching, inside the warning zone (d_min < 0.6)
    ("approach in d1", DS, DS, DS, 0.6, 0.59, -0.3),
    ("approach in d2", DS, DS, DS, 0.8, 0.59, -0.6),
    ("approach in d3", DS, DS, DS, 1.0, 0.59, -1.0),
    ("approach in d4", DS, DS, DS, 1.2, 0.59, -1.0),
    # evading
    ("evade leaves warning zone", DS, DS, DS, 0.5, 0.7, 0.7),
    ("evade already outside", DS, DS, DS, 0.7, 0.9, 0.3),
    ("evade CS->CS outside", CS, CS, CS, 1.5, 1.7, 0.3),
    ("evade still inside", DS, DS, DS, 0.3, 0.5, 0.0),
    # neither
    ("DS->DS same level", DS, DS, DS, 0.81, 0.85, 0.0),
    ("CS->CS approaching", CS, CS, CS, 1.9, 1.5, 0.0),
    ("SS->SS", SS, SS, SS, 2.0, 2.0, 0.0),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_table1_rule(case):
    _, pz, cls, z, d0, d1, expected = case
    terms = one(pz, cls, z, d0, d1)
    assert sum(terms.values()) == pytest.approx(expected)
    # exactly one Table 1 term is nonzero at most (one value per transition)
    assert sum(1 for k in TERMS if terms[k] != 0.0) <= 1


def test_r6_option_gives_the_lost_sign():
    terms = one(CS, DS, DS, 1.5, 1.3, opts=Reward(r6=-0.6))
    assert terms["cs_to_ds"] == pytest.approx(-0.6)


def test_step_cost_only_in_non_safe_states():
    opts = Reward(step_cost=0.01)
    assert one(SS, SS, SS, 2.0, 2.0, opts=opts)["step_cost"] == 0.0
    assert one(SS, CS, CS, 2.0, 1.5, opts=opts)["step_cost"] == pytest.approx(-0.01)
    assert one(CS, FS, DS, 1.5, 0.2, opts=opts)["step_cost"] == 0.0  # the crash pays R1 only


def test_progress_term_is_weight_times_metres_gained():
    opts = Reward(progress=0.5)
    assert one(SS, SS, SS, 2.0, 2.0, progress=0.2, opts=opts)["progress"] == pytest.approx(0.1)
    assert one(SS, SS, SS, 2.0, 2.0, progress=-0.2, opts=opts)["progress"] == pytest.approx(-0.1)


def test_paper_profile_has_no_options():
    terms = one(SS, CS, CS, 2.0, 1.5, progress=0.2)
    assert terms["step_cost"] == 0.0 and terms["progress"] == 0.0
