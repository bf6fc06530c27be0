"""Table 1 as SPEC.md reads it: every rule a named term, one (B,) array each.

One Table 1 value per transition, by precedence: R1 (-> FS), R2 (-> WS), then the zone change
(R3..R8), then the same-zone rules (approaching inside DS, evading in non-safe states). The
options (step cost, progress) are added on top; in the paper profile they are 0. Rules whose
value is 0 as printed (R3, R4, R8) have no term: they can never contribute.
"""

from __future__ import annotations

import functools

import numpy as np

from navrl.spaces import CS, DS, FS, SS, WS
from navrl.world.schema import Reward, Thresholds

TERMS: tuple[str, ...] = ("failure", "winning", "ds_to_cs", "cs_to_ds", "ds_to_ss",
                          "approach", "evade", "step_cost", "progress")


# Rule ids, in TERMS order for the Table 1 rules; NONE marks a transition that pays 0.
FAILURE, WINNING, DS_TO_CS, CS_TO_DS, DS_TO_SS, APPROACH, EVADE, NONE = range(8)
# The zone-change rules: ZONE_RULE[previous zone, zone] (SS, CS, DS order); the same zone
# stays NONE here and is resolved by the approaching / evading rules.
ZONE_RULE = np.full((3, 3), NONE)
ZONE_RULE[DS, CS], ZONE_RULE[CS, DS], ZONE_RULE[DS, SS] = DS_TO_CS, CS_TO_DS, DS_TO_SS
# Approaching inside DS: APPROACH_VALUE[inside the warning zone, min(delta, 3)]
APPROACH_VALUE = np.array([[0.0, 0.0, -0.3, -1.0], [0.0, -0.3, -0.6, -1.0]])
# Evading: EVADE_VALUE[was inside the warning zone, is inside]
EVADE_VALUE = np.array([[0.3, 0.3], [0.7, 0.0]])


def reward_terms(*args, **kwargs) -> dict[str, np.ndarray]:
    """Named reward terms for B transitions: ``{name: (B,)}`` views of ``reward_table``."""
    return dict(zip(TERMS, reward_table(*args, **kwargs)))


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
        value = np.where(rule == APPROACH, APPROACH_VALUE[inside, np.minimum(np.maximum(delta, 0), 3)],
                         np.where(rule == EVADE, EVADE_VALUE[(prev_dmin < th.d_warn).view(np.int8),
                                                        inside], value))
    table = np.zeros((len(TERMS), b))
    table[rule, _arange(b)] = value
    table[NONE] = 0.0  # row 7 is step_cost: NONE rows landed there, clear them
    if opts.step_cost:
        table[NONE] = np.where(~fail & (zone != SS), -opts.step_cost, 0.0)
    if opts.progress:
        table[NONE + 1] = np.where(fail, 0.0, opts.progress * progress_m)
    return table


@functools.lru_cache(maxsize=16)
def rule_values(opts: Reward) -> np.ndarray:
    """Each rule's value, indexed by rule id (graded rules filled in per transition)."""
    return np.array([opts.r1, 1.0, 0.6, opts.r6, opts.r7, 0.0, 0.0, 0.0])


@functools.lru_cache(maxsize=16)
def _arange(b: int) -> np.ndarray:
    return np.arange(b)
