"""Policies for evaluation: what the robot senses (arrays) -> one action per world.

Every policy reads only what the robot senses about each world (``env.obs``, ``env.zone``,
``env.sector_range``, ``env.wall``, ``env.target_bearing``, ``env.target_distance``) and, for
the random one, counter-based randoms keyed by the episode (``env.sim.keys``) and its step
(``env.steps``). Nothing here steps the environment, and world b's action depends on world b
alone, so an episode's actions do not depend on how many worlds run beside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navrl import spaces
from navrl.agent import mlp
from navrl.agent.qlearning import hybrid_actions
from navrl.agent.weights import load_weights
from navrl.engine.perception import observation_size
from navrl.errors import WeightsError
from navrl.kernels import rng as crng
from navrl.spaces import ACTION_NAMES, GOAL, NUM_ACTIONS, nearest_forward_action
from navrl.world.schema import World

_SECTOR_THETA = np.radians(spaces.SECTOR_CENTRES_DEG)  # [rad]
_SECTOR_COS, _SECTOR_SIN = np.cos(_SECTOR_THETA), np.sin(_SECTOR_THETA)


class Policy:
    """``policy(env) -> actions (B,)`` in 0..5 or GOAL; reads the env, never steps it."""

    name = "policy"

    def __call__(self, env) -> np.ndarray:
        raise NotImplementedError


class RandomPolicy(Policy):
    """Uniform over the six actions in every state. Draw t of an episode is
    ``uniform(episode key, POLICY, t)``, so the actions depend only on the case."""

    name = "random"

    def __call__(self, env) -> np.ndarray:
        u = crng.uniform(env.sim.keys, crng.POLICY, env.steps[:, None])[:, 0]
        return np.minimum((u * NUM_ACTIONS).astype(np.int64), NUM_ACTIONS - 1)


class GoToGoalPolicy(Policy):
    """The Safe-State rule everywhere: turn straight to the waypoint and step (GOAL)."""

    name = "goal"

    def __call__(self, env) -> np.ndarray:
        return np.full(env.num_worlds, GOAL, np.int64)


@dataclass(frozen=True)
class PotentialFieldPolicy(Policy):
    """An artificial potential field on the seven sensor sectors, in the robot's frame.

    With the waypoint bearing beta and sector i centred at theta_i (-90, -60, ..., 90 deg)
    reporting range d_i::

        F = attraction * (cos beta, sin beta)
            - repulsion * sum_i max(0, 1/d_i - 1/influence) * (cos theta_i, sin theta_i)

    The desired heading change atan2(F_y, F_x) is mapped to the nearest turn among F, L30, L60,
    R30, R60 (a desired change beyond 60 deg takes the 60 deg turn); when the front sector
    reads less than ``backoff`` the action is B instead. ``influence`` and ``backoff`` default
    to the world's d_bou and d_warn (``None`` here).
    """

    attraction: float = 1.0
    """Weight of the unit vector toward the waypoint."""
    repulsion: float = 4.0
    """Weight of each sector's (1/d - 1/influence) push away from it [m]. Tuned on worlds/a.yaml
    mission A with cases of seed 2000 (never an evaluation seed here): success 0.36-0.54 at
    0.5, 0.77-0.82 at 1, 0.92 at 2, 0.95-0.96 at 3-6."""
    influence: float | None = None
    """Range below which a sector repels [m]; None = the sensor range d_bou."""
    backoff: float | None = None
    """Front range below which the robot backs off with B [m]; None = d_warn."""
    name: str = "potential-field"

    @classmethod
    def for_world(cls, world: World, **params) -> PotentialFieldPolicy:
        """The defaults with ``influence`` = d_bou and ``backoff`` = d_warn of ``world``."""
        params.setdefault("influence", world.sensors.range)
        params.setdefault("backoff", world.thresholds.d_warn)
        return cls(**params)

    def heading_change(self, sector_range: np.ndarray, target_bearing: np.ndarray) -> np.ndarray:
        """sector_range (B, 7) [m], target_bearing (B,) [rad] -> desired turn (B,) [rad]."""
        d = np.maximum(sector_range, 1e-6)
        push = self.repulsion * np.maximum(0.0, 1.0 / d - 1.0 / self.influence)  # (B, 7)
        fx = self.attraction * np.cos(target_bearing) - (push * _SECTOR_COS).sum(-1)
        fy = self.attraction * np.sin(target_bearing) - (push * _SECTOR_SIN).sum(-1)
        return np.arctan2(fy, fx)

    def __call__(self, env) -> np.ndarray:
        if self.influence is None or self.backoff is None:
            raise ValueError("PotentialFieldPolicy needs influence and backoff; use "
                             "PotentialFieldPolicy.for_world(world)")
        return self.act(env.sector_range, env.target_bearing)

    def act(self, sector_range: np.ndarray, target_bearing: np.ndarray) -> np.ndarray:
        """The field's actions (B,) for sector ranges (B, 7) and the bearing (B,) it heads
        for (the waypoint's, or a navigator's sub-goal)."""
        phi = self.heading_change(sector_range, target_bearing)
        actions = nearest_forward_action(phi)
        return np.where(sector_range[:, spaces.FRONT_SECTOR] < self.backoff, spaces.BACK,
                        actions)


class LearnedPolicy(Policy):
    """Greedy on the trained network (one batched forward), with the paper's hybrid rule:
    GOAL wherever the zone of the current observation is the Safe State.

    The forward runs in float64 through ``mlp.forward_rows``, whose rows' bits do not depend
    on the batch: BLAS rounds a matrix product by a kernel chosen for its shape and CPU, so
    near a tie case i could act differently with B = 1 (``navrl render``) than with B = 64
    (``navrl eval``).
    """

    name = "learned"

    def __init__(self, params: mlp.Params, activation: str, hybrid: bool = True):
        self.params = {k: np.asarray(v, np.float64) for k, v in params.items()}
        self.activation = activation
        self.hybrid = hybrid

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """obs (N, D) -> Q (N, A) float64, each row's bits independent of N."""
        return mlp.forward_rows(self.params, np.asarray(obs, np.float64), self.activation)

    def __call__(self, env) -> np.ndarray:
        return hybrid_actions(self.q_values(env.obs).argmax(axis=1), env.zone, self.hybrid)


def expected_weights(world: World) -> dict:
    """What a weights file must match to drive ``world``: encoding, inputs, action set."""
    return {"encoding": world.perception.encoding,
            "n_inputs": observation_size(world.perception.encoding),
            "actions": list(ACTION_NAMES)}


def load_learned(world: World, weights_path) -> LearnedPolicy:
    """The paper's or dqn's network from its weights file, for ``world``: refused
    (WeightsError) where it was trained for another state encoding, action set or Safe-State
    move."""
    try:
        params, meta = load_weights(weights_path, expect=expected_weights(world))
    except WeightsError as e:
        if "encoding" not in e.message:
            raise
        raise WeightsError(e.file, e.message + "; evaluate it with navrl eval, which applies "
                           "the settings the weights carry") from None
    trained = (meta.get("config") or {}).get("robot", {}).get("goal_turn_max_deg")
    if "config" in meta and trained != world.robot.goal_turn_max_deg:
        raise WeightsError(str(weights_path), f"trained with robot.goal_turn_max_deg="
                           f"{trained}, this world has {world.robot.goal_turn_max_deg}: the "
                           "Safe-State move differs; pass the same --profile or --set")
    return LearnedPolicy(params, meta.get("activation", world.agent.activation),
                         bool(meta.get("hybrid", True)))


__all__ = ["Policy", "RandomPolicy", "GoToGoalPolicy", "PotentialFieldPolicy", "LearnedPolicy",
           "load_learned", "expected_weights"]
