"""Pure NumPy geometry kernels: rays vs circles, segments and oriented boxes; distances; arcs.

A few kernels also have a form for one point in Python floats (the name ending in 1), beside
the array form and with its bits, for the one-world engine (``navrl.engine.single``).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

# Every function broadcasts over leading axes ("..." below; B in the simulator). Misses are
# np.inf. The hot kernels avoid np.errstate by never dividing by zero: denominators are made
# safe first and the affected entries masked.

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_floor, _sqrt, _cos, _sin = math.floor, math.sqrt, math.cos, math.sin  # the one-point forms'
_copysign = math.copysign

# Box half extents are widened by this fraction so a ray running exactly along a face, or through
# a corner, touches the box whichever sign the nudge below gives its zero direction component.
BOX_WIDEN = 1.0 + 1e-12

# A ray meets a segment for segment parameter u in [-U_TOL, 1 + U_TOL]: endpoints count as hits
# even after rounding.
U_TOL = 1e-12

# Added (with the component's sign) to a box-frame ray direction so a ray parallel to a slab never
# divides by zero: the slab times become ~1e30 * distance, far beyond any range yet finite in
# float32 (1 / 1e-30 < 3.4e38). A direction component is at least 1e-17 off zero after rotation
# unless it is exactly zero, so the shift changes nothing else.
TINY = 1e-30


def norm2(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """sqrt(x^2 + y^2) elementwise: np.hypot's value to within an ulp at about ten times its
    speed here (``python benchmarks/numpy_costs.py``: 60 vs 567 us for 37,000 elements). Safe
    for lengths far from float limits, as every length of a world is."""
    r = x * x
    r += y * y
    return np.sqrt(r, out=r)


def wrap_angle(a: npt.ArrayLike) -> np.ndarray:
    """Angle(s) wrapped to [-pi, pi); values already in range are returned unchanged."""
    a = np.asarray(a)
    r = a - _TWO_PI * np.floor((a + _PI) / _TWO_PI)
    # Rounding can leave r an ulp outside [-pi, pi); both ends then mean -pi.
    r = np.where((r < -_PI) | (r >= _PI), -_PI, r)
    return r[()]


def wrap_angle1(a: float) -> float:
    """``wrap_angle`` of one float."""
    r = a - _TWO_PI * float(_floor((a + _PI) / _TWO_PI))
    return -_PI if (r < -_PI or r >= _PI) else r


def arc_endpoint(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    heading: npt.ArrayLike,
    turn: npt.ArrayLike,
    travel: npt.ArrayLike,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """End pose of a differential-drive arc with constant wheel speeds for one step.

    The heading turns by ``turn`` [rad] while the axle midpoint travels arc length ``travel`` [m]
    (negative = backwards). The chord is travel * sin(turn/2) / (turn/2), along heading + turn/2;
    straight when turn == 0. Returns (x2, y2, heading2) with heading2 wrapped to [-pi, pi).
    """
    half_turn = 0.5 * np.asarray(turn)
    # np.sinc(u) = sin(pi u) / (pi u), so this is sin(half_turn) / half_turn, 1 at zero.
    chord = travel * np.sinc(half_turn / _PI)
    direction = heading + half_turn
    return (
        x + chord * np.cos(direction),
        y + chord * np.sin(direction),
        wrap_angle(heading + 2.0 * half_turn),
    )


def arc_endpoint1(turn: float, travel: float) -> tuple[float, float, float]:
    """``arc_endpoint(0, 0, 0, turn, travel)`` in floats (np.sinc's own formula): the same
    bits where ``math.cos`` and ``math.sin`` return NumPy's (``single.trig_agrees``)."""
    half = 0.5 * turn
    x = half / _PI
    y = _PI * (1.0e-20 if x == 0 else x)  # np.sinc's guard at 0
    chord = travel * (_sin(y) / y)
    return 0.0 + chord * _cos(half), 0.0 + chord * _sin(half), wrap_angle1(0.0 + 2.0 * half)


def wheel_speeds(
    turn: npt.ArrayLike, travel: npt.ArrayLike, wheel_base: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Wheel speeds (v_left, v_right) [m/s] that, held for dt [s], turn by ``turn`` over ``travel``.

    wheel_base [m] is the distance between the wheels; a positive turn (counter-clockwise) needs
    the right wheel faster.
    """
    speed = np.asarray(travel) / dt
    spin = np.asarray(turn) * (0.5 * wheel_base / dt)
    return speed - spin, speed + spin


def integrate_wheels(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    heading: npt.ArrayLike,
    v_left: npt.ArrayLike,
    v_right: npt.ArrayLike,
    wheel_base: float,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """End pose (x2, y2, heading2) after holding wheel speeds [m/s] for dt [s]: the same arc."""
    v_left = np.asarray(v_left)
    v_right = np.asarray(v_right)
    turn = (v_right - v_left) * (dt / wheel_base)
    travel = (v_left + v_right) * (0.5 * dt)
    return arc_endpoint(x, y, heading, turn, travel)


def ray_circles(
    origins: npt.ArrayLike, dirs: npt.ArrayLike, centers: npt.ArrayLike, radii: npt.ArrayLike
) -> np.ndarray:
    """Distance along each unit ray to each circle: origins (B,2), dirs (B,K,2), centers (B,M,2),
    radii (B,M) -> (B,K,M).

    Solves |o + t d - c|^2 = r^2: t = b - sqrt(b^2 - c2), b = (c - o).d, c2 = |c - o|^2 - r^2.
    0 when the origin is inside (or on) a circle; inf when the ray misses or the circle is behind.
    """
    origins, dirs, centers, radii = map(np.asarray, (origins, dirs, centers, radii))
    dx = dirs[..., :, None, 0]
    dy = dirs[..., :, None, 1]
    rx = centers[..., None, :, 0] - origins[..., None, None, 0]  # (..., 1, M)
    ry = centers[..., None, :, 1] - origins[..., None, None, 1]
    r = radii[..., None, :]
    c2 = rx * rx + ry * ry - r * r  # < 0 when the origin is inside

    b = rx * dx
    b += ry * dy  # (..., K, M)
    disc = b * b
    disc -= c2
    root = np.maximum(disc, 0.0)
    np.sqrt(root, out=root)
    near = b - root
    np.maximum(near, 0.0, out=near)  # inside: the near root is negative, the distance 0
    hit = disc >= 0.0
    b += root  # far root; negative when the whole circle is behind
    hit &= b >= 0.0
    return np.where(hit, near, np.inf)


def ray_segments(
    origins: npt.ArrayLike, dirs: npt.ArrayLike, a: npt.ArrayLike, b: npt.ArrayLike
) -> np.ndarray:
    """Distance along each unit ray to each segment ab: origins (B,2), dirs (B,K,2), a and b
    (B,S,2) or (S,2) shared by all worlds -> (B,K,S).

    Solves o + t d = a + u (b - a) by cross products; a hit needs t >= 0 and u in [0, 1]
    (endpoints included). inf for misses and for rays parallel to the segment (even collinear).
    """
    origins, dirs, a, b = map(np.asarray, (origins, dirs, a, b))
    dx = dirs[..., :, None, 0]
    dy = dirs[..., :, None, 1]
    ax = a[..., None, :, 0]
    ay = a[..., None, :, 1]
    ex = b[..., None, :, 0] - ax  # (..., 1, S)
    ey = b[..., None, :, 1] - ay
    wx = ax - origins[..., None, None, 0]
    wy = ay - origins[..., None, None, 1]

    den = dx * ey
    den -= dy * ex  # d x e, (..., K, S)
    crossing = den != 0.0
    den = np.where(crossing, den, 1.0)  # parallel rays divide by 1 and are masked below
    t = (wx * ey - wy * ex) / den  # (w x e) / (d x e)
    u = wx * dy
    u -= wy * dx
    u /= den  # (w x d) / (d x e)
    hit = t >= 0.0  # full shape: den may lack the origins' leading axes
    hit &= crossing
    hit &= u >= -U_TOL
    hit &= u <= 1.0 + U_TOL
    return np.where(hit, t, np.inf)


def ray_boxes(
    origins: npt.ArrayLike,
    dirs: npt.ArrayLike,
    centers: npt.ArrayLike,
    half: npt.ArrayLike,
    headings: npt.ArrayLike,
) -> np.ndarray:
    """Distance along each unit ray to each oriented box: origins (B,2), dirs (B,K,2),
    centers (B,M,2), half (B,M,2) = (half-length along the heading, half-width), headings (B,M)
    -> (B,K,M).

    Slab method in each box's frame. Boxes are closed: 0 when the origin is inside or on a box; a
    ray running exactly along a face or through a corner touches it (faces widened by 1e-12
    relative). Zero direction components in the box frame are nudged by 1e-30 (keeping their
    sign) instead of dividing by zero.
    """
    origins, dirs, centers, half, headings = map(
        np.asarray, (origins, dirs, centers, half, headings)
    )
    cos = np.cos(headings)[..., None, :]  # (..., 1, M)
    sin = np.sin(headings)[..., None, :]
    rx = origins[..., None, None, 0] - centers[..., None, :, 0]
    ry = origins[..., None, None, 1] - centers[..., None, :, 1]
    px = rx * cos + ry * sin  # origin in the box frame (rotated by -heading)
    py = ry * cos - rx * sin
    hx = half[..., None, :, 0] * BOX_WIDEN
    hy = half[..., None, :, 1] * BOX_WIDEN

    dx = dirs[..., :, None, 0]
    dy = dirs[..., :, None, 1]
    lx = dx * cos
    lx += dy * sin  # (..., K, M)
    ly = dy * cos
    ly -= dx * sin
    lx += np.copysign(TINY, lx)
    ly += np.copysign(TINY, ly)

    tx1 = (-hx - px) / lx
    tx2 = (hx - px) / lx
    ty1 = (-hy - py) / ly
    ty2 = (hy - py) / ly
    near = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
    far = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
    hit = near <= far
    hit &= far >= 0.0
    np.maximum(near, 0.0, out=near)  # inside: entered before the origin
    return np.where(hit, near, np.inf)


def ray_segments1(x: float, y: float, dxs: list, dys: list, rows: list, ids, hit: list) -> list:
    """``ray_segments``' arithmetic for one origin (x, y): lowers ``hit[r]`` (the nearest hit of
    ray r so far) to ray r's distance to each segment ``rows[s]``, s in ``ids``; returns hit.

    rows: the segments' constants (ax, ay, ex, ey, den) from ``SegmentSet.rows``; dxs, dys the
    rays' unit directions."""
    nr = len(dxs)
    lo, hi = -U_TOL, 1.0 + U_TOL
    for s in ids:
        ax, ay, ex, ey, _ = rows[s]
        wx = ax - x
        wy = ay - y
        num = wx * ey - wy * ex
        for r in range(nr):
            dx, dy = dxs[r], dys[r]
            den = dx * ey - dy * ex
            if den != 0.0:
                t = num / den
                if t >= 0.0 and t < hit[r]:
                    u = (wx * dy - wy * dx) / den
                    if lo <= u <= hi:
                        hit[r] = t
    return hit


def ray_circles1(x: float, y: float, dxs: list, dys: list, cx: list, cy: list, radius: list,
                 ids, hit: list) -> list:
    """``ray_circles``' arithmetic for one origin: lowers ``hit[r]`` to ray r's distance to each
    circle i in ``ids`` (centre (cx[i], cy[i]), radius[i]); returns hit."""
    nr = len(dxs)
    for i in ids:
        rx = cx[i] - x
        ry = cy[i] - y
        rr = radius[i]
        c2 = rx * rx + ry * ry - rr * rr
        for r in range(nr):
            b = rx * dxs[r] + ry * dys[r]
            disc = b * b - c2
            if disc >= 0.0:
                root = _sqrt(disc)
                if b + root >= 0.0:
                    t = b - root
                    t = t if t >= 0.0 else 0.0
                    if t < hit[r]:
                        hit[r] = t
    return hit


def ray_boxes1(x: float, y: float, dxs: list, dys: list, cx: list, cy: list, hcos: list,
               hsin: list, hx: list, hy: list, ids, hit: list) -> list:
    """``ray_boxes``' arithmetic for one origin: lowers ``hit[r]`` to ray r's distance to each
    box i in ``ids`` (centre (cx[i], cy[i]), heading's cos and sin (NumPy's), half extents
    hx[i], hy[i] already widened by ``BOX_WIDEN``); returns hit."""
    nr = len(dxs)
    for i in ids:
        c, s = hcos[i], hsin[i]
        rx = x - cx[i]
        ry = y - cy[i]
        px = rx * c + ry * s
        py = ry * c - rx * s
        ax1, ax2 = -hx[i] - px, hx[i] - px
        ay1, ay2 = -hy[i] - py, hy[i] - py
        for r in range(nr):
            dx, dy = dxs[r], dys[r]
            lx = dx * c + dy * s
            ly = dy * c - dx * s
            lx += _copysign(TINY, lx)
            ly += _copysign(TINY, ly)
            t1, t2 = ax1 / lx, ax2 / lx
            t3, t4 = ay1 / ly, ay2 / ly
            if t1 > t2:
                t1, t2 = t2, t1
            if t3 > t4:
                t3, t4 = t4, t3
            near = t1 if t1 >= t3 else t3
            far = t2 if t2 <= t4 else t4
            if near <= far and far >= 0.0:
                near = near if near >= 0.0 else 0.0
                if near < hit[r]:
                    hit[r] = near
    return hit


def point_circles(
    points: npt.ArrayLike, centers: npt.ArrayLike, radii: npt.ArrayLike
) -> np.ndarray:
    """Signed distance to each circle's surface (negative inside): points (B,2), centers (B,M,2),
    radii (B,M) -> (B,M)."""
    points, centers, radii = map(np.asarray, (points, centers, radii))
    return (
        norm2(centers[..., 0] - points[..., None, 0], centers[..., 1] - points[..., None, 1])
        - radii
    )


def _segment_fraction(
    p: np.ndarray, q: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Clamped parameter u of the point of segment pq nearest to c, with q - p and c - p."""
    ex = q[..., 0] - p[..., 0]
    ey = q[..., 1] - p[..., 1]
    wx = c[..., 0] - p[..., 0]
    wy = c[..., 1] - p[..., 1]
    return _clamped_fraction(wx, wy, ex, ey, _safe_length2(ex, ey)), ex, ey, wx, wy


def _safe_length2(ex: np.ndarray, ey: np.ndarray) -> np.ndarray:
    """|e|^2, or 1 for a zero-length segment (then u = 0 / 1 = 0, the segment's only point)."""
    length2 = ex * ex + ey * ey
    return length2 + (length2 == 0.0)


def _clamped_fraction(wx, wy, ex, ey, den) -> np.ndarray:
    """u = (w . e) / den clamped to [0, 1]: the parameter of the nearest point of a segment."""
    u = (wx * ex + wy * ey) / den
    np.maximum(u, 0.0, out=u)  # np.clip's Python wrapper costs ~8 us a call
    np.minimum(u, 1.0, out=u)
    return u


def segment_point_distance(p: npt.ArrayLike, q: npt.ArrayLike, c: npt.ArrayLike) -> np.ndarray:
    """Distance from points c to segments pq, all broadcast together: (...,2) -> (...)."""
    u, ex, ey, wx, wy = _segment_fraction(np.asarray(p), np.asarray(q), np.asarray(c))
    return norm2(wx - u * ex, wy - u * ey)


class SegmentSet:
    """Fixed segments ab (S,) with the distance kernel's per-segment constants computed once:
    the same values as ``segment_point_distance``, a few NumPy calls fewer per use."""

    def __init__(self, a: npt.ArrayLike, b: npt.ArrayLike):
        a, b = np.asarray(a, float).reshape(-1, 2), np.asarray(b, float).reshape(-1, 2)
        self.ax, self.ay = a[:, 0].copy(), a[:, 1].copy()
        self.ex, self.ey = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
        self.den = _safe_length2(self.ex, self.ey)
        self.size = self.ax.size
        for v in (self.ax, self.ay, self.ex, self.ey, self.den):
            v.setflags(write=False)

    def _distance(self, cx: np.ndarray, cy: np.ndarray, shape: tuple) -> np.ndarray:
        ax, ay, ex, ey, den = (v.reshape(shape) for v in
                               (self.ax, self.ay, self.ex, self.ey, self.den))
        wx = cx - ax
        wy = cy - ay
        u = _clamped_fraction(wx, wy, ex, ey, den)
        return norm2(wx - u * ex, wy - u * ey)

    def to_points(self, points: np.ndarray) -> np.ndarray:
        """Distance from points (B, 2) to each segment: (B, S), as ``point_segments``."""
        return self._distance(points[:, 0:1], points[:, 1:2], (1, -1))

    def to_columns(self, p: np.ndarray) -> np.ndarray:
        """Distance from points p (K, 2) to each segment, segments first: (S, K)."""
        return self._distance(p[:, 0][None], p[:, 1][None], (-1, 1))

    def rows(self) -> list[tuple[float, float, float, float, float]]:
        """Each segment's constants (ax, ay, ex, ey, den) as floats, for ``segment_distance1``."""
        return list(zip(self.ax.tolist(), self.ay.tolist(), self.ex.tolist(), self.ey.tolist(),
                        self.den.tolist()))


def segment_distance1(px: float, py: float, ax: float, ay: float, ex: float, ey: float,
                      den: float) -> float:
    """``SegmentSet``'s distance from one point (px, py) to one segment a + u e, u in [0, 1]
    (its constants from ``SegmentSet.rows``)."""
    wx = px - ax
    wy = py - ay
    u = (wx * ex + wy * ey) / den
    u = u if u >= 0.0 else 0.0
    u = u if u <= 1.0 else 1.0
    x = wx - u * ex
    y = wy - u * ey
    return _sqrt(x * x + y * y)


def point_segments(points: npt.ArrayLike, a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
    """Distance from each point to each segment ab: points (B,2), a and b (B,S,2) or (S,2)
    -> (B,S)."""
    return segment_point_distance(a, b, np.asarray(points)[..., None, :])


def closest_on_segments(points: npt.ArrayLike, a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
    """Nearest point of segment ab to each point, all broadcast together: (...,2) -> (...,2).

    For every point against every segment pass points[..., None, :] with a, b (..., S, 2).
    """
    a = np.asarray(a)
    u, ex, ey, _, _ = _segment_fraction(a, np.asarray(b), np.asarray(points))
    return np.stack((a[..., 0] + u * ex, a[..., 1] + u * ey), axis=-1)


def point_boxes(
    points: npt.ArrayLike, centers: npt.ArrayLike, half: npt.ArrayLike, headings: npt.ArrayLike
) -> np.ndarray:
    """Signed distance to each oriented box's surface (negative inside): points (B,2),
    centers (B,M,2), half (B,M,2), headings (B,M) -> (B,M).

    Outside: Euclidean distance to the rectangle; inside: minus the distance to the nearest edge.
    """
    points, centers, half, headings = map(np.asarray, (points, centers, half, headings))
    cos = np.cos(headings)
    sin = np.sin(headings)
    rx = points[..., None, 0] - centers[..., 0]
    ry = points[..., None, 1] - centers[..., 1]
    # Distance beyond each pair of faces, in the box frame (mirrored into the first quadrant).
    qx = np.abs(rx * cos + ry * sin) - half[..., 0]
    qy = np.abs(ry * cos - rx * sin) - half[..., 1]
    outside = norm2(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
    inside = np.minimum(np.maximum(qx, qy), 0.0)
    return outside + inside


def segments_intersect(
    p: npt.ArrayLike, q: npt.ArrayLike, a: npt.ArrayLike, b: npt.ArrayLike
) -> np.ndarray:
    """Whether segment pq meets segment ab (touching and collinear overlap count), broadcast
    together: (...,2) -> bool (...)."""
    p, q, a, b = map(np.asarray, (p, q, a, b))
    px, py, qx, qy = p[..., 0], p[..., 1], q[..., 0], q[..., 1]
    ax, ay, bx, by = a[..., 0], a[..., 1], b[..., 0], b[..., 1]
    rx, ry = qx - px, qy - py
    sx, sy = bx - ax, by - ay
    # a and b on opposite sides of line pq (or on it), and p and q on opposite sides of line ab.
    side_a = rx * (ay - py) - ry * (ax - px)
    side_b = rx * (by - py) - ry * (bx - px)
    side_p = sx * (py - ay) - sy * (px - ax)
    side_q = sx * (qy - ay) - sy * (qx - ax)
    straddle = (side_a * side_b <= 0.0) & (side_p * side_q <= 0.0)
    # Needed only for collinear segments, where every side is 0: their extents must overlap.
    overlap_x = np.maximum(np.minimum(px, qx), np.minimum(ax, bx)) <= np.minimum(
        np.maximum(px, qx), np.maximum(ax, bx)
    )
    overlap_y = np.maximum(np.minimum(py, qy), np.minimum(ay, by)) <= np.minimum(
        np.maximum(py, qy), np.maximum(ay, by)
    )
    return straddle & overlap_x & overlap_y
