"""Geometry kernels against closed forms, slow per-ray Python references, and each other."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from navrl.kernels import geometry as g

INF = math.inf
SETTINGS = settings(max_examples=200, deadline=None)


# ---------------------------------------------------------------- slow references (math, loops)


def ref_ray_circle(ox, oy, dx, dy, cx, cy, r):
    """Geometric construction: foot of the perpendicular from the centre, then back off."""
    return ref_ray_circle_grazing(ox, oy, dx, dy, cx, cy, r)[0]


def ref_ray_circle_grazing(ox, oy, dx, dy, cx, cy, r):
    """(distance, grazing): grazing when the line passes within 1e-9 of tangency, where rounding
    may decide hit or miss and moves the hit by about sqrt(1e-9 r)."""
    vx, vy = cx - ox, cy - oy
    if math.hypot(vx, vy) <= r:
        return 0.0, False
    along = vx * dx + vy * dy
    off2 = (vx * vx + vy * vy) - along * along  # squared distance of the centre from the line
    grazing = along >= 0 and abs(math.sqrt(max(off2, 0.0)) - r) < 1e-9
    if along < 0 or off2 > r * r:
        return INF, grazing
    return along - math.sqrt(r * r - off2), grazing


def ref_ray_segment(ox, oy, dx, dy, ax, ay, bx, by):
    """2x2 linear system [d, a - b] (t, u) = a - o solved by Cramer's rule."""
    m11, m12, m21, m22 = dx, ax - bx, dy, ay - by
    det = m11 * m22 - m12 * m21
    if det == 0:
        return INF
    rx, ry = ax - ox, ay - oy
    t = (rx * m22 - m12 * ry) / det
    u = (m11 * ry - rx * m21) / det
    return t if t >= 0 and -1e-12 <= u <= 1 + 1e-12 else INF


def box_corners(cx, cy, hx, hy, heading):
    c, s = math.cos(heading), math.sin(heading)
    return [
        (cx + c * lx - s * ly, cy + s * lx + c * ly)
        for lx, ly in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))
    ]


def inside_box(px, py, cx, cy, hx, hy, heading):
    c, s = math.cos(heading), math.sin(heading)
    lx = c * (px - cx) + s * (py - cy)
    ly = -s * (px - cx) + c * (py - cy)
    return abs(lx) <= hx and abs(ly) <= hy


def ref_ray_box(ox, oy, dx, dy, cx, cy, hx, hy, heading):
    """Inside test, else the nearest hit over the four edges as segments."""
    if inside_box(ox, oy, cx, cy, hx, hy, heading):
        return 0.0
    corners = box_corners(cx, cy, hx, hy, heading)
    return min(
        ref_ray_segment(ox, oy, dx, dy, *corners[i], *corners[(i + 1) % 4]) for i in range(4)
    )


def ref_point_segment(px, py, ax, ay, bx, by):
    """Perpendicular foot if it falls on the segment, else the nearer endpoint."""
    ends = min(math.hypot(px - ax, py - ay), math.hypot(px - bx, py - by))
    ex, ey = bx - ax, by - ay
    length = math.hypot(ex, ey)
    if length == 0:
        return ends
    along = ((px - ax) * ex + (py - ay) * ey) / length
    if 0 <= along <= length:
        return min(ends, abs((px - ax) * ey - (py - ay) * ex) / length)
    return ends


def ref_point_box(px, py, cx, cy, hx, hy, heading):
    corners = box_corners(cx, cy, hx, hy, heading)
    edge = min(ref_point_segment(px, py, *corners[i], *corners[(i + 1) % 4]) for i in range(4))
    return -edge if inside_box(px, py, cx, cy, hx, hy, heading) else edge


def unit(angles):
    angles = np.asarray(angles, dtype=float)
    return np.stack((np.cos(angles), np.sin(angles)), axis=-1)


# ---------------------------------------------------------------- random worlds (hypothesis)

def _floats(lo, hi):
    # Rounded to 1e-9: keeps exact ties (0, integers, shared values) but drops 1e-300-sized
    # coordinates, whose products underflow in any float formula, reference or kernel.
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False).map(lambda v: round(v, 9))


coord = _floats(-8, 8)
size = _floats(0.05, 3)
angle = _floats(-math.pi, math.pi)


@st.composite
def worlds(draw):
    """B worlds, K rays each, M circles, M boxes and S segments per world."""
    b, k, m, s = (draw(st.integers(1, n)) for n in (2, 4, 3, 3))
    arr = lambda shape, el: draw(hnp.arrays(float, shape, elements=el))  # noqa: E731
    return {
        "origins": arr((b, 2), coord),
        "dirs": unit(arr((b, k), angle)),
        "centers": arr((b, m, 2), coord),
        "radii": arr((b, m), size),
        "half": arr((b, m, 2), size),
        "headings": arr((b, m), angle),
        "a": arr((b, s, 2), coord),
        "b": arr((b, s, 2), coord),
    }


def per_ray(w, n_shapes, fn):
    """Evaluate fn(world index, ray index, shape index) into a (B, K, n_shapes) array."""
    nb, nk = w["dirs"].shape[:2]
    return np.array(
        [[[fn(i, j, m) for m in range(n_shapes)] for j in range(nk)] for i in range(nb)]
    ).reshape(nb, nk, n_shapes)


def ray_args(w, i, j):
    return (*w["origins"][i], *w["dirs"][i, j])


@pytest.mark.slow
@SETTINGS
@given(worlds())
def test_ray_circles_equal_the_per_ray_reference(w):
    got = g.ray_circles(w["origins"], w["dirs"], w["centers"], w["radii"])
    ref = [
        per_ray(
            w,
            w["radii"].shape[1],
            lambda i, j, m: ref_ray_circle_grazing(
                *ray_args(w, i, j), *w["centers"][i, m], w["radii"][i, m]
            )[n],
        )
        for n in (0, 1)
    ]
    want, grazing = ref[0], ref[1].astype(bool)
    np.testing.assert_allclose(got[~grazing], want[~grazing], rtol=0, atol=1e-9)
    # Within 1e-9 of tangency either answer is right; a hit must still be near the tangent point.
    tangent = per_ray(
        w,
        w["radii"].shape[1],
        lambda i, j, m: np.dot(w["centers"][i, m] - w["origins"][i], w["dirs"][i, j]),
    )
    assert np.all(np.isinf(got[grazing]) | (np.abs(got[grazing] - tangent[grazing]) < 1e-4))


@pytest.mark.slow
@SETTINGS
@given(worlds())
def test_ray_segments_equal_the_per_ray_reference(w):
    got = g.ray_segments(w["origins"], w["dirs"], w["a"], w["b"])
    want = per_ray(
        w,
        w["a"].shape[1],
        lambda i, j, s: ref_ray_segment(*ray_args(w, i, j), *w["a"][i, s], *w["b"][i, s]),
    )
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


@pytest.mark.slow
@SETTINGS
@given(worlds())
def test_ray_boxes_equal_the_per_ray_reference(w):
    got = g.ray_boxes(w["origins"], w["dirs"], w["centers"], w["half"], w["headings"])
    want = per_ray(
        w,
        w["headings"].shape[1],
        lambda i, j, m: ref_ray_box(
            *ray_args(w, i, j), *w["centers"][i, m], *w["half"][i, m], w["headings"][i, m]
        ),
    )
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


@pytest.mark.slow
@SETTINGS
@given(worlds())
def test_point_distances_equal_the_reference(w):
    pts, nb = w["origins"], w["origins"].shape[0]
    nm, ns = w["radii"].shape[1], w["a"].shape[1]
    circles = np.array(
        [
            [math.dist(pts[i], w["centers"][i, m]) - w["radii"][i, m] for m in range(nm)]
            for i in range(nb)
        ]
    )
    segments = np.array(
        [
            [ref_point_segment(*pts[i], *w["a"][i, s], *w["b"][i, s]) for s in range(ns)]
            for i in range(nb)
        ]
    )
    boxes = np.array(
        [
            [
                ref_point_box(*pts[i], *w["centers"][i, m], *w["half"][i, m], w["headings"][i, m])
                for m in range(w["headings"].shape[1])
            ]
            for i in range(nb)
        ]
    )
    np.testing.assert_allclose(g.point_circles(pts, w["centers"], w["radii"]), circles, atol=1e-9)
    np.testing.assert_allclose(g.point_segments(pts, w["a"], w["b"]), segments, atol=1e-9)
    np.testing.assert_allclose(
        g.point_boxes(pts, w["centers"], w["half"], w["headings"]), boxes, atol=1e-9
    )


@pytest.mark.slow
@SETTINGS
@given(worlds())
def test_no_ray_hit_is_nearer_than_the_nearest_surface_point(w):
    o, d = w["origins"], w["dirs"]
    pairs = [
        (
            g.ray_circles(o, d, w["centers"], w["radii"]),
            g.point_circles(o, w["centers"], w["radii"]),
        ),
        (g.ray_segments(o, d, w["a"], w["b"]), g.point_segments(o, w["a"], w["b"])),
        (
            g.ray_boxes(o, d, w["centers"], w["half"], w["headings"]),
            g.point_boxes(o, w["centers"], w["half"], w["headings"]),
        ),
    ]
    for ray, point in pairs:
        assert np.all(ray >= np.maximum(point, 0.0)[:, None, :] - 1e-9)


@pytest.mark.slow
@SETTINGS
@given(worlds())
def test_a_ray_aimed_at_the_nearest_point_of_a_circle_hits_at_the_point_distance(w):
    o, c, r = w["origins"][:, None, :], w["centers"], w["radii"]
    to_center = c - o  # (B, M, 2): one ray per circle, straight at its centre
    dist = np.linalg.norm(to_center, axis=-1)
    outside = dist > r + 1e-6
    dirs = to_center / np.where(dist > 0, dist, 1.0)[..., None]
    hits = g.ray_circles(w["origins"], dirs, c, r)  # (B, M, M): ray m against circle m
    own = np.diagonal(hits, axis1=1, axis2=2)
    point = g.point_circles(w["origins"], c, r)
    np.testing.assert_allclose(own[outside], point[outside], atol=1e-9)


@pytest.mark.slow
@SETTINGS
@given(worlds())
def test_segments_intersect_agrees_with_a_ray_cast_over_the_segment_length(w):
    p, q = w["a"], w["b"]  # segment pq per (world, s), tested against every ab of world 0
    length = np.linalg.norm(q - p, axis=-1)
    pq = (q - p) / np.where(length > 0, length, 1.0)[..., None]
    a, b = w["a"][0], w["b"][0]
    for i in range(p.shape[0]):
        hits = g.ray_segments(p[i], pq[i][:, None, :], a, b)[:, 0, :]  # (S, S)
        expect = hits <= length[i][:, None]
        got = g.segments_intersect(p[i][:, None, :], q[i][:, None, :], a, b)
        # Ray casts call parallel segments a miss; skip those and near-touching pairs.
        cross = pq[i][:, None, 0] * (b - a)[None, :, 1] - pq[i][:, None, 1] * (b - a)[None, :, 0]
        clear = (np.abs(cross) > 1e-6) & (np.abs(hits - length[i][:, None]) > 1e-6)
        clear &= length[i][:, None] > 1e-6
        np.testing.assert_array_equal(got[clear], expect[clear])


# ---------------------------------------------------------------- closed forms: rays


O = np.zeros(2)
PLUS_X = np.array([[1.0, 0.0]])


@pytest.mark.parametrize(
    "center, radius, expected",
    [
        ((5.0, 0.0), 1.0, 4.0),
        ((5.0, 1.0), 1.0, 5.0),
        ((5.0, 1.0 + 1e-9), 1.0, INF),
        ((-5.0, 0.0), 1.0, INF),
        ((0.5, 0.0), 1.0, 0.0),
        ((-0.5, 0.3), 1.0, 0.0),
        ((1.0, 0.0), 1.0, 0.0),
    ],
    ids=[
        "head_on",
        "tangent",
        "just_past_tangent",
        "behind",
        "origin_inside",
        "inside_facing_away",
        "origin_on_surface",
    ],
)
def test_ray_along_x_hits_circle_at_known_distance(center, radius, expected):
    got = g.ray_circles(O, PLUS_X, np.array([center]), np.array([radius]))
    assert got.shape == (1, 1)
    assert got[0, 0] == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(
    "a, b, expected",
    [
        ((3.0, -1.0), (3.0, 1.0), 3.0),
        ((3.0, 0.0), (3.0, 2.0), 3.0),
        ((3.0, -2.0), (3.0, 0.0), 3.0),
        ((3.0, 1e-9), (3.0, 2.0), INF),
        ((1.0, 1.0), (5.0, 1.0), INF),
        ((1.0, 0.0), (5.0, 0.0), INF),
        ((-3.0, -1.0), (-3.0, 1.0), INF),
        ((0.0, -1.0), (0.0, 1.0), 0.0),
        ((2.0, -2.0), (6.0, 2.0), 4.0),
    ],
    ids=[
        "crossing",
        "start_endpoint",
        "end_endpoint",
        "just_past_endpoint",
        "parallel",
        "collinear",
        "behind",
        "through_origin",
        "slanted",
    ],
)
def test_ray_along_x_hits_segment_at_known_distance(a, b, expected):
    got = g.ray_segments(O, PLUS_X, np.array([a]), np.array([b]))
    assert got[0, 0] == pytest.approx(expected, abs=1e-12)


R2 = math.sqrt(2.0)


@pytest.mark.parametrize(
    "origin, direction, center, half, heading, expected",
    [
        ((0, 0), (1, 0), (5, 0), (1, 1), math.pi / 4, 5 - R2),
        ((0, 0), (1, 0), (5, 0), (1, 1), 0.0, 4.0),
        ((0, 0), (0, 1), (0, 5), (2, 1), 0.0, 4.0),
        ((0, 0), (0, 1), (0, 5), (2, 1), math.pi / 2, 3.0),
        ((0, 0), (-1, 0), (5, 0), (1, 1), 0.0, INF),
        ((5, 0.5), (1, 0), (5, 0), (1, 1), 0.3, 0.0),
        ((0, 0.999), (1, 0), (5, 0), (1, 1), 0.0, 4.0),
        ((0, 1.001), (1, 0), (5, 0), (1, 1), 0.0, INF),
        ((0, 1.0), (1, 0), (5, 0), (1, 1), 0.0, 4.0),
        ((0, 0), (1 / R2, 1 / R2), (4, 4), (1, 1), 0.0, 3 * R2),
        ((0, -2), (1 / R2, 1 / R2), (4, 0), (1, 1), 0.0, 3 * R2),
        ((4, 0), (1, 0), (5, 0), (1, 1), 0.0, 0.0),
    ],
    ids=[
        "rotated_45_corner",
        "axis_aligned_face",
        "face_from_below",
        "rotated_90_long_side",
        "behind",
        "origin_inside_rotated",
        "parallel_to_face_inside_slab",
        "parallel_to_face_outside_slab",
        "running_along_face",
        "diagonal_at_corner",
        "grazing_corner",
        "origin_on_face",
    ],
)
def test_ray_hits_box_at_known_distance(origin, direction, center, half, heading, expected):
    got = g.ray_boxes(
        np.array(origin, float),
        np.array([direction], float),
        np.array([center], float),
        np.array([half], float),
        np.array([heading]),
    )
    assert got[0, 0] == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize(
    "point, expected",
    [
        ((5, 0), -0.5),
        ((5, 0.4), -0.1),
        ((3, 0), 1.0),
        ((7, 3), math.hypot(1, 2.5)),
        ((4, 0.5), 0.0),
    ],
    ids=["center", "near_long_face", "beside_short_face", "off_corner", "on_corner"],
)
def test_point_box_signed_distance_closed_form(point, expected):
    center, half = np.array([[5.0, 0.0]]), np.array([[1.0, 0.5]])
    got = g.point_boxes(np.array(point, float), center, half, np.zeros(1))
    assert got[0] == pytest.approx(expected, abs=1e-12)


def test_point_segments_closed_form_and_closest_points():
    a, b = np.array([[0.0, 0.0], [2.0, 2.0]]), np.array([[4.0, 0.0], [2.0, 2.0]])
    pts = np.array([[1.0, 3.0], [-3.0, 4.0], [5.0, 0.0]])
    np.testing.assert_allclose(
        g.point_segments(pts, a, b),
        [[3.0, math.hypot(1, 1)], [5.0, math.hypot(5, 2)], [1.0, math.hypot(3, 2)]],
    )
    np.testing.assert_allclose(
        g.closest_on_segments(pts[:, None, :], a, b),
        [[[1, 0], [2, 2]], [[0, 0], [2, 2]], [[4, 0], [2, 2]]],
    )
    np.testing.assert_allclose(
        g.segment_point_distance(a[0], b[0], pts), [3.0, 5.0, 1.0]
    )


@pytest.mark.parametrize(
    "p, q, a, b, expected",
    [
        ((0, 0), (2, 2), (0, 2), (2, 0), True),
        ((0, 0), (2, 2), (0, 1), (2, 3), False),
        ((0, 0), (2, 0), (1, 0), (3, 0), True),
        ((0, 0), (1, 0), (2, 0), (3, 0), False),
        ((0, 0), (2, 0), (1, 0), (1, 5), True),
        ((0, 0), (2, 0), (1, 1e-9), (1, 5), False),
        ((0, 0), (0, 2), (0, 3), (0, 5), False),
        ((1, 1), (1, 1), (0, 0), (2, 2), True),
    ],
    ids=[
        "cross",
        "parallel",
        "collinear_overlap",
        "collinear_apart",
        "t_touch",
        "near_miss",
        "vertical_collinear_apart",
        "point_on_segment",
    ],
)
def test_segments_intersect_closed_forms(p, q, a, b, expected):
    assert bool(g.segments_intersect(*(np.array(v, float) for v in (p, q, a, b)))) is expected


def test_shared_segments_broadcast_like_per_world_segments():
    rng = np.random.default_rng(0)
    origins, dirs = rng.normal(size=(4, 2)), unit(rng.uniform(-3, 3, size=(4, 6)))
    a, b = rng.normal(size=(5, 2)) * 3, rng.normal(size=(5, 2)) * 3
    shared = g.ray_segments(origins, dirs, a, b)
    per_world = (np.broadcast_to(a, (4, 5, 2)), np.broadcast_to(b, (4, 5, 2)))
    tiled = g.ray_segments(origins, dirs, *per_world)
    assert shared.shape == (4, 6, 5)
    np.testing.assert_array_equal(shared, tiled)


def test_kernels_raise_no_floating_point_warnings_on_degenerate_inputs():
    o = np.array([[0.0, 0.0], [1.0, 1.0]])
    d = np.array([[[1.0, 0.0], [0.0, 1.0], [-1.0, -0.0]]] * 2)
    centers = np.array([[1.0, 1.0], [0.0, 0.0]])
    half = np.array([[1.0, 1.0], [0.5, 2.0]])
    headings = np.array([0.0, math.pi / 2])
    a = np.array([[0.0, 1.0], [2.0, 2.0]])
    b = np.array([[5.0, 1.0], [2.0, 2.0]])  # parallel segment, zero-length segment
    with np.errstate(all="raise"):
        g.ray_circles(o, d, centers[None], np.array([[0.0, 1.0]]))
        g.ray_segments(o, d, a, b)
        g.ray_boxes(o, d, centers[None], half[None], headings[None])
        g.point_segments(o, a, b)
        g.closest_on_segments(o[:, None, :], a, b)
        g.point_boxes(o, centers, half, headings)
        g.segments_intersect(a, b, a[::-1], b[::-1])
        g.arc_endpoint(0.0, 0.0, 0.0, np.array([0.0, 1.0]), 0.2)


@pytest.mark.parametrize("dtype", [np.float32, np.float64], ids=["float32", "float64"])
def test_ray_kernels_preserve_dtype_and_shape(dtype):
    o = np.zeros((3, 2), dtype)
    d = unit(np.linspace(-1, 1, 7)).astype(dtype)[None].repeat(3, 0)
    c = np.full((3, 4, 2), 2.0, dtype)
    r = np.ones((3, 4), dtype)
    outs = [
        g.ray_circles(o, d, c, r),
        g.ray_segments(o, d, c, c + 1),
        g.ray_boxes(o, d, c, c / 2, r),
    ]
    for out in outs:
        assert out.dtype == dtype and out.shape == (3, 7, 4)
    assert np.isfinite(outs[0]).any()


# ---------------------------------------------------------------- closed forms: arcs and angles


@pytest.mark.parametrize(
    "pose, turn, travel, expected",
    [
        ((0, 0, 0), math.pi / 2, math.pi / 2 * 3.0, (3.0, 3.0, math.pi / 2)),
        ((0, 0, 0), -math.pi / 2, math.pi / 2 * 3.0, (3.0, -3.0, -math.pi / 2)),
        ((1, 2, math.pi / 2), 0.0, 0.5, (1.0, 2.5, math.pi / 2)),
        ((1, 2, 0.0), 0.0, -0.2, (0.8, 2.0, 0.0)),
        ((0, 0, 0), math.pi / 2, -math.pi / 2 * 3.0, (-3.0, -3.0, math.pi / 2)),
        ((1, -1, 0.7), 2 * math.pi, 5.0, (1.0, -1.0, 0.7)),
        ((0, 0, 0), math.pi, math.pi, (0.0, 2.0, -math.pi)),
    ],
    ids=[
        "quarter_left",
        "quarter_right",
        "straight",
        "straight_backwards",
        "quarter_backwards",
        "full_turn_returns",
        "half_circle",
    ],
)
def test_arc_endpoint_closed_forms(pose, turn, travel, expected):
    got = g.arc_endpoint(*pose, turn, travel)
    np.testing.assert_allclose(got[:2], expected[:2], atol=1e-12)
    assert float(g.wrap_angle(got[2] - expected[2])) == pytest.approx(0.0, abs=1e-12)


def euler_wheels(x, y, heading, v_left, v_right, wheel_base, dt, steps=100_000):
    """Slow reference: midpoint Euler on x' = v cos(h), y' = v sin(h), h' = (v_r - v_l) / base."""
    v, omega, h = (v_left + v_right) / 2, (v_right - v_left) / wheel_base, dt / steps
    for _ in range(steps):
        mid = heading + 0.5 * omega * h
        x += v * math.cos(mid) * h
        y += v * math.sin(mid) * h
        heading += omega * h
    return x, y, heading


@pytest.mark.parametrize(
    "turn, travel", [(math.radians(30), 0.2), (math.radians(-60), 0.2), (0.0, -0.2), (2.5, -0.7)],
    ids=["left_30", "right_60", "reverse", "reverse_turning"],
)
def test_integrate_wheels_equals_arc_endpoint_and_euler(turn, travel):
    wheel_base, dt, pose = 0.3, 0.5, (0.4, -1.2, 2.9)
    v_left, v_right = g.wheel_speeds(turn, travel, wheel_base, dt)
    exact = g.arc_endpoint(*pose, turn, travel)
    wheels = g.integrate_wheels(*pose, v_left, v_right, wheel_base, dt)
    slow = euler_wheels(*pose, float(v_left), float(v_right), wheel_base, dt)
    np.testing.assert_allclose(wheels, exact, atol=1e-12)
    np.testing.assert_allclose(exact[:2], slow[:2], atol=1e-6)
    assert float(g.wrap_angle(exact[2] - slow[2])) == pytest.approx(0.0, abs=1e-6)


def test_arc_endpoint_broadcasts_over_worlds():
    turns = np.array([0.0, 0.5, -0.5, math.pi])
    x2, y2, h2 = g.arc_endpoint(np.zeros(4), np.zeros(4), np.zeros(4), turns, 0.2)
    assert x2.shape == y2.shape == h2.shape == (4,)
    assert y2[1] == pytest.approx(-y2[2]) and y2[0] == 0.0


@pytest.mark.parametrize(
    "angle, expected",
    [
        (0.1, 0.1),
        (math.pi, -math.pi),
        (-math.pi, -math.pi),
        (3 * math.pi, -math.pi),
        (7.0, 7.0 - 2 * math.pi),
        (-7.0, -7.0 + 2 * math.pi),
    ],
    ids=["in_range", "pi", "minus_pi", "three_pi", "above", "below"],
)
def test_wrap_angle_closed_forms(angle, expected):
    assert float(g.wrap_angle(angle)) == pytest.approx(expected, abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(-1e4, 1e4, allow_nan=False))
@example(-1e-20)
@example(math.pi - 1e-16)
@example(math.nextafter(-math.pi, -4.0))
def test_wrap_angle_lands_in_range_and_keeps_the_direction(a):
    w = float(g.wrap_angle(a))
    assert -math.pi <= w < math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


def test_rays_shared_by_all_worlds_broadcast_like_per_world_rays():
    rng = np.random.default_rng(1)
    origins, dirs = rng.normal(size=(3, 2)), unit(rng.uniform(-3, 3, size=6))
    c, r = rng.normal(size=(3, 4, 2)) * 3, rng.uniform(0.2, 1, size=(3, 4))
    tiled = np.broadcast_to(dirs, (3, 6, 2))
    for kernel, args in [
        (g.ray_circles, (c, r)),
        (g.ray_segments, (c, c[:, ::-1])),
        (g.ray_boxes, (c, np.stack((r, r[:, ::-1]), axis=-1), r)),
    ]:
        np.testing.assert_array_equal(kernel(origins, dirs, *args), kernel(origins, tiled, *args))


def test_wrap_angle_leaves_in_range_values_bit_identical():
    a = np.linspace(-math.pi, math.pi, 1001)[:-1]
    np.testing.assert_array_equal(g.wrap_angle(a), a)


# a world's coordinate differences: 0, or far above the squares' underflow (|v| > 1e-154)
_COORD_DIFF = st.one_of(st.just(0.0), st.floats(1e-100, 1e3), st.floats(-1e3, -1e-100))


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float64, st.integers(1, 64), elements=_COORD_DIFF),
       hnp.arrays(np.float64, st.integers(1, 64), elements=_COORD_DIFF))
def test_norm2_is_hypot_to_within_two_ulps(x, y):
    n = min(x.size, y.size)
    x, y = x[:n], y[:n]
    ref = np.array([math.hypot(a, b) for a, b in zip(x, y)])
    got = g.norm2(x, y)
    # sqrt of a rounded sum of rounded squares: at most ~1.5 ulp from the exact length
    assert np.all(np.abs(got - ref) <= 2 * np.spacing(ref) + 1e-300)
    np.testing.assert_array_equal(g.norm2(np.array([3.0, 0.0]), np.array([4.0, 0.0])), [5.0, 0.0])


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 6), st.integers(1, 5), st.integers(0, 2 ** 32 - 1))
def test_segment_set_equals_point_segments_bit_for_bit(n_seg, n_pts, seed):
    rng = np.random.default_rng(seed)
    a = rng.uniform(-5, 5, (n_seg, 2))
    b = rng.uniform(-5, 5, (n_seg, 2))
    b[0] = a[0]  # a zero-length segment: its point
    p = rng.uniform(-6, 6, (n_pts, 2))
    segs = g.SegmentSet(a, b)
    np.testing.assert_array_equal(segs.to_points(p), g.point_segments(p, a, b))
    np.testing.assert_array_equal(segs.to_columns(p), g.point_segments(p, a, b).T)
