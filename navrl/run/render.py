"""Text frames of one world: the arena, obstacles, pedestrians, robot, sensors, waypoints, trail.

The arena [0, width] x [0, height] m is cut into ``cols x rows`` cells, row 0 at the top
(largest y); a thing is drawn in the cell that contains its point. Characters, from the bottom
layer up (a later layer hides an earlier one):

    ,  trail (past robot positions)        .  a sensor sector's reading (its centre ray at
                                              the sector's range)
    a-z  a pedestrian's goal: the lowercase of its letter (% past the letters, and for every
         goal where the mission's waypoints use letters: more than nine of them)
    1-9 a-z  waypoints, in tour order
    O  cylinder  X  box  (every cell whose centre lies inside, and the cell of the centre)
    A-Z  pedestrians (orca, social-force), one letter each in slot order, without O, V and X,
         their cells as a cylinder's; & every pedestrian past the letters (not told apart)
    #  wall segment, or a map's blocked cell within the text cell (the arena boundary is the
       frame: + - |)
    *  the current waypoint                  > / ^ \\ < / v \\  heading, in the next cell
    @  the robot                             (a holonomic robot's: the direction of its last
                                              step's velocity, none when it stood still)

Where a world has pedestrians, ``legend_line`` names their letters and their goals' marks (a
frame of a replay carries it as a header line). ``STYLES`` names a colour per character for
front ends that colour; this module only returns strings.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from navrl import spaces
from navrl.engine.env import VecEnv, check_actions
from navrl.kernels import geometry as geo
from navrl.run.cases import check_mission
from navrl.spaces import CLASS_NAMES, OUTCOME_NAMES, SUCCESS, TIMEOUT, action_name
from navrl.world import motions
from navrl.world.schema import World

TRAIL, SENSOR, CYLINDER, BOX, WALL, CURRENT, ROBOT = ",", ".", "O", "X", "#", "*", "@"
HEADING_CHARS = ">/^\\</v\\"  # octants counter-clockwise from +x
_OCTANT_STEP = ((1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1))  # (dc, dr)
WAYPOINT_CHARS = "123456789abcdefghijklmnopqrstuvwxyz"
#: pedestrians' letters: no O and X (the other obstacles), no V (its goal's v reads as a heading)
PEDESTRIAN_CHARS = "ABCDEFGHIJKLMNPQRSTUWYZ"
CROWD, CROWD_GOAL = "&", "%"  # the pedestrians past the letters; goals not told apart

#: rich style names by character, for the CLI's colour output
STYLES: dict[str, str] = {TRAIL: "blue", SENSOR: "cyan", CYLINDER: "yellow", BOX: "magenta",
                          WALL: "bold white", CURRENT: "bold red", ROBOT: "bold green",
                          "+": "dim", "-": "dim", "|": "dim"}
STYLES.update({c: "bold green" for c in HEADING_CHARS})
STYLES.update({c: "red" for c in WAYPOINT_CHARS})  # a pedestrian's goal letter too
STYLES.update({c: "bold cyan" for c in PEDESTRIAN_CHARS + CROWD})
STYLES[CROWD_GOAL] = "red"


@dataclass
class Frame:
    """One picture: header lines above the map rows (frame included)."""

    header: list[str]
    rows: list[str]
    step: int = 0
    outcome: str | None = None  # "success" / "collision" / "timeout" on the final frame
    final: bool = False

    def text(self) -> str:
        return "\n".join(self.header + self.rows)


def waypoint_char(i: int) -> str:
    """Waypoint i (0-based) -> '1'..'9', then 'a'..'z', then '?'."""
    return WAYPOINT_CHARS[i] if i < len(WAYPOINT_CHARS) else "?"


def pedestrian_slots(layout) -> np.ndarray:
    """The obstacle slots of ``layout`` whose motion is a pedestrian's, in slot order (the
    k-th of them is pedestrian k)."""
    return np.flatnonzero([motions.rule(str(kind)).pedestrian for kind in layout.motion])


def pedestrian_char(k: int) -> str:
    """Pedestrian k (0-based) -> 'A'..'Z' without O, V and X, then '&'."""
    return PEDESTRIAN_CHARS[k] if k < len(PEDESTRIAN_CHARS) else CROWD


def goal_char(k: int, n_waypoints: int) -> str:
    """The mark of pedestrian k's goal: its letter in lowercase, or '%' past the letters and
    where the mission's waypoints use letters (more than nine of them)."""
    told_apart = k < len(PEDESTRIAN_CHARS) and n_waypoints <= 9
    return PEDESTRIAN_CHARS[k].lower() if told_apart else CROWD_GOAL


def legend_line(env: VecEnv, world_index: int = 0) -> str | None:
    """What the pedestrians' characters mean in world ``world_index``, e.g. ``"pedestrians
    ABCDE (orca), their goals abcde"``; None without pedestrians."""
    slots = pedestrian_slots(env.layout)
    if not slots.size:
        return None
    n_wp = int(env.n_waypoints[int(env.mission[world_index])])
    kinds = [str(k) for k in env.layout.motion[slots]]
    groups: dict[str, str] = {}  # behaviour -> its pedestrians' letters, each once
    for k, kind in enumerate(kinds):
        if pedestrian_char(k) not in groups.get(kind, ""):
            groups[kind] = groups.get(kind, "") + pedestrian_char(k)
    text = "pedestrians " + " ".join(f"{chars} ({kind})" for kind, chars in groups.items())
    goals = "".join(dict.fromkeys(goal_char(k, n_wp) for k in range(slots.size)))
    text += f", their goals {goals}"
    if slots.size > len(PEDESTRIAN_CHARS):
        text += (f"; {CROWD} is each of pedestrians {len(PEDESTRIAN_CHARS) + 1}-{slots.size} "
                 f"and {CROWD_GOAL} their goals (not told apart)")
    if n_wp > 9:
        text += f"; {CROWD_GOAL} is every goal (the mission's waypoints use letters)"
    return text


class _Canvas:
    def __init__(self, arena_w: float, arena_h: float, cols: int, rows: int):
        self.w, self.h, self.cols, self.rows = arena_w, arena_h, cols, rows
        self.sx, self.sy = arena_w / cols, arena_h / rows
        self.cells = [[" "] * cols for _ in range(rows)]

    def cell(self, x: float, y: float) -> tuple[int, int]:
        c = min(max(int(math.floor(x / self.sx)), 0), self.cols - 1)
        r = min(max(int(math.floor((self.h - y) / self.sy)), 0), self.rows - 1)
        return c, r

    def put(self, x: float, y: float, ch: str) -> tuple[int, int]:
        c, r = self.cell(x, y)
        self.cells[r][c] = ch
        return c, r

    def centres(self) -> np.ndarray:
        """(rows * cols, 2) cell centres [m], row by row."""
        xs = (np.arange(self.cols) + 0.5) * self.sx
        ys = self.h - (np.arange(self.rows) + 0.5) * self.sy
        return np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)

    def fill(self, inside: np.ndarray, ch: str) -> None:
        """inside (rows * cols,) bool."""
        for i in np.flatnonzero(inside):
            self.cells[i // self.cols][i % self.cols] = ch

    def segment(self, a, b, ch: str) -> None:
        length = math.dist(a, b)
        n = max(2, int(math.ceil(length / (0.25 * min(self.sx, self.sy)))) + 1)
        for t in np.linspace(0.0, 1.0, n):
            self.put(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), ch)

    def lines(self) -> list[str]:
        edge = "+" + "-" * self.cols + "+"
        return [edge] + ["|" + "".join(r) + "|" for r in self.cells] + [edge]


def frame_rows(env: VecEnv, world_index: int = 0, width: int = 60, height: int = 30,
               trail=None) -> list[str]:
    """The map of world ``world_index`` as ``height + 2`` strings (frame included).

    ``trail`` is a sequence of past robot positions (x, y) [m].
    """
    world, b = env.world, world_index
    sim = env.sim
    cv = _Canvas(world.arena.width, world.arena.height, width, height)
    x, y, heading = (float(v) for v in sim.pose[b])

    for px, py in (trail or ()):
        cv.put(px, py, TRAIL)
    # sensors: each sector's centre ray, out to the range that sector reports
    theta = heading + np.radians(spaces.SECTOR_CENTRES_DEG)
    for rng_i, th in zip(env.sector_range[b], theta):
        cv.put(x + rng_i * math.cos(th), y + rng_i * math.sin(th), SENSOR)
    mission = int(env.mission[b])
    n_wp = int(env.n_waypoints[mission])
    lay = env.layout
    walkers = pedestrian_slots(lay)
    for k, slot in enumerate(walkers):  # under the robot's own waypoints
        cv.put(*sim.goal[b, slot], goal_char(k, n_wp))
    for i in range(n_wp):
        cv.put(*env.waypoints[mission, i], waypoint_char(i))
    # obstacles at their current positions
    pts = cv.centres()
    plain = np.ones(lay.is_circle.shape, bool)
    plain[walkers] = False
    ci, bi = np.flatnonzero(lay.is_circle & plain), np.flatnonzero(~lay.is_circle & plain)
    if ci.size:
        d = geo.point_circles(pts, sim.center[b, ci], sim.radius[b, ci])  # (P, Mc)
        cv.fill((d <= 0).any(-1), CYLINDER)
        for cx, cy in sim.center[b, ci]:
            cv.put(cx, cy, CYLINDER)
    if bi.size:
        d = geo.point_boxes(pts, sim.center[b, bi], sim.half[b, bi], sim.heading[b, bi])
        cv.fill((d <= 0).any(-1), BOX)
        for cx, cy in sim.center[b, bi]:
            cv.put(cx, cy, BOX)
    if walkers.size:  # each pedestrian's cells in its letter, then every centre on top
        d = geo.point_circles(pts, sim.center[b, walkers], sim.radius[b, walkers])  # (P, n)
        for k in range(walkers.size):
            cv.fill(d[:, k] <= 0, pedestrian_char(k))
        for k, slot in enumerate(walkers):
            cv.put(*sim.center[b, slot], pedestrian_char(k))
    for wall in world.walls:
        cv.segment(wall.start, wall.end, WALL)
    if lay.grid is not None:  # every text cell that holds a blocked cell of the map
        half = np.array([cv.sx, cv.sy]) / 2
        cv.fill(lay.grid.any_in_box(pts - half, pts + half, margin=0), WALL)
    if int(env.wp[b]) < n_wp:
        cv.put(*env.waypoints[mission, int(env.wp[b])], CURRENT)
    # the robot, its heading marker in the neighbouring cell of the nearest octant (a
    # holonomic robot keeps its start heading: it shows where it moved instead)
    c, r = cv.cell(x, y)
    direction = _robot_direction(sim, b)
    if direction is not None:
        octant = int(round(direction / (math.pi / 4))) % 8
        dc, dr = _OCTANT_STEP[octant]
        if 0 <= c + dc < width and 0 <= r + dr < height:
            cv.cells[r + dr][c + dc] = HEADING_CHARS[octant]
    cv.cells[r][c] = ROBOT
    return cv.lines()


def _robot_direction(sim, b: int) -> float | None:
    """The direction [rad] the robot's marker shows: a diff-drive robot's heading, a holonomic
    robot's last velocity (None at rest)."""
    if not sim.holonomic:
        return float(sim.pose[b, 2])
    vx, vy = (float(v) for v in sim.robot_velocity[b])
    return math.atan2(vy, vx) if vx or vy else None


def wheels_text(v_left: float, v_right: float) -> str:
    """A step's wheel speeds for a status line: ``"+0.40/+0.40 m/s"`` (left/right)."""
    return f"{v_left:+.2f}/{v_right:+.2f} m/s"


def header_line(items: dict) -> str:
    """``{"step": 3, "class": "CS"}`` -> ``"step 3  class CS"``."""
    return "  ".join(f"{k} {v}" for k, v in items.items())


def render_frame(env: VecEnv, world_index: int = 0, width: int = 60, height: int = 30,
                 trail=None, header: dict | None = None) -> str:
    """World ``world_index`` of ``env`` as plain text: an optional header line, the
    pedestrians' legend where there are pedestrians, then the map."""
    rows = frame_rows(env, world_index, width, height, trail)
    legend = legend_line(env, world_index)
    return "\n".join(([header_line(header)] if header else []) + ([legend] if legend else [])
                     + rows)


# --------------------------------------------------------------------------- replay
@dataclass
class _Last:
    action: str = "-"
    state_class: str = "-"
    reward: float = 0.0
    terms: dict = field(default_factory=dict)
    wheels: str = "-"  # wheel speeds of the step (left/right)


def _header(env: VecEnv, step: int, cap: int, last: _Last) -> list[str]:
    mission = int(env.mission[0])
    n_wp = int(env.n_waypoints[mission])
    k = min(int(env.wp[0]) + 1, n_wp)
    terms = " ".join(f"{t} {v:+.2f}" for t, v in last.terms.items() if v != 0.0)
    line1 = header_line({"step": f"{step}/{cap}", "class": last.state_class,
                         "action": last.action, "wheels": last.wheels,
                         "reward": f"{last.reward:+.2f}"})
    line2 = header_line({"d_min": f"{float(env.dmin[0]):.2f} m",
                         "clearance": f"{float(env.clearance[0]):.2f} m",
                         "waypoint": f"{k} of {n_wp}",
                         "mission": env.mission_names[mission]})
    legend = legend_line(env)
    return [line1 + (f"  ({terms})" if terms else ""), line2] + ([legend] if legend else [])


@dataclass
class Moment:
    """One step of a replayed episode: ``env`` as that step left it (the live env, changed
    by the next step), the robot's earlier positions and what the step did."""

    step: int
    env: VecEnv
    cap: int  # the mission's step cap
    trail: list[tuple[float, float]]  # robot positions (x, y) [m] before this step
    last: _Last
    outcome: str | None = None  # how the episode ended, on its final moment
    final: bool = False
    note: str | None = None  # the final moment's line: how it ended, or that it was stopped


def walk(world: World, policy, seed: int, case: int, steps: int | None = None,
         mission: str | None = None) -> Iterator[Moment]:
    """Every step of evaluation case ``case`` (same seed and mission as ``evaluate``), from
    the start (step 0) to the episode's end or ``steps`` steps, whichever comes first; the
    last moment is ``final``. Text frames and pictures are drawn from these."""
    check_mission(world, mission)
    env = VecEnv(world, 1, seed, mission=mission, autoreset=False)
    env.reset(np.array([case]))
    cap = int(env.step_cap[env.mission[0]])
    limit = cap if steps is None else min(int(steps), cap)
    trail: list[tuple[float, float]] = []
    yield Moment(0, env, cap, trail, _Last())
    for t in range(1, limit + 1):
        trail.append((float(env.sim.pose[0, 0]), float(env.sim.pose[0, 1])))
        actions, said, wheels = _act(env, policy)
        res = env.step(actions)
        last = _Last(said, CLASS_NAMES[int(res.state_class[0])],
                     float(res.reward[0]), {k: float(v[0]) for k, v in res.terms.items()},
                     wheels)
        if res.episodes is not None and len(res.episodes):
            ep = res.episodes
            code = int(ep.outcome[0])
            outcome = OUTCOME_NAMES[code]
            how = {SUCCESS: "tour done", TIMEOUT: "step cap reached"}.get(code, "hit an obstacle")
            note = (f"episode ended: {outcome.upper()} ({how}) after {int(ep.steps[0])} steps, "
                    f"{int(ep.waypoints_reached[0])} of {int(env.n_waypoints[ep.mission[0]])} "
                    f"waypoints, total reward {float(ep.total_reward[0]):+.2f}")
            yield Moment(t, env, cap, trail, last, outcome, True, note)
            return
        stopped = f"stopped after {limit} steps (episode still running)" if t == limit else None
        yield Moment(t, env, cap, trail, last, None, t == limit, stopped)


def _act(env: VecEnv, policy) -> tuple[np.ndarray, str, str]:
    """World 0's action for this step, and its action and wheel-speed texts: a holonomic
    robot's velocity [m/s] (it has no wheels), or the diff-drive action's name and wheels."""
    if env.sim.holonomic:
        v = check_actions(policy(env), 1, env.sim.action_table)
        return v, f"v=({v[0, 0]:+.2f}, {v[0, 1]:+.2f})", "-"
    action = int(policy(env)[0])
    v_left, v_right = env.sim.wheel_speeds(np.array([action]), env.target)
    return (np.array([action]), action_name(action),
            wheels_text(float(v_left[0]), float(v_right[0])))


def shown(moment: Moment, every: int) -> bool:
    """Whether a replay showing every ``every``-th step shows ``moment`` (the start and the
    end always)."""
    return moment.final or moment.step % every == 0


def text_frame(moment: Moment, width: int = 60, height: int = 30) -> Frame:
    """The text frame of ``moment``: its header lines and the map."""
    head = _header(moment.env, moment.step, moment.cap, moment.last) + \
        ([moment.note] if moment.note else [])
    rows = frame_rows(moment.env, 0, width, height, moment.trail)
    return Frame(head, rows, moment.step, moment.outcome, moment.final)


def replay(world: World, policy, seed: int, case: int, steps: int | None = None,
           every: int = 1, mission: str | None = None, width: int = 60, height: int = 30
           ) -> Iterator[Frame]:
    """Frames of evaluation case ``case`` (same seed and mission as ``evaluate``): the start,
    every ``every``-th step, and a final frame saying how the episode ended (or that it was
    stopped after ``steps`` steps)."""
    for moment in walk(world, policy, seed, case, steps, mission):
        if shown(moment, every):
            yield text_frame(moment, width, height)


__all__ = ["Frame", "Moment", "render_frame", "frame_rows", "replay", "walk", "shown",
           "text_frame", "header_line", "wheels_text", "STYLES", "waypoint_char",
           "legend_line", "pedestrian_slots", "pedestrian_char", "goal_char",
           "PEDESTRIAN_CHARS"]
