"""Learning checks: a trained network beats a random policy and its own untrained weights.

The room: 12 x 12 m, four wandering obstacles, a two-waypoint tour of 9 + 9 m, 150-step cap.
Margins are stated against what was measured before the tests were written (seeds 0, 1, 2 of
the dqn run: greedy success 0.67, 0.79, 0.84 on these 100 cases; random 0.00; the untrained
network 0.00-0.02; paper profile: collisions 1.00 untrained -> 0.14 trained), set well inside.
"""

from __future__ import annotations

import pytest
from support import make_world

from navrl.agent.policies import LearnedPolicy, RandomPolicy
from navrl.agent.weights import load_weights
from navrl.run.evaluate import evaluate, summarize_eval
from navrl.run.train import Trainer, make_learner

ROOM = {
    "arena": {"width": 12, "height": 12},
    "dynamic": {"random": {"count": 4, "speed": [0.1, 0.2]}},
    "robot": {"start": {"x": 1.5, "y": 1.5, "heading_deg": 45}},
    "missions": {"hop": [[10.5, 10.5], [1.5, 10.5]]},
    "episode": {"step_cap": 150},
    "train": {"episodes": 400, "worlds": 8},
}
SHAPED_DQN = {"train.profile": "dqn", "agent.alpha": 1.0, "agent.optimizer": "adam",
              "agent.lr": 0.001, "agent.loss": "huber", "reward.r6": -0.6,
              "reward.step_cost": 0.05, "reward.progress": 1.0, "perception.encoding": "onehot"}
CASES, EVAL_SEED = 100, 777  # fixed evaluation cases, never used for training


def rates(world, policy):
    s = summarize_eval(evaluate(world, policy, CASES, seed=EVAL_SEED, worlds=50))
    return s["success_rate"], s["collision_rate"]


def train(world, tmp_path):
    Trainer(world, tmp_path / "run").run()
    params, _ = load_weights(tmp_path / "run" / "weights.npz")
    return params


@pytest.mark.slow
def test_trained_dqn_beats_random_and_its_untrained_self_on_success(tmp_path):
    world = make_world(SHAPED_DQN, base=ROOM)
    n_in = 24
    untrained = make_learner(world, n_in, world.train.seed).params
    trained = train(world, tmp_path)
    s_trained, _ = rates(world, LearnedPolicy(trained, world.agent.activation))
    s_random, _ = rates(world, RandomPolicy())
    s_untrained, _ = rates(world, LearnedPolicy(untrained, world.agent.activation))
    assert s_trained >= s_random + 0.35, (s_trained, s_random)
    assert s_trained >= s_untrained + 0.35, (s_trained, s_untrained)


@pytest.mark.slow
def test_paper_profile_learns_to_avoid_collisions(tmp_path):
    # Table 1 pays for evading and punishes approaching; it does not pay for progress, so
    # the paper's learner is judged on what its reward teaches: fewer collisions.
    world = make_world({"train.worlds": 4, "train.episodes": 300}, base=ROOM)
    untrained = make_learner(world, 16, world.train.seed).params
    trained = train(world, tmp_path)
    _, c_trained = rates(world, LearnedPolicy(trained, world.agent.activation))
    _, c_untrained = rates(world, LearnedPolicy(untrained, world.agent.activation))
    assert c_trained <= c_untrained - 0.4, (c_trained, c_untrained)


@pytest.mark.parametrize("seed", [0])
def test_untrained_network_is_no_better_than_chance_here(seed):
    # guards the margins above: if the room were easy, beating random would mean little
    world = make_world({"train.seed": seed}, base=ROOM)
    untrained = make_learner(world, 16, seed).params
    s, _ = rates(world, LearnedPolicy(untrained, world.agent.activation))
    assert s <= 0.1
