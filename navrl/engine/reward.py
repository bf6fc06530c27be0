"""Table 1 as docs/paper.md reads it: every rule a named term, one (B,) array each.

One Table 1 value per transition, by precedence: R1 (-> FS), R2 (-> WS), then the zone change
(R3..R8), then the same-zone rules (approaching inside DS, evading in non-safe states). The
options (step cost, progress) are added on top; in the paper profile they are 0. Rules whose
value is 0 as printed (R3, R4, R8) have no term: they can never contribute.

Each rule has an array form for B worlds (``reward_table``) and, beside it, a form for one world
in Python floats (``reward_terms1``) that gives the same bits; the one-world engine uses it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from navrl.kernels.folds import pairwise_sum1
from navrl.spaces import CS, DS, FS, SS, WS
from navrl.world.schema import Reward, Thresholds

TERMS: tuple[str, ...] = ("failure", "winning", "ds_to_cs", "cs_to_ds", "ds_to_ss",
                          "approach", "evade", "step_cost", "progress")
#: The rows of the reward options, after the Table 1 rules.
STEP_COST, PROGRESS = TERMS.index("step_cost"), TERMS.index("progress")

#: Rule ids: the row of the rule's term in ``TERMS`` order.
FAILURE, WINNING, DS_TO_CS, CS_TO_DS, DS_TO_SS, APPROACH, EVADE = range(7)
#: The id of a transition no Table 1 rule pays. Its value is 0, written into the step-cost row,
#: which the step cost then overwrites (or leaves 0): every transition's rule is written with
#: one index, no mask.
NONE = STEP_COST
#: Table 1's fixed values (R1, R6 and R7 are config: ``reward.r1`` ...).
R2_WINNING = 1.0
R5_DS_TO_CS = 0.6
# The zone-change rules: ZONE_RULE[previous zone, zone] (SS, CS, DS order); the same zone
# stays NONE here and is resolved by the approaching / evading rules.
ZONE_RULE = np.full((3, 3), NONE)
ZONE_RULE[DS, CS], ZONE_RULE[CS, DS], ZONE_RULE[DS, SS] = DS_TO_CS, CS_TO_DS, DS_TO_SS
#: Approaching inside DS closes in by delta levels: APPROACH_VALUE[inside the warning zone,
#: min(delta, APPROACH_MAX_DELTA)].
APPROACH_MAX_DELTA = 3
APPROACH_VALUE = np.array([[0.0, 0.0, -0.3, -1.0], [0.0, -0.3, -0.6, -1.0]])
#: Evading: EVADE_VALUE[was inside the warning zone, is inside]
EVADE_VALUE = np.array([[0.3, 0.3], [0.7, 0.0]])
for _table in (ZONE_RULE, APPROACH_VALUE, EVADE_VALUE):
    _table.setflags(write=False)


@functools.lru_cache(maxsize=16)
def rule_values(opts: Reward) -> np.ndarray:
    """Each rule's value, indexed by rule id (the graded rules are filled in per transition)."""
    values = np.zeros(len(TERMS) - 1)
    values[[FAILURE, WINNING, DS_TO_CS, CS_TO_DS, DS_TO_SS]] = (
        opts.r1, R2_WINNING, R5_DS_TO_CS, opts.r6, opts.r7)
    values.setflags(write=False)
    return values


def reward_table(prev_zone: np.ndarray, cls: np.ndarray, zone: np.ndarray,
                 prev_level: np.ndarray, level: np.ndarray,
                 prev_dmin: np.ndarray, dmin: np.ndarray, progress_m: np.ndarray,
                 th: Thresholds, opts: Reward) -> np.ndarray:
    """Reward terms for B transitions as one (T, B) array, rows in ``TERMS`` order.

    prev_zone, zone: SS/CS/DS of the states before and after; cls: class after (FS/WS/zone);
    prev_level, level: distance level of the sensed minimum; prev_dmin, dmin: that minimum [m];
    progress_m: metres gained toward the current waypoint during the step.
    """
    b = cls.shape[0]
    fail = cls == FS
    delta = prev_level - level  # > 0: the nearest obstacle came closer by delta levels
    same = (prev_zone == zone) & (zone != SS)
    approach = same & (zone == DS) & (delta >= 1)
    evade = same & (delta <= -1)  # non-safe -> the same non-safe zone, moving away

    rule = np.where(fail, FAILURE, np.where(cls == WS, WINNING, np.where(
        approach, APPROACH, np.where(evade, EVADE, ZONE_RULE[prev_zone, zone]))))
    value = rule_values(opts)[rule]
    # the graded rules, looked up only where they occur (most steps have neither)
    if approach.any() or evade.any():
        inside = (dmin < th.d_warn).view(np.int8)
        graded = np.minimum(np.maximum(delta, 0), APPROACH_MAX_DELTA)
        value = np.where(rule == APPROACH, APPROACH_VALUE[inside, graded],
                         np.where(rule == EVADE, EVADE_VALUE[(prev_dmin < th.d_warn).view(np.int8),
                                                             inside], value))
    table = np.zeros((len(TERMS), b))
    table[rule, _arange(b)] = value
    if opts.step_cost:
        table[STEP_COST] = np.where(~fail & (zone != SS), -opts.step_cost, 0.0)
    if opts.progress:
        table[PROGRESS] = np.where(fail, 0.0, opts.progress * progress_m)
    return table


def reward_sum(table: np.ndarray) -> np.ndarray:
    """The reward of B transitions: their terms (T, B) summed -> (B,)."""
    return table.sum(0)


@dataclass(frozen=True, slots=True)
class Table1:
    """Table 1 for one world's options, as Python values (what ``reward_terms1`` reads)."""

    values: tuple[float, ...]  # by rule id, as rule_values
    d_warn: float  # [m]
    step_cost: float
    progress: float

    @classmethod
    def of(cls, th: Thresholds, opts: Reward) -> Table1:
        return cls(tuple(rule_values(opts).tolist()), th.d_warn, opts.step_cost, opts.progress)


_N_TERMS = len(TERMS)
_ZONE_RULE1 = ZONE_RULE.tolist()
_APPROACH_VALUE1 = APPROACH_VALUE.tolist()
_EVADE_VALUE1 = EVADE_VALUE.tolist()


def reward_terms1(t: Table1, prev_zone: int, cls: int, zone: int, prev_level: int, level: int,
                  prev_dmin: float, dmin: float, progress_m: float) -> list[float]:
    """``reward_table`` for one transition in Python floats: its terms in ``TERMS`` order, the
    same bits."""
    table = [0.0] * _N_TERMS
    fail = cls == FS
    delta = prev_level - level
    same = prev_zone == zone and zone != SS
    if fail:
        table[FAILURE] = t.values[FAILURE]
    elif cls == WS:
        table[WINNING] = t.values[WINNING]
    elif same and zone == DS and delta >= 1:
        graded = delta if delta <= APPROACH_MAX_DELTA else APPROACH_MAX_DELTA
        table[APPROACH] = _APPROACH_VALUE1[dmin < t.d_warn][graded]
    elif same and delta <= -1:
        table[EVADE] = _EVADE_VALUE1[prev_dmin < t.d_warn][dmin < t.d_warn]
    else:
        rule = _ZONE_RULE1[prev_zone][zone]
        table[rule] = t.values[rule]
    if t.step_cost:
        table[STEP_COST] = -t.step_cost if (not fail and zone != SS) else 0.0
    if t.progress:
        table[PROGRESS] = 0.0 if fail else t.progress * progress_m
    return table


#: ``reward_sum`` for one transition, (T,) terms -> float: NumPy's summation order, the same bits.
reward_sum1 = pairwise_sum1


@functools.lru_cache(maxsize=16)
def _arange(b: int) -> np.ndarray:
    return np.arange(b)
