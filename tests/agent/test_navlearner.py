"""The navigator's learner (agent/navigator/learner.py) against slow references written from its
definitions, one world and one time index at a time in plain Python:

- ``GridReplay.sample``: the n-step return sum_{k<m} gamma^k r_{t+k}, where m is n or the first
  step inside the window whose episode ended (``done``) or was stopped (``cut``), that step's
  reward included; the bootstrap gamma^n from the state at t + n only when no step of the
  window ended; start times only where the whole window is still in the ring;
- ``NStepDQN.update``: the target G + gamma^n Q_target(s', a*), a* the allowed argmax of
  Q_online(s') (double Q) or GOAL where s' is a Safe State that allows it, and a parameter
  step along the gradient of the mean Huber loss plus the DQfD margin loss on teacher steps,
  found by finite differences of that loss written out here.

The reference keeps its own history of what was written (``History``), so it never reads the
grid it checks.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from navrl.agent import mlp
from navrl.agent.navigator.learner import GridReplay, NStepDQN
from navrl.agent.navigator.observation import GOAL_OUTPUT, N_NAV_ACTIONS

A = N_NAV_ACTIONS


class History:
    """Every step written into a GridReplay, kept in global time per world (lists of dicts),
    and the grid itself, filled through its public ``add_state`` / ``add_outcome``."""

    def __init__(self, capacity_t: int, n_worlds: int, d: int):
        self.replay = GridReplay(capacity_t, n_worlds, d)
        self.n_worlds, self.d = n_worlds, d
        self.steps: list[list[dict]] = []  # steps[t][w]
        self.where: dict[bytes, tuple[int, int]] = {}  # an observation's bytes -> (t, w)

    def write(self, rng: np.random.Generator, p_done: float, p_cut: float,
              p_ss: float = 0.3, reward_scale: float = 1.0,
              ends: np.ndarray | None = None) -> None:
        """One batched step of random content: state, then its outcome. ``ends`` (N,), where
        given, sets the episode ends instead: 0 none, 1 done, 2 cut."""
        n, d = self.n_worlds, self.d
        obs = rng.normal(size=(n, d)).astype(np.float32)
        mask = rng.random((n, A)) < 0.6
        mask[np.arange(n), rng.integers(0, A, n)] = True  # the shield always leaves one
        ss = rng.random(n) < p_ss
        act = np.array([rng.choice(np.flatnonzero(m)) for m in mask])
        rew = (reward_scale * rng.normal(size=n)).astype(np.float32)
        done = rng.random(n) < p_done
        cut = ~done & (rng.random(n) < p_cut)
        if ends is not None:
            done, cut = ends == 1, ends == 2
        demo = rng.random(n) < 0.4
        t = len(self.steps)
        self.steps.append([dict(obs=obs[w].copy(), mask=mask[w].copy(), ss=bool(ss[w]),
                                act=int(act[w]), rew=float(rew[w]), done=bool(done[w]),
                                cut=bool(cut[w]), demo=bool(demo[w])) for w in range(n)])
        for w in range(n):
            key = obs[w].tobytes()
            assert key not in self.where  # random rows never repeat; identifies a sample
            self.where[key] = (t, w)
        self.replay.add_state(obs, mask, ss)
        self.replay.add_outcome(act, rew, done, cut, demo)

    def identify(self, obs: np.ndarray) -> list[tuple[int, int]]:
        """(t, world) of each sampled start observation."""
        return [self.where[row.tobytes()] for row in obs]


def reference_window(hist: History, t: int, w: int, n: int, gamma: float):
    """(G, bootstrap discount, offset of the step that ended the window or None, its kind)
    for the window starting at time t in world w, step by step."""
    g = 0.0
    for k in range(n):
        step = hist.steps[t + k][w]
        g += gamma ** k * step["rew"]
        if step["done"] or step["cut"]:
            return g, 0.0, k, "done" if step["done"] else "cut"
    return g, gamma ** n, None, None


def valid_starts(hist: History, n: int) -> set[tuple[int, int]]:
    """Every (t, world) whose window t..t+n is written and not yet overwritten."""
    last, cap = len(hist.steps) - 1, hist.replay.T
    return {(t, w) for t in range(len(hist.steps)) for w in range(hist.n_worlds)
            if t >= last - cap + 1 and t + n <= last}


def filled(capacity_t, n_worlds, d, steps, seed, p_done=0.12, p_cut=0.08, **kw) -> History:
    rng = np.random.default_rng(seed)
    hist = History(capacity_t, n_worlds, d)
    for _ in range(steps):
        hist.write(rng, p_done, p_cut, **kw)
    return hist


# ----------------------------------------------------------------------------- GridReplay
def test_a_hand_computed_window_sums_up_to_the_episode_end_and_does_not_bootstrap():
    replay = GridReplay(8, 1, 1)
    rewards = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0]
    ends = [False, False, True, False, False, False]  # the episode ends at t = 2
    for t, (r, e) in enumerate(zip(rewards, ends)):
        replay.add_state(np.full((1, 1), t), np.ones((1, A), bool), np.zeros(1, bool))
        replay.add_outcome([0], [r], [e], [False], [False])
    # n = 3, gamma = 0.5: the valid starts are t = 0, 1, 2 (t + 3 <= 5)
    want = {0: (1 + 0.5 * 2 + 0.25 * 4, 0.0),  # the end is the window's last step
            1: (2 + 0.5 * 4, 0.0),  # the end is its second
            2: (4.0, 0.0)}  # its first: only that step's reward
    obs, _, g, boot_i, _, boot_gamma, _, _ = replay.sample(200, 3, 0.5, np.random.default_rng(0))
    starts = obs[:, 0].astype(int)
    assert set(starts) == {0, 1, 2}
    for t, gi, bg, bi in zip(starts, g, boot_gamma, boot_i):
        assert (gi, bg) == want[t]
        assert bi == (t + 3) % 8
    # after the episode, a full window bootstraps by gamma^3 from t + 3
    for t in range(6, 10):
        replay.add_state(np.full((1, 1), t), np.ones((1, A), bool), np.zeros(1, bool))
        replay.add_outcome([0], [1.0], [False], [False], [False])
    obs, _, g, _, _, boot_gamma, _, _ = replay.sample(400, 3, 0.5, np.random.default_rng(1))
    later = obs[:, 0] >= 3
    assert later.any()
    starts = obs[later, 0].astype(int)
    want_g = {3: 8 + 0.5 * 16 + 0.25 * 32, 4: 16 + 0.5 * 32 + 0.25, 5: 32 + 0.5 + 0.25,
              6: 1.75}
    assert all(gi == want_g[t] for t, gi in zip(starts, g[later]))
    assert np.all(boot_gamma[later] == 0.125)


@pytest.mark.parametrize("n", [1, 2, 3, 5])
@pytest.mark.parametrize("capacity_t, steps", [(40, 25), (13, 47)],
                         ids=["before-the-ring-wraps", "ring-wrapped"])
def test_sample_equals_the_per_world_reference(n, capacity_t, steps):
    """Worlds 0..2n+1 end an episode every n + 1 steps, each at its own phase, half of them
    by ``done`` and half by ``cut``: every window start meets an end at every offset (or none)
    in some world, on both sides of the ring's end. Two more worlds end at random."""
    gamma, periodic = 0.9, 2 * (n + 1)
    n_worlds = periodic + 2
    hist = History(capacity_t, n_worlds, 4)
    data = np.random.default_rng(10 * n + capacity_t)
    w = np.arange(periodic)
    for t in range(steps):
        ends = np.zeros(n_worlds, np.int64)
        ends[:periodic] = np.where((t + w) % (n + 1) == 0, 1 + (w >= n + 1), 0)
        ends[periodic:] = data.choice(3, 2, p=[0.8, 0.12, 0.08])
        hist.write(data, 0.0, 0.0, ends=ends)
    rng = np.random.default_rng(n)
    seen, ends_at, crossing, ends_past_the_wrap = set(), set(), set(), set()
    for _ in range(60):
        obs, act, g, boot_i, boot_b, boot_gamma, demo, mask = hist.replay.sample(
            64, n, gamma, rng)
        assert obs.shape == (64, 4) and act.dtype == np.int64
        for i, (t, w) in enumerate(hist.identify(obs)):
            step = hist.steps[t][w]
            want_g, want_bg, end, kind = reference_window(hist, t, w, n, gamma)
            # each discounted reward is rounded to the rewards' float32
            assert g[i] == pytest.approx(want_g, rel=1e-6, abs=1e-6)
            assert boot_gamma[i] == pytest.approx(want_bg, rel=1e-15)
            # the bootstrap state is the same world's, n steps on
            assert boot_b[i] == w
            np.testing.assert_array_equal(hist.replay.obs[boot_i[i], boot_b[i]],
                                          hist.steps[t + n][w]["obs"])
            assert (act[i], bool(demo[i])) == (step["act"], step["demo"])
            np.testing.assert_array_equal(mask[i], step["mask"])
            seen.add((t, w))
            ends_at.add((end, kind))
            if t % capacity_t + n >= capacity_t:  # the window runs past the ring's end
                crossing.add(t)
                if end is not None and t % capacity_t + end >= capacity_t:
                    ends_past_the_wrap.add(end)
    # only windows still whole in the ring are drawn, and every one of them is
    assert seen == valid_starts(hist, n)
    # every place an episode can end inside the window came up, of both kinds
    assert ends_at == {(None, None)} | {(k, kind) for k in range(n) for kind in ("done", "cut")}
    if capacity_t < steps:
        assert crossing
        if n > 1:
            assert ends_past_the_wrap, "no episode end was read from past the ring's end"


def test_ready_counts_the_windows_that_can_be_drawn():
    n, n_worlds, need = 3, 4, 30
    hist = History(100, n_worlds, 2)
    rng = np.random.default_rng(5)
    for _ in range(15):
        hist.write(rng, 0.1, 0.1)
        assert hist.replay.ready(n, need) == (len(valid_starts(hist, n)) >= need)


def test_safe_state_starts_are_kept_with_probability_safe_keep():
    # half the starts are Safe States; kept with p = 0.3, they are 0.3 / 1.3 of the draws
    hist = filled(200, 8, 3, 150, seed=3, p_ss=0.5)
    ss_keep, n = 0.3, 2
    rng = np.random.default_rng(7)
    is_ss = []
    for _ in range(50):
        obs = hist.replay.sample(256, n, 0.9, rng, ss_keep)[0]
        assert len(obs) == 256  # four candidates a sample leave enough at p = 0.3
        is_ss += [hist.steps[t][w]["ss"] for t, w in hist.identify(obs)]
    starts = valid_starts(hist, n)
    p_ss = np.mean([hist.steps[t][w]["ss"] for t, w in starts])
    want = p_ss * ss_keep / (p_ss * ss_keep + (1 - p_ss))
    sd = math.sqrt(want * (1 - want) / len(is_ss))
    assert abs(np.mean(is_ss) - want) < 5 * sd


# ----------------------------------------------------------------------------- NStepDQN
def q_ref(params: dict, x: np.ndarray, activation: str) -> np.ndarray:
    """Q-values of one observation in float64, from the network's definition."""
    p = {k: v.astype(np.float64) for k, v in params.items()}
    z = x.astype(np.float64) @ p["W1"] + p["b1"]
    h = {"relu": np.maximum(z, 0.0), "tanh": np.tanh(z)}[activation]
    return h @ p["W2"] + p["b2"]


def reference_target(hist, online, target, activation, t, w, n, gamma):
    """y = G + gamma^n Q_target(s', a*) (no bootstrap where the window ended): a* is GOAL at a
    Safe State that allows it, else the allowed action of the highest online Q-value."""
    g, bg, _, _ = reference_window(hist, t, w, n, gamma)
    if bg == 0.0:
        return g, None
    nxt = hist.steps[t + n][w]
    q_online = q_ref(online, nxt["obs"], activation)
    if nxt["ss"] and nxt["mask"][GOAL_OUTPUT]:
        a_star = GOAL_OUTPUT
    else:
        a_star = max((a for a in range(A) if nxt["mask"][a]), key=lambda a: q_online[a])
    return g + bg * q_ref(target, nxt["obs"], activation)[a_star], a_star


def reference_loss(params, batch, activation, margin, margin_weight):
    """Mean Huber(Q(s, a) - y) over the minibatch, plus margin_weight / nb times the sum over
    teacher steps of max over allowed a of (Q(s, a) + margin [a != a_E]) - Q(s, a_E)."""
    total = 0.0
    nb = len(batch)
    for s in batch:
        q = q_ref(params, s["obs"], activation)
        e = q[s["act"]] - s["y"]
        total += (0.5 * e * e if abs(e) <= 1 else abs(e) - 0.5) / nb
        if s["demo"] and margin_weight > 0:
            best = max(q[a] + margin * (a != s["act"]) for a in range(A) if s["mask"][a])
            total += margin_weight * (best - q[s["act"]]) / nb
    return total


def finite_difference_grad(params, batch, activation, margin, margin_weight, h=1e-6):
    p64 = {k: v.astype(np.float64) for k, v in params.items()}
    grads = {}
    for k, v in p64.items():
        g = np.zeros_like(v)
        for idx in np.ndindex(v.shape):
            old = v[idx]
            v[idx] = old + h
            up = reference_loss(p64, batch, activation, margin, margin_weight)
            v[idx] = old - h
            down = reference_loss(p64, batch, activation, margin, margin_weight)
            v[idx] = old
            g[idx] = (up - down) / (2 * h)
        grads[k] = g
    return grads


def learner_with_distinct_target(d, hidden, activation, seed, **kw) -> NStepDQN:
    """A learner whose target network differs from its online one, so that double Q (online
    argmax, target value) is told apart from a max over either network."""
    learner = NStepDQN(d, hidden, np.random.default_rng(seed), activation=activation, **kw)
    learner.target = mlp.init_params(d, hidden, A, activation, np.random.default_rng(seed + 1),
                                     "float32")
    for k in ("b1", "b2"):  # biases too, so every parameter shapes the targets
        learner.params[k] += np.random.default_rng(seed + 2).normal(
            0, 0.3, learner.params[k].shape).astype(np.float32)
    return learner


N_STEP, GAMMA = 3, 0.9


@pytest.fixture(scope="module")
def grid() -> History:
    # the ring wraps (capacity 12 < 40 steps); rewards large enough for |errors| > 1
    return filled(12, 6, 5, 40, seed=21, p_done=0.1, p_cut=0.08, p_ss=0.4, reward_scale=2.0)


@pytest.mark.parametrize("activation", ["relu", "tanh"])
def test_each_target_is_the_double_q_bootstrap_of_the_reference(grid, activation):
    """Batch 1, squared loss, SGD with step 1 and no clipping: the step on b2 at the taken
    action is exactly -(q - y), which gives back the learner's target y sample by sample."""
    kinds = set()
    for i in range(150):
        learner = learner_with_distinct_target(5, 8, activation, seed=1, huber=False,
                                               grad_clip=None)
        learner.opt = mlp.SGD(1.0)
        online, target = mlp.copy_params(learner.params), mlp.copy_params(learner.target)
        rng = np.random.default_rng(100 + i)
        obs = grid.replay.sample(1, N_STEP, GAMMA, copy.deepcopy(rng))[0]
        (t, w), = grid.identify(obs)
        a = grid.steps[t][w]["act"]
        learner.update(grid.replay, 1, N_STEP, GAMMA, rng)
        y = q_ref(online, obs[0], activation)[a] + (learner.params["b2"][a] - online["b2"][a])
        want, a_star = reference_target(grid, online, target, activation, t, w, N_STEP, GAMMA)
        assert y == pytest.approx(want, rel=1e-5, abs=1e-5)
        if a_star is None:
            kinds.add("no bootstrap")
            continue
        nxt = grid.steps[t + N_STEP][w]
        q_on, q_tg = q_ref(online, nxt["obs"], activation), q_ref(target, nxt["obs"], activation)
        allowed = np.flatnonzero(nxt["mask"])
        if a_star == GOAL_OUTPUT and nxt["ss"]:
            kinds.add("Safe State: GOAL")
        else:
            kinds.add("Safe State, GOAL masked" if nxt["ss"] else "double Q")
            if allowed[np.argmax(q_tg[allowed])] != a_star:
                kinds.add("the target's argmax differs")
            if np.argmax(q_on) != a_star:
                kinds.add("the unmasked argmax is masked")
    # the draws reached every case the rule tells apart
    assert kinds == {"no bootstrap", "Safe State: GOAL", "Safe State, GOAL masked", "double Q",
                     "the target's argmax differs", "the unmasked argmax is masked"}


def minibatch_of(grid, learner, activation, rng, batch):
    """The minibatch ``update`` will draw from ``rng`` (a copy is drawn from), with the
    reference targets from the learner's networks as they are now."""
    obs = grid.replay.sample(batch, N_STEP, GAMMA, copy.deepcopy(rng))[0]
    out = []
    for t, w in grid.identify(obs):
        step = grid.steps[t][w]
        y, _ = reference_target(grid, learner.params, learner.target, activation, t, w,
                                N_STEP, GAMMA)
        out.append(dict(obs=step["obs"], act=step["act"], mask=step["mask"],
                        demo=step["demo"], y=y))
    return out


@pytest.mark.parametrize("activation", ["relu", "tanh"])
@pytest.mark.parametrize("margin_weight", [0.0, 0.5])
def test_update_steps_along_the_gradient_of_the_reference_loss(grid, activation,
                                                               margin_weight):
    margin, batch = 0.8, 48
    learner = learner_with_distinct_target(5, 8, activation, seed=4, grad_clip=None)
    learner.opt = mlp.SGD(1.0)  # the step is minus the gradient itself
    before = mlp.copy_params(learner.params)
    rng = np.random.default_rng(9)
    mb = minibatch_of(grid, learner, activation, rng, batch)
    errors = [q_ref(before, s["obs"], activation)[s["act"]] - s["y"] for s in mb]
    # the minibatch has errors in both pieces of the Huber loss, and teacher steps
    assert min(map(abs, errors)) < 1 < max(map(abs, errors))
    assert any(s["demo"] for s in mb)
    want = finite_difference_grad(before, mb, activation, margin, margin_weight)
    loss = learner.update(grid.replay, batch, N_STEP, GAMMA, rng, margin=margin,
                          margin_weight=margin_weight)
    for k in mlp.PARAM_KEYS:
        step = learner.params[k].astype(np.float64) - before[k]
        np.testing.assert_allclose(-step, want[k], rtol=1e-3, atol=2e-6, err_msg=k)
    # what it returns is the mean squared TD error before the step
    assert loss == pytest.approx(np.mean(np.square(errors)), rel=1e-5)
    assert learner.n_updates == 1


def test_the_gradient_is_clipped_to_its_global_norm(grid):
    clip = 0.05
    learner = learner_with_distinct_target(5, 8, "relu", seed=4, grad_clip=clip)
    learner.opt = mlp.SGD(1.0)
    before = mlp.copy_params(learner.params)
    rng = np.random.default_rng(9)
    mb = minibatch_of(grid, learner, "relu", rng, 48)
    want = finite_difference_grad(before, mb, "relu", 0.8, 0.5)
    norm = math.sqrt(sum(float(np.sum(g * g)) for g in want.values()))
    assert norm > clip  # so the clip acts
    learner.update(grid.replay, 48, N_STEP, GAMMA, rng, margin=0.8, margin_weight=0.5)
    for k in mlp.PARAM_KEYS:
        step = learner.params[k].astype(np.float64) - before[k]
        np.testing.assert_allclose(-step, want[k] * clip / norm, rtol=1e-3, atol=1e-7,
                                   err_msg=k)


def test_adam_steps_on_the_reference_gradient_and_the_target_follows_by_polyak(grid):
    lr, tau = 5e-4, 0.3
    learner = learner_with_distinct_target(5, 8, "relu", seed=6, lr=lr, tau=tau)
    before, target_before = mlp.copy_params(learner.params), mlp.copy_params(learner.target)
    rng = np.random.default_rng(11)
    mb = minibatch_of(grid, learner, "relu", rng, 48)
    grads = finite_difference_grad(before, mb, "relu", 0.8, 0.5)
    norm = math.sqrt(sum(float(np.sum(g * g)) for g in grads.values()))
    learner.update(grid.replay, 48, N_STEP, GAMMA, rng, margin=0.8, margin_weight=0.5)
    scale = min(1.0, 10.0 / norm)  # the default clip, 10
    for k in mlp.PARAM_KEYS:
        g = grads[k] * scale
        # Adam's first step, bias-corrected: m / (1 - b1) = g, v / (1 - b2) = g^2
        want = -lr * g / (np.abs(g) + 1e-8)
        step = learner.params[k].astype(np.float64) - before[k]
        clear = np.abs(g) > 1e-5  # where float32 rounding cannot flip the gradient's sign
        np.testing.assert_allclose(step[clear], want[clear], rtol=1e-3, atol=1e-9, err_msg=k)
        assert np.all(np.abs(step) <= lr * (1 + 1e-3))
        # the target moves a fraction tau of the way to the updated online network
        np.testing.assert_allclose(learner.target[k],
                                   (1 - tau) * target_before[k] + tau * learner.params[k],
                                   rtol=1e-6, atol=1e-7, err_msg=k)


def test_a_grid_one_step_longer_than_the_window_draws_its_one_window():
    # the shortest grid the world checks allow (navigator.replay_steps > agent.n_step)
    n, gamma = 4, 0.5
    hist = filled(n + 1, 3, 2, 12, seed=8)
    obs, _, g, _, _, boot_gamma, _, _ = hist.replay.sample(30, n, gamma, np.random.default_rng(0))
    starts = hist.identify(obs)
    assert {t for t, _ in starts} == {12 - 1 - n}
    for (t, w), gi, bg in zip(starts, g, boot_gamma):
        want_g, want_bg, _, _ = reference_window(hist, t, w, n, gamma)
        assert (gi, bg) == (pytest.approx(want_g, rel=1e-6), want_bg)
