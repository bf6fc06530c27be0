"""How far each sensed surface moved in one step, from two consecutive scans.

A ray at a fixed angle from a moving robot hits a different point of an obstacle every step,
so a hit point has no partner in the scan before. What does have one is the surface: the hits
of the previous scan, joined ray to neighbouring ray, trace the obstacles' outlines as they
were. A current hit's distance to that traced outline, and the direction to it, is the
surface's motion along its normal over the step (the only component a range sensor can see:
motion along a surface moves no point of it closer). Static surfaces give zero; so does the
robot's own motion, since both scans are placed in the map's frame.

``surface_motion`` is that measurement for every hit of every row at once, each against its
row's N outline segments; the shield extrapolates the hits with it (``navigator.predict``).
"""

from __future__ import annotations

import numpy as np

#: Neighbouring rays farther apart than this are not joined (a fan's two ends) [rad].
MAX_GAP = np.pi / 4


def outline(prev: np.ndarray, angles: np.ndarray, join: float
            ) -> tuple[np.ndarray, np.ndarray]:
    """The previous scan's hits ``prev`` (B, N, 2), NaN where a ray hit nothing, as segments
    (B, N, 2) ``a`` -> ``b``: each hit to the hit of the next ray by angle (cyclic), where the
    rays are at most ``MAX_GAP`` apart and both hits lie within ``join`` of each other, else
    the hit alone (a = b)."""
    turn = np.mod(angles, 2 * np.pi)
    order = np.argsort(turn, kind="stable")
    gap = np.mod(np.roll(turn[order], -1) - turn[order], 2 * np.pi)
    a = prev[:, order]
    b = np.roll(a, -1, axis=1)
    with np.errstate(invalid="ignore"):
        near = np.linalg.norm(b - a, axis=-1) <= join  # NaN (a miss) is not near
    b = np.where((near & (gap <= MAX_GAP))[..., None], b, a)
    return a, b


def surface_motion(prev: np.ndarray, now: np.ndarray, angles: np.ndarray, join: float,
                   reach: float) -> np.ndarray:
    """(B, N, 2): for each current hit ``now`` (B, N, 2; NaN = none), the vector from the
    nearest point of the previous scan's outline (``prev``, see ``outline``) to it: how far
    that surface moved toward the hit over the step. Zero where there is no current hit, no
    previous outline, or the nearest outline point is farther than ``reach`` (a surface that
    just came into view)."""
    out = np.zeros(now.shape)
    row, ray = np.nonzero(~np.isnan(now[..., 0]))  # the hits; each is measured on its own
    if not row.size:
        return out
    a, b = outline(prev, angles, join)
    ax, ay = a[row, :, 0], a[row, :, 1]  # (H, M): each hit's row's outline
    abx, aby = b[row, :, 0] - ax, b[row, :, 1] - ay
    apx, apy = now[row, ray, 0][:, None] - ax, now[row, ray, 1][:, None] - ay
    den = abx * abx + aby * aby
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.clip(np.where(den > 0, (apx * abx + apy * aby) / den, 0.0), 0.0, 1.0)
    dx, dy = apx - t * abx, apy - t * aby  # from the outline's nearest point to the hit
    dist = dx * dx + dy * dy
    dist[np.isnan(dist)] = np.inf
    j = dist.argmin(-1)[:, None]
    ok = np.take_along_axis(dist, j, 1)[:, 0] <= reach * reach
    best = np.stack([np.take_along_axis(dx, j, 1)[:, 0], np.take_along_axis(dy, j, 1)[:, 0]], -1)
    out[row[ok], ray[ok]] = best[ok]
    return out
