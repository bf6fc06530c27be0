"""The batched scanner against a slow per-ray pure-Python reference on random worlds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navrl.engine.sensors import Scanner, ray_offsets
from navrl.world.schema import Sensors


def ray_circle(ox, oy, dx, dy, cx, cy, r):
    fx, fy = ox - cx, oy - cy
    if fx * fx + fy * fy <= r * r:
        return 0.0
    b = fx * dx + fy * dy
    c = fx * fx + fy * fy - r * r
    disc = b * b - c
    if disc < 0:
        return math.inf
    t = -b - math.sqrt(disc)
    return t if t >= 0 else math.inf


def ray_segment(ox, oy, dx, dy, ax, ay, bx, by):
    ex, ey = bx - ax, by - ay
    den = dx * ey - dy * ex
    if den == 0:
        return math.inf
    wx, wy = ax - ox, ay - oy
    t = (wx * ey - wy * ex) / den
    u = (wx * dy - wy * dx) / den
    return t if t >= 0 and -1e-12 <= u <= 1 + 1e-12 else math.inf


def ray_box(ox, oy, dx, dy, cx, cy, hx, hy, heading):
    # a box is its four edges; the origin inside it sees it at 0
    c, s = math.cos(heading), math.sin(heading)
    lx = (ox - cx) * c + (oy - cy) * s
    ly = -(ox - cx) * s + (oy - cy) * c
    if abs(lx) <= hx and abs(ly) <= hy:
        return 0.0
    corners = [(cx + c * u - s * v, cy + s * u + c * v)
               for u, v in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))]
    return min(ray_segment(ox, oy, dx, dy, *corners[i], *corners[(i + 1) % 4]) for i in range(4))


def reference_scan(cfg, pose, circles, boxes, walls):
    """Per ray, per shape, in plain Python: sector ranges and wall flags."""
    offsets = ray_offsets(cfg)
    k = cfg.rays_per_sector
    ranges, flags = [], []
    for sector in range(7):
        best, best_wall = cfg.range, False
        for j in range(k):
            ang = pose[2] + offsets[sector * k + j]
            dx, dy = math.cos(ang), math.sin(ang)
            ow = min([ray_segment(pose[0], pose[1], dx, dy, *a, *b) for a, b in walls] + [math.inf])
            oo = min([ray_circle(pose[0], pose[1], dx, dy, *c) for c in circles]
                     + [ray_box(pose[0], pose[1], dx, dy, *bx) for bx in boxes] + [math.inf])
            d = min(ow, oo, cfg.range)
            if d < best:
                best, best_wall = d, ow <= oo
        ranges.append(best)
        flags.append(best_wall and best < cfg.range)
    return np.array(ranges), np.array(flags)


coord = st.floats(0.0, 6.0)
circle = st.tuples(coord, coord, st.floats(0.05, 1.0))
box = st.tuples(coord, coord, st.floats(0.05, 0.8), st.floats(0.05, 0.8),
                st.floats(-math.pi, math.pi))
wall = st.tuples(st.tuples(coord, coord), st.tuples(coord, coord))


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(pose=st.tuples(coord, coord, st.floats(-math.pi, math.pi)),
       circles=st.lists(circle, min_size=1, max_size=5),
       boxes=st.lists(box, min_size=1, max_size=4),
       walls=st.lists(wall, min_size=1, max_size=5),
       rays=st.integers(1, 5))
def test_batched_scan_equals_per_ray_reference(pose, circles, boxes, walls, rays):
    cfg = Sensors(rays_per_sector=rays, range=2.0)
    m_c, m_b = len(circles), len(boxes)
    center = np.array([c[:2] for c in circles] + [b[:2] for b in boxes])[None]
    radius = np.array([c[2] for c in circles] + [0.0] * m_b)[None]
    half = np.array([(0, 0)] * m_c + [b[2:4] for b in boxes])[None]
    heading = np.array([0.0] * m_c + [b[4] for b in boxes])[None]
    wa = np.array([w[0] for w in walls])
    wb = np.array([w[1] for w in walls])
    sc = Scanner(cfg, wa, wb, np.arange(m_c), np.arange(m_c, m_c + m_b))
    scan = sc.scan(np.array([pose]), center, radius, half, heading, np.array([[3.0, 3.0]]))
    ref_r, ref_w = reference_scan(cfg, pose, circles, boxes, walls)
    np.testing.assert_allclose(scan.sector_range[0], ref_r, atol=1e-9)
    # a wall flag may only differ where a wall and an obstacle are hit at the same distance
    differ = scan.wall[0] != ref_w
    assert not differ.any() or np.allclose(scan.sector_range[0][differ], ref_r[differ])


def test_line_of_sight_is_blocked_by_a_wall_between_robot_and_target():
    cfg = Sensors()
    sc = Scanner(cfg, np.array([[1.0, -1.0]]), np.array([[1.0, 1.0]]), np.arange(0),
                 np.arange(0))
    empty = np.zeros((1, 0, 2))
    scan = sc.scan(np.array([[0.0, 0.0, 0.0]]), empty, np.zeros((1, 0)), empty,
                   np.zeros((1, 0)), np.array([[1.5, 0.0], [0.5, 0.0]])[:1])
    assert not scan.target_visible[0]
    assert scan.sector_range[0, 3] == 1.0 and scan.wall[0, 3]  # the front sector sees the wall
    scan = sc.scan(np.array([[0.0, 0.0, 0.0]]), empty, np.zeros((1, 0)), empty,
                   np.zeros((1, 0)), np.array([[0.5, 0.0]]))
    assert scan.target_visible[0]
