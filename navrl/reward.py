"""Table 1 as SPEC.md reads it: every rule a named term, one (B,) array each.

One Table 1 value per transition, by precedence: R1 (-> FS), R2 (-> WS), then the zone change
(R3..R8), then the same-zone rules (approaching inside DS, evading in non-safe states). The
options (step cost, progress) are added on top; in the paper profile they are 0. Rules whose
value is 0 as printed (R3, R4, R8) have no term: they can never contribute.
"""

from __future__ import annotations

import numpy as np

from navrl.config import Reward, Thresholds
from navrl.spaces import CS, DS, FS, SS, WS

TERMS: tuple[str, ...] = ("failure", "winning", "ds_to_cs", "cs_to_ds", "ds_to_ss",
                          "approach", "evade", "step_cost", "progress")


def reward_terms(prev_zone: np.ndarray, cls: np.ndarray, zone: np.ndarray,
                 prev_level: np.ndarray, level: np.ndarray,
                 prev_dmin: np.ndarray, dmin: np.ndarray, progress_m: np.ndarray,
                 th: Thresholds, opts: Reward) -> dict[str, np.ndarray]:
    """Named reward terms for B transitions.

    prev_zone, zone: SS/CS/DS of the states before and after; cls: class after (FS/WS/zone);
    prev_level, level: distance level of the sensed minimum; prev_dmin, dmin: that minimum [m];
    progress_m: metres gained toward the current waypoint during the step.
    """
    fail = cls == FS
    win = cls == WS
    plain = ~(fail | win)
    p_ss, p_cs, p_ds = prev_zone == SS, prev_zone == CS, prev_zone == DS
    z_ss, z_cs, z_ds = zone == SS, zone == CS, zone == DS
    delta = prev_level - level  # > 0: the nearest obstacle came closer by delta levels
    inside = dmin < th.d_warn
    was_inside = prev_dmin < th.d_warn

    # approaching inside DS (DS -> DS, delta >= 1)
    approaching = plain & p_ds & z_ds & (delta >= 1)
    approach_value = np.where(
        delta >= 3, -1.0,
        np.where(delta == 2, np.where(inside, -0.6, -0.3), np.where(inside, -0.3, 0.0)))
    # evading: non-safe -> same non-safe zone, delta <= -1
    evading = plain & ((p_cs & z_cs) | (p_ds & z_ds)) & (delta <= -1)
    evade_value = np.where(was_inside & ~inside, 0.7, np.where(~was_inside, 0.3, 0.0))

    terms = {
        "failure": np.where(fail, -1.0, 0.0),
        "winning": np.where(win, 1.0, 0.0),
        "ds_to_cs": np.where(plain & p_ds & z_cs, 0.6, 0.0),
        "cs_to_ds": np.where(plain & p_cs & z_ds, opts.r6, 0.0),
        "ds_to_ss": np.where(plain & p_ds & z_ss, 0.6, 0.0),
        "approach": np.where(approaching, approach_value, 0.0),
        "evade": np.where(evading, evade_value, 0.0),
        "step_cost": np.where(~fail & (zone != SS), -opts.step_cost, 0.0),
        "progress": np.where(fail, 0.0, opts.progress * progress_m),
    }
    return terms


def total(terms: dict[str, np.ndarray]) -> np.ndarray:
    out = np.zeros_like(terms["failure"])
    for v in terms.values():
        out += v
    return out
