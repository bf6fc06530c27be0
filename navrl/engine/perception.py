"""The paper's state S = [D V I U] and the five state classes, from a sensor scan.

D_i = N - l(d_i) is sensor i's degree of danger, with distance level l(d) = min(floor(d/q), N);
V is the target's region (1..9), I whether the target is detected, U the wall flags.
"""

from __future__ import annotations

import math

import numpy as np

from navrl.spaces import CS, DS, FS, SS, WS

LEVEL_EPS = 1e-9  # d/q is computed in floating point: 0.6/0.2 must be level 3, not 2
FRONT_EDGE = math.radians(105.0)
SECTOR = math.radians(30.0)
UNIFORM = math.radians(40.0)


def distance_levels(d: np.ndarray, q: float, n: int) -> np.ndarray:
    """l(d) = min(floor(d / q), N) as int64, any shape."""
    return np.minimum(np.floor(d / q + LEVEL_EPS), n).astype(np.int64)


def target_region(bearing: np.ndarray, mode: str = "front7") -> np.ndarray:
    """(B,) bearing of the waypoint relative to the heading [rad] -> region V in 1..9.

    front7: regions 1..7 are the seven sensor sectors from right (-90 deg) to left (+90 deg),
    8 is rear-left (bearing > 105 deg), 9 rear-right (bearing < -105 deg).
    uniform9: nine 40 deg sectors from -180 deg, region 1 first.
    """
    if mode == "uniform9":
        v = np.floor((bearing + math.pi) / UNIFORM).astype(np.int64) + 1
        return np.minimum(np.maximum(v, 1), 9)
    front = np.floor((bearing + FRONT_EDGE) / SECTOR).astype(np.int64) + 1
    np.minimum(np.maximum(front, 1, out=front), 7, out=front)
    return np.where(bearing > FRONT_EDGE, 8, np.where(bearing < -FRONT_EDGE, 9, front))


def observation_size(encoding: str) -> int:
    return 24 if encoding == "onehot" else 16


def state_vector(danger: np.ndarray, n_levels: int, region: np.ndarray, detected: np.ndarray,
                 wall: np.ndarray, encoding: str = "scaled", out: np.ndarray | None = None
                 ) -> np.ndarray:
    """danger (B, 7) ints in 0..N, region (B,) 1..9, detected (B,), wall (B, 7) -> (B, 16|24).

    scaled: [D/N (7), V/9, I, U (7)]; onehot: [D/N (7), onehot(V) (9), I, U (7)].
    """
    b = danger.shape[0]
    if out is None:
        out = np.empty((b, observation_size(encoding)))
    out[:, :7] = danger * (1.0 / n_levels)
    if encoding == "onehot":
        out[:, 7:16] = 0.0
        out[np.arange(b), 6 + region] = 1.0
        out[:, 16] = detected
        out[:, 17:] = wall
    else:
        out[:, 7] = region * (1.0 / 9.0)
        out[:, 8] = detected
        out[:, 9:] = wall
    return out


def zone(d_min: np.ndarray, d_bou: float, d_cozy: float) -> np.ndarray:
    """(B,) sensed minimum distance -> SS (d_min >= d_bou), CS (d_cozy <= d_min), else DS."""
    return np.where(d_min >= d_bou, SS, np.where(d_min >= d_cozy, CS, DS))


def state_class(clearance: np.ndarray, waypoint_distance: np.ndarray, zones: np.ndarray,
                d_col: float, d_win: float) -> np.ndarray:
    """FS (clearance <= d_col), else WS (waypoint within d_win), else the zone."""
    return np.where(clearance <= d_col, FS, np.where(waypoint_distance <= d_win, WS, zones))


__all__ = ["distance_levels", "target_region", "state_vector", "zone", "state_class",
           "observation_size", "SS", "CS", "DS", "WS", "FS"]
