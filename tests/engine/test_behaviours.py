"""The behaviour registry: what it refuses, the built-ins' one-world forms, the shared hold rule in
both forms, and world files validated against it."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from support import make_world

from navrl.engine.behaviours import Behaviour, lookup, names, register, without_one_world_form
from navrl.engine.behaviours.base import held, held1
from navrl.errors import WorldError
from navrl.world import motions
from navrl.world.motions import MotionRule


def test_the_built_ins_are_registered_with_one_world_forms():
    assert names()[:4] == ("static", "bounce", "wander", "patrol")
    assert without_one_world_form(["static", "bounce", "wander", "patrol"]) == []
    assert [lookup(n).rule for n in names()[:4]] == [motions.STATIC, motions.BOUNCE,
                                                     motions.WANDER, motions.PATROL]
    assert [lookup(n).keeps_course for n in names()[:4]] == [False, False, False, True]


def test_register_refuses_what_would_break_an_engine():
    class NoRule(Behaviour):
        pass

    class NoMove(Behaviour):
        rule = MotionRule("test-no-move")

    class HalfOneWorld(Behaviour):
        rule = MotionRule("test-half")

        def propose(self, sim, cols):
            pass

        def propose1(self, w, nx, ny, arrive):
            pass

        def settle(self, sim, step):  # the one-world form would not react alike
            pass

    class Taken(Behaviour):
        rule = MotionRule("bounce")

        def propose(self, sim, cols):
            pass

    with pytest.raises(TypeError, match="rule must be"):
        register(NoRule)
    with pytest.raises(ValueError, match="does not define propose"):
        register(NoMove)
    with pytest.raises(ValueError, match="settle and settle1 come as a pair"):
        register(HalfOneWorld)
    with pytest.raises(ValueError, match="already registered"):
        register(Taken)
    with pytest.raises(TypeError, match="Behaviour subclass"):
        register(object)
    assert not {"test-no-move", "test-half"} & set(names() + motions.names())


def test_held_and_held1_are_one_rule():
    for closing, own, keeps in itertools.product((False, True), repeat=3):
        batched = held(np.array([closing]), np.array([own]), np.array([keeps]))[0]
        assert batched == held1(closing, own, keeps)
        # a pair without a course-keeper holds whatever closes in; with one, only the slot
        # whose own move closes in on the other's present centre
        assert held1(closing, own, keeps) == (closing and (own or not keeps))


@pytest.mark.parametrize("key,value,where,hint", [
    ("dynamic.random.motion", "wandr", "dynamic.random.motion", "did you mean 'wander'?"),
    ("dynamic.random.motion", "patrol", "dynamic.random.motion", "(got 'patrol')"),
    ("dynamic.obstacles", [{"shape": "cylinder", "center": [4, 4],
                            "motion": {"kind": "bonce", "speed": 0.2}}],
     "dynamic.obstacles[0].motion.kind", "did you mean 'bounce'?"),
])
def test_motion_names_are_checked_against_the_registry(key, value, where, hint):
    with pytest.raises(WorldError) as err:
        make_world({key: value})
    message = str(err.value)
    assert f"{where}: must be one of" in message and hint in message
