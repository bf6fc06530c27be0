"""Worlds stepped in several processes: the arrays of one VecEnv, step by step, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from navrl.engine.env import VecEnv
from navrl.engine.shards import ShardedVecEnv, WorkerError, can_fork, shard_bounds

pytestmark = pytest.mark.skipif(not can_fork(), reason="shards need the fork start method")

RESULT_ARRAYS = ("obs", "final_obs", "reward", "terminated", "truncated", "state_class", "zone",
                 "final_zone")


def assert_same_step(one, many) -> None:
    """Two StepResults hold the same arrays (values, dtypes and shapes), records included."""
    for name in RESULT_ARRAYS:
        a, b = getattr(one, name), getattr(many, name)
        assert a.dtype == b.dtype, name
        np.testing.assert_array_equal(a, b, err_msg=name)
    for term in one.terms:
        np.testing.assert_array_equal(one.terms[term], many.terms[term], err_msg=term)
    assert (one.episodes is None) == (many.episodes is None)
    if one.episodes is not None:
        for name in one.episodes.__dataclass_fields__:
            a, b = getattr(one.episodes, name), getattr(many.episodes, name)
            if name == "terms":
                for term in a:
                    np.testing.assert_array_equal(a[term], b[term])
            else:
                np.testing.assert_array_equal(a, b, err_msg=name)


def assert_same_state(one: VecEnv, many: ShardedVecEnv) -> None:
    a, b = one.state_dict(), many.state_dict()
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype, k
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_shard_bounds_cover_the_rows_once_in_order():
    for b, p in [(7, 3), (1024, 2), (5, 5), (9, 2)]:
        bounds = shard_bounds(b, p)
        rows = np.concatenate([np.arange(lo, hi) for lo, hi in bounds])
        np.testing.assert_array_equal(rows, np.arange(b))
        sizes = [hi - lo for lo, hi in bounds]
        assert max(sizes) - min(sizes) <= 1


@pytest.mark.parametrize("worlds, processes, limit, prefetch, steps", [
    (12, 2, None, 256, 300), (7, 3, 24, 4, 160), (5, 2, None, 3, 300)],
    ids=["B12-P2", "B7-P3-episode-limit-ring-wraps", "B5-P2-ring-wraps"])
def test_sharded_steps_equal_one_vecenv_bit_for_bit(room, monkeypatch, worlds, processes, limit,
                                                    prefetch, steps):
    # a small PREFETCH makes the shared ring of first states wrap around many times
    monkeypatch.setattr(VecEnv, "PREFETCH", prefetch)
    acts = np.random.default_rng(3).integers(0, 7, (steps, worlds))  # GOAL (6) included
    one = VecEnv(room, worlds, seed=5, episode_limit=limit)
    with ShardedVecEnv(room, worlds, seed=5, processes=processes, episode_limit=limit) as many:
        np.testing.assert_array_equal(one.reset(), many.reset())
        ended = 0
        for a in acts:
            r_one, r_many = one.step(a), many.step(a)
            assert_same_step(r_one, r_many)
            for name in ("zone", "active", "target_bearing"):
                np.testing.assert_array_equal(getattr(one, name), getattr(many, name))
            assert many.next_episode == one.next_episode
            ended += 0 if r_one.episodes is None else len(r_one.episodes)
        assert_same_state(one, many)
    # the test saw what it is about: restarts across shards, and the ring wrapped
    assert ended > 2 * worlds
    if prefetch < 256:
        assert one.next_episode > worlds + 2 * prefetch
    if limit is not None:
        assert not one.active.all()  # the budget was reached: worlds stopped, as autoreset does


def test_a_checkpoint_moves_between_one_process_and_several(room):
    acts = np.random.default_rng(11).integers(0, 7, (240, 6))
    one = VecEnv(room, 6, seed=2)
    one.reset()
    for a in acts[:80]:
        one.step(a)
    with ShardedVecEnv(room, 6, seed=2, processes=2) as many:
        many.load_state_dict(one.state_dict())
        for a in acts[80:160]:
            assert_same_step(one.step(a), many.step(a))
        back = VecEnv(room, 6, seed=2)
        back.load_state_dict(many.state_dict())
    for a in acts[160:]:
        assert_same_step(one.step(a), back.step(a))


def test_a_failing_worker_is_an_error_naming_it_with_its_traceback(room):
    with ShardedVecEnv(room, 4, seed=0, processes=2) as many:
        many.reset()
        worker = many.workers[0]
        many.boxes[0].actions[...] = 99  # what a step would never write: the worker's env rejects it
        with pytest.raises(WorkerError, match="actions must be integers in 0..6"):
            worker.call("step")
        many.step(np.zeros(4, np.int64))  # the worker stays up after a failed request
        worker.proc.kill()
        worker.proc.join()
        with pytest.raises(WorkerError, match="a simulator worker ended"):
            many.step(np.zeros(4, np.int64))


def test_processes_beyond_the_worlds_are_refused(room):
    with pytest.raises(ValueError, match="processes must be in 1..3"):
        ShardedVecEnv(room, 3, processes=4)
