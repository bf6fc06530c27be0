"""The bundled weights in worlds/weights/ load, refuse a world of other settings, and act as
docs/results.md says."""

from __future__ import annotations

import math

import pytest
from support import WEIGHTS, WORLDS

from navrl.agent.registry import make_policy
from navrl.agent.weights import load_weights
from navrl.engine.env import VecEnv
from navrl.errors import WeightsError
from navrl.run.evaluate import evaluate, summarize_eval
from navrl.spaces import GOAL, SS
from navrl.world.loader import load_world, world_to_dict
from navrl.world.profiles import apply_preset

A = WORLDS / "a.yaml"


def reference_q(params: dict, x: list[float]) -> list[float]:
    """The paper's network by hand for one observation: tanh hidden layer, linear outputs,
    every dot product an exact sum rounded once (math.fsum)."""
    w1, b1, w2, b2 = (params[k].tolist() for k in ("W1", "b1", "W2", "b2"))
    h = [math.tanh(math.fsum([x[i] * w1[i][j] for i in range(len(x))] + [b1[j]]))
         for j in range(len(b1))]
    return [math.fsum([h[j] * w2[j][a] for j in range(len(h))] + [b2[a]])
            for a in range(len(b2))]


def test_paper_weights_were_trained_on_the_bundled_world_as_it_is_and_act_on_it():
    world = load_world(A)
    params, meta = load_weights(WEIGHTS / "a-paper.npz")
    # trained on a.yaml's own settings (the paper protocol): nothing to apply before they run
    assert meta["config"] == world_to_dict(world)
    assert (meta["activation"], meta["hybrid"]) == ("tanh", True)
    policy = make_policy("learned", world, WEIGHTS / "a-paper.npz")
    env = VecEnv(world, 8, seed=2026)
    env.reset()
    safe = learned = 0
    for _ in range(40):
        actions = policy(env)
        for b in range(env.num_worlds):
            if env.zone[b] == SS:  # the hybrid rule: GOAL in the Safe State
                assert actions[b] == GOAL
                safe += 1
                continue
            q = reference_q(params, env.obs[b].tolist())
            top = max(q)
            assert q[actions[b]] >= top - 1e-9  # the greedy action (either one of a tie)
            learned += 1
        env.step(actions)
    assert safe and learned  # both branches were seen


def test_shaped_weights_refuse_a_world_of_another_encoding_when_not_given_their_settings():
    # the CLI applies the settings the weights carry (tests/agent/test_settings.py); the
    # library call on a world of other settings refuses
    with pytest.raises(WeightsError, match="encoding"):
        make_policy("learned", load_world(A), WEIGHTS / "a-shaped.npz")
    make_policy("learned", apply_preset(load_world(A), "shaped"), WEIGHTS / "a-shaped.npz")


@pytest.mark.slow
def test_shaped_weights_reach_waypoints_on_the_documented_cases():
    # docs/results.md: 60.6 % success on cases 0..499 of seed 2026, mission A; here the first
    # 60 of those cases, with a margin for the smaller sample
    world = apply_preset(load_world(A), "shaped")
    s = summarize_eval(evaluate(world, make_policy("learned", world, WEIGHTS / "a-shaped.npz"),
                                60, seed=2026, worlds=60, mission="A"))
    assert s["success_rate"] >= 0.35
    assert s["mean_waypoints_reached"] >= 8
