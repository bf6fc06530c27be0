"""Gymnasium adapter: a navrl world as a ``gymnasium.Env``, and navrl's batch as a ``VectorEnv``.

Installed with the extra ``navrl[gym]``; no other navrl module imports gymnasium. Importing
this module registers ``navrl/A-v0``, ``navrl/B-v0``, ``navrl/Tiny-v0`` ... (the bundled
``worlds/*.yaml``) and ``navrl/World-v0`` (any world file or bundled name: ``world=PATH``)::

    import gymnasium as gym
    import navrl.gym  # registers the ids
    env = gym.make("navrl/A-v0", render_mode="ansi")
    obs, info = env.reset(seed=0)

Spaces. Actions are ``Discrete(6)`` in the paper's order F L30 L60 R30 R60 B
(``navrl.spaces.ACTION_NAMES``); the observation is the state vector of the world's encoding,
``Box(0, 1, (16,) or (24,), float32)``.

The Safe-State rule. With ``safe_state_rule=True`` (default, as the paper and navrl's learned
policy act) the env itself replaces the agent's action by the goal-seeking move (``GOAL``) when
the zone of the current observation is SS, so the agent's choice only matters in CS and DS;
``info["action_executed"]`` says what ran (6 = GOAL). With ``False`` the agent's action runs
everywhere and GOAL is never available.

Seeding. ``reset(seed=s)`` selects run seed s and starts its episode 0; a plain ``reset()``
starts the next episode index; ``reset(options={"episode": i})`` starts (replays) episode i
(an integer from 0 to 2**63 - 1; anything else is a ValueError).
Episode i of seed s is a pure function of (s, i) (``navrl.kernels.rng``), so evaluation case i of
``navrl eval --seed s`` is ``reset(seed=s, options={"episode": i})``. The first reset without
a seed draws a run seed from gymnasium's ``np_random``.

info (every reset and step): ``episode_index``, ``mission``, ``waypoint`` (index of the current
waypoint), ``zone`` (SS/CS/DS of the returned observation), ``steps``; after a step also
``state_class`` (SS/CS/DS/WS/FS of the state reached), ``terms`` (Table 1's reward terms, which
sum to the reward), ``action_executed`` and ``wheel_speeds`` ((v_left, v_right) [m/s]: the
wheel speeds of the step, for the world's ``robot.wheel_base``; ``Sim.wheel_speeds``); on an
episode's last step ``outcome``
(success/collision/timeout) and ``episode_stats`` (total reward, path and optimal length [m],
waypoints reached, minimum clearance [m]). The key is ``episode_index``, not ``episode``:
gymnasium's ``RecordEpisodeStatistics`` writes ``info["episode"]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces as gspaces
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from navrl.agent.qlearning import hybrid_actions
from navrl.engine.env import Episodes, StepResult, VecEnv
from navrl.engine.perception import observation_size
from navrl.errors import NavrlError
from navrl.run.cases import check_mission
from navrl.run.render import render_frame, wheels_text
from navrl.spaces import CLASS_NAMES, NUM_ACTIONS, OUTCOME_NAMES, action_name
from navrl.world import bundled
from navrl.world.checks import check_trainable
from navrl.world.loader import apply_overrides, load_world
from navrl.world.schema import World

#: ``bundled_worlds(package folder)``: navrl/bundled in a wheel, else the checkout's worlds/.
bundled_worlds = bundled.bundled_root

#: The bundled world files (``worlds/*.yaml`` of the repository).
BUNDLED_WORLDS = bundled.ROOT

#: Registered ids of the bundled worlds -> file name in ``BUNDLED_WORLDS``: ``navrl/A-v0`` for
#: ``a.yaml``, ``navrl/Tiny-v0`` for ``tiny.yaml`` ...
WORLD_IDS: dict[str, str] = {f"navrl/{name.capitalize()}-v0": f"{name}.yaml"
                             for name in bundled.world_names()}
#: The id that takes any world file: ``gymnasium.make("navrl/World-v0", world=PATH)``.
ANY_WORLD_ID = "navrl/World-v0"

_OPTIONS = ("episode",)
_VECTOR_OPTIONS = ("episodes",)
_CLASS = np.array(CLASS_NAMES)


def resolve_world(world: str | Path | World, overrides: Sequence[str] = ()) -> World:
    """A World from a path, a bundled world's name (``"a"``, as the command line takes it:
    ``navrl.world.bundled.world_path``) or a World, with ``--set``-style ``overrides``
    ("a.b=v")."""
    if not isinstance(world, World):
        path = bundled.world_path(world)
        if not path.exists() and path.parent == BUNDLED_WORLDS:
            raise NavrlError(f"{path}: the bundled worlds are missing from this install of "
                             "navrl; pass world=PATH to a world file instead, e.g. "
                             f"gymnasium.make('{ANY_WORLD_ID}', world='my_world.yaml')")
        world = load_world(path)
    overrides = list(overrides)
    return apply_overrides(world, overrides) if overrides else world


def _spaces(world: World) -> tuple[gspaces.Box, gspaces.Discrete]:
    check_trainable(world)  # the six actions are the diff-drive robot's
    n = observation_size(world.perception.encoding)
    return gspaces.Box(0.0, 1.0, (n,), np.float32), gspaces.Discrete(NUM_ACTIONS)


def _check_options(options: dict | None, allowed: tuple[str, ...]) -> dict:
    options = dict(options or {})
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"reset options {unknown} are not known; allowed: {list(allowed)}")
    return options


#: The largest episode index: the simulator counts episodes in int64 (as ``navrl eval``'s case
#: ids).
MAX_EPISODE = 2**63 - 1


def _episode_index(value: Any, what: str) -> int:
    """``value`` as an episode index (an integer 0..MAX_EPISODE, NumPy's included); anything
    else (a float, a bool, None, a string, a larger integer) is one ValueError."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{what} = {value!r}: an episode index is an integer, not "
                         f"{type(value).__name__}")
    if not 0 <= int(value) <= MAX_EPISODE:
        raise ValueError(f"{what} = {value!r}: episode indices run from 0 to 2**63 - 1")
    return int(value)


def _episode_stats(ep: Episodes, j: int) -> dict[str, float]:
    return {"total_reward": float(ep.total_reward[j]), "steps": int(ep.steps[j]),
            "waypoints_reached": int(ep.waypoints_reached[j]),
            "path_length": float(ep.path_length[j]),
            "optimal_length": float(ep.optimal_length[j]),
            "min_clearance": float(ep.min_clearance[j]),
            "near_miss_steps": int(ep.near_miss_steps[j])}


class NavrlEnv(gymnasium.Env):
    """One world of a navrl world file (internally ``VecEnv(world, 1, autoreset=False)``).

    ``world`` is a path or a ``World``; ``mission`` None follows the world's
    ``train.schedule`` by episode index (as ``navrl train`` and ``navrl eval`` do), a name pins
    it; ``overrides`` are ``--set`` assignments ("agent.hidden=64"). See the module docstring
    for seeding, the Safe-State rule and info.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 2}

    def __init__(self, world: str | Path | World = BUNDLED_WORLDS / "a.yaml",
                 mission: str | None = None, safe_state_rule: bool = True,
                 render_mode: str | None = None, overrides: Sequence[str] = ()):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode {render_mode!r}: allowed None or 'ansi'")
        self.world = resolve_world(world, overrides)
        check_mission(self.world, mission)
        self.mission = mission
        self.safe_state_rule = bool(safe_state_rule)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.world.episode.dt}
        self.observation_space, self.action_space = _spaces(self.world)
        self.vec: VecEnv | None = None  # navrl's env, one world
        self._next_episode = 0
        self._needs_reset = True
        self._trail: list[tuple[float, float]] = []
        self._last: dict[str, Any] = {}

    @property
    def run_seed(self) -> int | None:
        """The navrl run seed of the current episodes (None before the first reset)."""
        return None if self.vec is None else self.vec.seed

    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        options = _check_options(options, _OPTIONS)
        if seed is not None or self.vec is None:
            run_seed = int(seed) if seed is not None else int(self.np_random.integers(2**31))
            if self.vec is None or run_seed != self.vec.seed:
                self.vec = VecEnv(self.world, 1, run_seed, self.mission, autoreset=False)
            self._next_episode = 0
        episode = _episode_index(options.get("episode", self._next_episode),
                                 "options['episode']" if "episode" in options
                                 else "the next episode")
        self._next_episode = episode + 1
        obs = self.vec.reset(np.array([episode]))
        self._needs_reset = False
        self._trail = []
        self._last = {}
        return obs[0].astype(np.float32), self._info()

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._needs_reset:
            raise ResetNeeded("call reset() before step(): the episode has ended or not begun")
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        env = self.vec
        executed = int(hybrid_actions(np.array([int(action)]), env.zone, self.safe_state_rule)[0])
        if self.render_mode is not None:
            self._trail.append((float(env.sim.pose[0, 0]), float(env.sim.pose[0, 1])))
        v_left, v_right = env.sim.wheel_speeds(np.array([executed]), env.target)
        wheels = (float(v_left[0]), float(v_right[0]))
        res = env.step(np.array([executed]))
        terminated, truncated = bool(res.terminated[0]), bool(res.truncated[0])
        self._needs_reset = terminated or truncated
        info = self._info(res, executed)
        info["wheel_speeds"] = wheels
        self._last = {"action": executed, "reward": float(res.reward[0]),
                      "class": info["state_class"], "wheels": wheels}
        return res.obs[0].astype(np.float32), float(res.reward[0]), terminated, truncated, info

    def _info(self, res: StepResult | None = None, executed: int | None = None) -> dict:
        env = self.vec
        info: dict[str, Any] = {
            "episode_index": int(env.episode[0]),
            "mission": env.mission_names[int(env.mission[0])],
            "waypoint": int(env.wp[0]), "zone": CLASS_NAMES[int(env.zone[0])],
            "steps": int(env.steps[0])}
        if res is None:
            return info
        info["state_class"] = CLASS_NAMES[int(res.state_class[0])]
        info["terms"] = {k: float(v[0]) for k, v in res.terms.items()}
        info["action_executed"] = executed
        if res.episodes is not None and len(res.episodes):
            info["outcome"] = OUTCOME_NAMES[int(res.episodes.outcome[0])]
            info["episode_stats"] = _episode_stats(res.episodes, 0)
        return info

    def render(self) -> str | None:
        """The text frame of ``navrl.run.render`` (``render_mode="ansi"``)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: use render_mode='ansi'")
            return None
        if self.vec is None:
            raise ResetNeeded("call reset() before render()")
        env = self.vec
        header = {"episode": int(env.episode[0]),
                  "step": f"{int(env.steps[0])}/{int(env.step_cap[env.mission[0]])}",
                  "zone": CLASS_NAMES[int(env.zone[0])],
                  "waypoint": f"{int(env.wp[0]) + 1} of {int(env.n_waypoints[env.mission[0]])}"}
        if self._last:
            header.update(action=action_name(self._last["action"]),
                          wheels=wheels_text(*self._last["wheels"]),
                          reward=f"{self._last['reward']:+.2f}", **{"class": self._last["class"]})
        return render_frame(env, 0, trail=self._trail, header=header)


class NavrlVectorEnv(VectorEnv):
    """``num_envs`` worlds stepped as one navrl batch (one array step, no subprocesses).

    Autoreset is navrl's, in the same step (``AutoresetMode.SAME_STEP``): where an episode
    ends, the returned observation is the next episode's first, and ``info["final_obs"]``
    (object array, mask ``info["_final_obs"]``) holds the observation it ended on;
    ``info["final_info"]`` holds the finished rows' step info (``outcome``, ``episode_stats``,
    ... as in NavrlEnv), each key with its ``_key`` mask.

    Episodes: ``reset(seed=s)`` starts world i on episode i; finished worlds take the next
    unused index, in row order, as they finish. So world i's k-th episode is generally not
    episode i + k * num_envs, and not what a single NavrlEnv's k-th ``reset()`` gives; every
    episode still depends on (s, index) alone (``info["episode_index"]``).
    ``reset(options={"episodes": [...]})`` starts the given indices; a plain ``reset()``
    continues after the highest index started so far.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 2,
                "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, world: str | Path | World = BUNDLED_WORLDS / "a.yaml",
                 num_envs: int = 1, mission: str | None = None, safe_state_rule: bool = True,
                 render_mode: str | None = None, overrides: Sequence[str] = ()):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode {render_mode!r}: allowed None or 'ansi'")
        if int(num_envs) < 1:
            raise ValueError(f"num_envs = {num_envs}: at least 1")
        self.world = resolve_world(world, overrides)
        check_mission(self.world, mission)
        self.mission = mission
        self.safe_state_rule = bool(safe_state_rule)
        self.render_mode = render_mode
        self.num_envs = int(num_envs)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.world.episode.dt}
        self.single_observation_space, self.single_action_space = _spaces(self.world)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.vec: VecEnv | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        options = _check_options(options, _VECTOR_OPTIONS)
        first = 0
        if seed is not None or self.vec is None:
            run_seed = int(seed) if seed is not None else int(self.np_random.integers(2**31))
            if self.vec is None or run_seed != self.vec.seed:
                self.vec = VecEnv(self.world, self.num_envs, run_seed, self.mission)
        else:
            first = self.vec.next_episode
        if "episodes" in options:
            given = options["episodes"]
            if np.ndim(given) != 1 or len(given) != self.num_envs:
                raise ValueError(f"options['episodes'] must be {self.num_envs} indices, got "
                                 f"{given!r}")
            episodes = np.array([_episode_index(e, f"options['episodes'][{i}]")
                                 for i, e in enumerate(given)], np.int64)
        else:
            episodes = first + np.arange(self.num_envs, dtype=np.int64)
        obs = self.vec.reset(episodes)
        return obs.astype(np.float32), self._state_info()

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        if self.vec is None:
            raise ResetNeeded("call reset() before step()")
        actions = np.asarray(actions)
        # the space's own check, on the actions as given: as the single env refuses 1.0, a
        # float or a string is refused here too, never truncated to an integer
        if (actions.shape != (self.num_envs,) or not np.issubdtype(actions.dtype, np.integer)
                or not self.action_space.contains(actions)):
            raise ValueError(f"actions must be {self.num_envs} integers in 0..{NUM_ACTIONS - 1}, "
                             f"got {actions!r}")
        env = self.vec
        executed = hybrid_actions(actions.astype(np.int64), env.zone, self.safe_state_rule)
        wheels = np.stack(env.sim.wheel_speeds(executed, env.target), -1)  # (num_envs, 2)
        res = env.step(executed)
        transition = {"state_class": _CLASS[res.state_class],
                      "terms": {k: v.copy() for k, v in res.terms.items()},
                      "action_executed": executed, "wheel_speeds": wheels}
        info = {**self._state_info(), **_masked(transition, np.ones(self.num_envs, bool))}
        if res.episodes is not None and len(res.episodes):
            info.update(self._final(res, transition))
        return (res.obs.astype(np.float32), res.reward.copy(), res.terminated.copy(),
                res.truncated.copy(), info)

    def _state_info(self) -> dict:
        env = self.vec
        state = {"episode_index": env.episode.copy(),
                 "mission": np.array(env.mission_names)[env.mission],
                 "waypoint": env.wp.copy(), "zone": _CLASS[env.zone], "steps": env.steps.copy()}
        return _masked(state, np.ones(self.num_envs, bool))

    def _final(self, res: StepResult, transition: dict) -> dict:
        """final_obs / final_info of the rows whose episode ended this step."""
        ep, env, n = res.episodes, self.vec, self.num_envs
        rows = ep.rows
        mask = np.zeros(n, bool)
        mask[rows] = True
        final_obs = np.full(n, None, dtype=object)
        for r in rows:
            final_obs[r] = res.final_obs[r].astype(np.float32)
        # the finished episodes' last state (the rows now hold the next episode): index,
        # mission, waypoint and steps from the records, the zone from the step's result
        def at_rows(values, dtype) -> np.ndarray:
            out = np.full(n, None, object) if dtype is object else np.zeros(n, dtype)
            out[rows] = values
            return out

        stats = [_episode_stats(ep, j) for j in range(len(ep))]
        final = {"episode_index": at_rows(ep.episode, np.int64),
                 "mission": at_rows(np.array(env.mission_names)[ep.mission], object),
                 "waypoint": at_rows(ep.waypoints_reached, np.int64),
                 "zone": at_rows(_CLASS[res.final_zone[rows]], object),
                 "steps": at_rows(ep.steps, np.int64), **transition,
                 "outcome": at_rows(np.array(OUTCOME_NAMES)[ep.outcome], object),
                 "episode_stats": {k: at_rows([s[k] for s in stats], type(stats[0][k]))
                                   for k in stats[0]}}
        return {"final_obs": final_obs, "_final_obs": mask,
                "final_info": _masked(final, mask), "_final_info": mask}

    def render(self) -> tuple[str, ...] | None:
        """One text frame per world (``render_mode="ansi"``)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: use render_mode='ansi'")
            return None
        if self.vec is None:
            raise ResetNeeded("call reset() before render()")
        return tuple(render_frame(self.vec, b) for b in range(self.num_envs))


def _masked(info: dict, mask: np.ndarray) -> dict:
    """gymnasium's vector-info layout: every key k beside a boolean mask "_k"."""
    out: dict = {}
    for k, v in info.items():
        out[k] = _masked(v, mask) if isinstance(v, dict) else v
        out[f"_{k}"] = mask.copy()
    return out


def register_envs() -> None:
    """Register the bundled worlds' ids and ``navrl/World-v0`` (idempotent)."""
    for env_id, file in WORLD_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="navrl.gym:NavrlEnv",
                               vector_entry_point="navrl.gym:NavrlVectorEnv",
                               kwargs={"world": str(BUNDLED_WORLDS / file)})
    if ANY_WORLD_ID not in gymnasium.registry:
        gymnasium.register(ANY_WORLD_ID, entry_point="navrl.gym:NavrlEnv",
                           vector_entry_point="navrl.gym:NavrlVectorEnv")


register_envs()

__all__ = ["NavrlEnv", "NavrlVectorEnv", "register_envs", "resolve_world", "WORLD_IDS",
           "ANY_WORLD_ID", "BUNDLED_WORLDS"]
