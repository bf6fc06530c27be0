"""The one ray caster of the sensors and the navigator, batched and one-world, and range noise.

Rays run from robots against a world's static walls and its obstacle slots (circles and
oriented boxes); the range noise is what the sensors add to the hits.

Two forms of one computation, with the same bits:

- batched (``RayCaster.cast``): B worlds x K rays as NumPy arrays, by the geometry kernels
  ``ray_segments``, ``ray_circles`` and ``ray_boxes``; given the robots' distances to the
  shapes it casts only at the (world, shape) pairs within the sensor range;
- one world (``RayCaster.cast1``): Python floats for ``navrl.engine.single``, by the kernels'
  one-origin forms ``ray_segments1``, ``ray_circles1`` and ``ray_boxes1``, over the shapes the
  caller lists.

A world with a map (``navrl.world.gridmap``) adds its blocked cells to the walls: the segment
kernel against the grid's outline where it has one, else ``grid_hits``, which walks each ray's
crossings of the grid's lines, vectorised over worlds and rays (the batched form only: such a
world always runs on the batched engine).

The paper's sensors (``sensors.Scanner``, ``single_sensing``) and the navigator's front and
rear rays (``navrl.agent.navigator.observation``) all cast through it.
"""

from __future__ import annotations

import math

import numpy as np

from navrl.kernels import geometry as geo
from navrl.kernels import rng as crng
from navrl.kernels.folds import min_last
from navrl.world.gridmap import OccupancyGrid

_INF = float("inf")
GRID_BLOCK = 8  # grid lines per axis walked at once before the rays that hit leave the walk


def _blocked_at(grid: OccupancyGrid, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Whether cell (column i, row j) is blocked; cells outside the grid are free (the padded
    grid's free border stands for them all)."""
    padded = grid.padded
    rows, cols = padded.shape
    jj = np.clip(j + 1, 0, rows - 1)
    jj *= cols
    jj += np.clip(i + 1, 0, cols - 1)
    return padded.ravel().take(jj)


def grid_hits(grid: OccupancyGrid, origin: np.ndarray, dirs: np.ndarray, reach: float,
              after: np.ndarray | None = None) -> np.ndarray:
    """origin (R, 2), unit dirs (R, 2) -> (R,) distance to the first blocked cell each ray
    touches (cells are closed squares: 0 when the origin is in or on one; a ray along a cell
    edge or through a corner touches the cells on both sides), inf when none within ``reach``.

    A ray first touches a cell on one of its faces, so only the crossings of grid lines matter:
    at the crossing of line k (x = k res, then y = k res) at distance t, the cell entered
    beyond the line, and where the crossing lies exactly on a perpendicular line, the cells on
    both sides of it. Cell membership is decided on the products k x res, the same numbers that
    bound the cells. The lines are walked GRID_BLOCK at a time on both axes, and a ray leaves
    the walk once its nearest hit is nearer than every crossing not yet looked at. ``after``
    (R,): a distance before which each ray is known to touch no blocked cell (from a coarser
    grid): the walk starts one line before it."""
    r = origin.shape[0]
    out = np.full(r, np.inf)
    if not r:
        return out
    res = grid.resolution
    local = (origin[:, 0] - grid.x0, origin[:, 1] - grid.y0)
    cell = (grid.cell_edges(local[0], 0).astype(np.int64),
            grid.cell_edges(local[1], 1).astype(np.int64))
    on = (cell[0] * res == local[0], cell[1] * res == local[1])
    i, j = cell
    start = (_blocked_at(grid, i, j) | (on[0] & _blocked_at(grid, i - 1, j))
             | (on[1] & _blocked_at(grid, i, j - 1))
             | (on[0] & on[1] & _blocked_at(grid, i - 1, j - 1)))
    out[start] = 0.0
    n_lines = int(math.ceil(reach / res)) + 1
    # per axis: the first line beyond the origin and the step between lines (+1 or -1)
    first, step = [], []
    for axis in (0, 1):
        forward = dirs[:, axis] > 0
        ca = cell[axis]
        k0 = np.where(forward, ca + 1, np.where(ca * res == local[axis], ca - 1, ca))
        step.append(np.where(forward, 1, -1))
        if after is not None:  # lines crossed before ``after``, less one for rounding
            skip = np.floor(np.abs(dirs[:, axis]) * np.where(start, 0.0, after) / res) - 1
            k0 = k0 + step[-1] * np.maximum(skip, 0).astype(np.int64)
        first.append(k0)
    rows = np.flatnonzero(~start)
    block = np.arange(GRID_BLOCK)
    for lo in range(0, n_lines, GRID_BLOCK):
        if not rows.size:
            break
        nxt = np.full(rows.size, np.inf)  # the nearest crossing after this block
        for axis in (0, 1):
            across = 1 - axis
            da = dirs[rows, axis]
            moving = da != 0
            sub = rows[moving]
            if not sub.size:
                continue
            da = da[moving, None]
            k = first[axis][sub, None] + step[axis][sub, None] * (lo + block)  # (P, G)
            a = local[axis][sub, None]
            t = (k * res - a) / da
            cross = local[across][sub, None] + t * dirs[sub, across, None]
            cb = grid.cell_edges(cross, across).astype(np.int64)
            edge = cb * res == cross
            entered = np.where(step[axis][sub, None] > 0, k, k - 1)
            ij = (entered, cb) if axis == 0 else (cb, entered)
            ij_below = (entered, cb - 1) if axis == 0 else (cb - 1, entered)
            hit = _blocked_at(grid, *ij)
            hit |= edge & _blocked_at(grid, *ij_below)
            hit &= t <= reach
            out[sub] = np.minimum(out[sub], np.where(hit, t, np.inf).min(1))
            k_next = first[axis][sub] + step[axis][sub] * (lo + GRID_BLOCK)
            nxt[moving] = np.minimum(nxt[moving], (k_next * res - local[axis][sub]) / da[:, 0])
        rows = rows[(out[rows] > nxt) & (nxt <= reach)]
    return out


def fan_directions(heading: np.ndarray, offset_cos: np.ndarray, offset_sin: np.ndarray,
                   out: np.ndarray | None = None) -> np.ndarray:
    """(B, K, 2) unit directions of K rays at fixed offsets from B headings (B, 1) [rad],
    given the offsets' cos and sin (K,): by the angle-sum identity, two trig calls per world,
    not per ray. ``out``: a (B, K, 2) array (or view) to write them into."""
    if out is None:
        out = np.empty((heading.shape[0], offset_cos.size, 2))
    ch, sh = np.cos(heading), np.sin(heading)
    np.subtract(ch * offset_cos, sh * offset_sin, out=out[..., 0])
    np.add(sh * offset_cos, ch * offset_sin, out=out[..., 1])
    return out


def fan_directions1(heading: float, offsets: list) -> tuple[list, list]:
    """``fan_directions`` of one heading: (dxs, dys), given the offsets' (cos, sin) pairs;
    ``math.cos`` / ``math.sin`` give NumPy's bits where ``single.trig_agrees``."""
    ch, sh = math.cos(heading), math.sin(heading)
    return [ch * c - sh * s for c, s in offsets], [sh * c + ch * s for c, s in offsets]


def range_noise(keys: np.ndarray, steps: np.ndarray, n: int, std: float,
                stream: int = crng.NOISE) -> np.ndarray:
    """(B, n) Gaussian range noise of ``std`` [m] for n rays of B worlds: counter
    ``step * n + ray`` of ``stream`` under each world's episode key, so a draw depends only on
    (episode, step, ray)."""
    ctr = steps.astype(np.uint64)[:, None] * np.uint64(n) + np.arange(n, dtype=np.uint64)
    return std * crng.normal(keys, stream, ctr)


def add_noise(ranges: np.ndarray, noise: np.ndarray, reach: float) -> np.ndarray:
    """Noisy ranges, kept within [0, reach]."""
    return np.minimum(np.maximum(ranges + noise, 0.0), reach)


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


class RayCaster:
    """Casts rays against one world's static walls (shared by every copy of the world) and
    its obstacle slots: ``circles`` and ``boxes`` index the slots of each kind. Hits are not
    clipped: a miss is inf, and the caller clips to ``reach`` (the sensor range)."""

    def __init__(self, wall_a: np.ndarray, wall_b: np.ndarray, circles, boxes, reach: float,
                 grid: OccupancyGrid | None = None):
        self.wall_a, self.wall_b = wall_a, wall_b
        self.grid = grid  # a map's blocked cells: hits count as walls
        self.circles, self.boxes = circles, boxes
        self.reach = reach
        # the one-world form's wall constants (ax, ay, ex, ey, den), as ``Sim.walls.rows()``
        self.wall_rows = geo.SegmentSet(wall_a, wall_b).rows()

    def cast(self, origin: np.ndarray, dirs: np.ndarray, center: np.ndarray,
             radius: np.ndarray, half: np.ndarray, heading: np.ndarray,
             near: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
        """origin (B, 2), unit dirs (B, K, 2), the obstacle arrays of the B worlds (B, M, ...)
        -> (nearest wall hit, nearest obstacle hit), each (B, K) [m], inf for none.

        ``near`` = (walls (B, S), circles (B, Mc), boxes (B, Mb)) exact distances from the
        origins: only the shapes within ``reach`` are cast at (hits within reach unchanged).
        """
        b, k = dirs.shape[:2]
        ci, bi = self.circles, self.boxes
        has_w = self.wall_a.size > 0
        has_c, has_b = center[:, ci].shape[1] > 0, center[:, bi].shape[1] > 0
        if near is not None:
            d_w, d_c, d_b = near
            reach = self.reach
            wall_hit = _culled_min(geo.ray_segments, origin, dirs, d_w, reach, self.wall_a,
                                   self.wall_b, shared=True) if has_w \
                else np.full((b, k), np.inf)
            obst_hit = _culled_min(geo.ray_circles, origin, dirs, d_c, reach, center[:, ci],
                                   radius[:, ci]) if has_c else np.full((b, k), np.inf)
            if has_b:
                np.minimum(obst_hit, _culled_min(geo.ray_boxes, origin, dirs, d_b, reach,
                                                 center[:, bi], half[:, bi], heading[:, bi]),
                           out=obst_hit)
        else:
            wall_hit = min_last(geo.ray_segments(origin, dirs, self.wall_a, self.wall_b)) \
                if has_w else np.full((b, k), np.inf)
            obst_hit = min_last(geo.ray_circles(origin, dirs, center[:, ci], radius[:, ci])) \
                if has_c else np.full((b, k), np.inf)
            if has_b:
                np.minimum(obst_hit, min_last(geo.ray_boxes(origin, dirs, center[:, bi],
                                                            half[:, bi], heading[:, bi])),
                           out=obst_hit)
        if self.grid is not None:
            np.minimum(wall_hit, self._grid_cast(origin, dirs), out=wall_hit)
        # a ray from a point on two shapes hits both at t = 0.0 and -0.0: the least of them
        # is either, in either form; + 0.0 makes both 0.0, as cast1 does
        wall_hit += 0.0
        obst_hit += 0.0
        return wall_hit, obst_hit

    def _grid_cast(self, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """(B, K) hits on the map's cells within ``reach`` (inf beyond): against the grid's
        outline segments where it has one (``OccupancyGrid.outline``), else by the cells."""
        ends = self.grid.outline_ends
        if ends is None:
            return self._cell_cast(origin, dirs)
        grid, reach = self.grid, self.reach
        b, k = dirs.shape[:2]
        dirs = np.broadcast_to(dirs, (origin.shape[0], k, 2))
        local = origin - (grid.x0, grid.y0)
        if not ends[0].size:
            out = np.full((b, k), np.inf)
        else:
            idx = grid.near_outline(local[:, 0], local[:, 1], reach)
            bi, col = np.nonzero(idx < ends[0].shape[0])  # the padding is skipped
            out = np.full((b, k), np.inf)
            if bi.size:
                si = idx[bi, col]
                hits = geo.ray_segments(local[bi], dirs[bi], ends[0][si][:, None],
                                        ends[1][si][:, None])[..., 0]  # (P, K)
                starts = np.flatnonzero(np.concatenate(([True], bi[1:] != bi[:-1])))
                out[bi[starts]] = np.minimum.reduceat(hits, starts, axis=0)
            out[out > reach] = np.inf
        out[grid.touches(local[:, 0], local[:, 1])] = 0.0  # in or on a cell: every ray at 0
        return out

    def _cell_cast(self, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """(B, K) hits on the map's cells, cast only along the rays whose box (origin to
        origin + reach x direction) holds a blocked cell and that touch a block of the coarse
        grid holding one (no other ray can hit one in reach), each walked from that touch."""
        b, k = dirs.shape[:2]
        out = np.full((b, k), np.inf)
        near = np.flatnonzero(self.grid.any_within(origin, self.reach))
        if near.size:
            o = np.repeat(origin[near], k, axis=0)
            d = np.broadcast_to(dirs[near] if dirs.shape[0] == b else dirs,
                                (near.size, k, 2)).reshape(-1, 2)
            end = o + self.reach * d
            rays = np.flatnonzero(self.grid.any_in_box(np.minimum(o, end), np.maximum(o, end)))
            # the coarse grid's first touch: no blocked cell is touched before it
            coarse = grid_hits(self.grid.coarse, o[rays], d[rays], self.reach)
            rays, coarse = rays[np.isfinite(coarse)], coarse[np.isfinite(coarse)]
            hits = np.full(o.shape[0], np.inf)
            hits[rays] = grid_hits(self.grid, o[rays], d[rays], self.reach, coarse)
            out[near] = hits.reshape(-1, k)
        return out

    def ranges(self, pose: np.ndarray, offset_cos: np.ndarray, offset_sin: np.ndarray,
               center: np.ndarray, radius: np.ndarray, half: np.ndarray,
               heading: np.ndarray, near: tuple | None = None) -> np.ndarray:
        """(B, K) ranges, clipped to ``reach``, of K rays at fixed offsets (their cos and sin)
        from robots at ``pose`` (B, 3), against everything (``near``: as ``cast``'s, the
        same ranges)."""
        dirs = fan_directions(pose[:, 2:3], offset_cos, offset_sin)
        wall_hit, obst_hit = self.cast(pose[:, :2], dirs, center, radius, half, heading, near)
        hit = np.minimum(wall_hit, obst_hit, out=wall_hit)
        return np.minimum(hit, self.reach, out=hit)

    def cast1(self, x: float, y: float, dxs: list, dys: list, walls, circles, boxes,
              cx: list, cy: list, radius: list, hcos: list, hsin: list, hx: list,
              hy: list) -> tuple[list, list]:
        """``cast`` of one world in Python floats, from (x, y) along unit directions
        (dxs, dys), against the walls, circle slots and box slots listed (indices):
        (nearest wall hit, nearest obstacle hit) per ray, inf for none. The obstacles as
        lists by slot: centres (cx, cy), radii, and the boxes' heading cos and sin (NumPy's)
        and half extents widened by ``geometry.BOX_WIDEN``."""
        nr = len(dxs)
        wall_hit, obst_hit = [_INF] * nr, [_INF] * nr
        if walls:  # (a kernel call saved where no shape of a kind is listed)
            geo.ray_segments1(x, y, dxs, dys, self.wall_rows, walls, wall_hit)
        if circles:
            geo.ray_circles1(x, y, dxs, dys, cx, cy, radius, circles, obst_hit)
        if boxes:
            geo.ray_boxes1(x, y, dxs, dys, cx, cy, hcos, hsin, hx, hy, boxes, obst_hit)
        return [h + 0.0 for h in wall_hit], [h + 0.0 for h in obst_hit]  # -0.0 as cast's 0.0
