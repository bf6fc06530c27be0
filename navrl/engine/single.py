"""One world stepped in plain Python floats: ``VecEnv.step`` for B = 1, bit for bit.

At B = 1 the batched step is a few hundred NumPy calls on arrays of a few dozen numbers, and
each call costs about a microsecond whatever its size. ``OneWorld`` runs the same step in
Python floats, operation for operation: the robot's arc, the obstacles' moves, contact, the
rays (``single_motion``, ``single_sensing``), then perception, Table 1 and the missions by
the one-world forms that sit beside each rule's array form (``perception.zone1``,
``reward.reward_terms1`` ...). Its results are the batched engine's bits: +, -, *, / and sqrt
are IEEE in both, min and max are exact, Python's float % is np.remainder's, and math.cos /
math.sin give np.cos / np.sin's values on this platform (``trig_agrees``; where they do not,
VecEnv keeps the batched engine). arctan2, hypot and the range noise, where NumPy has its own
implementation, are called through NumPy. ``tests/engine/test_single.py`` holds the two
engines together step by step.

Work that cannot change a result is skipped, with bounds that hold in floating point: a wall
or obstacle is not measured while it cannot have come within sensor range of the robot (nor
nearer than the nearest thing measured), and an obstacle's wall and pair tests wait while the
distance travelled since the last test cannot have closed the gap (``SKIP_MARGIN`` covers
rounding). Conditional expressions stand in for min() and max(): the same values, without a
function call each.

The state lives here between steps and is written back to the VecEnv's arrays after each one;
it is read from them again whenever ``Sim.epoch`` changes (a reset, or state set from outside
followed by ``Sim.invalidate_caches``).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from navrl.engine.perception import (
    danger1,
    distance_levels1,
    state_class1,
    state_vector1,
    target_region1,
    zone1,
)
from navrl.engine.reward import Table1, reward_sum1, reward_terms1
from navrl.engine.sensors import Scan
from navrl.engine.behaviours.base import STRIDE_PAD, STRIDE_WIDEN
from navrl.engine.single_motion import OneMotion
from navrl.engine.single_sensing import OneSensing
from navrl.kernels.geometry import BOX_WIDEN
from navrl.spaces import FS, WS

_INF = math.inf
_PI = math.pi
_TWO_PI = 2 * math.pi
_hypot = np.hypot


@functools.cache
def trig_agrees() -> bool:
    """Whether math.cos and math.sin return np.cos and np.sin's bits here, on 20,000 angles
    over the range headings and ray directions take (and beyond)."""
    x = np.concatenate([np.random.default_rng(0).uniform(-7.0, 7.0, 20_000),
                        np.arange(-8, 9) * (math.pi / 4)])
    xs = x.tolist()
    return (np.cos(x).tolist() == [math.cos(v) for v in xs]
            and np.sin(x).tolist() == [math.sin(v) for v in xs])


class OneWorld(OneMotion, OneSensing):
    """The scalar engine behind a one-world VecEnv (see the module docstring).

    What a world file fixes is read once here, from the VecEnv's public tables; world 0's
    state (robot pose, obstacle lists, mission progress, episode sums, the test agendas and
    contact bounds) is read in ``_sync``.
    """

    def __init__(self, env):
        self.env = env  # a VecEnv of one world (this module does not import navrl.engine.env)
        sim, lay, world = env.sim, env.layout, env.world
        self.sim = sim
        self._epoch = -1
        self._scan: Scan | tuple | None = None  # the last step's scan, or what builds it
        th = world.thresholds
        self.d_col, self.d_warn, self.d_cozy, self.d_win = th.d_col, th.d_warn, th.d_cozy, th.d_win
        self.q, self.n = th.level_width, env.n_levels
        self.d_bou = world.sensors.range
        # robot
        self.moves = mv = sim.moves
        self.act = list(zip(mv.dx.tolist(), mv.dy.tolist(), mv.dh.tolist()))
        self.goal_turn_max = mv.goal_turn_max
        self.step_length = sim.step_length
        self.robot_step = sim.step_length * STRIDE_WIDEN + STRIDE_PAD
        # walls: (ax, ay, ex, ey, den) for contact and the rays, and the interior ones
        self.walls = sim.walls.rows()
        self.n_walls = len(self.walls)
        self.inner = sim.inner_walls.rows()
        # obstacle slots
        self.m = lay.is_circle.size
        self.nc = int(lay.is_circle.sum())
        # the behaviours' one-world forms (VecEnv picks this engine only where each has one)
        self.movers = sim.obstacles.movers
        self.is_moving = moves = sim.obstacles.moving.tolist()
        self.keeps = sim.obstacles.keeps.tolist()
        self.moving = [i for i in range(self.m) if moves[i]]
        self.pairs = [(i, j) for i in range(self.m) for j in range(i + 1, self.m)
                      if moves[i] or moves[j]]
        self.all_walls, self.all_circles = range(len(self.walls)), range(self.nc)
        self.all_boxes = range(self.nc, self.m)
        self.patrol_points = lay.patrol_points.tolist()
        self.patrol_count = lay.patrol_count.tolist()
        self.arena = lay.arena
        self.dt = sim.dt
        # sensors
        sc = env.scanner
        self.ray_cs = list(zip(sc.offset_cos.tolist(), sc.offset_sin.tolist()))
        self.caster = sc.caster
        self.k = sc.n_rays
        self.misses = [_INF] * (self.k + 1)
        self.sectors, self.per = sc.cfg.sectors, sc.cfg.rays_per_sector
        self.noise_std = sc.cfg.noise_std
        # perception and reward
        per = world.perception
        self.regions = per.target_regions
        self.line_of_sight = per.target_detection == "line_of_sight"
        self.encoding = env.encoding
        self.table1 = Table1.of(th, world.reward)
        self.waypoints = env.waypoints.tolist()
        self.n_waypoints = env.n_waypoints.tolist()
        self.step_cap = env.step_cap.tolist()

    # ------------------------------------------------------------------ state
    def _sync(self) -> None:
        """Read world 0's state from the VecEnv's arrays."""
        env, sim = self.env, self.sim
        self._epoch = sim.epoch
        self.x, self.y, self.h = sim.pose[0].tolist()
        self.cx, self.cy = sim.center[0, :, 0].tolist(), sim.center[0, :, 1].tolist()
        self.vx, self.vy = sim.velocity[0, :, 0].tolist(), sim.velocity[0, :, 1].tolist()
        self.gx, self.gy = sim.goal[0, :, 0].tolist(), sim.goal[0, :, 1].tolist()
        self.speed = sim.speed[0].tolist()
        self.bound = sim.bound[0].tolist()
        self.radius = sim.radius[0].tolist()
        self.hx = (sim.half[0, :, 0] * BOX_WIDEN).tolist()  # ray_boxes' widened faces
        self.hy = (sim.half[0, :, 1] * BOX_WIDEN).tolist()
        self.half_x, self.half_y = sim.half[0, :, 0].tolist(), sim.half[0, :, 1].tolist()
        self.hcos = np.cos(sim.heading[0]).tolist()  # NumPy's own: computed once an episode
        self.hsin = np.sin(sim.heading[0]).tolist()
        self.goal_count = sim.goal_count[0].tolist()
        self.patrol_index = sim.patrol_index[0].tolist()
        self.key = int(sim.keys[0])
        self.tx, self.ty = env.target[0].tolist()
        self.mission = int(env.mission[0])
        self.wp, self.steps = int(env.wp[0]), int(env.steps[0])
        self.zone, self.level, self.dmin = int(env.zone[0]), int(env.level[0]), float(env.dmin[0])
        self.ret = float(env.episode_return[0])
        self.terms = env.episode_terms[:, 0].tolist()
        self.min_clear = float(env.episode_min_clearance[0])
        self.near = int(env.episode_near_misses[0])
        self.t_dist = float(_hypot(self.tx - self.x, self.ty - self.y))
        # the obstacles' wall and pair tests: each slot's displacement bound per step, and an
        # agenda of the tests due at each step (test ids: pairs, then (slot, wall))
        self.stride = [self._stride(i) for i in range(self.m)]
        self.tick = 0
        n_tests = len(self.pairs) + self.m * len(self.inner)
        self.due_at = [1] * n_tests
        self.agenda = {1: list(range(len(self.pairs)))
                       + [len(self.pairs) + i * len(self.inner) + s
                          for i in self.moving for s in range(len(self.inner))]}
        # contact's lower bounds: per shape (walls, then slots) base - tick * rate
        self.ctick = 0
        self.rate = [self.robot_step] * self.n_walls \
            + [self.robot_step + self.stride[i] for i in range(self.m)]
        self.base = [-_INF] * (self.n_walls + self.m)

    def flush(self) -> None:
        """Write the episode sums kept here back to the VecEnv (before anything reads them)."""
        if self.sim.epoch != self._epoch:
            return  # the arrays are newer (a reset or a load since the last step)
        env = self.env
        env.episode_return[0] = self.ret
        env.episode_terms[:, 0] = self.terms
        env.episode_min_clearance[0], env.episode_near_misses[0] = self.min_clear, self.near

    def last_scan(self) -> Scan | None:
        """The last step's scan (``VecEnv.last_scan``), built when first asked for."""
        if isinstance(self._scan, tuple):
            rays, sector, wall, visible, t_dist, bearing = self._scan
            self._scan = Scan(np.array([rays()]), np.array([sector]), np.array([wall]),
                              np.array([visible]), np.array([t_dist]), np.array([bearing]))
        return self._scan

    # ------------------------------------------------------------------ step
    def step(self, action: int) -> tuple:
        """VecEnv.step for world 0 up to the episode's end, which VecEnv handles: returns
        ``(obs (1, D), reward, terms (T,) list, terminated, truncated, state class, zone (1,),
        success, collision)``, with the batched engine's bits."""
        if self.sim.epoch != self._epoch:
            self._sync()
        prev_dist = self.t_dist
        self._move_robot(action)
        if self.moving:
            self._move_obstacles()
        clear, near_w, near_c, near_b = self._contact()
        sector, wall, visible, t_dist, bearing, rays = self._sense(near_w, near_c, near_b)
        d_min = min(sector)
        levels = distance_levels1(sector, self.q, self.n)
        level = min(levels)  # the level of d_min (l is monotone)
        z = zone1(d_min, self.d_bou, self.d_cozy)
        cls = state_class1(clear, t_dist, z, self.d_col, self.d_win)
        table = reward_terms1(self.table1, self.zone, cls, z, self.level, level, self.dmin,
                              d_min, prev_dist - t_dist)
        reward = reward_sum1(table)

        # missions and episode ends
        self.steps += 1
        mission = self.mission
        win = cls == WS
        if win:
            self.wp += 1
        success = win and self.wp >= self.n_waypoints[mission]
        collision = cls == FS
        terminated = success or collision
        truncated = not terminated and self.steps >= self.step_cap[mission]
        if win and not success:  # the next waypoint: its line of sight, past every shape
            visible, t_dist, bearing = self._next_waypoint()
        self.t_dist = t_dist

        # observation (VecEnv._observe)
        detected = t_dist <= self.d_bou and (visible or not self.line_of_sight)
        obs = np.array([state_vector1(danger1(levels, self.n), self.n,
                                      target_region1(bearing, self.regions), detected, wall,
                                      self.encoding)])

        # episode sums (kept here: see flush), then the state back into the VecEnv's arrays
        self.ret += reward
        terms = self.terms
        for i, v in enumerate(table):
            if v:
                terms[i] += v
        if clear < self.min_clear:
            self.min_clear = clear
        if clear < self.d_warn:
            self.near += 1
        self.zone, self.level, self.dmin = z, level, d_min
        sim, env = self.sim, self.env
        sim.pose[0] = (self.x, self.y, self.h)
        if self.moving:
            c = sim.center[0]
            c[:, 0] = self.cx
            c[:, 1] = self.cy
        env.steps[0], env.wp[0] = self.steps, self.wp
        env.obs = obs
        env.zone = z_arr = np.array([z])
        env.level[0], env.dmin[0], env.clearance[0] = level, d_min, clear
        env.sector_range[0] = sector
        env.wall[0] = wall
        env.target_bearing[0], env.target_distance[0] = bearing, t_dist
        self._scan = (rays, sector, wall, visible, t_dist, bearing)
        return obs, reward, table, terminated, truncated, cls, z_arr, success, collision

    def _next_waypoint(self) -> tuple[bool, float, float]:
        """Aim at the mission's next waypoint: whether it is visible, its distance, bearing."""
        self.tx, self.ty = self.waypoints[self.mission][self.wp]
        self.env.target[0] = (self.tx, self.ty)
        t_dist, t_angle, lx, ly = self._line_of_sight()
        wh, oh = self._cast([lx], [ly], self.all_walls, self.all_circles, self.all_boxes)
        v = wh[0] if wh[0] <= oh[0] else oh[0]
        rng_ = self.d_bou
        visible = (v if v <= rng_ else rng_) >= (t_dist if t_dist <= rng_ else rng_)
        return visible, t_dist, (t_angle - self.h + _PI) % _TWO_PI - _PI
