"""Cross-field checks of a World: the relations between fields that no field's metadata states.

Each check is named for what it guards (threshold order, walls and obstacles inside the arena,
random obstacles that fit, no tunnelling, a clear start and waypoints, the schedule) and they
run in the order of the world file's sections, so the first error reported is the first one a
reader of the file meets.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from navrl.errors import WorldError
from navrl.kernels import geometry
from navrl.world.quote import fmt, show
from navrl.world.schema import Obstacle, Point, World


@dataclass(frozen=True)
class StaticGeometry:
    """The world's static shapes as arrays: walls (boundary first, when on), cylinders, boxes.

    ``wall_a, wall_b (S, 2)``; ``circle_centers (M, 2), circle_radii (M,)``;
    ``box_centers (N, 2), box_half (N, 2)`` (half-length along heading, half-width),
    ``box_headings (N,)`` [rad]. ``*_keys`` name each shape's dotted key.
    """

    wall_a: Any
    wall_b: Any
    wall_keys: tuple[str, ...]
    circle_centers: Any
    circle_radii: Any
    circle_keys: tuple[str, ...]
    box_centers: Any
    box_half: Any
    box_headings: Any
    box_keys: tuple[str, ...]


def static_geometry(world: World) -> StaticGeometry:
    """Arrays of the static walls (with the arena boundary when on) and static obstacles."""
    w, h = world.arena.width, world.arena.height
    a: list[Point] = []
    b: list[Point] = []
    wkeys: list[str] = []
    if world.arena.boundary_walls:
        corners = [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)]
        for i in range(4):
            a.append(corners[i])
            b.append(corners[(i + 1) % 4])
            wkeys.append("arena.boundary_walls")
    for i, wall in enumerate(world.walls):
        a.append(wall.start)
        b.append(wall.end)
        wkeys.append(f"walls[{i}]")
    cyl = [(i, o) for i, o in enumerate(world.obstacles) if o.shape == "cylinder"]
    box = [(i, o) for i, o in enumerate(world.obstacles) if o.shape == "box"]
    return StaticGeometry(
        wall_a=np.array(a, dtype=float).reshape(-1, 2),
        wall_b=np.array(b, dtype=float).reshape(-1, 2),
        wall_keys=tuple(wkeys),
        circle_centers=np.array([o.center for _, o in cyl], dtype=float).reshape(-1, 2),
        circle_radii=np.array([o.radius for _, o in cyl], dtype=float),
        circle_keys=tuple(f"obstacles[{i}]" for i, _ in cyl),
        box_centers=np.array([o.center for _, o in box], dtype=float).reshape(-1, 2),
        box_half=np.array([o.size for _, o in box], dtype=float).reshape(-1, 2) / 2,
        box_headings=np.radians(np.array([o.heading_deg for _, o in box], dtype=float)),
        box_keys=tuple(f"obstacles[{i}]" for i, _ in box),
    )


def _clearances(geo: StaticGeometry, point: Point) -> list[tuple[float, str]]:
    """Distance from ``point`` to each static shape's surface (negative inside), with its key."""
    p = np.array([point], dtype=float)
    out: list[tuple[float, str]] = []
    if len(geo.wall_keys):
        d = geometry.point_segments(p, geo.wall_a[None], geo.wall_b[None])[0]
        out += list(zip(d.tolist(), geo.wall_keys))
    if len(geo.circle_keys):
        d = geometry.point_circles(p, geo.circle_centers[None], geo.circle_radii[None])[0]
        out += list(zip(d.tolist(), geo.circle_keys))
    if len(geo.box_keys):
        d = geometry.point_boxes(p, geo.box_centers[None], geo.box_half[None],
                                 geo.box_headings[None])[0]
        out += list(zip(d.tolist(), geo.box_keys))
    return out


def check_world(world: World, file: str) -> None:
    """Relations between fields that no single field's metadata can express."""
    tol = 1e-9
    W, H = world.arena.width, world.arena.height
    th, robot = world.thresholds, world.robot

    def fail(key: str, message: str) -> None:
        raise WorldError(file, key, message)

    def in_arena(p: Point, margin: float = 0.0) -> bool:
        return (margin - tol <= p[0] <= W - margin + tol
                and margin - tol <= p[1] <= H - margin + tol)

    arena_text = f"[0, {fmt(W)}] x [0, {fmt(H)}]"

    # distance thresholds: d_col < d_warn < d_cozy < d_bou, and the robot disc fits in d_col
    chain = [("thresholds.d_col", th.d_col), ("thresholds.d_warn", th.d_warn),
             ("thresholds.d_cozy", th.d_cozy), ("sensors.range", world.sensors.range)]
    for (ka, va), (kb, vb) in zip(chain, chain[1:]):
        if not va < vb:
            fail(ka, f"must be < {kb} = {fmt(vb)} (got {fmt(va)})")
    if th.d_col < robot.radius:
        fail("thresholds.d_col", f"must be >= robot.radius = {fmt(robot.radius)} "
                                 f"(got {fmt(th.d_col)})")
    ratio = world.sensors.range / th.level_width
    if abs(ratio - round(ratio)) > tol * max(1.0, ratio) or round(ratio) < 1:
        fail("thresholds.level_width", f"sensors.range / thresholds.level_width must be a "
                                       f"whole number of levels (got {fmt(world.sensors.range)}"
                                       f" / {fmt(th.level_width)} = {fmt(ratio)})")

    # walls
    for i, wall in enumerate(world.walls):
        if math.dist(wall.start, wall.end) <= tol:
            fail(f"walls[{i}]", f"has zero length (start = end = {show(wall.start)})")
        for end in ("start", "end"):
            p = getattr(wall, end)
            if not in_arena(p):
                fail(f"walls[{i}].{end}", f"must lie inside the arena {arena_text} "
                                          f"(got {show(p)})")

    # obstacles
    def check_obstacle(o: Obstacle, key: str) -> None:
        if not in_arena(o.center):
            fail(f"{key}.center", f"must lie inside the arena {arena_text} "
                                  f"(got {show(o.center)})")
        if o.shape == "box" and not (o.size[0] > 0 and o.size[1] > 0):
            fail(f"{key}.size", f"both entries must be > 0 (got {show(o.size)})")

    for i, o in enumerate(world.obstacles):
        key = f"obstacles[{i}]"
        check_obstacle(o, key)
        if o.motion.kind != "static":
            fail(f"{key}.motion.kind", f"must be static here; list moving obstacles under "
                                       f"dynamic.obstacles (got {o.motion.kind!r})")
    for i, o in enumerate(world.dynamic.obstacles):
        key = f"dynamic.obstacles[{i}]"
        check_obstacle(o, key)
        m = o.motion
        if m.kind == "static":
            fail(f"{key}.motion.kind", "must be bounce, wander or patrol for a dynamic "
                                       "obstacle; list static ones under obstacles "
                                       "(got 'static')")
        if m.speed <= 0:
            fail(f"{key}.motion.speed", f"must be > 0 for a {m.kind} obstacle "
                                        f"(got {fmt(m.speed)})")
        if m.kind == "patrol":
            if len(m.points) < 2:
                fail(f"{key}.motion.points", f"patrol needs at least 2 points "
                                             f"(got {len(m.points)})")
            for j, p in enumerate(m.points):
                if not in_arena(p):
                    fail(f"{key}.motion.points[{j}]", f"must lie inside the arena "
                                                      f"{arena_text} (got {show(p)})")

    # random obstacles: ranges, and room to place the largest one
    rnd = world.dynamic.random
    for name in ("radius", "length", "width", "speed"):
        low, high = getattr(rnd, name)
        key = f"dynamic.random.{name}"
        if name == "speed":
            if low < 0:
                fail(key, f"low must be >= 0 (got {show((low, high))})")
        elif low <= 0:
            fail(key, f"low must be > 0 (got {show((low, high))})")
        if low > high:
            fail(key, f"must be (low, high) with low <= high (got {show((low, high))})")
    if rnd.count > 0:
        if rnd.motion != "static" and rnd.speed[0] <= 0:
            fail("dynamic.random.speed", f"low must be > 0 for {rnd.motion} obstacles "
                                         f"(got {show(rnd.speed)})")
        bound = max(rnd.radius[1] if "cylinder" in rnd.shapes else 0.0,
                    math.hypot(rnd.length[1], rnd.width[1]) / 2 if "box" in rnd.shapes
                    else 0.0)
        if 2 * (bound + rnd.clearance) >= min(W, H):
            fail("dynamic.random", f"the largest obstacle (bounding radius {fmt(bound)} m) "
                                   f"plus clearance {fmt(rnd.clearance)} m does not fit in "
                                   f"the {fmt(W)} x {fmt(H)} m arena")
        # even the smallest drawn obstacles, each keeping clearance / 2 all round, must fit
        # packed as densely as discs can be (hexagonal, pi / sqrt(12) of the area)
        low = min(rnd.radius[0] if "cylinder" in rnd.shapes else math.inf,
                  math.hypot(rnd.length[0], rnd.width[0]) / 2 if "box" in rnd.shapes
                  else math.inf)
        need = rnd.count * math.pi * (low + rnd.clearance / 2) ** 2
        room = math.pi / math.sqrt(12) * W * H
        if need > room:
            fail("dynamic.random.count", f"{rnd.count} obstacles of bounding radius >= "
                                         f"{fmt(low)} m with clearance {fmt(rnd.clearance)} m "
                                         f"need {fmt(need)} m^2, more than the "
                                         f"{fmt(room)} m^2 that fit in the {fmt(W)} x "
                                         f"{fmt(H)} m arena")

    # no tunnelling: one step of the robot plus one of the fastest obstacle stays under 2 d_col
    speeds = [(o.motion.speed, f"dynamic.obstacles[{i}].motion.speed")
              for i, o in enumerate(world.dynamic.obstacles)]
    if rnd.count > 0 and rnd.motion != "static":
        speeds.append((rnd.speed[1], "dynamic.random.speed"))
    vmax, vkey = max(speeds, default=(0.0, ""))
    dt = world.episode.dt
    reach = robot.step_length + vmax * dt
    if reach >= 2 * th.d_col:
        key = "robot.step_length" if robot.step_length >= 2 * th.d_col or not vkey else vkey
        fail(key, f"robot.step_length + max obstacle speed x episode.dt = "
                  f"{fmt(robot.step_length)} + {fmt(vmax)} x {fmt(dt)} = {fmt(reach)} m "
                  f"must be < 2 x thresholds.d_col = {fmt(2 * th.d_col)} m, else the robot "
                  f"or an obstacle could pass through a wall between two steps")

    # robot start and waypoints against the static geometry
    geo = static_geometry(world)
    start = (robot.start.x, robot.start.y)
    if not in_arena(start):
        fail("robot.start", f"must lie inside the arena {arena_text} (got {show(start)})")
    for dist, what in _clearances(geo, start):
        if dist <= th.d_col:
            where = "inside" if dist < 0 else f"{fmt(dist)} m from"
            fail("robot.start", f"{show(start)} is {where} {what}; the clearance must be > "
                                f"thresholds.d_col = {fmt(th.d_col)} m")
    names: list[str] = []
    for mission in world.missions:
        mkey = f"missions.{mission.name}"
        if mission.name in names:
            fail(mkey, "duplicate mission name")
        names.append(mission.name)
        for j, p in enumerate(mission.waypoints):
            if not in_arena(p, robot.radius):
                fail(f"{mkey}[{j}]", f"must lie inside the arena at least robot.radius = "
                                     f"{fmt(robot.radius)} m from its edge (got {show(p)})")
            for dist, what in _clearances(geo, p):
                if dist < 0 and not what.startswith(("walls", "arena")):
                    fail(f"{mkey}[{j}]", f"{show(p)} is inside {what}")

    # the training schedule
    previous = 0
    for i, entry in enumerate(world.train.schedule):
        key = f"train.schedule[{i}]"
        if entry.mission not in names:
            close = difflib.get_close_matches(entry.mission, names, n=1)
            hint = f"did you mean {close[0]!r}?" if close else "missions: " + ", ".join(names)
            fail(f"{key}.mission", f"unknown mission {entry.mission!r} ({hint})")
        if i == 0 and entry.from_episode != 1:
            fail(f"{key}.from_episode", f"the first entry must start at episode 1 "
                                        f"(got {entry.from_episode})")
        if entry.from_episode <= previous:
            fail(f"{key}.from_episode", f"must be > the previous entry's from_episode "
                                        f"{previous} (got {entry.from_episode})")
        previous = entry.from_episode
