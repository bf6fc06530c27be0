"""Surface motion from two scans (agent/navigator/motion.py) and the shield that extrapolates with it,
against closed-form geometry: lines and circles moved by known vectors."""

from __future__ import annotations

import numpy as np
import pytest
from support import make_world

from navrl.agent.navigator.motion import outline, surface_motion
from navrl.agent.navigator.observation import NavSensor
from navrl.agent.navigator.shield import Shield
from navrl.engine.env import VecEnv
from navrl.world.schema import Navigator

F = 0
ANGLES = np.radians(np.arange(60.0, 121.0, 5.0))  # rays from the origin, up and about


def on_line(y: float, angles=ANGLES) -> np.ndarray:
    """(1, N, 2) where rays from the origin at ``angles`` meet the line at height ``y``."""
    return np.stack([y / np.tan(angles), np.full(angles.size, y)], -1)[None]


def on_circle(center, radius: float, angles: np.ndarray) -> np.ndarray:
    """(1, N, 2) where rays from the origin first meet the circle (NaN where they miss)."""
    d = np.stack([np.cos(angles), np.sin(angles)], -1)
    c = np.asarray(center, float)
    b = d @ c
    disc = b * b - (c @ c - radius * radius)
    with np.errstate(invalid="ignore"):
        t = b - np.sqrt(disc)
    t = np.where(disc >= 0, t, np.nan)
    return (d * t[:, None])[None]


def test_a_wall_moved_along_its_normal_moves_every_hit_by_that_much():
    m = surface_motion(on_line(1.0), on_line(0.9), ANGLES, join=0.4, reach=0.3)[0]
    inside = slice(1, -1)  # the end rays' hits may fall beyond the old outline's ends
    np.testing.assert_allclose(m[inside], np.tile([0.0, -0.1], (ANGLES.size - 2, 1)),
                               atol=1e-12)


def test_motion_along_a_surface_moves_no_point_of_it():
    prev = on_line(1.0)
    shifted = prev + [0.15, 0.0]  # the same line, slid along itself
    m = surface_motion(prev, shifted, ANGLES, join=0.4, reach=0.3)[0]
    x = shifted[0, :, 0]
    over = (x >= prev[0, :, 0].min()) & (x <= prev[0, :, 0].max())  # not past its old end
    assert over.sum() >= ANGLES.size - 3
    np.testing.assert_allclose(m[over], 0.0, atol=1e-12)


def test_an_approaching_cylinder_is_seen_closing_by_its_displacement():
    angles = np.radians(np.arange(-20.0, 20.5, 1.0))
    prev = on_circle([2.0, 0.0], 0.5, angles)
    now = on_circle([1.88, 0.0], 0.5, angles)
    m = surface_motion(prev, now, angles, join=0.4, reach=0.3)[0]
    mid = angles.size // 2  # the ray through the centre: the normal is the motion itself
    # the previous outline is chords of the circle: within 1-cos(0.5 deg) of its radius
    assert m[mid] == pytest.approx([-0.12, 0.0], abs=0.5 * (1 - np.cos(np.radians(1.0))))
    hit = ~np.isnan(now[0, :, 0])
    assert (m[hit, 0] < 0).all()  # every hit of it is seen coming closer


def test_no_motion_without_a_previous_outline_within_reach():
    now = on_line(0.9)
    nothing = np.full_like(now, np.nan)
    assert (surface_motion(nothing, now, ANGLES, 0.4, 0.3) == 0).all()
    assert (surface_motion(on_line(2.0), now, ANGLES, 0.4, 0.3) == 0).all()  # 1.1 m: new
    assert (surface_motion(on_line(1.0), nothing, ANGLES, 0.4, 0.3) == 0).all()  # no hits


def test_the_outline_joins_neighbouring_hits_only_when_close():
    prev = np.array([[[0.0, 1.0], [0.3, 1.0], [2.0, 1.0]]])
    angles = np.radians([90.0, 80.0, 30.0])
    a, b = outline(prev, angles, join=0.4)
    # by angle: 30 deg (2, 1), 80 deg (0.3, 1), 90 deg (0, 1); only the last two are joined
    np.testing.assert_array_equal(a[0], prev[0, [2, 1, 0]])
    np.testing.assert_array_equal(b[0], [[2.0, 1.0], [0.0, 1.0], [0.0, 1.0]])


def test_the_shield_extrapolates_each_hit_by_its_motion():
    world = make_world({"obstacles": [], "dynamic": {}})
    angles = np.radians([0.0, 180.0])
    cfg = Navigator(depth=1, prefer=0.0, predict=True)
    shield = Shield(world, angles, cfg)
    rays = np.array([[1.0, world.sensors.range]])
    closing = np.array([[[-0.2, 0.0], [0.0, 0.0]]])  # the hit ahead comes 0.2 m a step
    # F ends 0.2 m ahead at the step's end, when the hit is 0.8 m ahead: 0.6 m apart; its
    # midpoint (0.1 m, half a step) against the hit then (0.9 m): 0.8 m
    assert shield.clearance(rays, np.zeros(1), motion=closing)[0, F] == pytest.approx(0.6)
    assert shield.clearance(rays, np.zeros(1))[0, F] == pytest.approx(0.8)
    # 0.9 m ahead: standing hits leave F 0.7 m > d_col + margin; closing at 0.2 m a step,
    # 0.5 m; a margin of 0.3 refuses it only when the motion is known
    near = Shield(world, angles, Navigator(depth=1, prefer=0.0, margin=0.3, predict=True))
    rays = np.array([[0.9, world.sensors.range]])
    assert near.mask(rays, np.zeros(1))[0, F]
    assert not near.mask(rays, np.zeros(1), motion=closing)[0, F]


def test_the_sensor_sees_a_moving_obstacle_move_and_the_walls_stand_while_it_drives():
    # a cylinder 2 m ahead drives at the robot at 0.3 m/s (0.15 m a step); the robot drives
    # forward too: the hits on the cylinder close by 0.15 m, those on the walls by nothing
    world = make_world({"walls": [], "obstacles": [],
                        "dynamic": {"obstacles": [{"shape": "cylinder", "center": [7.0, 5.0],
                                                   "radius": 0.4,
                                                   "motion": {"kind": "bounce", "speed": 0.3,
                                                              "heading_deg": 180}}]},
                        "robot": {"start": {"x": 5.0, "y": 5.0, "heading_deg": 0}},
                        "missions": {"A": [[9.0, 5.0]]}})
    env = VecEnv(world, 1, 0, engine="batched")
    env.reset()
    sensor = NavSensor(world, Navigator(predict=True, static_margin=0.05, pf_hint=False))
    sensor.observe(env)
    env.step(np.array([F]))
    sensor.observe(env)
    ahead = int(np.argmin(np.abs(sensor.angles)))
    assert not sensor.on_map[0, ahead]
    np.testing.assert_allclose(sensor.motion[0, ahead], [-0.3 * world.episode.dt, 0.0],
                               atol=1e-9)
    assert (sensor.motion[0, sensor.on_map[0]] == 0).all()  # the map's hits do not move
