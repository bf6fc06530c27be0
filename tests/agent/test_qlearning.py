"""Q-learning: Eq. 4 by hand, termination vs truncation, exploration statistics, convergence
to value iteration on a chain, bit-exact resume."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from navrl.agent import mlp
from navrl.agent.qlearning import (
    DQNLearner,
    PaperLearner,
    boltzmann,
    epsilon_greedy,
    eq4_targets,
    exploration_value,
    hybrid_actions,
)
from navrl.errors import TrainingDiverged
from navrl.spaces import CS, DS, GOAL, NUM_ACTIONS, SS
from navrl.world.schema import Agent

CHI2_5DOF_P001 = 20.52  # chi-square critical value, 5 degrees of freedom, p = 0.001


# --------------------------------------------------------------------------- Eq. 4
def test_eq4_hand_computed_transition():
    # Q(s,a) = 0.4, r = 0.6, max Q(s',.) = 1.2, alpha = 0.5, gamma = 0.9:
    # TD error = 0.6 + 0.9 * 1.2 - 0.4 = 1.28, so y = 0.4 + 0.5 * 1.28 = 1.04
    y = eq4_targets(np.array([0.4]), np.array([0.6]), np.array([1.2]), np.array([False]),
                    0.5, 0.9)
    np.testing.assert_allclose(y, [1.04], rtol=1e-14)


def test_termination_stops_the_bootstrap_and_truncation_does_not():
    # Row 0 ends in a collision (terminated): y = Q + alpha (r - Q) = 0.4 + 0.5 (0.6 - 0.4) = 0.5.
    # Row 1 hit the step cap (truncated, not terminated): it bootstraps, y = 1.04 as above.
    # Passing the truncation flag where the termination flag belongs gives [1.04, 0.5].
    terminated = np.array([True, False])
    truncated = np.array([False, True])
    args = (np.array([0.4, 0.4]), np.array([0.6, 0.6]), np.array([1.2, 1.2]))
    np.testing.assert_allclose(eq4_targets(*args, terminated, 0.5, 0.9), [0.5, 1.04])
    assert not np.allclose(eq4_targets(*args, truncated, 0.5, 0.9), [0.5, 1.04])


def test_scalar_and_array_eq4_agree():
    for term in (False, True):
        y = eq4_targets(0.4, 0.6, 1.2, term, 0.5, 0.9)
        assert y == pytest.approx(0.5 if term else 1.04, rel=1e-14)


@pytest.mark.parametrize("terminated", [True, False], ids=["terminated", "truncated"])
def test_paper_learner_loss_uses_termination_flag(terminated):
    cfg = Agent(hybrid=False)
    learner = PaperLearner(cfg, 4, np.random.default_rng(0))
    s, s2 = np.array([[0.1, 0.2, 0.3, 0.4]]), np.array([[0.4, 0.3, 0.2, 0.1]])
    q, q2 = learner.q_values(s)[0], learner.q_values(s2)[0]
    r = 0.6
    td = r - q[2] if terminated else r + cfg.gamma * q2.max() - q[2]
    n, loss = learner.observe(s, np.array([2]), np.array([r]), s2, np.array([terminated]))
    # squared loss of the Eq. 4 target: 0.5 (Q - y)^2 = 0.5 (alpha * td)^2
    assert n == 1
    assert loss == pytest.approx(0.5 * (cfg.alpha * td) ** 2, rel=1e-12)


# --------------------------------------------------------------------------- exploration
def test_boltzmann_at_zero_temperature_is_argmax():
    q = np.random.default_rng(1).normal(size=(1000, NUM_ACTIONS))
    for t in (0.0, 1e-9):
        np.testing.assert_array_equal(boltzmann(q, t, np.random.default_rng(2)), q.argmax(1))


def test_boltzmann_is_stable_for_huge_values():
    q = np.array([[1e4, 2e4, -1e300, 0.0, 3e4, 1e308]])
    a = boltzmann(np.repeat(q, 100, axis=0), 1.0, np.random.default_rng(3))
    assert (a == 5).all()


def _chi2(counts: np.ndarray, probs: np.ndarray) -> float:
    expected = probs * counts.sum()
    return float(np.sum((counts - expected) ** 2 / expected))


def test_boltzmann_at_high_temperature_is_uniform():
    q = np.tile(np.random.default_rng(4).normal(size=NUM_ACTIONS), (60_000, 1))
    a = boltzmann(q, 1e6, np.random.default_rng(5))
    counts = np.bincount(a, minlength=NUM_ACTIONS)
    assert _chi2(counts, np.full(NUM_ACTIONS, 1 / NUM_ACTIONS)) < CHI2_5DOF_P001


def test_boltzmann_frequencies_match_softmax():
    q_row = np.array([1.0, 0.0, 2.0, -1.0, 0.5, 0.0])
    temperature = 0.7
    probs = np.exp(q_row / temperature) / np.exp(q_row / temperature).sum()
    a = boltzmann(np.tile(q_row, (100_000, 1)), temperature, np.random.default_rng(6))
    counts = np.bincount(a, minlength=NUM_ACTIONS)
    assert _chi2(counts, probs) < CHI2_5DOF_P001


def test_boltzmann_is_deterministic_given_rng():
    q = np.random.default_rng(7).normal(size=(50, NUM_ACTIONS))
    a1 = boltzmann(q, 0.5, np.random.default_rng(8))
    a2 = boltzmann(q, 0.5, np.random.default_rng(8))
    np.testing.assert_array_equal(a1, a2)


@pytest.mark.parametrize("epsilon", [0.0, 0.3, 1.0], ids=["greedy", "eps0.3", "uniform"])
def test_epsilon_greedy_frequencies(epsilon):
    q_row = np.array([0.0, 1.0, 3.0, 2.0, -1.0, 0.5])  # greedy action 2
    a = epsilon_greedy(np.tile(q_row, (60_000, 1)), epsilon, np.random.default_rng(9))
    counts = np.bincount(a, minlength=NUM_ACTIONS)
    probs = np.full(NUM_ACTIONS, epsilon / NUM_ACTIONS)
    probs[2] += 1 - epsilon
    if epsilon == 0.0:
        assert (a == 2).all()
    else:
        assert _chi2(counts, probs) < CHI2_5DOF_P001


@pytest.mark.parametrize("index,expected", [(0, 1.0), (100, 0.99 ** 100), (1000, 0.05)],
                         ids=["first", "decayed", "floored"])
def test_exploration_value_schedule(index, expected):
    assert exploration_value(index, 1.0, 0.99, 0.05) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("hybrid,expected", [(True, [GOAL, 1, 4, GOAL]), (False, [0, 1, 4, 5])],
                         ids=["hybrid", "network-everywhere"])
def test_hybrid_rule_replaces_safe_state_actions_with_goal(hybrid, expected):
    actions = hybrid_actions(np.array([0, 1, 4, 5]), np.array([SS, CS, DS, SS]), hybrid)
    np.testing.assert_array_equal(actions, expected)


def test_act_greedy_with_hybrid_rule():
    learner = PaperLearner(Agent(), 16, np.random.default_rng(10))
    obs = np.random.default_rng(11).random((4, 16))
    a = learner.act(obs, np.array([SS, CS, DS, SS]), np.random.default_rng(0), greedy=True)
    greedy = learner.q_values(obs).argmax(1)
    np.testing.assert_array_equal(a, [GOAL, greedy[1], greedy[2], GOAL])


# --------------------------------------------------------------------------- the paper learner
def _random_batch(seed: int, n: int, d: int = 16):
    rng = np.random.default_rng(seed)
    return (rng.random((n, d)), rng.integers(0, NUM_ACTIONS, n), rng.normal(0, 0.5, n),
            rng.random((n, d)), rng.random(n) < 0.1)


def test_rows_are_applied_one_after_another_in_row_order():
    obs, actions, rewards, next_obs, term = _random_batch(12, 5)
    batched = PaperLearner(Agent(), 16, np.random.default_rng(13))
    one_by_one = PaperLearner(Agent(), 16, np.random.default_rng(13))
    n, loss = batched.observe(obs, actions, rewards, next_obs, term)
    total = 0.0
    for i in range(5):
        total += one_by_one.observe(obs[i:i + 1], actions[i:i + 1], rewards[i:i + 1],
                                    next_obs[i:i + 1], term[i:i + 1])[1]
    assert n == 5 and loss == pytest.approx(total, rel=1e-14)
    for k in mlp.PARAM_KEYS:
        np.testing.assert_array_equal(batched.params[k], one_by_one.params[k])


def test_learn_mask_skips_rows():
    obs, actions, rewards, next_obs, term = _random_batch(14, 3)
    learner = PaperLearner(Agent(), 16, np.random.default_rng(15))
    before = mlp.copy_params(learner.params)
    actions[0] = GOAL  # a Safe-State row: not a network output, masked out
    assert learner.observe(obs, actions, rewards, next_obs, term,
                           np.array([False, False, False])) == (0, 0.0)
    for k in mlp.PARAM_KEYS:
        np.testing.assert_array_equal(learner.params[k], before[k])
    assert learner.observe(obs, actions, rewards, next_obs, term,
                           np.array([False, True, True]))[0] == 2
    with pytest.raises(ValueError, match="not a network output"):
        learner.observe(obs, actions, rewards, next_obs, term)


@pytest.mark.parametrize("make", [PaperLearner, DQNLearner], ids=["paper", "dqn"])
def test_divergence_raises(make):
    cfg = Agent(learning_starts=1, batch_size=2)
    learner = make(cfg, 16, np.random.default_rng(16))
    obs, actions, rewards, next_obs, term = _random_batch(17, 2)
    with pytest.raises(TrainingDiverged, match="diverged"):
        learner.observe(obs, actions, np.array([np.inf, np.inf]), next_obs, term)


def test_nan_weights_raise():
    learner = PaperLearner(Agent(), 16, np.random.default_rng(18))
    learner.params["W1"][0, 0] = np.nan
    obs, actions, rewards, next_obs, term = _random_batch(19, 1)
    obs[0, 0] = 1.0
    with pytest.raises(TrainingDiverged):
        learner.observe(obs, actions, rewards, next_obs, term)


# --------------------------------------------------------------------------- the chain MDP
N_CHAIN, LEFT, RIGHT, GAMMA = 5, 0, 1, 0.9


def _chain_step(s: np.ndarray, a: np.ndarray):
    """States 0..4, 4 is terminal; right moves up, left moves down (floored at 0); reward 1 on
    reaching 4."""
    s2 = np.where(a == RIGHT, s + 1, np.maximum(s - 1, 0))
    done = s2 == N_CHAIN - 1
    return s2, done.astype(float), done


def _chain_q_star() -> np.ndarray:
    """Tabular value iteration; Q*[s, a] for the non-terminal states 0..3."""
    q = np.zeros((N_CHAIN, 2))
    for _ in range(200):
        v = q.max(axis=1)
        v[N_CHAIN - 1] = 0.0
        new = np.zeros_like(q)
        for s in range(N_CHAIN - 1):
            for a in (LEFT, RIGHT):
                s2, r, done = _chain_step(np.array([s]), np.array([a]))
                new[s, a] = r[0] + GAMMA * (0.0 if done[0] else v[s2[0]])
        q = new
    return q[:N_CHAIN - 1]


def test_chain_value_iteration_reference():
    # V*(3) = 1, V*(s) = 0.9^(3-s); Q*(0, left) = 0.9 V*(0) = 0.6561
    q = _chain_q_star()
    np.testing.assert_allclose(q[:, RIGHT], [0.729, 0.81, 0.9, 1.0])
    np.testing.assert_allclose(q[:, LEFT], [0.6561, 0.6561, 0.729, 0.81])


def _train_on_chain(learner, n_steps: int, rows: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    eye = np.eye(N_CHAIN)
    for _ in range(n_steps):
        s = rng.integers(0, N_CHAIN - 1, rows)  # random exploration over non-terminal states
        a = rng.integers(0, 2, rows)
        s2, r, done = _chain_step(s, a)
        learner.observe(eye[s], a, r, eye[s2], done)
    return learner.q_values(eye[:N_CHAIN - 1])


@pytest.mark.slow
def test_paper_learner_reaches_value_iteration_on_chain():
    cfg = Agent(hidden=32, lr=0.05, alpha=0.5, gamma=GAMMA, hybrid=False)
    learner = PaperLearner(cfg, N_CHAIN, np.random.default_rng(20), n_actions=2)
    q = _train_on_chain(learner, 2500, 8, seed=21)  # 20,000 online updates
    assert np.max(np.abs(q - _chain_q_star())) < 0.05


@pytest.mark.slow
def test_dqn_learner_reaches_value_iteration_on_chain():
    cfg = Agent(hidden=32, lr=0.003, alpha=1.0, gamma=GAMMA, optimizer="adam", hybrid=False,
                replay_size=2000, batch_size=32, learning_starts=100, target_update=50,
                double_q=True)
    learner = DQNLearner(cfg, N_CHAIN, np.random.default_rng(22), n_actions=2)
    q = _train_on_chain(learner, 3000, 4, seed=23)
    assert np.max(np.abs(q - _chain_q_star())) < 0.05


# --------------------------------------------------------------------------- resume
RESUME_CASES = {
    "paper-sgd": (PaperLearner, Agent()),
    "paper-adam-clip": (PaperLearner, Agent(optimizer="adam", grad_clip=1.0)),
    "dqn-adam": (DQNLearner, Agent(optimizer="adam", replay_size=150, batch_size=8,
                                   learning_starts=20, target_update=7, loss="huber")),
    "dqn-momentum": (DQNLearner, Agent(optimizer="momentum", replay_size=500, batch_size=8,
                                       learning_starts=20, target_update=7, train_every=3,
                                       double_q=False)),
}


@pytest.mark.parametrize("case", list(RESUME_CASES), ids=list(RESUME_CASES))
def test_state_dict_resume_is_bit_identical(case):
    make, cfg = RESUME_CASES[case]
    data = [_random_batch(100 + i, 2) for i in range(200)]
    straight = make(cfg, 16, np.random.default_rng(30))
    for batch in data:
        straight.observe(*batch)

    first = make(cfg, 16, np.random.default_rng(30))
    for batch in data[:100]:
        first.observe(*batch)
    saved = first.state_dict()
    for batch in data[100:110]:  # training on after the snapshot must not change it
        first.observe(*batch)
    resumed = make(cfg, 16, np.random.default_rng(999))  # different init: all comes from saved
    resumed.load_state_dict(saved)
    for batch in data[100:]:
        resumed.observe(*batch)

    assert resumed.n_updates == straight.n_updates > 50
    for k in mlp.PARAM_KEYS:
        np.testing.assert_array_equal(resumed.params[k], straight.params[k], err_msg=k)
    if make is DQNLearner:
        for k in mlp.PARAM_KEYS:
            np.testing.assert_array_equal(resumed.target[k], straight.target[k])


def test_state_dict_holds_only_arrays_and_scalars():
    cfg = Agent(optimizer="adam", learning_starts=1, batch_size=2)
    learner = DQNLearner(cfg, 16, np.random.default_rng(31))
    learner.observe(*_random_batch(32, 3))
    for k, v in learner.state_dict().items():
        assert isinstance(v, np.ndarray) and v.dtype != object, k


def test_float32_learners_keep_float32():
    for make in (PaperLearner, DQNLearner):
        cfg = dataclasses.replace(Agent(dtype="float32"), learning_starts=1, batch_size=4)
        learner = make(cfg, 16, np.random.default_rng(33))
        for i in range(3):
            learner.observe(*_random_batch(34 + i, 4))
        assert learner.n_updates > 0
        for k in mlp.PARAM_KEYS:
            assert learner.params[k].dtype == np.float32
