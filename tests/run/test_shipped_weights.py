"""The bundled weights in worlds/weights/ load, refuse a world of other settings, and act as
docs/results.md says."""

from __future__ import annotations

import pytest
from support import WEIGHTS, WORLDS

from navrl.agent.registry import make_policy
from navrl.errors import WeightsError
from navrl.run.evaluate import evaluate, summarize_eval
from navrl.world.loader import load_world
from navrl.world.profiles import apply_preset

A = WORLDS / "a.yaml"


def test_paper_weights_drive_the_bundled_world_as_it_is():
    make_policy("learned", load_world(A), WEIGHTS / "a-paper.npz")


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
