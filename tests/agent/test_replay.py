"""The replay ring and the n-step window, against slow references written transition by
transition."""

from __future__ import annotations

import numpy as np
import pytest

from navrl.agent.qlearning import DQNLearner
from navrl.agent.replay import NStepWindow, ReplayBuffer, transition_bytes
from navrl.world.schema import Agent


def batch(rng, n, d=4):
    return (rng.random((n, d)), rng.integers(0, 6, n), rng.normal(size=n), rng.random((n, d)),
            rng.random(n) < 0.2)


def test_ring_keeps_the_last_capacity_transitions_in_order():
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(10, 4)
    reference = []  # a plain list, trimmed to the capacity
    for n in (3, 4, 6, 0, 12, 1):
        obs, a, r, nxt, term = batch(rng, n)
        buf.add(obs, a, r, nxt, term)
        reference += list(zip(obs, a, r, nxt, term))
        reference = reference[-10:]
    assert len(buf) == 10 and buf.added == 26
    # row (pos + i) % C holds the i-th oldest transition
    for i, (obs, a, r, nxt, term) in enumerate(reference):
        j = (buf.pos + i) % 10
        np.testing.assert_array_equal(buf.obs[j], obs)
        assert (buf.actions[j], buf.rewards[j], buf.terminated[j]) == (a, r, term)
        np.testing.assert_array_equal(buf.next_obs[j], nxt)


def test_samples_are_stored_rows_drawn_by_the_generator():
    rng = np.random.default_rng(1)
    buf = ReplayBuffer(50, 4)
    buf.add(*batch(rng, 30))
    idx = np.random.default_rng(7).integers(0, 30, size=16)
    obs, a, r, nxt, term, h = buf.sample(16, np.random.default_rng(7))
    np.testing.assert_array_equal(obs, buf.obs[idx])
    np.testing.assert_array_equal(a, buf.actions[idx])
    assert (h == 1).all()


def test_float32_observations_are_stored_as_the_float32_network_sees_them():
    rng = np.random.default_rng(2)
    buf = ReplayBuffer(8, 4, np.float32)
    obs, a, r, nxt, term = batch(rng, 8)
    buf.add(obs, a, r, nxt, term)
    np.testing.assert_array_equal(buf.obs, obs.astype(np.float32))
    assert buf.rewards.dtype == np.float32


def test_a_million_transitions_of_24_float32_inputs_fit_in_200_mb():
    # 2 x 24 x 4 bytes of observations + 1 action + 4 reward + 1 flag + 1 horizon = 199 bytes
    assert transition_bytes(24, np.float32) == 2 * 24 * 4 + 1 + 4 + 1 + 1
    buf = ReplayBuffer(1000, 24, np.float32)
    assert buf.nbytes == 1000 * transition_bytes(24, np.float32)
    assert 1_000_000 * transition_bytes(24, np.float32) <= 200e6


def reference_nstep(traj, n, gamma):
    """Per world, the n-step transitions of a trajectory, written out one step at a time.
    ``traj``: list of (obs, action, reward, next_obs, terminated, ended, learn) for one world."""
    out = []
    for t, (obs, a, _, _, _, _, learn) in enumerate(traj):
        if not learn:
            continue
        ret, k = 0.0, 0
        while True:
            _, _, r, nxt, term, ended, _ = traj[t + k]
            ret += gamma ** k * r
            k += 1
            if k == n or ended:
                out.append((t + k - 1, obs, a, ret, nxt, term, k))
                break
            if t + k >= len(traj):  # still open when the trajectory stops
                break
    return out


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_nstep_window_equals_the_reference_for_every_world(n):
    rng = np.random.default_rng(n)
    b, d, steps, gamma = 4, 3, 40, 0.9
    window = NStepWindow(n, b, d, gamma)
    trajectories = [[] for _ in range(b)]
    got = [[] for _ in range(b)]
    for t in range(steps):
        obs, a, r, nxt = rng.random((b, d)), rng.integers(0, 6, b), rng.normal(size=b), \
            rng.random((b, d))
        term = rng.random(b) < 0.08
        ended = term | (rng.random(b) < 0.05)
        learn = rng.random(b) < 0.7
        for w in range(b):
            trajectories[w].append((obs[w], a[w], r[w], nxt[w], term[w], ended[w], learn[w]))
        closed = window.push(obs, a, r, nxt, term, ended, learn)
        if closed:
            c_obs, c_a, c_r, c_next, c_term, c_h = closed
            for i in range(len(c_a)):
                # which world: the one whose next_obs this is
                w = int(np.flatnonzero((nxt == c_next[i]).all(1))[0])
                got[w].append((t, c_obs[i], c_a[i], c_r[i], c_next[i], c_term[i], c_h[i]))
    for w in range(b):
        want = reference_nstep(trajectories[w], n, gamma)
        assert len(got[w]) == len(want)
        for g, e in zip(sorted(got[w], key=lambda x: (x[0], -int(x[6]))),
                        sorted(want, key=lambda x: (x[0], -int(x[6])))):
            assert g[0] == e[0] and g[2] == e[2] and g[5] == e[5] and g[6] == e[6]
            np.testing.assert_array_equal(g[1], e[1])
            np.testing.assert_array_equal(g[4], e[4])
            assert g[3] == pytest.approx(e[3], rel=1e-12)


def test_one_step_window_gives_the_plain_transitions_in_row_order():
    rng = np.random.default_rng(3)
    window = NStepWindow(1, 5, 2, 0.9)
    obs, a, r, nxt = rng.random((5, 2)), rng.integers(0, 6, 5), rng.normal(size=5), \
        rng.random((5, 2))
    learn = np.array([True, False, True, True, False])
    c_obs, c_a, c_r, c_next, c_term, c_h = window.push(obs, a, r, nxt, np.zeros(5, bool),
                                                       np.zeros(5, bool), learn)
    np.testing.assert_array_equal(c_obs, obs[learn])
    np.testing.assert_array_equal(c_r, r[learn])
    np.testing.assert_array_equal(c_next, nxt[learn])
    assert (c_h == 1).all()


def test_updates_per_step_and_the_replay_ratio():
    cfg = Agent(replay_size=1000, batch_size=16, learning_starts=10, train_every=2,
                updates_per_step=3)
    learner = DQNLearner(cfg, 4, np.random.default_rng(0), num_worlds=8)
    rng = np.random.default_rng(4)
    updates = 0
    for _ in range(20):
        obs, a, r, nxt, term = batch(rng, 8)
        n, _ = learner.observe(obs, a, r * 0.1, nxt, term)
        updates += n
    # stored from the first call; learning once 10 are stored, i.e. on calls 2, 4, ..., 20
    assert updates == 3 * 10 and learner.n_updates == 30
    assert learner.replay_ratio == pytest.approx(30 * 16 / (20 * 8))


def test_nstep_targets_discount_the_bootstrap_by_gamma_to_the_horizon():
    # one transition with horizon 3: y = q + alpha (R + gamma^3 max Q' - q) with the target net
    cfg = Agent(alpha=1.0, gamma=0.9, lr=1e-3, n_step=3, double_q=False, replay_size=10,
                batch_size=1)
    learner = DQNLearner(cfg, 2, np.random.default_rng(5))
    obs, nxt = np.array([[0.3, -0.2]]), np.array([[0.1, 0.4]])
    q = learner.q_values(obs)[0, 2]
    q_next = learner.q_values(nxt)[0].max()  # target net == online net before any update
    w2 = learner.params["W2"].copy()
    b2 = learner.params["b2"].copy()
    h = np.tanh(obs @ learner.params["W1"] + learner.params["b1"])[0]
    learner.update(obs, np.array([2]), np.array([1.5]), nxt, np.array([False]),
                   np.array([3], np.uint8))
    y = 1.5 + 0.9 ** 3 * q_next
    # SGD on 0.5 (q - y)^2: the output bias of action 2 moved by -lr (q - y)
    assert learner.params["b2"][2] - b2[2] == pytest.approx(-1e-3 * (q - y), rel=1e-9)
    assert learner.params["W2"][:, 2] - w2[:, 2] == pytest.approx(-1e-3 * (q - y) * h, rel=1e-9)
