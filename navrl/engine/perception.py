"""The paper's state S = [D V I U] and the five state classes, from a sensor scan.

D_i = N - l(d_i) is sensor i's degree of danger, with distance level l(d) = min(floor(d/q), N);
V is the target's region (1..9), I whether the target is detected, U the wall flags.

Each rule has an array form for B worlds and, beside it, a form for one world in Python
numbers (the same name ending in 1) that gives the same bits: ``math.floor`` is ``np.floor``
and the comparisons are exact. The one-world engine (``navrl.engine.single``) uses those.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navrl.spaces import CS, DS, FS, SECTORS, SS, WS

LEVEL_EPS = 1e-9  # d/q is computed in floating point: 0.6/0.2 must be level 3, not 2
# front7: the seven sectors cover bearings within FRONT_EDGE of the heading, SECTOR each
FRONT_EDGE = math.radians(105.0)
SECTOR = math.radians(30.0)
UNIFORM = math.radians(40.0)  # uniform9: nine regions of this width from -180 deg
_floor = math.floor  # an int already, for the one-world forms
REGIONS = 9  # V takes the values 1..REGIONS
FRONT_REGIONS = 7  # front7: 1..7 the sectors right to left, then ...
REAR_LEFT, REAR_RIGHT = 8, 9  # ... beyond FRONT_EDGE to the left and to the right


@dataclass(frozen=True)
class ObsLayout:
    """Where each part of the state vector sits in an observation of one encoding."""

    danger: slice  # D / N, one per sector
    region: slice  # V / 9 (scaled: one column), or onehot(V) (onehot: nine)
    detected: int  # I
    wall: slice  # U, one per sector
    size: int

    @classmethod
    def of(cls, encoding: str) -> ObsLayout:
        v = REGIONS if encoding == "onehot" else 1
        return cls(slice(0, SECTORS), slice(SECTORS, SECTORS + v), SECTORS + v,
                   slice(SECTORS + v + 1, 2 * SECTORS + v + 1), 2 * SECTORS + v + 1)


SCALED, ONEHOT = ObsLayout.of("scaled"), ObsLayout.of("onehot")


def obs_layout(encoding: str) -> ObsLayout:
    return ONEHOT if encoding == "onehot" else SCALED


def observation_size(encoding: str) -> int:
    return obs_layout(encoding).size


# ----------------------------------------------------------------------------- D
def distance_levels(d: np.ndarray, q: float, n: int) -> np.ndarray:
    """l(d) = min(floor(d / q), N) as int64, any shape."""
    return np.minimum(np.floor(d / q + LEVEL_EPS), n).astype(np.int64)


def distance_levels1(d: list[float], q: float, n: int) -> list[int]:
    """``distance_levels`` of one world's distances (a list). As l is monotone, the level of
    their minimum is the minimum of their levels."""
    out = []
    for x in d:
        level = _floor(x / q + LEVEL_EPS)
        out.append(level if level <= n else n)
    return out


def danger(levels: np.ndarray, n: int) -> np.ndarray:
    """D = N - l per sector: (B, 7) distance levels -> (B, 7) ints in 0..N."""
    return n - levels


def danger1(levels: list[int], n: int) -> list[int]:
    """``danger`` of one world's sector levels."""
    return [n - v for v in levels]


# ----------------------------------------------------------------------------- V
def target_region(bearing: np.ndarray, mode: str = "front7") -> np.ndarray:
    """(B,) bearing of the waypoint relative to the heading [rad] -> region V in 1..9.

    front7: regions 1..7 are the seven sensor sectors from right (-90 deg) to left (+90 deg),
    8 is rear-left (bearing > 105 deg), 9 rear-right (bearing < -105 deg).
    uniform9: nine 40 deg sectors from -180 deg, region 1 first.
    """
    if mode == "uniform9":
        v = np.floor((bearing + math.pi) / UNIFORM).astype(np.int64) + 1
        return np.minimum(np.maximum(v, 1), REGIONS)
    front = np.floor((bearing + FRONT_EDGE) / SECTOR).astype(np.int64) + 1
    np.minimum(np.maximum(front, 1, out=front), FRONT_REGIONS, out=front)
    return np.where(bearing > FRONT_EDGE, REAR_LEFT,
                    np.where(bearing < -FRONT_EDGE, REAR_RIGHT, front))


def target_region1(bearing: float, mode: str = "front7") -> int:
    """``target_region`` of one bearing [rad]."""
    if mode == "uniform9":
        v = _floor((bearing + math.pi) / UNIFORM) + 1
        return 1 if v < 1 else (REGIONS if v > REGIONS else v)
    if bearing > FRONT_EDGE:
        return REAR_LEFT
    if bearing < -FRONT_EDGE:
        return REAR_RIGHT
    v = _floor((bearing + FRONT_EDGE) / SECTOR) + 1
    return 1 if v < 1 else (FRONT_REGIONS if v > FRONT_REGIONS else v)


# ----------------------------------------------------------------------------- S
def state_vector(danger: np.ndarray, n_levels: int, region: np.ndarray, detected: np.ndarray,
                 wall: np.ndarray, encoding: str = "scaled", out: np.ndarray | None = None
                 ) -> np.ndarray:
    """danger (B, 7) ints in 0..N, region (B,) 1..9, detected (B,), wall (B, 7) -> (B, 16|24).

    scaled: [D/N (7), V/9, I, U (7)]; onehot: [D/N (7), onehot(V) (9), I, U (7)]
    (``ObsLayout`` names the parts).
    """
    b = danger.shape[0]
    lay = obs_layout(encoding)
    if out is None:
        out = np.empty((b, lay.size))
    out[:, lay.danger] = danger * (1.0 / n_levels)
    if encoding == "onehot":
        out[:, lay.region] = 0.0
        out[np.arange(b), lay.region.start - 1 + region] = 1.0
    else:
        out[:, lay.region.start] = region * (1.0 / REGIONS)
    out[:, lay.detected] = detected
    out[:, lay.wall] = wall
    return out


def state_vector1(danger: list[int], n_levels: int, region: int, detected: bool,
                  wall: list[bool], encoding: str = "scaled") -> list[float]:
    """``state_vector`` of one world, as a list of floats."""
    inv = 1.0 / n_levels
    out = [d * inv for d in danger]
    if encoding == "onehot":
        onehot = [0.0] * REGIONS
        onehot[region - 1] = 1.0
        out += onehot
    else:
        out.append(region * (1.0 / REGIONS))
    out.append(1.0 if detected else 0.0)
    for u in wall:
        out.append(1.0 if u else 0.0)
    return out


# ----------------------------------------------------------------------------- classes
def zone(d_min: np.ndarray, d_bou: float, d_cozy: float) -> np.ndarray:
    """(B,) sensed minimum distance -> SS (d_min >= d_bou), CS (d_cozy <= d_min), else DS."""
    return np.where(d_min >= d_bou, SS, np.where(d_min >= d_cozy, CS, DS))


def zone1(d_min: float, d_bou: float, d_cozy: float) -> int:
    """``zone`` of one world."""
    return SS if d_min >= d_bou else (CS if d_min >= d_cozy else DS)


def state_class(clearance: np.ndarray, waypoint_distance: np.ndarray, zones: np.ndarray,
                d_col: float, d_win: float) -> np.ndarray:
    """FS (clearance <= d_col), else WS (waypoint within d_win), else the zone."""
    return np.where(clearance <= d_col, FS, np.where(waypoint_distance <= d_win, WS, zones))


def state_class1(clearance: float, waypoint_distance: float, zone: int, d_col: float,
                 d_win: float) -> int:
    """``state_class`` of one world."""
    return FS if clearance <= d_col else (WS if waypoint_distance <= d_win else zone)


__all__ = ["distance_levels", "distance_levels1", "danger", "danger1", "target_region",
           "target_region1", "state_vector", "state_vector1", "zone", "zone1", "state_class",
           "state_class1", "observation_size", "obs_layout", "ObsLayout", "SS", "CS", "DS",
           "WS", "FS"]
