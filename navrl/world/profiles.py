"""Named presets: lists of config overrides, applied after the world file and before --set.

``paper`` is the config's defaults: the paper's method as SPEC.md reads it. The others are
measured against it in docs/results.md. Evaluating or rendering weights
trained with a preset needs the same preset (``--profile``): it sets the state encoding and
the Safe-State move the network was trained with.
"""

from __future__ import annotations

from navrl.world.loader import apply_overrides
from navrl.world.schema import World

# The shaped world: Table 1 plus the reward options, V one-hot, and a Safe-State move no
# sharper than L60/R60 (docs/paper.md argues each); eight worlds feed one network.
_SHAPED = ["reward.r6=-0.6", "reward.step_cost=0.05", "reward.progress=1.0",
           "perception.encoding=onehot", "robot.goal_turn_max_deg=60", "train.worlds=8"]
_DQN = ["train.profile=dqn", "agent.alpha=1.0", "agent.optimizer=adam", "agent.lr=0.001",
        "agent.loss=huber"]

PRESETS: dict[str, tuple[str, list[str]]] = {
    "paper": ("online SGD on Eq. 4, Table 1 as printed, the Safe-State rule (the paper)",
              ["train.profile=paper"]),
    "dqn": ("replay, target network, double Q, Adam, Huber; the paper's world and reward",
            _DQN),
    "shaped": ("the paper's learner with the reward options, V one-hot, a 60 deg Safe-State "
               "turn and 8 worlds", ["train.profile=paper"] + _SHAPED),
    "shaped-dqn": ("dqn on the shaped world", _DQN + _SHAPED),
}


def apply_preset(world: World, name: str, extra: list[str] | tuple[str, ...] = ()) -> World:
    """``world`` with preset ``name``'s overrides, then ``extra`` (--set), validated alike."""
    return apply_overrides(world, list(PRESETS[name][1]) + list(extra))
