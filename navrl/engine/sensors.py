"""The seven range sensors: ray casts against the same geometry contact uses.

Sector i (0..6) is centred at ``spaces.SECTOR_CENTRES_DEG[i]`` = -90 + 30 i deg from the heading
(right to left) and casts
``rays_per_sector`` rays spread evenly across its width; it reports the nearest hit within
range d_bou, and whether that hit is static wall geometry (the paper's U). One more ray,
toward the current waypoint, tells whether the waypoint is in line of sight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navrl import spaces
from navrl.kernels import geometry as geo
from navrl.kernels import rng as crng
from navrl.kernels.folds import min_groups, min_last
from navrl.world.schema import Sensors


@dataclass
class Scan:
    """One sensing pass over B worlds (K = 7 x rays_per_sector rays)."""

    ray_range: np.ndarray  # (B, K) range per ray, clipped to d_bou [m]
    sector_range: np.ndarray  # (B, 7) nearest hit per sector [m]; d_bou = nothing seen
    wall: np.ndarray  # (B, 7) bool: that nearest hit is a wall
    target_visible: np.ndarray  # (B,) bool: nothing blocks the straight line to the waypoint
    target_distance: np.ndarray  # (B,) [m]
    target_bearing: np.ndarray  # (B,) relative to the heading [rad]


def ray_offsets(cfg: Sensors) -> np.ndarray:
    """(K,) ray angles relative to the heading [rad], sector by sector, right to left."""
    width = cfg.sector_width_deg
    centres = spaces.SECTOR_CENTRES_DEG[: cfg.sectors]
    k = cfg.rays_per_sector
    within = -width / 2 + width * (np.arange(k) + 0.5) / k
    return np.radians((centres[:, None] + within[None]).ravel())


def _culled_min(kernel, origin: np.ndarray, dirs: np.ndarray, dist: np.ndarray, reach: float,
                *shape: np.ndarray, shared: bool = False) -> np.ndarray:
    """Per world and ray, the nearest hit among the shapes within ``reach`` only.

    dist (B, N) exact distances to N shapes; shape arrays (B, N, ...), or (N, ...) when
    ``shared`` by every world (the walls).
    Shapes farther than ``reach`` cannot produce a hit within it, so they are skipped: the
    kernel runs on the (world, shape) pairs left, and a segmented min folds them per world.
    """
    b, k = dirs.shape[:2]
    out = np.full((b, k), np.inf)
    bi, si = np.nonzero(dist <= reach)  # sorted by world
    if bi.size:
        args = [(a[si] if shared else a[bi, si])[:, None] for a in shape]
        hits = kernel(origin[bi], dirs[bi], *args)[..., 0]  # (P, K)
        if b == 1:  # one world: a plain minimum, without the segment bookkeeping
            np.minimum.reduce(hits, axis=0, out=out[0])
        else:
            starts = np.flatnonzero(np.concatenate(([True], bi[1:] != bi[:-1])))
            out[bi[starts]] = np.minimum.reduceat(hits, starts, axis=0)
    return out


class Scanner:
    """Casts every sensor ray of B worlds in one batch.

    With ``near`` distances (from the contact test) and at least ``cull_from`` worlds, only the
    (world, shape) pairs within range are cast; the result is the same (tests check both).
    """

    cull_from = 1  # measured: culling pays even for one world (3,183-3,503 vs 2,954-2,964 steps/s)

    def __init__(self, cfg: Sensors, wall_a: np.ndarray, wall_b: np.ndarray,
                 circles, boxes):
        self.cfg = cfg
        self.offsets = ray_offsets(cfg)  # (K,) [rad], read-only, as the next two
        self.n_rays = self.offsets.size
        # each ray's direction in the robot's frame (rotated by the heading in every scan)
        self.offset_cos, self.offset_sin = np.cos(self.offsets), np.sin(self.offsets)
        for a in (self.offsets, self.offset_cos, self.offset_sin):
            a.setflags(write=False)
        self.wall_a, self.wall_b = wall_a, wall_b
        self.ci, self.bi = circles, boxes
        self.range = cfg.range

    def scan(self, pose: np.ndarray, center: np.ndarray, radius: np.ndarray, half: np.ndarray,
             heading: np.ndarray, target: np.ndarray, keys: np.ndarray | None = None,
             step: np.ndarray | None = None, near: tuple | None = None) -> Scan:
        """pose (B, 3), obstacle arrays (B, M, ...), target (B, 2) -> Scan.

        ``keys`` (B,) and ``step`` (B,) seed the range noise when ``noise_std`` > 0. ``near``
        = (walls (B,S), circles (B,Mc), boxes (B,Mb)) exact distances enables culling.
        Every ray, the line-of-sight ray included, is clipped to the sensor range.
        """
        b, k = pose.shape[0], self.n_rays
        origin = pose[:, :2]
        to_t = target - origin
        t_dist = np.hypot(to_t[:, 0], to_t[:, 1])
        t_angle = np.arctan2(to_t[:, 1], to_t[:, 0])
        # unit directions (B, K+1, 2): the rays by the angle-sum identity (two trig calls per
        # world, not per ray), then the line of sight (east when standing on the waypoint)
        dirs = np.empty((b, k + 1, 2))
        ch, sh = np.cos(pose[:, 2:3]), np.sin(pose[:, 2:3])
        np.subtract(ch * self.offset_cos, sh * self.offset_sin, out=dirs[:, :k, 0])
        np.add(sh * self.offset_cos, ch * self.offset_sin, out=dirs[:, :k, 1])
        there = t_dist == 0.0
        np.divide(to_t, (t_dist + there)[:, None], out=dirs[:, k])
        dirs[:, k, 0] += there
        ci, bi = self.ci, self.bi
        has_w = self.wall_a.size > 0
        has_c, has_b = center[:, ci].shape[1] > 0, center[:, bi].shape[1] > 0
        if near is not None and b >= self.cull_from:
            d_w, d_c, d_b = near
            reach = self.range
            wall_hit = _culled_min(geo.ray_segments, origin, dirs, d_w, reach, self.wall_a,
                                   self.wall_b, shared=True) if has_w \
                else np.full((b, k + 1), np.inf)
            obst_hit = _culled_min(geo.ray_circles, origin, dirs, d_c, reach, center[:, ci],
                                   radius[:, ci]) if has_c else np.full((b, k + 1), np.inf)
            if has_b:
                np.minimum(obst_hit, _culled_min(geo.ray_boxes, origin, dirs, d_b, reach,
                                                 center[:, bi], half[:, bi], heading[:, bi]),
                           out=obst_hit)
        else:
            wall_hit = min_last(geo.ray_segments(origin, dirs, self.wall_a, self.wall_b)) \
                if has_w else np.full((b, k + 1), np.inf)
            obst_hit = min_last(geo.ray_circles(origin, dirs, center[:, ci], radius[:, ci])) \
                if has_c else np.full((b, k + 1), np.inf)
            if has_b:
                np.minimum(obst_hit, min_last(geo.ray_boxes(origin, dirs, center[:, bi],
                                                            half[:, bi], heading[:, bi])),
                           out=obst_hit)
        hit = np.minimum(wall_hit, obst_hit)
        np.minimum(hit, self.range, out=hit)
        visible = hit[:, k] >= np.minimum(t_dist, self.range)

        rays = hit[:, :k]
        if self.cfg.noise_std > 0 and keys is not None:
            ctr = step.astype(np.uint64)[:, None] * np.uint64(k) + np.arange(k, dtype=np.uint64)
            noise = self.cfg.noise_std * crng.normal(keys, crng.NOISE, ctr)
            rays = np.minimum(np.maximum(rays + noise, 0.0), self.range)
        ns, per = self.cfg.sectors, self.cfg.rays_per_sector
        sector = min_groups(rays, ns, per)
        # the sector's nearest hit is a wall when its nearest wall is in range and no farther
        # than its nearest obstacle (noiseless hits: noise never makes a wall appear)
        near_wall = min_groups(wall_hit, ns, per)
        wall = near_wall <= min_groups(obst_hit, ns, per)
        wall &= near_wall < self.range
        bearing = (t_angle - pose[:, 2] + math.pi) % (2 * math.pi) - math.pi
        return Scan(rays, sector, wall, visible, t_dist, bearing)
